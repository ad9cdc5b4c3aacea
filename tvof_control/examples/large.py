"""A large heterogeneous scenario for scale benchmarks: ``large_scenario(N)``."""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.sparse as sp

from ..errors import GainError, ShapeError
from ..io.scenario_type import Scenario
from ..model.delay import Delay
from ..model.formation import Formation
from ..model.problem import TVOFProblem
from ..model.switching import SwitchingSignal
from ..model.topology import Topology
from ..synthesis.algorithm import observer_stability
from ..synthesis.gains import k2_place

__all__ = ["large_scenario"]

# Example 2's certified observer gain (lambda in [0.586, 5.236], tau <= 0.06), scaled below.
_K1_BASE = np.kron(np.eye(2), np.array([[0.3780, 0.0064], [-0.0064, 0.3780]]))


def _follower_types() -> list[tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]]:
    """(A, B, C, poles) of three planar vehicle types with p = 2 outputs (positions)."""
    z2, i2 = np.zeros((2, 2)), np.eye(2)
    single = (z2, i2, i2, [-1.0, -2.0])                                     # n=2, m=2
    double = (np.block([[z2, i2], [z2, z2]]), np.vstack([z2, i2]),
              np.hstack([i2, z2]), [-1.0, -1.5, -2.0, -2.5])                 # n=4, m=2
    mixed = (np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 0]]),
             np.array([[1.0, 0], [0, 0], [0, 1]]),
             np.array([[1.0, 0, 0], [0, 1, 0]]), [-1.0, -1.5, -2.0])        # n=3, m=2
    return [single, double, mixed]


def large_scenario(n_followers: int, seed: int = 0, *, t_final: float = 50.0):
    """N heterogeneous followers tracking two leaders over two switching topologies.

    * followers drawn (seeded) from three types: single integrators (n=2, m=2),
      double integrators (n=4, m=2) and a mixed type (n=3, m=2), outputs = planar
      positions (p = 2); K2 by pole placement (one ``k2_place`` per type);
    * leaders as Example 2: ``S = I2 (x) [[0, 1], [-1, 0]]``, ``U = I2 (x) [1, 0]``;
    * each topology: a ring plus N/10 random chords, 10% of the followers informed
      (hearing both leaders, weight 1); two topologies, switching every 10 s;
    * tau(t) = 0.05 + 0.01 cos t;
    * formation ``h_i(t) = expm(S t) c_i`` (rotating with the leaders, so
      ``S h - h' = 0`` and (21) holds for every follower type);
    * K1: Example 2's certified gain scaled by ``min(1, 5.236 / lambda_max)`` so that
      ``lambda_max ||K1||`` stays where that certificate holds; the smallest
      and largest lambda are checked with the rightmost-root test.

    Parameters
    ----------
    n_followers : int
        N (>= 10).
    seed : int
        Seed of the follower types, chords, informed followers and initial states.
    t_final : float
        Horizon (also the delay check horizon), seconds.

    Returns
    -------
    Scenario

    Raises
    ------
    ShapeError
        ``n_followers < 10``.

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.large_scenario(40, seed=0)
    >>> pr = sc.problem
    >>> sc.name, pr.N, pr.M, pr.q, pr.p, sorted({fd.n for fd in pr.follower_data})
    ('large-40', 40, 2, 4, 2, [2, 3, 4])
    >>> [round(v, 4) for v in pr.lambda_range], sc.K1.shape
    ([0.0513, 6.0932], (4, 4))
    >>> tv.examples.large_scenario(5)
    Traceback (most recent call last):
    ...
    tvof_control.errors.ShapeError: large_scenario needs n_followers >= 10, got 5
    """
    N = int(n_followers)
    if N < 10:
        raise ShapeError(f"large_scenario needs n_followers >= 10, got {N}")
    rng = np.random.default_rng(seed)
    types = _follower_types()
    kind = rng.integers(0, len(types), size=N)
    # one system per type, the names as plain data (TVOFProblem(follower_names=)): 10,000
    # python-control constructions cost ~0.5 s of CPU and a full garbage collection
    systems = [ct.ss(*t[:3], np.zeros((2, 2))) for t in types]
    followers = [systems[k] for k in kind]
    names = [f"f{i}" for i in range(N)]
    blk = np.array([[0.0, 1.0], [-1.0, 0.0]])
    S = np.kron(np.eye(2), blk)
    U = np.kron(np.eye(2), np.array([[1.0, 0.0]]))
    M, q = 2, 4
    leaders = [ct.ss(S, np.zeros((q, 0)), U, np.zeros((2, 0)), name=f"leader{k}")
               for k in range(M)]
    tops = []
    sparse_ok = hasattr(Topology, "W_F_sparse")   # a Topology that stores CSR takes sparse input
    for g in range(2):
        i = np.arange(N)
        a = rng.integers(0, N, size=N // 10)
        b = (a + rng.integers(2, N - 1, size=a.size)) % N
        rows = np.concatenate([i, (i + 1) % N, a, b])
        cols = np.concatenate([(i + 1) % N, i, b, a])
        keep = rows != cols
        W = sp.coo_array((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(N, N))
        W = sp.csr_array(W)
        W.data[:] = 1.0                                  # duplicates summed: weight 1 per edge
        inf = np.sort(rng.choice(N, size=max(1, N // 10), replace=False))   # informed
        WE = sp.csr_array((np.ones(inf.size * M), (np.repeat(inf, M), np.tile(np.arange(M),
                                                                             inf.size))),
                          shape=(N, M))
        tops.append(Topology(W if sparse_ok else W.toarray(),
                             WE if sparse_ok else WE.toarray(), name=f"G{g + 1}"))
    sw = SwitchingSignal(tops, np.arange(0.0, max(t_final, 10.0), 10.0))
    delay = Delay(lambda t: 0.05 + 0.01 * np.cos(t), bound=0.06, rate_bound=0.01,
                  derivative=lambda t: -0.01 * np.sin(t), check_horizon=t_final)
    ang = 2 * np.pi * np.arange(N) / N
    rad = 2.0 + 0.5 * rng.random(N)
    c = np.stack([rad * np.cos(ang), -rad * np.sin(ang), rad * np.sin(ang), rad * np.cos(ang)],
                 axis=1)                                                    # (N, q)

    def rot_T(t: np.ndarray, deriv: bool) -> np.ndarray:
        """``expm(S t)^T`` (or ``(S expm(S t))^T``), shape t.shape + (q, q): on each 2x2
        block [[0, 1], [-1, 0]], expm is [[cos, sin], [-sin, cos]]."""
        co, si = np.cos(t), np.sin(t)
        if deriv:
            co, si = -si, co
        R = np.zeros(t.shape + (q, q))
        for k in (0, 2):
            R[..., k, k] = R[..., k + 1, k + 1] = co
            R[..., k + 1, k] = si
            R[..., k, k + 1] = -si
        return R

    def h(t):                       # h_i(t) = expm(S t) c_i for all i: one product per time
        return np.matmul(c, rot_T(np.asarray(t, dtype=float), False))

    def hdot(t):
        return np.matmul(c, rot_T(np.asarray(t, dtype=float), True))

    problem = TVOFProblem(followers, leaders, sw, delay, Formation(h, hdot, vectorized=True),
                          follower_names=names)
    lam_min, lam_max = problem.lambda_range
    K1 = _K1_BASE * min(1.0, 5.236 / lam_max)
    # the same exact check design() applies: stable for every constant delay in [0, sigma]
    st = observer_stability(S, K1, (lam_min, lam_max), delay.sigma)
    if not st.stable:  # pragma: no cover - the scaling above is meant to prevent it
        raise GainError(f"large_scenario: the scaled K1 fails: {st.summary()}")
    # One pole placement per follower type (paper sign: K2 = -K of python-control).
    K2_type = [k2_place(A, B, pl, who=f"follower type {j}")
               for j, (A, B, _, pl) in enumerate(types)]
    K2 = [K2_type[k] for k in kind]
    x0 = [rng.standard_normal(types[k][0].shape[0]) for k in kind]
    z0 = np.array([[10.0, -1.0, 1.0, 10.0], [10.0, 1.0, -1.0, 10.0]])
    zeta0 = rng.standard_normal((N, q))
    return Scenario(f"large-{N}", problem, K1, K2, x0, z0, zeta0, float(t_final),
                    description=f"{N} heterogeneous followers, 2 leaders, 2 switching "
                                "topologies (ring + chords, 10% informed)")

"""Integrators for the closed loop ``X' = A0 X + A1_sigma X(t - tau(t)) + f(t)``.

Two methods, chosen by small option objects (diffrax style):

:class:`RK4` (default)
    Classical fixed-step Runge-Kutta 4 on a grid that lands exactly on every
    switching instant and on the first propagation ``t - tau(t) = b`` of every
    discontinuity b (t = 0 and the switches), where the solution's second
    derivative jumps. It exploits linearity and the block-triangular structure
    leaders -> observers -> followers:

    * leaders are exact, ``z_k(t) = expm(S t) z_k(0)``: from the real modes of S
      (``e^{alpha t} cos / sin(beta t)``, one product for all sample times of a chunk,
      ``leaders_packed``) when its eigenvectors are well conditioned, else batched
      scaling and squaring;
    * the observers (5), ``zeta' = (I (x) S) zeta - (L^F_sigma (x) K1) zeta(t - tau)
      - (L^FE_sigma (x) K1) z(t - tau)``, are advanced in *blocks* of B steps: when
      ``B h <= tau_min`` every delayed value the block needs lies in completed
      steps, so the 2B + 1 delayed samples (times ``t_n + c h``, c in {0, 1/2, 1})
      are one vectorized Hermite read of the ring buffer, and the RK4 map of the
      whole block is one precomputed linear map (per topology, step and B) from
      ``(zeta_a, coupling samples)`` to the block's states and end derivatives;
      the Kronecker structure is kept (q x q matrices on one side, L on the other);
    * (numpy backend; the numba backend does the same steps one by one in a fused
      compiled kernel, see :mod:`.steppers.rk4_numba` and ``_packed``)
    * the followers ``x_i' = (A_i + B_i K2_i) x_i + B_i K3_i (zeta_i + h_i) + B_i r_i``
      are driven by the observers' Hermite interpolant; their RK4 recursion
      ``x_{n+1} = P x_n + g_n`` with a constant P is solved by a log-depth
      (Hillis-Steele) scan, batched over followers of equal size.

    Default step (the *dt rule*)::

        rho = max(rho(A_i + B_i K2_i), rho(S) + lambda_max ||K1||_2, omega_h)
        (lambda_max: ``lambda_max``, sparse for N >= 1000)
        h_acc = (120 rtol)^(1/4) / rho     (RK4 local error ~ (h rho)^5 / 120 per step,
                                            so ~ rtol per unit time at the fastest mode)
        h = min(h_acc, tau_min / 2, 0.1)  if tau_min >= h_acc / 8  else min(h_acc, 0.1)

    where ``omega_h`` is 1 (the formation frequency is not known a priori) and
    ``tau_min`` is the minimum of tau on the horizon. With ``h <= tau_min / 2`` no
    stage ever needs the current step. When tau is smaller than the step (down
    to tau = 0), the step is done alone: the delayed values inside the current
    step are first *extrapolated* from the previous step's cubic, then the step
    is repeated three times with its own Hermite interpolant (fixed-point
    iteration, converging for h ||A1|| < 1).

:class:`Adaptive`
    Error-controlled Dormand-Prince 5(4) with its quartic continuous extension
    (see :mod:`tvof_control.simulation.dp5`): breakpoints at the switches and four
    propagations of 0 and of every switch, leaders exact, the delayed values read from the extension
    of the accepted steps. The tolerances are global: the achieved maximal error
    over the horizon is about ``rtol`` (``atol`` for components near zero);
    measured 0.7-1.3 tol on the paper's examples (``benchmarks/README.md``).

Both methods have a compiled backend (numba, :mod:`.kernels`) and a numpy
backend; they agree to rounding. Each method and backend is a stepper
(:mod:`.steppers`) run by the one driver loop (:mod:`.driver`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np
from scipy.optimize import brentq

from ..errors import DelayError, SimulationError, TVOFError
from ..model.agents import agent_label
from ..utils.validate import real_number
from ._packed import topology_csr
from .closedloop import ClosedLoop
from .history import HermiteHistory, hermite_weights
from .tableau import BLOWUP

__all__ = ["RK4", "Adaptive", "DP5", "SolverStats", "breakpoints", "default_step"]


# ----------------------------------------------------------------------------- options
@dataclass(frozen=True)
class RK4:
    """Fixed-step RK4 options.

    Parameters
    ----------
    dt : float, optional
        Nominal step; default from :func:`default_step`. Each interval between
        breakpoints is divided into equal steps no longer than ``dt``.
    rtol : float, default 1e-8
        Accuracy target of the step rule (not an error control).
    block : int, default 16
        Maximum number of steps advanced as one linear map (numpy backend).
    backend : {"auto", "numba", "numpy"}, default "auto"
        Compiled step kernel (numba) or the numpy reference implementation;
        "auto" takes numba when it imports.

    Raises
    ------
    SimulationError
        ``dt`` or ``rtol`` not a finite positive number, ``block`` not an integer
        >= 1, an unknown backend.

    Examples
    --------
    Five seconds of Example 2 with a step of 0.01 s (the grid lands on the
    breakpoints, so there is one step more than 5 / 0.01):

    >>> import tvof_control as tv
    >>> from tvof_control.simulation import RK4
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0, method=RK4(dt=0.01))
    >>> sim.stats["method"], sim.stats["steps"], sim.stats["rejected"]
    ('rk4', 501, 0)
    >>> RK4(dt=-1.0)
    Traceback (most recent call last):
    ...
    tvof_control.errors.SimulationError: RK4 dt must be a finite positive number, got -1.0
    """

    dt: float | None = None
    rtol: float = 1e-8
    block: int = 16
    backend: str = "auto"

    def __post_init__(self) -> None:
        _positive("RK4 dt", self.dt, optional=True)
        _positive("RK4 rtol", self.rtol)
        if not isinstance(self.block, (int, np.integer)) or self.block < 1:
            raise SimulationError(f"RK4 block must be an integer >= 1, got {self.block!r}")
        _backend_name("RK4", self.backend)


@dataclass(frozen=True)
class Adaptive:
    """Error-controlled Dormand-Prince 5(4) options (see :mod:`tvof_control.simulation.dp5`).

    Parameters
    ----------
    rtol, atol : float
        Tolerances of the *global* error: the per-step test is
        ``max |err| / (atol_l + rtol_l max(|X_n|, |X_n+1|)) <= 1`` with
        ``(rtol_l, atol_l) = local_tolerance(rtol, atol)``, calibrated so that the
        achieved maximal error over the horizon is about ``rtol |X| + atol``.
    max_step : float, optional
        Default ``t_final / 10``.
    first_step : float, optional
    backend : {"auto", "numba", "numpy"}, default "auto"

    Raises
    ------
    SimulationError
        A tolerance or step not a finite positive number, an unknown backend.

    Examples
    --------
    The adaptive method against a fine fixed-step RK4 run on Example 2: the
    tracking errors agree to well within the tolerance:

    >>> import tvof_control as tv
    >>> from tvof_control.simulation import RK4, Adaptive
    >>> sc = tv.examples.example2(); d = sc.design()
    >>> a = tv.simulate(d, 5.0, sc.x0, sc.z0, sc.zeta0, method=Adaptive(rtol=1e-6))
    >>> b = tv.simulate(d, 5.0, sc.x0, sc.z0, sc.zeta0, method=RK4(dt=0.01))
    >>> a.stats["method"], bool(np.abs(a.tracking_error - b.tracking_error).max() < 1e-5)
    ('adaptive', True)
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    max_step: float | None = None
    first_step: float | None = None
    backend: str = "auto"

    def __post_init__(self) -> None:
        _backend_name("Adaptive", self.backend)
        _positive("Adaptive rtol", self.rtol)
        _positive("Adaptive atol", self.atol)
        _positive("Adaptive max_step", self.max_step, optional=True)
        _positive("Adaptive first_step", self.first_step, optional=True)


@dataclass(frozen=True)
class DP5(Adaptive):
    """Dormand-Prince 5(4) options: :class:`Adaptive` under the name of its method.

    The same fields, defaults, checks and results (``stats["method"]`` is
    ``"adaptive"``); ``simulate(..., method=DP5(rtol=r, atol=a))`` is
    ``method="adaptive", rtol=r, atol=a``. Named as the solver objects of diffrax
    (``Dopri5``) and scipy (``RK45``) are: by the method, not by a property of it.

    Examples
    --------
    >>> import numpy as np
    >>> import tvof_control as tv
    >>> from tvof_control.simulation import DP5
    >>> sc = tv.examples.example2(); d = sc.design()
    >>> a = tv.simulate(d, 2.0, sc.x0, sc.z0, sc.zeta0, method=DP5(rtol=1e-6, atol=1e-8))
    >>> b = tv.simulate(d, 2.0, sc.x0, sc.z0, sc.zeta0, method="adaptive", rtol=1e-6,
    ...                 atol=1e-8)
    >>> a.stats["method"], bool(np.array_equal(a.y, b.y))
    ('adaptive', True)
    """


def _backend_name(who: str, backend: Any) -> None:
    if backend not in ("auto", "numba", "numpy"):
        raise SimulationError(f"{who} backend must be 'auto', 'numba' or 'numpy', got "
                              f"{backend!r}")


def _positive(name: str, value: Any, *, optional: bool = False) -> None:
    """A finite positive number (or None when optional), else SimulationError."""
    if value is None and optional:
        return
    real_number(value, name, error=SimulationError, positive=True, convert=True,
                messages=dict.fromkeys(("type", "finite", "positive"),
                                       "{name} must be a finite positive number, got {value!r}"))


@dataclass
class SolverStats:
    """Solver statistics: steps, rejected steps, right-hand-side evaluations, wall time.

    The integrators fill one; :attr:`Simulation.stats <tvof_control.simulation.Simulation.stats>`
    holds :meth:`as_dict` of it, plus the backend, the compile time and the work estimate.

    Attributes
    ----------
    method : str
        ``"rk4"`` or ``"adaptive"``.
    dt : float
        The RK4 step (nan for the adaptive method).
    steps, rejected : int
        Accepted and rejected steps.
    rhs_evaluations : int
        Stage evaluations of the right-hand side.
    blocks : int
        Multi-step blocks advanced as one linear map (numpy RK4).
    implicit_steps : int
        Steps shorter than the delay, done by fixed-point iteration.
    breakpoints : int
        Grid points forced by the switches and their propagations.
    wall_time : float
        Seconds spent integrating.

    Examples
    --------
    >>> st = SolverStats(method="rk4", dt=0.01, steps=501, rhs_evaluations=1503)
    >>> st.as_dict()["steps"], st.rejected
    (501, 0)
    """

    method: str = ""
    dt: float = float("nan")
    steps: int = 0
    rejected: int = 0
    rhs_evaluations: int = 0
    blocks: int = 0
    implicit_steps: int = 0
    breakpoints: int = 0
    wall_time: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


# ----------------------------------------------------------------------------- helpers
def expm_batch(M: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack, shape (P, q, q) -> (P, q, q).

    Scaling and squaring with a degree-18 Taylor polynomial on ``||M|| / 2^s <= 1/2``
    (truncation below 1e-22), vectorized over the stack.
    """
    M = np.asarray(M, dtype=float)
    if M.shape[0] == 0:
        return M.copy()
    nrm = np.abs(M).sum(axis=-2).max()
    s = max(0, math.ceil(math.log2(nrm / 0.5))) if nrm > 0.5 else 0
    X = M / 2.0 ** s
    eye = np.eye(M.shape[-1])
    E = eye + X / 18.0
    for k in range(17, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(s):
        E = E @ E
    return E


def _rk4_polys(Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 for ``y' = A y + b(t)`` with ``Z = h A`` (last two axes):
    ``y+ = P y + h/6 (R1 b(t) + R2 b(t + h/2) + b(t + h))``.

    ``P = I + Z + Z^2/2 + Z^3/6 + Z^4/24``, ``R1 = I + Z + Z^2/2 + Z^3/4``,
    ``R2 = 4 I + 2 Z + Z^2/2``.
    """
    eye = np.broadcast_to(np.eye(Z.shape[-1]), Z.shape)
    Z2 = Z @ Z
    Z3 = Z2 @ Z
    P = eye + Z + Z2 / 2 + Z3 / 6 + (Z3 @ Z) / 24
    R1 = eye + Z + Z2 / 2 + Z3 / 4
    R2 = 4 * eye + 2 * Z + Z2 / 2
    return P, R1, R2


def _lag_root(tau: Callable[[float], float], b: float, sigma: float) -> float | None:
    """The t > b with ``t - tau(t) = b`` (unique since tau' < 1), or None if tau(b) = 0."""
    g = lambda t: t - tau(t) - b  # noqa: E731
    if g(b) >= 0:
        return None
    hi = b + max(sigma, 1e-300)
    if g(hi) <= 0:
        return hi
    return float(brentq(g, b, hi, xtol=1e-14, rtol=1e-15))


def breakpoints(problem: Any, t_final: float, propagations: int = 1) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """Breakpoints of the solution on [0, t_final].

    At a breakpoint b (t = 0 and the switching instants) the solution's derivative
    jumps, and the jump propagates to the t with ``t - tau(t) = b`` (unique, since
    tau' < 1), where a higher derivative jumps; the integrators put grid points there.

    Parameters
    ----------
    problem : TVOFProblem
    t_final : float
    propagations : int, default 1
        How many times every discontinuity is propagated through the delays (each
        delay group's).

    Returns
    -------
    points : ndarray
        Sorted: 0, the switching instants, their propagations
        ``t - tau(t) = b`` (``propagations`` times, starting from 0 and every switch),
        and ``t_final``.
    switches : ndarray
        The switching instants in (0, t_final) where the topology changes.

    Examples
    --------
    Example 2 switches every 10 s; ``tau(t) = 0.05 + 0.01 cos t`` moves each
    discontinuity by about 0.05 s:

    >>> import tvof_control as tv
    >>> pr = tv.examples.example2().problem
    >>> pts, sw = breakpoints(pr, 25.0)
    >>> pts.round(6), sw
    (array([ 0.      ,  0.059982, 10.      , 10.041844, 20.      , 20.053586, 25.      ]),
     array([10., 20.]))
    >>> round(float(pts[3] - pr.delay.tau(pts[3])), 9)     # t - tau(t) = 10
    10.0
    """
    ivs = problem.switching.intervals(t_final)
    sw = [a for a, _, _ in ivs[1:]]
    pts = {0.0, float(t_final), *sw}
    front = [0.0, *sw]
    delays = problem_delays(problem)
    for _ in range(propagations):
        new = []
        for b in front:
            for d in delays:            # every delay group propagates every discontinuity
                r = _lag_root(d.tau, b, float(d.bound))
                if r is not None and r < t_final:
                    new.append(r)
        pts.update(new)
        front = sorted(set(new))
    return np.array(sorted(pts)), np.array(sw, dtype=float)


def problem_delays(problem: Any) -> list[Any]:
    """The distinct delays of a problem: one per delay group (just ``problem.delay`` for a
    uniform delay)."""
    groups = getattr(problem, "delay_groups", None)
    return [g.delay for g in groups] if groups else [problem.delay]


def _segments(problem: Any, t_final: float, dt: float, propagations: int = 1
              ) -> list[tuple[float, float, int, float, int]]:
    """``(a, b, n_steps, h, topology)`` with equal steps ``h <= dt`` on each piece.

    Breakpoints closer than ``1e-3 dt`` to the previous one are merged into it (a
    switch or the end point replaces it, except the start 0); the horizon always keeps
    at least one segment ``[0, t_final]``, however short. The topology of a segment is
    the one active at its middle (a switch merged into the segment's start applies to
    the whole segment)."""
    pts, sw = breakpoints(problem, t_final, propagations)
    keep = [0.0]
    swset = set(sw.tolist()) | {float(t_final)}
    for p in pts[1:]:
        if p - keep[-1] < 1e-3 * dt:  # too close: keep the switch / end point
            if p in swset and len(keep) > 1:
                keep[-1] = float(p)
            elif p == t_final and len(keep) == 1:
                keep.append(float(p))      # t_final below 1e-3 dt: one short segment
            continue
        keep.append(float(p))
    if keep[-1] != float(t_final):        # pragma: no cover - t_final is always in pts
        keep.append(float(t_final))
    out = []
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        n = max(1, math.ceil((b - a) / dt - 1e-9))
        out.append((float(a), float(b), n, (b - a) / n,
                    int(problem.switching.index_at(0.5 * (a + b)))))
    return out


def step_rate(cl: ClosedLoop) -> float:
    """rho of the step rule: the fastest rate of the closed loop (see the module docstring).

    ``max(rho(Ab_i), rho(S) + lambda_max ||K1||_2, 1)`` with ``Ab_i`` the follower blocks
    (``A_i + B_i K2_i``, or the block with the local observer); cached on ``cl``."""
    cached = getattr(cl, "_step_rate", None)
    if cached is not None:
        return cached
    rho_f = max(float(np.abs(np.linalg.eigvals(a)).max())
                for a in _unique([b[0] for b in cl.follower_blocks()]))
    rho_s = float(np.abs(np.linalg.eigvals(cl.S)).max()) if cl.q else 0.0
    lam = max(lambda_max(G) for G in cl.problem.switching.topologies)
    rho_o = rho_s + lam * float(np.linalg.norm(cl.K1, 2))
    rho = max(rho_f, rho_o, 1.0)
    if not np.isfinite(rho):
        raise SimulationError(f"the closed loop has a non-finite rate (rho = {rho}): check the "
                              "gains and the topology weights")
    cl._step_rate = rho
    return rho


def accuracy_step(cl: ClosedLoop, rtol: float = 1e-8) -> float:
    """``h_acc = (120 rtol)^(1/4) / rho`` of the step rule (an upper bound of the default
    step, computed without looking at the delay)."""
    return (120.0 * rtol) ** 0.25 / step_rate(cl)


def default_step(cl: ClosedLoop, t_final: float, rtol: float = 1e-8) -> float:
    """The default RK4 step (see the module docstring for the rule).

    ``h = min(h_acc, tau_min / 2, 0.1)`` when the smallest delay on the horizon
    ``tau_min >= h_acc / 8``, else ``min(h_acc, 0.1)``, with
    ``h_acc = (120 rtol)^(1/4) / rho`` and rho the fastest rate of the closed loop.

    Parameters
    ----------
    cl : ClosedLoop
    t_final : float
    rtol : float, default 1e-8

    Returns
    -------
    float

    Examples
    --------
    Example 2's fastest rate is rho = 2.98 (``rho(S) + lambda_max ||K1||``), so
    ``h_acc = (120e-8)^(1/4) / 2.98``, below half the smallest delay (0.04 s):

    >>> import tvof_control as tv
    >>> from tvof_control.simulation import closed_loop
    >>> cl = closed_loop(tv.examples.example2().design())
    >>> round(default_step(cl, 10.0), 6), round(default_step(cl, 10.0, rtol=1e-4), 6)
    (0.011108, 0.02)
    """
    h_acc = accuracy_step(cl, rtol)
    tmin = min(_tau_min(d, t_final) for d in problem_delays(cl.problem))
    if tmin >= h_acc / 8:
        return float(min(h_acc, tmin / 2, 0.1))
    return float(min(h_acc, 0.1))


# Below this many followers the Laplacian's spectrum is computed densely (today's numbers).
DENSE_EIG_MAX = 1000


def lambda_max(G: Any) -> float:
    """Largest |eigenvalue| of L^F of a topology, for the step rule.

    ``G.eigenvalue_bounds[1]`` (a certified upper bound) when the topology has
    it; the dense spectrum for N < 1000 (the paper's numbers); otherwise, with no
    dense N x N matrix: the largest Ritz value of a sparse Lanczos run (``eigsh``)
    plus its residual norm, capped by the Gershgorin bound
    ``max_i sum_j |L_ij|`` (which holds for any square matrix).
    """
    if not getattr(G, "directed", False):
        b = getattr(G, "eigenvalue_bounds", None)
        if b is not None:
            return float(b[1])
    if G.n_followers < DENSE_EIG_MAX:
        return float(np.max(np.abs(G.eigenvalues)))
    L = topology_csr(G, "L_F")
    N = L.shape[0]
    gersh = float(np.max(np.abs(L).sum(axis=1))) if L.nnz else 0.0
    if getattr(G, "directed", False) or (abs(L - L.T) > 1e-12 * max(gersh, 1.0)).nnz:
        return gersh
    from scipy.sparse.linalg import eigsh

    try:
        v0 = np.random.default_rng(0).standard_normal(N)
        mu, x = eigsh(L, k=1, which="LA", tol=1e-8, v0=v0)
    except Exception:  # noqa: BLE001 - no convergence: the Gershgorin bound holds anyway
        return gersh
    res = float(np.linalg.norm(L @ x[:, 0] - mu[0] * x[:, 0]))
    return float(min(gersh, mu[0] + res))


def _unique(mats: list[np.ndarray]) -> list[np.ndarray]:
    seen: dict[bytes, np.ndarray] = {}
    for a in mats:
        seen.setdefault(a.tobytes() + bytes(str(a.shape), "ascii"), a)
    return list(seen.values())


def _tau_min(delay: Any, t_final: float) -> float:
    """min tau on [0, t_final] on a grid of step max(1e-3, t_final / 1e6), in windows of
    10^4 points (bounded memory and time; the step rule only needs it approximately: a
    step that meets a shorter delay is done as an implicit step)."""
    step = max(1e-3, t_final / 1e6)
    width = 10.0 * step / 1e-3
    m, a = np.inf, 0.0
    while a < t_final:
        b = min(t_final, a + width)
        m = min(m, float(np.min(delay.tau(np.linspace(a, b, int((b - a) / step) + 2)))))
        a = b
    return m


def _lmul(L: Any, X: np.ndarray) -> np.ndarray:
    """``L`` (N, N') acting on axis 0 of X (N', P, q) -> (N, P, q)."""
    a, P, q = X.shape
    return (L @ X.reshape(a, P * q)).reshape(L.shape[0], P, q)


def _check_finite(vals: np.ndarray, t: np.ndarray, kind: str,
                  index: np.ndarray | None = None) -> None:
    """Raise SimulationError naming the first time/agent where ``vals`` (A, P, B) blows up."""
    bad = ~np.isfinite(vals) | (np.abs(vals) > BLOWUP)
    if bad.any():
        a, p, _ = np.nonzero(bad)
        k = int(np.argmin(p))
        agent = int(a[k]) if index is None else int(index[a[k]])
        raise SimulationError(
            f"the simulation diverged: {agent_label(kind, agent)} is "
            f"{'NaN/inf' if not np.isfinite(vals[a[k], p[k]]).all() else 'above 1e12'} "
            f"at t = {float(t[p[k]]):.6g}")


# Tolerances of the run-time delay checks, as in Delay.check: bounds relative to max(1, sigma),
# the rate bound absolute, the secant slack relative to max(1, sigma).
_TAU_TOL, _RATE_TOL, _SECANT_TOL = 1e-9, 1e-7, 1e-12


class DelayGuard:
    """Assumption 4 checked on every value of tau_l the simulator evaluates.

    The construction-time :meth:`~tvof_control.Delay.check` samples a grid; here every
    delayed time ``s = t - tau_l(t)`` the integrator uses is checked: ``0 <= tau_l(t) <=
    sigma_l`` (finite), and between any two evaluated times (consecutive in t, within a
    call and from one call to the next) ``|tau_l(t_b) - tau_l(t_a)| <= delta_l |t_b - t_a|``
    (the mean value theorem for a delay with ``|tau'| <= delta``), with the tolerances of
    :meth:`~tvof_control.Delay.check`. A violation is a DelayError naming the group (its
    links), the time and the values.
    """

    __slots__ = ("delay", "label", "sigma", "delta", "_t", "_v")

    def __init__(self, delay: Any, label: str) -> None:
        self.delay, self.label = delay, label
        self.sigma, self.delta = float(delay.bound), float(delay.rate_bound)
        self._t = np.zeros(0)
        self._v = np.zeros(0)

    def lags(self, t: np.ndarray) -> np.ndarray:
        """The delayed times ``t - tau_l(t)`` (same shape as t), checked."""
        t = np.asarray(t, dtype=float)
        v = np.asarray(self.delay.tau(t), dtype=float).reshape(t.shape)
        self.check(t, v)
        return t - v

    def check(self, t: np.ndarray, v: np.ndarray) -> None:
        """Raise DelayError at the first evaluated ``tau(t) = v`` that breaks Assumption 4."""
        sig, tol = self.sigma, _TAU_TOL * max(1.0, self.sigma)
        who = f"{self.label}: " if self.label else ""
        bad = ~np.isfinite(v) | (v < -tol) | (v > sig + tol)
        if bad.any():
            k = int(np.argmin(np.where(bad, t, np.inf)))
            what = ("is not finite" if not np.isfinite(v[k]) else "is negative" if v[k] < 0
                    else f"exceeds its declared bound sigma = {sig:g}")
            raise DelayError(f"{who}tau({t[k]:.6g}) = {v[k]:.6g} {what} (found while "
                             "simulating: every delay value the simulator uses is checked)")
        tt = np.concatenate([self._t, t.reshape(-1)])
        vv = np.concatenate([self._v, v.reshape(-1)])
        if tt.size > 1 and not (tt[1:] >= tt[:-1]).all():    # the integrators' are sorted
            order = np.argsort(tt, kind="stable")
            tt, vv = tt[order], vv[order]
        dt, dv = np.diff(tt), np.abs(np.diff(vv))
        over = dv - (self.delta + _RATE_TOL) * dt - _SECANT_TOL * max(1.0, sig)
        if over.size and over.max() > 0:
            k = int(np.argmax(over > 0))
            raise DelayError(
                f"{who}tau changes by {dv[k]:.6g} between t = {tt[k]:.6g} and "
                f"t = {tt[k + 1]:.6g}, more than delta * {dt[k]:.3g} = {self.delta * dt[k]:.3g}: "
                f"tau jumps or moves faster than its declared rate bound delta = "
                f"{self.delta:g} (found while simulating)")
        k = int(np.argmax(tt))
        self._t, self._v = tt[k:k + 1], vv[k:k + 1]


def delay_guards(cl: ClosedLoop) -> list[DelayGuard]:
    """One :class:`DelayGuard` per delay group of ``cl`` (fresh state for a run)."""
    return [DelayGuard(d, lab) for (d, _, _), lab in zip(cl.delay_groups, group_labels(cl),
                                                         strict=True)]


def group_labels(cl: ClosedLoop) -> list[str]:
    """Human names of the delay groups for messages: ``""`` for one group; else
    ``"delay group l (links j -> i, ...; leader links of follower(s) ...)"``."""
    groups = cl.delay_groups
    if len(groups) == 1:
        return [""]
    src = getattr(cl.problem, "delay_groups", None) or ()
    out = []
    for l in range(len(groups)):
        g = src[l] if len(src) == len(groups) else None
        parts = []
        if g is not None and g.follower_links:
            links = [f"{j} -> {i}" for i, j in g.follower_links[:4]]
            more = len(g.follower_links) - 4
            parts.append("links " + ", ".join(links) + (f" and {more} more" if more > 0 else ""))
        if g is not None and g.leader_followers:
            lf = list(g.leader_followers[:4])
            more = len(g.leader_followers) - 4
            parts.append("leader links of follower(s) " + ", ".join(map(str, lf))
                         + (f" and {more} more" if more > 0 else ""))
        out.append(f"delay group {l}" + (f" ({'; '.join(parts)})" if parts else ""))
    return out


def _raise_forcing(cl: ClosedLoop, vals: np.ndarray, t: np.ndarray,
                   index: np.ndarray) -> NoReturn:
    """Raise SimulationError for a non-finite forcing ``Bz zeta + F1 h + F2 h'`` of the
    followers ``index`` ((G, P, n) values at times t): see :func:`nonfinite_formation`."""
    g, p, _ = np.nonzero(~np.isfinite(vals))
    k = int(np.argmin(p))
    raise nonfinite_formation(cl.problem.formation, float(t[p[k]]),
                              follower=int(index[g[k]]))


def _expression(formation: Any, which: str, i: int, j: int) -> str:
    """`` = 'text' (field)`` for entry (i, j) of a formation built from expressions (scenario
    files: the callables carry their parsed expressions), else ''."""
    fn = getattr(formation, "_h" if which == "h" else "_hdot_user", None)
    exprs = getattr(fn, "exprs", None)
    try:
        e = exprs[i][j]  # type: ignore[index]
    except (TypeError, IndexError, KeyError):
        return ""
    text, field = getattr(e, "text", None), getattr(e, "field", None)
    if text is None:
        return ""
    return f" = {text!r}" + (f" ({field})" if field else "")


def nonfinite_formation(formation: Any, t: float, h: np.ndarray | None = None,
                        hd: np.ndarray | None = None, where: str = "",
                        follower: int | None = None) -> SimulationError:
    """The SimulationError for a NaN/inf formation at time t: the follower, the entry of h or
    h' at fault, its value and, for a formation given by expressions (a scenario file), the
    expression; ``follower`` is the one whose forcing was found non-finite."""
    try:
        h = np.asarray(formation.h(t), dtype=float) if h is None else h
        hd = np.asarray(formation.hdot(t), dtype=float) if hd is None else hd
    except TVOFError as exc:
        return SimulationError(f"the simulation diverged: the formation fails at t = {t:.6g}: "
                               f"{exc}")
    for which, v, name in (("h", h, "h"), ("hdot", hd, "h'")):
        bad = ~np.isfinite(v)
        if follower is not None and bad[follower].any():
            bad[:follower] = False
        if bad.any():
            i, j = (int(a) for a in np.argwhere(bad)[0])
            src = _expression(formation, which, i, j)
            x = float(v[i, j])
            val = "NaN" if np.isnan(x) else ("+inf" if x > 0 else "-inf")
            return SimulationError(
                f"the simulation diverged: the formation {name}(t) of "
                f"{agent_label('follower', i)} is "
                f"{val} at t = {t:.6g}{' (' + where + ')' if where else ''}: entry "
                f"[{i}][{j}]{src}; the compensation r(t) of (22) and the input u_i depend on "
                "it")
    who = "" if follower is None else " of " + agent_label("follower", follower)
    return SimulationError(f"the simulation diverged: the forcing{who} (formation h(t) or "
                           f"compensation r(t) of (22)) is NaN/inf at t = {t:.6g}")


class _FollowerGroups:
    """Followers of equal block size nb (see :meth:`.ClosedLoop.follower_blocks`), batched:
    ``xb' = Ab xb + Bz zeta + F1 h + F2 h'``."""

    def __init__(self, cl: ClosedLoop) -> None:
        keys: dict[int, list[int]] = {}
        for i in range(cl.N):
            keys.setdefault(cl.nb[i], []).append(i)
        blocks = cl.follower_blocks()
        self.groups = []
        for n, idx in keys.items():
            self.groups.append(dict(
                idx=np.array(idx), n=n,
                Ab=np.stack([blocks[i][0] for i in idx]),
                Bz=np.stack([blocks[i][1] for i in idx]),
                F1=np.stack([blocks[i][2] for i in idx]),
                F2=np.stack([blocks[i][3] for i in idx]),
            ))
        self._cache: dict[tuple[int, float], tuple[np.ndarray, ...]] = {}

    def polys(self, g: int, h: float) -> tuple[np.ndarray, ...]:
        key = (g, h)
        if key not in self._cache:
            self._cache[key] = _rk4_polys(h * self.groups[g]["Ab"])
        return self._cache[key]


def _scan(P: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Inclusive scan ``Y_k <- sum_{l <= k} P^{k-l} Y_l`` along axis 1 (batched over axis 0).

    P : (G, n, n); Y : (G, K, n). Log-depth (Hillis-Steele): ceil(log2 K) batched matmuls.
    """
    Y = Y.copy()
    K = Y.shape[1]
    Ps = P
    s = 1
    while s < K:
        Y[:, s:] = Y[:, s:] + np.matmul(Y[:, :-s], np.swapaxes(Ps, 1, 2))
        s *= 2
        if s < K:
            Ps = Ps @ Ps
    return Y


# ----------------------------------------------------------------------------- RK4 core
class _BlockMaps:
    """Precomputed linear maps of B observer RK4 steps (per step length and B).

    Output rows (flat ring order) ``[D+_a, D-_a, X_{a+1}, D+_{a+1}, ..., X_b]`` equal
    ``zeta_a @ Pm + C.reshape(N, (2B+1) q) @ Tm`` where C are the coupling samples
    ``L^F zeta(s) + L^FE z(s)`` at ``t_a + c h``, c = 0, 1/2, ..., B.
    """

    def __init__(self, S: np.ndarray, K1: np.ndarray) -> None:
        self.S, self.K1 = S, K1
        self._cache: dict[tuple[float, int], tuple[np.ndarray, np.ndarray]] = {}

    def get(self, h: float, B: int) -> tuple[np.ndarray, np.ndarray]:
        key = (h, B)
        if key in self._cache:
            return self._cache[key]
        S, K1 = self.S, self.K1
        q = S.shape[0]
        P, R1, R2 = _rk4_polys(h * S)
        PT, ST, KT = P.T, S.T, K1.T
        M1, M2, M4 = -(h / 6) * KT @ R1.T, -(h / 6) * KT @ R2.T, -(h / 6) * KT
        npts = 2 * B + 1
        Pk = np.eye(q)
        Tk = np.zeros((npts, q, q))
        Pout, Tout = [], []
        for k in range(B):
            TDs = Tk @ ST
            TDs[2 * k] -= KT
            Pn, Tn = Pk @ PT, Tk @ PT
            Tn[2 * k] += M1
            Tn[2 * k + 1] += M2
            Tn[2 * k + 2] += M4
            TDe = Tn @ ST
            TDe[2 * k + 2] -= KT
            Pout += [Pk @ ST, Pn @ ST, Pn]
            Tout += [TDs, TDe, Tn]
            Pk, Tk = Pn, Tn
        Pm = np.concatenate(Pout, axis=1)                          # (q, 3B q)
        Tm = np.stack(Tout, axis=0)                                 # (3B, npts, q, q)
        Tm = Tm.transpose(1, 2, 0, 3).reshape(npts * q, 3 * B * q)  # (npts q, 3B q)
        self._cache[key] = (Pm, Tm)
        return Pm, Tm


def _steps(segs: list[tuple[float, float, int, float, int]], chunk: int
           ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]]:
    """Yield chunks ``(t0, h, topology, segment_id, t_end)`` of at most ``chunk`` steps,
    lazily (the grid is never stored whole); ``t_end`` is exact at segment ends."""
    buf: list[tuple[np.ndarray, ...]] = []
    count = 0
    for sid, (a, b, n, h, top) in enumerate(segs):
        k = 0
        while k < n:
            take = min(n - k, chunk - count)
            ks = np.arange(k, k + take)
            buf.append((a + ks * h, np.full(take, h), np.full(take, top), np.full(take, sid)))
            count += take
            k += take
            if count == chunk or (sid == len(segs) - 1 and k == n):
                end = b if k == n else a + k * h
                yield (*(np.concatenate(c) for c in zip(*buf, strict=True)), end)  # type: ignore
                buf, count = [], 0


def _leader_flow(cl: ClosedLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(lambda, V, V^-1)`` with ``S = V diag(lambda) V^-1`` when V is well conditioned
    (cond <= 100) and ``expm(S t)`` from it matches scaling and squaring to 1e-14 at
    t = 1 and t = 37; else None (then :func:`expm_batch` is used). Cached on ``cl``."""
    if hasattr(cl, "_flow"):
        return cl._flow
    flow = None
    S = cl.S
    if S.size:
        lam, V = np.linalg.eig(S)
        if np.linalg.cond(V) <= 100.0:
            Vinv = np.linalg.solve(V, np.eye(S.shape[0], dtype=complex))
            ts = np.array([1.0, 37.0])
            E = (V[None] * np.exp(ts[:, None] * lam[None, :])[:, None, :]) @ Vinv
            ref = expm_batch(S[None] * ts[:, None, None])
            scale = np.abs(ref).max(axis=(1, 2)) + 1.0
            if np.all(np.abs(E - ref).max(axis=(1, 2)) <= 1e-14 * scale[:] * 10):
                flow = (lam, V, Vinv)
    cl._flow = flow
    return flow


class _LeaderModes:
    """The leaders' flow ``z_k(s) = expm(S s) z_k(0)`` as a sum of real modes.

    With ``S = V diag(lambda) V^-1`` (see :func:`_leader_flow`) and ``c = V^-1 z0^T``,
    ``z_k(s)_a = Re sum_j V_aj c_jk e^{lambda_j s}``; eigenvalue ``alpha + i beta`` gives
    ``e^{alpha s} (Re(V_aj c_jk) cos(|beta| s) - sign(beta) Im(V_aj c_jk) sin(|beta| s))``.
    Eigenvalues with equal ``(alpha, |beta|)`` (a conjugate pair, a repeated eigenvalue)
    share one pair of basis functions, so the states at P times are one product
    ``F (P, 2u) @ W (2u, q M)`` with ``u`` the distinct modes: ``u`` exponentials and
    cosines/sines per time instead of ``q`` complex exponentials and a complex product.
    """

    __slots__ = ("alpha", "beta", "mode", "sign", "V", "Vinv", "_last")

    def __init__(self, lam: np.ndarray, V: np.ndarray, Vinv: np.ndarray) -> None:
        modes: dict[tuple[float, float], int] = {}
        self.mode = np.empty(lam.size, dtype=np.int64)
        self.sign = np.where(lam.imag < 0, -1.0, 1.0)
        for j, v in enumerate(lam):
            self.mode[j] = modes.setdefault((float(v.real), abs(float(v.imag))), len(modes))
        self.alpha = np.array([k[0] for k in modes])
        self.beta = np.array([k[1] for k in modes])
        self.V, self.Vinv = V, Vinv
        self._last: tuple[bytes, np.ndarray] = (b"", np.zeros((0, 0)))

    def weights(self, z0: np.ndarray) -> np.ndarray:
        """W (2u, q M) for the initial leader states z0 (M, q): rows ``[cos modes; sin
        modes]``, column ``a M + k`` (component major); cached for the last z0 (one tuple,
        replaced whole: safe for threads simulating the same loop with other z0)."""
        key = z0.tobytes() + bytes(str(z0.shape) + z0.dtype.str, "ascii")
        last = self._last
        if last[0] == key:
            return last[1]
        q, M = self.V.shape[0], z0.shape[0]
        c = self.Vinv @ z0.T.astype(complex)                          # (q, M)
        Wj = self.V[:, :, None] * c[None, :, :]                        # (a, j, k)
        u = self.alpha.size
        W = np.zeros((2 * u, q, M))
        np.add.at(W, self.mode, np.moveaxis(Wj.real, 1, 0))
        np.add.at(W, u + self.mode, -self.sign[:, None, None] * np.moveaxis(Wj.imag, 1, 0))
        W = W.reshape(2 * u, q * M)
        self._last = (key, W)
        return W

    def at(self, z0: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Leader states at times s (P,), shape (P, q M) (column ``a M + k``)."""
        W = self.weights(z0)
        u = self.alpha.size
        F = np.empty((s.size, 2 * u))
        for m in range(u):          # u is tiny (<= q); each column is one vectorized call
            a, b = self.alpha[m], self.beta[m]
            e = np.exp(a * s) if a != 0.0 else None
            if b != 0.0:
                bs = b * s
                np.cos(bs, out=F[:, m])
                np.sin(bs, out=F[:, u + m])
                if e is not None:
                    F[:, m] *= e
                    F[:, u + m] *= e
            else:
                F[:, m] = 1.0 if e is None else e
                F[:, u + m] = 0.0
        return F @ W


def _leader_modes(cl: ClosedLoop) -> _LeaderModes | None:
    """:class:`_LeaderModes` of ``cl`` when :func:`_leader_flow` accepts the
    eigen-decomposition, else None; cached on ``cl``."""
    if "_modes" not in cl.__dict__:
        flow = _leader_flow(cl)
        cl._modes = None if flow is None else _LeaderModes(*flow)
    return cl._modes


def leaders_packed(cl: ClosedLoop, z0: np.ndarray, s: np.ndarray,
                   pre: Callable[[np.ndarray], np.ndarray] | None = None,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Exact leader states at times s (P,), shape (P, q M), column ``a M + k`` (the
    component-major layout of the compiled kernels): ``expm(S s) z0`` for s > 0 and the
    prehistory ``pre(s)`` ((M, P', q), default the constant z0) for s <= 0.

    ``expm(S s)`` is evaluated from the real modes of S (:class:`_LeaderModes`) when its
    eigenvector matrix is well conditioned, else by batched scaling and squaring
    (:func:`expm_batch`); both match ``scipy.linalg.expm`` to ~1e-14 relative
    (``tests/test_simulation_leaders.py``)."""
    M, q = cl.M, cl.q
    s = np.asarray(s, dtype=float)
    if out is None:
        out = np.empty((s.size, q * M))
    pos = s > 0
    allpos = bool(pos.all())
    if allpos or pos.any():
        sp_ = s if allpos else s[pos]
        modes = _leader_modes(cl)
        if modes is not None:
            vals = modes.at(z0, sp_)
        else:
            E = expm_batch(cl.S[None] * sp_[:, None, None])          # (P, q, q)
            vals = np.einsum("pij,kj->pik", E, z0).reshape(sp_.size, q * M)
        if allpos:
            out[:] = vals
        else:
            out[pos] = vals
    if not allpos:
        neg = ~pos
        if pre is None:
            out[neg] = z0.T.reshape(-1)
        else:
            out[neg] = np.transpose(pre(s[neg]), (1, 2, 0)).reshape(int(neg.sum()), q * M)
    return out


def _leaders_at(cl: ClosedLoop, z0: np.ndarray, s: np.ndarray,
                pre: Callable[[np.ndarray], np.ndarray] | None) -> np.ndarray:
    """Exact leader states at times s, shape (M, P, q): ``expm(S s) z0`` for s > 0 and the
    prehistory (default constant z0) for s <= 0 (see :func:`leaders_packed`)."""
    z = leaders_packed(cl, z0, s, pre).reshape(s.size, cl.q, cl.M)
    return np.transpose(z, (2, 0, 1))


def rk4_plan(cl: ClosedLoop, t_final: float, opts: RK4
             ) -> tuple[SolverStats, list[tuple[float, float, int, float, int]]]:
    """The RK4 grid: statistics (method, dt, breakpoints) and the segments of equal steps.

    Cached on the closed loop per (t_final, dt, rtol): the breakpoints (root finding)
    and the step rule are done once for repeated runs of one design."""
    key = (float(t_final), opts.dt, float(opts.rtol))
    cache = cl.__dict__.setdefault("_plans", {})
    if key in cache:
        dt, segs = cache[key]
        stats = SolverStats(method="rk4", dt=dt, breakpoints=len(segs) + 1)
        return stats, segs
    stats = SolverStats(method="rk4")
    dt = float(opts.dt) if opts.dt is not None else default_step(cl, t_final, opts.rtol)
    coarse = default_step(cl, t_final, 1e-4) if opts.dt is not None else dt
    if dt > 4.0 * coarse:
        warnings.warn(f"RK4 dt = {dt:g} is more than 4x the step rule's {coarse:.3g} for "
                      "rtol = 1e-4: the result is not accurate (and may be unstable); use the "
                      "default dt or method='adaptive'", RuntimeWarning, stacklevel=4)
    stats.dt = dt
    segs = _segments(cl.problem, t_final, dt)
    stats.breakpoints = len(segs) + 1
    cache[key] = (dt, segs)
    return stats, segs


def _dense_groups(cl: ClosedLoop) -> list[tuple[Any, tuple[Any, ...], tuple[Any, ...]]]:
    """The delay groups with dense matrices for small loops (as ``cl.L_F``), CSR otherwise."""
    if cl.sparse:
        return cl.delay_groups
    return [(d, tuple(L.toarray() for L in Ls), tuple(E.toarray() for E in Es))
            for d, Ls, Es in cl.delay_groups]


def rk4_chunk_steps(cl: ClosedLoop, backend: str, block: int = 16) -> int:
    """Steps per chunk of the RK4 drivers: about 2^21 numbers per chunk array."""
    if backend == "numpy":
        return int(np.clip(2 ** 21 // max(1, 3 * cl.N * cl.q + 3 * sum(cl.nb)), 4 * block,
                           1024))
    return int(np.clip(2 ** 21 // max(1, 3 * cl.N * cl.q + 3 * sum(cl.nb)), 64, 1024))


def leaders_out(cl: ClosedLoop, z0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Exact leader states at output times t (>= 0), shape (T, M, q)."""
    z = np.swapaxes(_leaders_at(cl, z0, t, None), 0, 1)
    if t.size and t[0] <= 0:
        z[t <= 0] = z0
    return z


def _implicit_step(hist: HermiteHistory, groups: list[tuple[Any, ...]],
                   reads: list[tuple[Any, ...]], maps: _BlockMaps, zeta_a: np.ndarray, a: int,
                   g0: int, k: int, h: float, t0: np.ndarray) -> np.ndarray:
    """One step whose delayed samples fall inside the step itself (tau_l < h for a group).

    First pass: those samples are extrapolated by the previous step's cubic (or
    held at zeta_a at the first step); then three fixed-point passes with the
    step's own Hermite interpolant. ``reads[l] = (s, W, rows, PRE, ZL)`` of group l.
    """
    N, q = zeta_a.shape
    ga = g0 + a
    sl = slice(2 * a, 2 * a + 3)
    Pm, Tm = maps.get(h, 1)
    local = []
    for s, W, rows, _, _ in reads:
        ss = s[sl]
        local.append((ss > t0[a], ss, W[sl].copy(), rows[sl].copy()))
    for it in range(4):
        C = None
        for (_, LF, _), (_, _, _, PRE, ZL), (inside, ss, Wl, rl) in zip(groups, reads, local,
                                                                        strict=True):
            if inside.any():
                if it == 0:
                    if ga > 0:
                        jprev = ga - 1
                        hp = hist.h[jprev % hist.R]
                        th = (ss[inside] - hist.t0[jprev % hist.R]) / hp
                        Wl[inside] = hermite_weights(th, np.full(th.size, hp))
                        rl[inside] = hist.rows(np.full(th.size, jprev))
                    else:
                        Wl[inside] = np.array([1.0, 0.0, 0.0, 0.0])
                        rl[inside] = hist.rows(np.zeros(int(inside.sum()), dtype=np.intp))
                else:
                    th = (ss[inside] - t0[a]) / h
                    Wl[inside] = hermite_weights(th, np.full(th.size, h))
                    rl[inside] = hist.rows(np.full(th.size, ga))
            Zd = hist.gather(rl, Wl)
            if PRE is not None:
                Zd += PRE[:, sl]
            Cl = _lmul(LF[k], Zd) + ZL[k][:, sl]
            C = Cl if C is None else C + Cl
        new = (zeta_a @ Pm + C.reshape(N, 3 * q) @ Tm).reshape(N, 3, q)
        hist.write_rows(3 * ga + 1, new)
    hist.n_done = ga + 1
    return new[:, -1, :]

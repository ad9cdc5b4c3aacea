r"""Network-level LMI certificates for directed switching topologies and delay groups.

With a directed graph or several delay groups the observer error no longer splits
over the Laplacian spectrum (see :doc:`/theory/generalized`): it is certified as one
stacked system of size :math:`Nq`,

.. math::

    \dot x(t) = A x(t) + \sum_{l=1}^{G} A_{l,p}\, x(t - \tau_l(t)), \qquad
    A = I_N \otimes S, \quad A_{l,p} = -(L_{l,p} \otimes K_1),

where :math:`p` indexes the topologies (arbitrary switching among them) and
:math:`l` the delay groups, :math:`0 \le \tau_l(t) \le \sigma_l`,
:math:`|\dot\tau_l| \le \delta_l < 1`. One Lyapunov--Krasovskii functional with one
delay term per group,

.. math::

    V = x^TPx + \sum_l \Big[\int_{t-\sigma_l}^t x^TS_lx + \int_{t-\tau_l(t)}^t x^TQ_lx
        + \sigma_l\int_{-\sigma_l}^0\int_{t+\theta}^t \dot x^TR_l\dot x\Big],

must decrease along every topology with the SAME matrices. Its derivative is bounded
per group by Jensen's inequality (``"jensen"``, Fridman 2014, sections 3.6-3.8) or
the Wirtinger inequality (``"wirtinger"``, Seuret & Gouaisbaut 2013), the two pieces
:math:`[t-\tau_l, t]` and :math:`[t-\sigma_l, t-\tau_l]` being combined by the
reciprocally convex lemma (Park, Ko & Jeong 2011) with a slack :math:`X_l`. This is
the multi-delay extension of the single-delay LMIs of :mod:`tvof_control.lmi`
(:doc:`/theory/lmi`), whose building blocks it imports.

* :func:`certify_network` (analysis, ``K1`` given): :math:`\dot x` substituted, one LMI
  block per topology.
* :func:`network_observer_gain` (synthesis): Fridman's descriptor form with the slack
  restricted to :math:`P_2 = I_N\otimes P_{20}`, :math:`P_3 = \varepsilon P_2`; the
  congruence by :math:`I_N\otimes X_0`, :math:`X_0 = P_{20}^{-1}`, turns the products
  :math:`P_2^T A_{l,p}` into :math:`-(L_{l,p}\otimes Y)` with :math:`Y = K_1X_0`, so
  the LMI is linear in :math:`(X_0, Y)` and :math:`K_1 = YX_0^{-1}` (a solve). The
  synthesis solution, transformed back, is itself a candidate certificate of the
  analysis LMI (checked in numpy); if the check fails the analysis LMI is solved
  with K1 fixed (:func:`certify_network`).

**Structure and solver.** A free LK matrix of size :math:`Nq` has :math:`Nq(Nq+1)/2`
unknowns, and a general-purpose conic solver (Clarabel) holds the dense scaling of every
PSD cone in its KKT system (about :math:`(m^2/2)^2` entries for a block of m rows):
hopeless for :math:`Nq \gtrsim 16`. Here the LK matrices are first restricted to
``structure="kron"`` (:math:`M = I_N\otimes M_0`: the paper's functional, few unknowns),
then ``"agent"`` (block diagonal per follower) and ``"full"`` while they stay cheap
(``structure="auto"``). A structured solution is a point of the free LMI, so the numpy
check on the full matrices is the proof. The default solver (``solver=None``, or
``"ipm"``) is CVXOPT's primal-dual interior point with a KKT solver written for few
unknowns and large blocks: the Schur complement over the unknowns, :math:`O(mn^3 +
m^2n^2)` per iteration for m unknowns and blocks of n rows. Any cvxpy solver name
(``"CLARABEL"``, ``"SCS"``) uses cvxpy instead (also the fallback without cvxopt).

Every certificate is re-checked in numpy exactly as :class:`tvof_control.lmi.Certificate`
(every block rebuilt from the solved matrices and checked by eigenvalues, relative
margin ``RTOL = 1e-9``) and cross-checked with the exact characteristic roots of every
topology at constant delays at the corners and the centre of the box
:math:`\prod_l[0, \sigma_l]` (:func:`tvof_control.spectral.group_spectral_abscissa`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import LMIError, LMISizeError, ShapeError
from ..spectral import UnstableAtZeroDelayError, group_delay_margin, group_spectral_abscissa
from ..spectral.limits import check_delays
from .blocks import RTOL
from .blocks import numpy_margins as _numpy_margins
from .box import BoxSamplingWarning, box_points
from .core import RHO, check_flag, check_square
from .network_blocks import (
    _ANALYSIS_OPTIONS,
    IPM,
    STRUCTURES,
    _active_groups,
    _check_groups_delays,
    _check_method,
    _check_solver,
    _check_structure,
    _check_topologies,
    _k_of,
    _lk_spec,
    _LKVariables,
    _net_solve,
    _one_blas_thread,
    _phi,
    _positivity,
    _structured,
    _structures_for,
    _Unknowns,
    _use_ipm,
)
from .network_budget import DEFAULT_MAX_SECONDS, check_network_lmi_size, fitting_grouping
from .network_grouping import (
    DelayGroupMergeWarning,
    GroupMerge,
    collapse,
    merge_delay_groups,
    merged_phi,
    rows_per_block,
)
from .network_io import load_network_certificate, save_network_certificate, verify_network
from .network_ipm import ipm_max_t_sparse, sparse_affine_blocks

__all__ = [
    "STRUCTURES",
    "IPM",
    "NetworkCertificate",
    "NetworkLMIProblem",
    "certify_network",
    "exact_box_check",
    "NetworkData",
    "network_data",
    "NetworkStability",
    "NetworkMargin",
    "network_stability",
]

# --------------------------------------------------------------------------- certificate


@dataclass(frozen=True, eq=False)
class NetworkCertificate:
    """Result of a network-level LMI test, re-checked in numpy and by exact roots.

    Attributes
    ----------
    feasible : bool
        True only if every LMI block passes the numpy check (largest eigenvalue of every
        topology block below ``-RTOL * scale``, smallest eigenvalue of every positivity
        block above ``RTOL * scale``, as :class:`tvof_control.lmi.Certificate`).
    method : str
        ``"jensen"`` or ``"wirtinger"``.
    solver, status : str
    matrices : dict of str to ndarray
        ``P``, and per group ``l``: ``S{l}``, ``R{l}``, ``Q{l}`` (unless its delta is
        None), ``X{l}`` (reciprocally convex slack); all of size ``N q`` (``X{l}``
        ``2 N q`` for Wirtinger).
    margin : dict of str to float
        ``"LMI[<topology>]"``: largest eigenvalue (< 0 needed); positivity blocks:
        smallest eigenvalue (> 0 needed).
    topologies : tuple of str
        Labels of the topologies.
    sigmas : ndarray, shape (G,)
    deltas : tuple of (float or None)
    n_followers, q : int
    exact_abscissa : dict of str to float
        Worst spectral abscissa of each topology over the constant delays checked
        (corners and centre of the box); must be < 0 when ``feasible``.
    exact_points : ndarray, shape (k, G)
        The constant delay vectors of the exact check.
    solve_time : float
        Build + solve + numpy check + exact check, seconds.
    details : dict
        ``worst_relative_margin``, ``t`` (solver margin), and for synthesis ``eps``,
        ``eps_tried``, ``synthesis_margin``, ``synthesis_time``, ``certification_time``.
    structure : str
        Structure of the LK matrices found (``"kron"``, ``"agent"`` or ``"full"``).
    S, K1 : ndarray (q, q) or None
        The data the LMI was built from (kept so that the certificate can be saved and
        re-verified on its own: :meth:`save`, :meth:`verify`).
    groups : ndarray (P, G, N, N) or None
        The group Laplacian parts :math:`L_{l,p}`.
    grouping : GroupMerge or None
        The delay grouping certified: None for the exact grouping (one functional term
        per delay group), else the merged groups with their envelope bounds
        (:mod:`tvof_control.lmi.network_grouping`); the LK matrices are then named by
        merged group (``S{c}``, ``R{c}``, ...).

    Examples
    --------
    Two followers, two directed topologies, one delay group:

    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> L_a = np.array([[1.0, 0.0], [-1.0, 1.0]])     # leader -> 0 -> 1
    >>> L_b = np.array([[1.0, -1.0], [0.0, 1.0]])     # leader -> 1 -> 0
    >>> c = certify_network(S, 0.5 * np.eye(2), [[L_a], [L_b]], [0.2], [0.1])
    >>> c.feasible, c.structure, sorted(c.matrices)
    (True, 'kron', ['P', 'Q0', 'R0', 'S0', 'X0'])
    >>> c.matrices["P"].shape, bool(c.worst_margin > 1e-9), bool(c.worst_exact_abscissa < 0)
    ((4, 4), True, True)

    Saved (npz + JSON, no pickles), loaded and verified with numpy only:

    >>> import tempfile, pathlib
    >>> path = c.save(pathlib.Path(tempfile.mkdtemp()) / "net")
    >>> c2 = NetworkCertificate.load(path)
    >>> c2.verify().ok, sorted(c2.matrices) == sorted(c.matrices)
    (True, True)
    """

    feasible: bool
    method: str
    solver: str
    matrices: dict[str, np.ndarray]
    margin: dict[str, float]
    topologies: tuple[str, ...]
    sigmas: np.ndarray
    deltas: tuple[float | None, ...]
    n_followers: int
    q: int
    exact_abscissa: dict[str, float] = field(default_factory=dict)
    exact_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    solve_time: float = 0.0
    status: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    structure: str = "full"
    S: np.ndarray | None = None
    K1: np.ndarray | None = None
    groups: np.ndarray | None = None
    grouping: GroupMerge | None = None

    def save(self, path: Any) -> Any:
        """Write the certificate to ``path`` (``.npz`` appended if missing), atomically:
        LK matrices, S, K1, group Laplacians and metadata as JSON, no pickles
        (:mod:`tvof_control.lmi.network_io`). Returns the pathlib.Path written."""
        return save_network_certificate(self, path)

    @classmethod
    def load(cls, path: Any) -> NetworkCertificate:
        """Read a file written by :meth:`save` (CertificateError if foreign or damaged)."""
        return load_network_certificate(cls, path)

    def verify(self, S: Any = None, K1: Any = None, topologies_groups: Any = None) -> Any:
        """Rebuild every block in numpy and check it (see
        ``tvof_control.lmi.network_io.verify_network``); returns a Verification."""
        return verify_network(self, S, K1, topologies_groups)

    @property
    def worst_margin(self) -> float:
        """Smallest relative margin over all blocks (> RTOL iff feasible)."""
        return float(self.details.get("worst_relative_margin", -np.inf))

    @property
    def worst_exact_abscissa(self) -> float:
        """Largest spectral abscissa found by the exact check (``nan`` if not run)."""
        return max(self.exact_abscissa.values()) if self.exact_abscissa else float("nan")

    def summary(self) -> str:
        """Multi-line human-readable summary."""
        head = "FEASIBLE" if self.feasible else "NOT certified"
        groups = ", ".join(f"(sigma={s:g}, delta={d})" for s, d in
                           zip(self.sigmas, self.deltas, strict=True))
        lines = [
            f"{head}: network {self.method} LMI, N={self.n_followers}, q={self.q}, "
            f"{len(self.topologies)} topologies, delay groups {groups}",
            f"  solver {self.solver} ({self.status}), {self.solve_time:.2f} s",
        ]
        if self.grouping is not None:
            lines.append(f"  certified with merged delay groups (envelope bounds, shared LK "
                         f"matrices): {self.grouping!r}")
        for name, val in self.margin.items():
            kind = "max eig" if name.startswith("LMI") else "min eig"
            lines.append(f"  {name:<28s} {kind} {val: .3e}")
        lines.append(f"  worst relative margin {self.worst_margin:.3e} (needs > {RTOL:g})")
        for name, a in self.exact_abscissa.items():
            lines.append(f"  exact abscissa {name:<16s} {a: .6e} "
                         f"(max over {len(self.exact_points)} constant delay vectors)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"NetworkCertificate(feasible={self.feasible}, method={self.method!r}, "
            f"N={self.n_followers}, q={self.q}, topologies={len(self.topologies)}, "
            f"groups={len(self.sigmas)}, worst_margin={self.worst_margin:.2e}, "
            f"worst_exact_abscissa={self.worst_exact_abscissa:.3g}, solver={self.solver!r})"
        )


# --------------------------------------------------------------------------- analysis


class NetworkLMIProblem:
    """The analysis LMI of :func:`certify_network` as an inspectable object.

    ``max t`` subject to ``Phi_p <= -t I`` for every topology ``p`` and every positivity
    block ``>= t I``, with ``P <= I`` and the other symmetric LK matrices ``<= 1e4 I``
    (the LMIs are homogeneous). Feasible iff the numpy check passes.

    Attributes
    ----------
    method : str
    n : int
        Size ``N q`` of the stacked error.
    blocks : list of (name, kind, cvxpy expression)
    variables : dict of str to cvxpy.Variable
    problem : cvxpy.Problem
        Built on first use (the in-house interior point does not need cvxpy's model).

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> L = np.array([[[[1.0, 0.0], [-1.0, 1.0]]]])      # (P, G, N, N) = (1, 1, 2, 2)
    >>> prob = NetworkLMIProblem("jensen", S, 0.5 * np.eye(2), L, np.array([0.2]), (0.1,),
    ...                          ["chain"], "kron")
    >>> prob.n_scalars, prob.size       # P, S0, R0, Q0 (3 each, symmetric 2 x 2), X0 (4)
    (16, 12)
    >>> mats, margins, worst, solver, status, t = prob.solve()
    >>> solver, bool(worst > 1e-9), sorted(margins)[:2]
    ('ipm', True, ['LMI[chain]', 'P'])
    """

    def __init__(self, method, S, K1, Ls, sigmas, deltas, labels, structure="full",
                 grouping=None):
        self.method = method
        P_, G, N, _ = Ls.shape
        q = S.shape[0]
        self.n = n = N * q
        self.N, self.q = N, q
        self.labels = labels
        act = _active_groups(sigmas)
        self.sigmas = sigmas[act]
        self.deltas = tuple(deltas[l] for l in act)
        A = np.kron(np.eye(N), S)
        self.systems = []
        for p in range(P_):
            # groups with sigma = 0 are undelayed: they belong to A
            Ap = A - sum((np.kron(Ls[p, l], K1) for l in range(G) if sigmas[l] == 0),
                         np.zeros((n, n)))
            Ads = [-np.kron(Ls[p, l], K1) for l in act]
            self.systems.append((Ap, Ads))
        self.structure = structure
        # merged delay groups (network_grouping): one delayed state per active group at
        # its envelope bounds, the LK matrices (and the sigma-states) per merged group
        self.grouping = grouping
        self.act = act
        if grouping is not None:
            of = grouping.cluster_of()
            self.g_sigmas = np.array([grouping.sigmas[of[l]] for l in act])
            self.g_deltas = tuple(grouping.deltas[of[l]] for l in act)
            self.sigmas = np.array(grouping.sigmas)
            self.deltas = tuple(grouping.deltas)
            self._T = collapse(method, grouping, act, self.n)
        self.spec = _lk_spec(method, N, q, self.deltas, structure)
        self.n_scalars = _Unknowns(self.spec).size
        self._cvx: tuple[Any, ...] | None = None

    # ---- cvxpy model (built on first use: the in-house interior point does not need it)
    def _model(self):
        if self._cvx is None:
            lk = _LKVariables(self.method, self.N, self.q, self.deltas, self.structure)
            t = cp.Variable(name="t")
            blocks = [(f"LMI[{label}]", "negative", self._phi(lk.full, Ap, Ads))
                      for label, (Ap, Ads) in zip(self.labels, self.systems, strict=True)]
            cons = [M << -t * np.eye(M.shape[0]) for _, _, M in blocks]
            cons += lk.positivity(self.method, self.deltas, t)
            cons += lk.bounds(1.0, RHO)
            self._cvx = (lk, t, blocks, cp.Problem(cp.Maximize(t), cons))
        return self._cvx

    @property
    def variables(self) -> dict[str, Any]:
        """The LK matrices as cvxpy expressions (full size)."""
        return self._model()[0].full

    @property
    def blocks(self) -> list:
        """(name, kind, cvxpy expression) of the topology blocks."""
        return self._model()[2]

    @property
    def problem(self) -> cp.Problem:
        return self._model()[3]

    def _phi(self, m, Ap, Ads):
        xdot = {"x": Ap}
        for l, Ad in enumerate(Ads):
            xdot[f"t{l}"] = Ad
        if self.grouping is not None:
            return merged_phi(self.method, self.n, m, self.grouping, self.act, self.g_sigmas,
                              self.g_deltas, xdot, self._T)
        return _phi(self.method, self.n, m, self.sigmas, self.deltas, xdot)

    def full_matrices(self, parts: dict[str, list[np.ndarray]]) -> dict[str, np.ndarray]:
        """Full LK matrices (numpy) from their parts."""
        return {name: _structured(vs, self.structure, self.N, self.q, _k_of(self.method, name),
                                  np.block, np.kron) for name, vs in parts.items()}

    def numeric_blocks(self, mats: dict[str, np.ndarray]) -> list[tuple[str, str, np.ndarray]]:
        """Rebuild every block in numpy from given matrices (the a-posteriori check)."""
        out = [(f"LMI[{label}]", "negative", self._phi(mats, Ap, Ads))
               for label, (Ap, Ads) in zip(self.labels, self.systems, strict=True)]
        out += [(name, "positive", M) for name, M in
                _positivity(self.method, self.n, mats, self.deltas)]
        return out

    @property
    def size(self) -> int:
        """Rows of the topology blocks."""
        if self.grouping is not None:
            return len(self.systems) * rows_per_block(self.method, len(self.act),
                                                      self.grouping.n_merged, self.n)
        return len(self.systems) * (1 + (2 if self.method == "jensen" else 4)
                                    * len(self.sigmas)) * self.n

    def __repr__(self) -> str:
        return (f"NetworkLMIProblem(method={self.method!r}, structure={self.structure!r}, "
                f"N={self.N}, q={self.q}, {len(self.systems)} topology blocks of size "
                f"{self.size // max(len(self.systems), 1)}, {self.n_scalars} scalar unknowns, "
                f"groups={len(self.sigmas)})")

    # ---- in-house interior point
    def _ipm_blocks(self, parts):
        """Every constraint as ``(M, d)``, ``M - t d I > 0`` wanted (numpy, from parts)."""
        full = self.full_matrices(parts)
        out = [(-self._phi(full, Ap, Ads), 1) for Ap, Ads in self.systems]
        sz = self.n if self.structure == "full" else self.q
        for a in range(len(parts["P"])):
            m = {name: vs[a] for name, vs in parts.items()}
            out += [(M, 1) for _, M in _positivity(self.method, sz, m, self.deltas)]
        for name, vs in parts.items():
            if not name.startswith("X"):
                rho = 1.0 if name == "P" else RHO
                out += [(rho * np.eye(v.shape[0]) - v, 0) for v in vs]
        return out

    def _solve_ipm(self):
        unk = _Unknowns(self.spec)
        blocks = sparse_affine_blocks(self._ipm_blocks, unk)  # no dense (m, r, r) tensor
        x, t, status, its = ipm_max_t_sparse(blocks)
        self.iterations = its
        if x is None:
            return None, t, status
        return self.full_matrices(unk.unpack(x)), t, status

    def solve(self, solver: str | None = None):
        """Solve; returns (matrices, margins, worst relative margin, solver, status, t)."""
        if _use_ipm(solver):
            mats, tval, status = self._solve_ipm()
            used = IPM
        else:
            lk, t, _, problem = self._model()
            used, status = _net_solve(problem, solver, _ANALYSIS_OPTIONS)
            mats = lk.values()
            tval = float(t.value) if t.value is not None else float("nan")
        if mats:
            margins, worst = _numpy_margins(self.numeric_blocks(mats), mats)
        else:
            mats, margins, worst = {}, {}, -np.inf
        return mats, margins, worst, used, status, tval


def _box_points(sigmas: np.ndarray) -> np.ndarray:
    """Corners of prod_l [0, sigma_l] and its centre; a seeded sample above a cap (box.py)."""
    pts, exhaustive, n_corners = box_points(sigmas)
    if not exhaustive:
        warnings.warn(f"exact box check: {len(sigmas)} delay groups give {n_corners} corners; "
                      f"checked a seeded sample of {pts.shape[0]} delay vectors (centre, extreme "
                      "and one-group corners, random corners; see tvof_control.lmi.box)",
                      BoxSamplingWarning, stacklevel=3)
    return pts


#: Most delay vectors one exact box check evaluates (each is one collocation solve).
MAX_BOX_POINTS = 4096


def _check_box_points(points: Any, sig: np.ndarray) -> np.ndarray:
    """Given delay vectors: real, (k, G) with 1 <= k <= MAX_BOX_POINTS, inside the box."""
    a = np.asarray(points)
    if np.iscomplexobj(a) or a.dtype == bool or not np.issubdtype(a.dtype, np.number):
        raise ShapeError(f"points must hold real delays (seconds), got dtype {a.dtype}")
    a = a.astype(float)
    G = sig.size
    if a.ndim != 2 or a.shape[1] != G or a.shape[0] == 0:
        raise ShapeError(f"points must have shape (k, {G}) with k >= 1 (one delay vector per "
                         f"row), got {a.shape}")
    if a.shape[0] > MAX_BOX_POINTS:
        raise ShapeError(f"points has {a.shape[0]} delay vectors; at most {MAX_BOX_POINTS} "
                         "are checked (each is one exact root computation)")
    bad = ~np.isfinite(a) | (a < 0) | (a > sig * (1 + 1e-12))
    if bad.any():
        k, g = np.argwhere(bad)[0]
        raise ShapeError(f"points[{k}][{g}] = {a[k, g]:g} is outside the box: delay group {g} "
                         f"takes delays in [0, {sig[g]:g}]")
    return a


@_one_blas_thread
def exact_box_check(
    S: Any,
    K1: Any,
    topologies_groups: Any,
    sigmas: Any,
    *,
    points: Any = None,
    labels: Sequence[str] | None = None,
) -> tuple[dict[str, float], np.ndarray]:
    r"""Worst exact spectral abscissa of every topology over constant delay vectors.

    For each topology :math:`p` and each delay vector :math:`\tau` (default: the
    corners and the centre of :math:`\prod_l [0, \sigma_l]`) the rightmost root of
    :math:`\det(sI - I_N\otimes S + \sum_l (L_{l,p}\otimes K_1)e^{-s\tau_l})` is computed
    by :func:`tvof_control.spectral.group_spectral_abscissa`. A sound certificate
    implies every value is negative.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    topologies_groups : sequence (P) of sequences (G) of array_like (N, N)
    sigmas : array_like, shape (G,)
    points : array_like, shape (k, G), optional
        Delay vectors to check instead of the corners and centre.
    labels : sequence of str, optional
        Topology labels (default ``"topology 0"``, ...).

    Returns
    -------
    abscissa : dict of str to float
        Per topology, the largest abscissa over the points.
    points : ndarray, shape (k, G)

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> L_a = np.array([[1.0, 0.0], [-1.0, 1.0]])
    >>> worst, pts = exact_box_check(S, 0.5 * np.eye(2), [[L_a]], [0.2], labels=["chain"])
    >>> pts.tolist(), bool(worst["chain"] < 0)
    ([[0.0], [0.1], [0.2]], True)
    """

    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    Ls = _check_topologies(topologies_groups)
    G = Ls.shape[1]
    sig = check_delays(sigmas, "sigmas")  # real numbers: strings and complex refused
    if sig.size != G:
        raise ShapeError(f"sigmas must hold one bound per delay group ({G}), got {sig.size}")
    pts = _box_points(sig) if points is None else _check_box_points(points, sig)
    labels = _labels(labels, len(Ls))
    out = {}
    for label, groups in zip(labels, Ls, strict=True):
        out[label] = max(group_spectral_abscissa(S, K1, groups, tau) for tau in pts)
    return out, pts


def _grouping(merge_groups: Any, sig: np.ndarray, dl: Sequence[Any]) -> GroupMerge | None:
    """The GroupMerge of ``merge_groups`` (None: exact; a merge keeping every group
    on its own is the exact grouping too)."""
    if merge_groups is None:
        return None
    if isinstance(merge_groups, GroupMerge):
        gm = merge_delay_groups(sig, dl, [list(c) for c in merge_groups.partition])
    else:
        gm = merge_delay_groups(sig, dl, merge_groups)
    if all(len(c) == 1 for c in gm.partition):
        return None
    return gm


def resolve_grouping(merge_groups: Any, method: str, shape: tuple[int, ...], q: int,
                     sig: np.ndarray, dl: Sequence[Any], structure: str, *,
                     synthesis: bool = False, solver: str | None = None,
                     max_memory: Any = None, max_seconds: float | None = None
                     ) -> tuple[GroupMerge | None, dict[str, Any] | None]:
    """``(grouping, record)`` of ``merge_groups`` (record only for "auto")."""
    if isinstance(merge_groups, str):
        if merge_groups != "auto":
            raise LMIError(f"merge_groups must be None, 'auto', an integer >= 1 or a partition "
                           f"of the delay groups, got {merge_groups!r}")
        gm, rec = fitting_grouping(method, shape[0], shape[2], q, sig, dl, structure,
                                   synthesis=synthesis, solver=solver,
                                   max_memory=max_memory, max_seconds=max_seconds)
        rec["grouping"] = "exact" if gm is None else gm.to_json()
        if gm is not None:
            warnings.warn(f"network {method} {'synthesis' if synthesis else 'analysis'} LMI: "
                          f"{rec['reason']}: {gm!r}. A certificate of the merged LMI "
                          "certifies the original delays (docs/theory/network.md, section 6)",
                          DelayGroupMergeWarning, stacklevel=3)
        return gm, rec
    return _grouping(merge_groups, sig, dl), None


def _labels(labels, P_):
    if labels is None:
        return [f"topology {p}" for p in range(P_)]
    if isinstance(labels, (str, bytes)) or not np.iterable(labels) \
            or not all(isinstance(x, str) for x in labels):
        raise ShapeError(f"topology labels must be a sequence of {P_} strings (one name per "
                         f"topology), got {labels!r:.60}")
    labels = list(labels)
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:   # results are keyed by label: one topology's would overwrite another's
        raise ShapeError(f"topology labels must be distinct, got {twice[0]!r} more than once")
    if len(labels) != P_:
        raise ShapeError(f"topology_labels must hold {P_} names, got {len(labels)}")
    return labels


@_one_blas_thread
def _finish(prob, S, K1, Ls, sig, dl, labels, mats, margins, worst, used, status, tval, t0,
            exact_check, extra):
    """The NetworkCertificate of checked matrices, with the exact box cross-check."""
    method = prob.method
    feasible = bool(worst > RTOL)
    exact, pts = {}, np.zeros((0, Ls.shape[1]))
    if feasible and exact_check:
        exact, pts = exact_box_check(S, K1, Ls, sig, labels=labels)
        bad = {k: a for k, a in exact.items() if not a < 0}
        if bad:
            raise LMIError(
                f"the network {method} LMI certifies sigmas={sig.tolist()}, deltas={list(dl)}"
                f" but the exact roots give abscissa {bad} at constant delays in the box;"
                " this is a soundness bug, please report it"
            )
    return NetworkCertificate(
        feasible=feasible, method=method, solver=used, matrices=mats, margin=margins,
        topologies=tuple(labels), sigmas=sig, deltas=dl, n_followers=Ls.shape[2],
        q=S.shape[0], exact_abscissa=exact, exact_points=pts,
        solve_time=time.perf_counter() - t0, status=status,
        details={"worst_relative_margin": worst, "t": tval, "lmi_size": prob.size,
                 "n_scalars": prob.n_scalars,
                 "grouping": ("exact" if prob.grouping is None else prob.grouping.to_json()),
                 **extra},
        structure=prob.structure, S=np.array(S, dtype=float), K1=np.array(K1, dtype=float),
        groups=np.array(Ls, dtype=float), grouping=prob.grouping,
    )


def certify_network(
    S: Any,
    K1: Any,
    topologies_groups: Any,
    sigmas: Any,
    deltas: Any,
    method: str = "jensen",
    *,
    topology_labels: Sequence[str] | None = None,
    exact_check: bool = True,
    solver: str | None = None,
    structure: str | Sequence[str] = "auto",
    max_memory: Any = None,
    merge_groups: Any = None,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
) -> NetworkCertificate:
    r"""Certify the stacked observer error for arbitrary switching and per-group delays.

    The error :math:`\dot x = (I_N\otimes S)x - \sum_l (L_{l,p}\otimes K_1)x(t-\tau_l(t))`,
    :math:`p` switching arbitrarily among the topologies, :math:`0\le\tau_l\le\sigma_l`,
    :math:`|\dot\tau_l|\le\delta_l`. With :math:`\xi = (x, x_{\tau_1}, x_{\sigma_1},
    [w_1, v_1,] \dots)` (``w_l, v_l``: means of x over :math:`[t-\tau_l, t]` and
    :math:`[t-\sigma_l, t-\tau_l]`, Wirtinger only) and :math:`\dot x = G_p\xi`, the LMI
    for topology p is (``"jensen"``)

    .. math::

        \mathrm{He}(e_x^TPG_p) + G_p^T\Big(\sum_l\sigma_l^2R_l\Big)G_p
        + \sum_l\Big[e_x^T(S_l+Q_l)e_x - e_{\sigma_l}^TS_le_{\sigma_l}
        - (1-\delta_l)e_{\tau_l}^TQ_le_{\tau_l}
        - \Gamma_l^T\begin{bmatrix}R_l & X_l\\ * & R_l\end{bmatrix}\Gamma_l\Big] \prec 0,

    :math:`\Gamma_l = [e_x - e_{\tau_l};\ e_{\tau_l} - e_{\sigma_l}]`, and for
    ``"wirtinger"`` :math:`\Gamma_l = [e_x-e_{\tau_l};\ e_x+e_{\tau_l}-2w_l;\
    e_{\tau_l}-e_{\sigma_l};\ e_{\tau_l}+e_{\sigma_l}-2v_l]` with
    :math:`\mathrm{diag}(R_l, 3R_l)` diagonal blocks; :math:`P\succ0`,
    :math:`S_l, Q_l\succeq0` and the reciprocally convex matrices :math:`\succeq0`.
    ``delta_l = None`` drops :math:`Q_l` (fast-varying delay); a group with
    :math:`\sigma_l = 0` is undelayed. Derivation: :doc:`/theory/generalized`.

    Parameters
    ----------
    S : array_like, shape (q, q)
    K1 : array_like, shape (q, q)
    topologies_groups : sequence (P) of sequences (G) of array_like or sparse (N, N)
        ``topologies_groups[p][l]`` is the group Laplacian part :math:`L_{l,p}`
        (``sum_l L_{l,p} = L^F_p``; :func:`tvof_control.spectral.link_delay_groups`).
        Or an ndarray of shape (P, G, N, N).
    sigmas : array_like, shape (G,)
        Delay bounds per group, ``>= 0``.
    deltas : float, None or sequence of (float or None), length G
        Derivative bounds per group, ``0 <= delta < 1`` (None: unknown derivative).
    method : {"jensen", "wirtinger"}
    topology_labels : sequence of str, optional
    exact_check : bool, default True
        Cross-check a feasible certificate with the exact roots of every topology at the
        corners and centre of the delay box (:func:`exact_box_check`).
    solver : str, optional
        None or ``"ipm"``: the structured Schur-complement interior point (module
        docstring; needs cvxopt, else cvxpy's default order). A cvxpy solver name:
        ``"CLARABEL"`` (cost per iteration about :math:`(m^2/2)^3` for a block of
        :math:`m = (1+2G)Nq` rows, Jensen) or ``"SCS"`` (first order, tolerances 1e-7, at
        most 50000 iterations). The numpy check decides feasibility either way.
    structure : "auto", "kron", "agent", "full" or a sequence of them, default "auto"
        Structure of the LK matrices, tried in order until one certifies ("auto": kron,
        then agent and full while one interior-point iteration stays below ~2e10 flops).
    max_memory : int, str or None
        Memory budget in bytes (or ``"8GiB"``); None:
        :func:`tvof_control.utils.resources.default_max_memory` (half the available
        memory). The LMI's size is estimated before anything is assembled
        (:func:`tvof_control.lmi.network_budget.network_lmi_estimate`); "auto" skips the
        structures that do not fit.
    merge_groups : None, "auto", int, sequence of sequences of int or GroupMerge
        None: the exact grouping (one functional term per delay group). ``"auto"``: the
        exact grouping when its estimate fits ``max_memory`` and ``max_seconds``, else
        the merge into the most groups that fits
        (:func:`tvof_control.lmi.network_budget.fitting_grouping`). An integer K:
        merge the delayed groups into at most K merged groups
        (:func:`tvof_control.lmi.network_grouping.merge_delay_groups`), or an explicit
        partition of the group indices. The merged LMI keeps one delayed state per
        original group, shares the LK matrices within a merged group and uses its
        envelope bounds (largest sigma, largest delta): a certificate of it certifies the
        original delays (:doc:`/theory/network`, section 6). Fewer unknowns and rows
        (Jensen :math:`(1 + G + K)Nq`), more conservative. The certificate records it
        (``grouping``; ``details["grouping_choice"]`` says why for "auto").
    max_seconds : float or None, default 300
        Time budget of the (rough) estimate for ``merge_groups="auto"``.

    Returns
    -------
    NetworkCertificate

    Raises
    ------
    ShapeError
        Inconsistent shapes (the message names the topology and group).
    DelayError
        A ``delta >= 1`` or a negative bound (names the group).
    LMIError
        A feasible certificate contradicted by the exact roots (a soundness bug).
    LMISizeError
        The estimated memory of the LMI (the first structure tried) exceeds
        ``max_memory``; raised before any large allocation, naming the sizes.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> L_a = np.array([[1.0, 0.0], [-1.0, 1.0]])     # leader -> 0 -> 1
    >>> L_b = np.array([[1.0, -1.0], [0.0, 1.0]])     # leader -> 1 -> 0
    >>> c = certify_network(S, 0.5 * np.eye(2), [[L_a], [L_b]], [0.2], [0.1])
    >>> c.feasible, c.worst_exact_abscissa < 0
    (True, True)
    """
    t0 = time.perf_counter()
    method = _check_method(method)
    solver = _check_solver(solver)
    exact_check = check_flag(exact_check, "exact_check")
    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    Ls = _check_topologies(topologies_groups)
    sig, dl = _check_groups_delays(sigmas, deltas, Ls.shape[1], certify=True)
    labels = _labels(topology_labels, Ls.shape[0])
    tried: list[tuple[str, float, float]] = []
    act = _active_groups(sig)
    seq = _structures_for(_check_structure(structure), method, Ls.shape, S.shape[0])
    grouping, choice = resolve_grouping(merge_groups, method, Ls.shape, S.shape[0], sig, dl,
                                        seq[0], solver=solver, max_memory=max_memory,
                                        max_seconds=max_seconds)
    size_deltas = [dl[l] for l in act] if grouping is None else list(grouping.deltas)
    for i, struct in enumerate(seq):
        try:
            check_network_lmi_size(method, Ls.shape[0], Ls.shape[2], S.shape[0],
                                   size_deltas, struct, solver=solver,
                                   max_memory=max_memory,
                                   n_links=None if grouping is None else len(act))
        except LMISizeError:
            if i == 0 or len(seq) == 1:
                raise
            continue  # a later, larger structure of the cascade does not fit: skip it
        t1 = time.perf_counter()
        prob = NetworkLMIProblem(method, S, K1, Ls, sig, dl, labels, struct, grouping)
        mats, margins, worst, used, status, tval = prob.solve(solver)
        tried.append((struct, worst, time.perf_counter() - t1))
        if worst > RTOL:
            break
    return _finish(prob, S, K1, Ls, sig, dl, labels, mats, margins, worst, used, status, tval,
                   t0, exact_check,
                   {"structures_tried": [(st, float(w), float(dt)) for st, w, dt in tried],
                    **({} if choice is None else {"grouping_choice": choice})})


# --------------------------------------------------------------------------- problem level


@dataclass(frozen=True)
class NetworkData:
    """The network LMI's inputs of a problem, from ``problem.delay_groups``.

    Attributes
    ----------
    topologies_groups : ndarray, shape (P, G, N, N)
        ``[p, l]``: the Laplacian part :math:`L_{l,p}` of delay group l in topology p
        (``sum_l L_{l,p} = L^F_p``).
    sigmas : ndarray, shape (G,)
        Delay bound of every group.
    deltas : tuple of float, length G
        Rate bound of every group.
    labels : tuple of str
        Topology names (``"topology p"`` for an unnamed one).

    Examples
    --------
    >>> import tvof_control as tv
    >>> nd = network_data(tv.examples.directed_example().problem)
    >>> nd.topologies_groups.shape, nd.sigmas.tolist(), nd.labels
    ((2, 2, 5, 5), [0.05, 0.1], ('ring', 'reverse ring'))
    """

    topologies_groups: np.ndarray
    sigmas: np.ndarray
    deltas: tuple[float, ...]
    labels: tuple[str, ...]


def network_data(problem: Any) -> NetworkData:
    """The group Laplacian parts, delay bounds and topology names of a problem.

    Parameters
    ----------
    problem : TVOFProblem

    Returns
    -------
    NetworkData

    Examples
    --------
    >>> import tvof_control as tv
    >>> nd = network_data(tv.examples.example1().problem)      # one delay group
    >>> nd.topologies_groups.shape, nd.sigmas.tolist(), nd.deltas
    ((3, 1, 4, 4), [0.06], (0.01,))
    """
    groups = problem.delay_groups
    tops = problem.topologies
    Ls = np.array([[np.asarray(g.L[p].toarray(), dtype=float) for g in groups]
                   for p in range(len(tops))])
    labels = tuple(t.name if t.name else f"topology {p}" for p, t in enumerate(tops))
    return NetworkData(Ls, np.array([float(g.delay.sigma) for g in groups]),
                       tuple(float(g.delay.delta) for g in groups), labels)


class NetworkMargin(tuple):
    r"""The exact delay margin along the ray of the delay bounds, readable.

    A 2-tuple ``(theta, topology)`` (so ``theta, where = design.network_margin`` works)
    with attributes: constant delays :math:`\tau_l = \theta\sigma_l` are stable in every
    topology for :math:`\theta < \theta^*`; :attr:`seconds` is
    :math:`\theta^*\sigma_l`, the margin in seconds of every delay group along that ray.

    Attributes
    ----------
    sigmas : ndarray, shape (G,)
        The delay bounds of the groups, seconds. The properties :attr:`theta` (the
        unitless multiplier, > 1: stable at constant delays in the box),
        :attr:`topology` (where it is smallest) and :attr:`seconds` (``theta * sigmas``)
        read the rest.

    Examples
    --------
    >>> m = NetworkMargin(7.4455, "reversed", [0.05, 0.1])
    >>> theta, where = m
    >>> where, m.seconds.round(4).tolist()
    ('reversed', [0.3723, 0.7446])
    >>> m                                      # doctest: +ELLIPSIS
    NetworkMargin(theta*=7.4455 x the delay bounds, smallest in 'reversed'; per group: ...)
    """

    def __new__(cls, theta: float, topology: str, sigmas: Any) -> NetworkMargin:
        obj = super().__new__(cls, (float(theta), topology))
        obj.sigmas = np.asarray(sigmas, dtype=float).ravel()
        return obj

    @property
    def theta(self) -> float:
        """The ray multiplier theta* (unitless)."""
        return float(self[0])

    @property
    def topology(self) -> str:
        """The topology where the margin is smallest."""
        return str(self[1])

    @property
    def seconds(self) -> np.ndarray:
        """theta* sigma_l: the margin in seconds of every delay group along the ray."""
        return self.theta * self.sigmas

    def __repr__(self) -> str:
        groups = ", ".join(f"{t:.4g} s (sigma {s:g} s)"
                           for t, s in zip(self.seconds, self.sigmas, strict=True))
        return (f"NetworkMargin(theta*={self.theta:.6g} x the delay bounds, smallest in "
                f"{self.topology!r}; per group: {groups})")

    def __reduce__(self):
        return (NetworkMargin, (self.theta, self.topology, self.sigmas))


@dataclass(frozen=True, eq=False)
class NetworkStability:
    r"""Exact constant-delay stability of the stacked observer error, per topology.

    For each topology p: the spectral abscissa of
    :math:`\det(sI - I_N\otimes S + \sum_l (L_{l,p}\otimes K_1)e^{-s\tau_l}) = 0` without
    delay and at the constant delays :math:`\tau_l = \sigma_l`, and the delay margin along
    the ray :math:`\theta^*_p` (constant delays :math:`\theta\sigma` are stable for
    :math:`\theta < \theta^*_p`; :func:`tvof_control.spectral.group_delay_margin`).
    Time-varying delays and switching are the certificate's business
    (:class:`NetworkCertificate`); this is the exact necessary condition.

    Attributes
    ----------
    labels : tuple of str
    sigmas : ndarray, shape (G,)
    zero_delay_abscissa : dict of str to float
    abscissa : dict of str to float
        At the constant delays ``sigmas``.
    theta_star : dict of str to float
        ``0`` when the topology is unstable without delay, ``inf`` when no crossing
        occurs up to ``theta_max``.

    Examples
    --------
    >>> import numpy as np
    >>> L_a = np.array([[[1.0, 0.0], [-1.0, 1.0]]])        # leader -> 0 -> 1, one group
    >>> st = network_stability([[0.0]], [[1.0]], [L_a], [1.0])
    >>> bool(st.stable), round(st.margin[0], 6)            # pi/2 per unit of sigma
    (True, 1.570796)
    """

    labels: tuple[str, ...]
    sigmas: np.ndarray
    zero_delay_abscissa: dict[str, float]
    abscissa: dict[str, float]
    theta_star: dict[str, float]

    @property
    def margin(self) -> NetworkMargin:
        """``(theta*, topology)``: the smallest ray margin and where it occurs, as a
        :class:`NetworkMargin` (also the margin in seconds per delay group)."""
        label = min(self.theta_star, key=lambda k: self.theta_star[k])
        return NetworkMargin(float(self.theta_star[label]), label, self.sigmas)

    @property
    def stable(self) -> bool:
        """Every topology is stable for all constant delays ``theta * sigmas``,
        ``0 <= theta <= 1`` (ray margin above 1)."""
        return self.margin[0] > 1.0

    def summary(self) -> str:
        theta, where = self.margin
        sig = ", ".join(f"{s:g}" for s in self.sigmas)
        head = (f"exact network check (constant delays along the ray theta * ({sig}) s): "
                + ("stable up to theta = 1" if self.stable else "NOT stable up to theta = 1")
                + f"; ray margin theta* = {theta:.6g} ({where})")
        rows = [f"    {k}: abscissa {self.zero_delay_abscissa[k]:.4g} without delay, "
                f"{self.abscissa[k]:.4g} at tau = sigma; theta* = {self.theta_star[k]:.6g}"
                for k in self.labels]
        return "\n".join([head, *rows])

    def __repr__(self) -> str:
        theta, where = self.margin
        return (f"<NetworkStability: {len(self.labels)} topologies, "
                f"{'stable' if self.stable else 'UNSTABLE'} along the ray, "
                f"theta*={theta:.4g} ({where})>")


@_one_blas_thread
def network_stability(S: Any, K1: Any, topologies_groups: Any, sigmas: Any, *,
                      labels: Sequence[str] | None = None,
                      theta_max: float = 100.0) -> NetworkStability:
    """Exact abscissae and ray margins of every topology (see :class:`NetworkStability`).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    topologies_groups : sequence (P) of sequences (G) of array_like (N, N)
    sigmas : array_like, shape (G,)
    labels : sequence of str, optional
    theta_max : float, default 100
        Search range of the ray margin.

    Returns
    -------
    NetworkStability

    Examples
    --------
    >>> import numpy as np
    >>> L = np.array([[[1.0, 0.0], [-1.0, 1.0]]])
    >>> st = network_stability([[0.0]], [[-1.0]], [L], [0.5])   # wrong sign of K1
    >>> bool(st.stable), st.theta_star["topology 0"]
    (False, 0.0)
    """

    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    Ls = _check_topologies(topologies_groups)
    sig, _ = _check_groups_delays(sigmas, None, Ls.shape[1])
    if sig.size != Ls.shape[1]:
        raise ShapeError(f"sigmas must hold one bound per delay group ({Ls.shape[1]}), "
                         f"got {sig.size}")
    labels = _labels(labels, Ls.shape[0])
    q, N = S.shape[0], Ls.shape[2]
    zero, at, theta = {}, {}, {}
    for label, groups in zip(labels, Ls, strict=True):
        A0 = np.kron(np.eye(N), S) - np.kron(groups.sum(axis=0), K1)
        zero[label] = float(np.linalg.eigvals(A0).real.max()) if N * q else -np.inf
        at[label] = float(group_spectral_abscissa(S, K1, groups, sig))
        if zero[label] >= 0:
            theta[label] = 0.0
            continue
        try:
            theta[label] = float(group_delay_margin(S, K1, groups, sig, theta_max=theta_max))
        except UnstableAtZeroDelayError:
            theta[label] = 0.0
    return NetworkStability(tuple(labels), sig, zero, at, theta)

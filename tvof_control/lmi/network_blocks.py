"""The network LMI blocks (internal): options, checks, sparse block structures and the
CVXOPT interior-point path."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import DelayError, LMIError, ShapeError
from ..utils.time_limit import check_time
from .blocks import sym
from .certificate import finite_square
from .core import SYNTHESIS_OPTIONS, check_delay, check_solver, solve

_METHODS = ("jensen", "wirtinger")


# Solver settings. Clarabel (interior point, first by default) costs about (m^2 / 2)^3 per
# iteration for an LMI block of m rows (its KKT system holds the dense scaling of every PSD
# cone), and the network blocks have (1 + 2G) N q rows (Jensen; (1 + 4G) N q Wirtinger), so
# for N q >~ 16 solver="SCS" (first order, one eigendecomposition per block and iteration)
# is the practical choice; the numpy check decides feasibility either way.
_ANALYSIS_OPTIONS = {
    cp.CLARABEL: {"max_threads": 1},
    cp.SCS: {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 50_000},
    cp.CVXOPT: {"max_iters": 100},
}


_NET_SYNTHESIS_OPTIONS = {
    **SYNTHESIS_OPTIONS,
    cp.SCS: {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": 20_000},
    cp.CVXOPT: {"max_iters": 100},
}


def _one_blas_thread(fn):
    """Run ``fn`` with one BLAS thread: its dense blocks are small (a few hundred rows),
    where threads only contend (10x slower measured on a loaded 2-core machine)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper


def _have_cvxopt() -> bool:
    try:
        import cvxopt  # noqa: F401
    except ImportError:  # cvxopt is optional (the cvxopt, fast and all extras)
        return False
    return True


def _use_ipm(solver: str | None) -> bool:
    """``solver=None``: the in-house interior point when cvxopt is installed, else cvxpy's
    default order (Clarabel, then SCS); ``solver="ipm"`` insists on it."""
    if solver == IPM:
        if not _have_cvxopt():
            raise LMIError("solver='ipm' needs cvxopt (pip install cvxopt); or pass a cvxpy "
                           "solver name such as 'CLARABEL' or 'SCS'")
        return True
    return solver is None and _have_cvxopt()


def _check_solver(solver: Any) -> str | None:
    """``solver`` of the network entry points: None, ``"ipm"`` or an installed cvxpy SDP
    solver, checked before any LMI is built (an unknown name would otherwise make every
    structure's solve fail and be reported as an infeasible topology)."""
    if isinstance(solver, str) and solver.lower() == IPM:
        return IPM
    return check_solver(solver)


def _default_solvers() -> list[str]:
    """CVXOPT first when installed (a Schur-complement interior point: its cost per
    iteration grows with the number of scalar unknowns, not with the square of the cone
    size as Clarabel's), then Clarabel, then SCS."""
    import cvxpy

    have = set(cvxpy.installed_solvers())
    return [s for s in (cp.CVXOPT, cp.CLARABEL, cp.SCS) if s in have]


def _net_solve(problem: cp.Problem, solver: str | None, options: dict) -> tuple[str, str]:
    """Solve with ``solver`` or the default order; the first optimal (or inaccurate,
    infeasible) status wins. The numpy check decides feasibility either way."""
    used, status = "none", "not solved"
    for s in ([solver] if solver is not None else _default_solvers()):
        used, status = solve(problem, s, options)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.UNBOUNDED):
            break
    return used, status


# --------------------------------------------------------------------------- inputs


def _dense(M: Any, name: str) -> np.ndarray:
    """A finite real square matrix (a sparse one densified); ShapeError naming ``name``
    for strings, complex entries, other shapes or non-finite entries."""
    if hasattr(M, "toarray"):
        M = M.toarray()
    if M is None or isinstance(M, (str, bytes)):
        raise ShapeError(f"{name} must be a real square matrix, got {type(M).__name__} {M!r:.40}")
    return finite_square(M, name, error=ShapeError)


def _check_topologies(topologies_groups: Any, n_groups: int | None = None) -> np.ndarray:
    """Validate the per-topology, per-group Laplacian parts; returns (P, G, N, N)."""
    if isinstance(topologies_groups, np.ndarray) and topologies_groups.ndim == 4:
        seq = [list(t) for t in topologies_groups]
    else:
        seq = [list(t) for t in topologies_groups]
    if not seq:
        raise ShapeError("topologies_groups is empty: give one sequence of L_l per topology")
    G = len(seq[0]) if n_groups is None else n_groups
    out = []
    N = None
    for p, groups in enumerate(seq):
        if len(groups) != G:
            raise ShapeError(
                f"topology {p} has {len(groups)} group matrices, expected {G} (one per delay group)"
            )
        mats = []
        for l, L in enumerate(groups):
            L = _dense(L, f"topology {p}, group {l}: L")
            if L.ndim != 2 or L.shape[0] != L.shape[1] or L.shape[0] == 0:
                raise ShapeError(f"topology {p}, group {l}: L must be square (N, N), got {L.shape}")
            N = L.shape[0] if N is None else N
            if L.shape != (N, N):
                raise ShapeError(f"topology {p}, group {l}: L must be {N} x {N}, got {L.shape}")
            off = L - np.diag(np.diag(L))
            if np.any(off > 0) or np.any(np.diag(L) < 0):
                i, j = np.argwhere((off > 0) | np.diag(np.diag(L) < 0))[0]
                raise ShapeError(
                    f"topology {p}, group {l}: L is not a Laplacian part: entry ({i}, {j}) = "
                    f"{L[i, j]:g} (off-diagonal entries are minus link weights, <= 0; "
                    "diagonal entries are in-weights, >= 0)")
            mats.append(L)
        out.append(mats)
    return np.array(out, dtype=float)


def _as_list(v: Any, name: str) -> list[Any]:
    """A scalar or a flat sequence of per-group values as a list of the values themselves
    (no conversion: a string or a complex number is refused by the value's checker)."""
    if isinstance(v, (str, bytes)) or not np.iterable(v):
        return [v]
    out = list(np.asarray(v, dtype=object).ravel()) if isinstance(v, np.ndarray) else list(v)
    if any(np.iterable(x) and not isinstance(x, (str, bytes)) for x in out):
        raise ShapeError(f"{name} must be a flat sequence of numbers, one per delay group")
    return out


def _check_groups_delays(sigmas: Any, deltas: Any, G: int, certify: bool = False):
    """The per-group bounds (sigmas, deltas), each checked and named by its group;
    ``certify``: at least one bound must be positive (there is a delay to certify)."""
    sig, dl = _groups_delays(sigmas, deltas, G)
    if certify and not np.any(sig > 0):
        raise DelayError("every delay bound is 0: there is no delay to certify (the delay-free "
                         "error is stable iff its exact roots are, see network_stability); give "
                         "a positive bound for at least one delay group")
    return sig, dl


def _groups_delays(sigmas: Any, deltas: Any, G: int):
    sig = _as_list(sigmas, "sigmas")
    if len(sig) != G:
        raise ShapeError(f"sigmas must hold one bound per delay group ({G}), got {len(sig)}")
    if deltas is None or np.isscalar(deltas):
        dl = [deltas] * G
    else:
        dl = list(deltas)
    if len(dl) != G:
        raise ShapeError(f"deltas must hold one bound per delay group ({G}), got {len(dl)}")
    out_s, out_d = [], []
    for l, (s, d) in enumerate(zip(sig, dl, strict=True)):
        try:
            s, d = check_delay(s, d)
        except Exception as exc:  # name the group, keep the class
            raise type(exc)(f"delay group {l}: {exc}") from None
        out_s.append(s)
        out_d.append(d)
    return np.array(out_s), tuple(out_d)


def _check_method(method: str) -> str:
    if method not in _METHODS:
        raise LMIError(f"unknown method {method!r} for the network LMI; choose one of {_METHODS}")
    return method


# --------------------------------------------------------------------------- algebra


def _sparse(c: Any) -> Any:
    if isinstance(c, np.ndarray):
        import scipy.sparse

        return scipy.sparse.csr_array(c)
    return c


class _Blocks:
    """Symmetric block matrix accumulated block by block (numpy or cvxpy entries).

    ``quad(u, M, v)`` adds :math:`u^T M v` where u, v are block vectors given as
    ``{name: coefficient}`` (a scalar or an n x n numpy/cvxpy matrix multiplying that
    coordinate); ``he=True`` adds the transpose as well.
    """

    def __init__(self, names: Sequence[str], n: int) -> None:
        self.names = list(names)
        self.n = n
        self.blocks: dict[tuple[str, str], Any] = {}

    def _add(self, a: str, b: str, M: Any) -> None:
        key = (a, b)
        self.blocks[key] = M if key not in self.blocks else self.blocks[key] + M

    def quad(self, u: dict, M: Any, v: dict, he: bool = False) -> None:
        symbolic = isinstance(M, cp.Expression)
        if not symbolic and isinstance(M, np.ndarray) and not M.any():
            return  # a zero term (the sparse assembly evaluates the blocks at unit vectors)
        for a, ca in u.items():
            for b, cb in v.items():
                if symbolic:  # sparse constants keep cvxpy's coefficient maps small
                    ca, cb = _sparse(ca), _sparse(cb)
                left = ca.T @ M if not np.isscalar(ca) else ca * M
                T = left @ cb if not np.isscalar(cb) else left * cb
                self._add(a, b, T)
                if he:
                    self._add(b, a, T.T)

    def matrix(self) -> Any:
        zero = np.zeros((self.n, self.n))
        if any(isinstance(M, cp.Expression) for M in self.blocks.values()):
            rows = [[self.blocks.get((a, b), zero) for b in self.names] for a in self.names]
            return sym(cp.bmat(rows))
        # numpy: place the nonzero blocks (np.block of mostly zero blocks was 90 % of the
        # build time of a 35 x 35-block LMI)
        # and symmetrize block by block: 0.5 (M + M^T), the same sums as sym() of the
        # whole matrix without its full-size transpose
        n, pos = self.n, {a: i for i, a in enumerate(self.names)}
        out = np.zeros((len(self.names) * n,) * 2)
        keys = set(self.blocks) | {(b, a) for a, b in self.blocks}
        for a, b in keys:
            M, Mt = self.blocks.get((a, b)), self.blocks.get((b, a))
            M = zero if M is None else M
            Mt = zero if Mt is None else Mt
            out[pos[a] * n:(pos[a] + 1) * n, pos[b] * n:(pos[b] + 1) * n] = 0.5 * (M + Mt.T)
        return out


def _names(method: str, G: int, descriptor: bool) -> list[str]:
    names = ["x"]
    for l in range(G):
        names += [f"t{l}", f"h{l}"] + ([f"w{l}", f"v{l}"] if method == "wirtinger" else [])
    if descriptor:
        names.append("d")
    return names


def _phi(method, n, m, sigmas, deltas, xdot, *, descriptor=None):
    """LMI matrix of one topology (see the module docstring and :doc:`/theory/generalized`).

    ``xdot``: block vector of x' (analysis: ``{"x": A, "t0": A_0, ...}``; synthesis:
    ``{"d": 1}``). ``descriptor = (row, eps)`` adds He((e_x + eps e_d)^T row) with
    ``row`` the block vector of the transformed ``A X x + sum A_l X x_tau_l - X x'``.
    """
    G = len(sigmas)
    B = _Blocks(_names(method, G, descriptor is not None), n)
    ex = {"x": 1.0}
    B.quad(ex, m["P"], xdot, he=True)
    Rsum = sum(float(h) ** 2 * m[f"R{l}"] for l, h in enumerate(sigmas))
    B.quad(xdot, Rsum, xdot)
    for l in range(G):
        et, eh = f"t{l}", f"h{l}"
        S_l = m[f"S{l}"]
        B.quad(ex, S_l, ex)
        B.quad({eh: 1.0}, -S_l, {eh: 1.0})
        if deltas[l] is not None:
            Q_l = m[f"Q{l}"]
            B.quad(ex, Q_l, ex)
            B.quad({et: 1.0}, -(1.0 - deltas[l]) * Q_l, {et: 1.0})
        if method == "jensen":
            gam = [{"x": 1.0, et: -1.0}, {et: 1.0, eh: -1.0}]
        else:
            ew, ev = f"w{l}", f"v{l}"
            gam = [{"x": 1.0, et: -1.0}, {"x": 1.0, et: 1.0, ew: -2.0},
                   {et: 1.0, eh: -1.0}, {et: 1.0, eh: 1.0, ev: -2.0}]
        W = _rcc(method, n, m, l)
        for r, gr in enumerate(gam):
            for c, gc in enumerate(gam):
                if isinstance(W[r][c], np.ndarray) and not np.any(W[r][c]):
                    continue
                B.quad(gr, -W[r][c], gc)
    if descriptor is not None:
        row, eps = descriptor
        for a, ca in row.items():
            B.quad({"x": 1.0}, ca, {a: 1.0}, he=True)
            B.quad({"d": 1.0}, eps * ca, {a: 1.0}, he=True)
    return B.matrix()


def _rcc(method, n, m, l):
    """Blocks of the reciprocally convex matrix of group l: [[R, X], [X', R]] (Jensen) or
    [[diag(R, 3R), X], [X', diag(R, 3R)]] (Wirtinger, X of size 2n)."""
    R_l, X_l = m[f"R{l}"], m[f"X{l}"]
    if method == "jensen":
        return [[R_l, X_l], [X_l.T, R_l]]
    Z = np.zeros((n, n))
    Rt = [[R_l, Z], [Z, 3.0 * R_l]]
    Xb = [[X_l[:n, :n], X_l[:n, n:]], [X_l[n:, :n], X_l[n:, n:]]]
    W = [[None] * 4 for _ in range(4)]
    for r in range(2):
        for c in range(2):
            W[r][c] = W[r + 2][c + 2] = Rt[r][c]
            W[r][c + 2] = Xb[r][c]
            W[r + 2][c] = Xb[c][r].T
    return W


def _positivity(method, n, m, deltas):
    """Positivity blocks: P > 0, S_l, Q_l >= 0, the reciprocally convex matrices >= 0."""
    out = [("P", sym(m["P"]))]
    for l, d in enumerate(deltas):
        out.append((f"S{l}", sym(m[f"S{l}"])))
        if d is not None:
            out.append((f"Q{l}", sym(m[f"Q{l}"])))
        W = _rcc(method, n, m, l)
        M = cp.bmat(W) if any(isinstance(b, cp.Expression) for r in W for b in r) else np.block(W)
        out.append((f"RCC{l}", sym(M)))
    return out


#: Structures of the LK matrices (each a restriction of the previous one; see
#: :class:`_LKVariables`).
STRUCTURES = ("full", "agent", "kron")

#: Name of the in-house interior-point engine (the default ``solver``).
IPM = "ipm"


_AUTO = ("kron", "agent", "full")


#: "auto" tries a more general structure only while one interior-point iteration costs at
#: most this many flops (about a second on one core; see :func:`_iteration_cost`).
_AUTO_FLOPS = 2e10


def _check_structure(structure: Any) -> tuple[str, ...]:
    """``"auto"``, one of :data:`STRUCTURES`, or a sequence of them (tried in order)."""
    if isinstance(structure, str):
        if structure == "auto":
            return _AUTO
        seq: tuple[Any, ...] = (structure,)
    else:
        try:
            seq = tuple(structure)
        except TypeError:
            seq = (structure,)
    if not seq or any(s not in STRUCTURES for s in seq):
        raise LMIError(f"unknown structure {structure!r}: use 'auto', one of {STRUCTURES} or a "
                       "sequence of them (tried in order)")
    return seq


def _iteration_cost(method: str, shape: tuple[int, ...], q: int, structure: str,
                    synthesis: bool = False) -> float:
    """Flops of one interior-point iteration (Schur complement: ~4 m n^3 + m^2 n^2 per
    topology block of n rows, m scalar unknowns)."""
    P_, G, N = shape[0], shape[1], shape[2]
    rows = (1 + (2 if method == "jensen" else 4) * G + (1 if synthesis else 0)) * N * q
    m = _Unknowns(_lk_spec(method, N, q, [0.0] * G, structure)).size + (
        2 * q * q if synthesis else 0)
    return float(P_ * (4.0 * m * rows**3 + float(m) ** 2 * rows**2))


def _structures_for(seq: tuple[str, ...], method: str, shape: tuple[int, ...], q: int,
                    synthesis: bool = False) -> tuple[str, ...]:
    """The structures of an "auto" cascade worth trying: the cheapest always, the others
    while one interior-point iteration costs at most _AUTO_FLOPS (explicit choices are
    kept as given)."""
    if seq != _AUTO:
        return seq
    if shape[2] == 1:  # one follower: every structure is the same
        return ("full",)
    out = [s for s in seq if s == seq[0]
           or _iteration_cost(method, shape, q, s, synthesis) <= _AUTO_FLOPS]
    return tuple(out)


def _k_of(method: str, name: str) -> int:
    """Number of n x n sub-blocks per side of an LK matrix (2 for the Wirtinger slack)."""
    return 2 if method == "wirtinger" and name.startswith("X") else 1


def _lk_spec(method: str, N: int, q: int, deltas, structure: str):
    """name -> [(part size, symmetric), ...] of the LK matrices of a structure."""
    names = ["P"]
    for l, d in enumerate(deltas):
        names += [f"S{l}", f"R{l}"] + ([f"Q{l}"] if d is not None else []) + [f"X{l}"]
    count = N if structure == "agent" else 1
    size = N * q if structure == "full" else q
    return {name: [(_k_of(method, name) * size, not name.startswith("X"))] * count
            for name in names}


class _LKVariables:
    r"""The LK matrices of the network LMI with a structure, as cvxpy expressions.

    ``"full"``: every matrix free (:math:`Nq \times Nq`). ``"agent"``: block diagonal per
    follower, :math:`M = \mathrm{diag}(M_1, \dots, M_N)` (a separable functional
    :math:`\sum_i V_i(x_i)`; it contains every :math:`D\otimes M_0`, :math:`D > 0`
    diagonal, hence the diagonal Lyapunov scalings of nonsingular M-matrices).
    ``"kron"``: :math:`M = I_N\otimes M_0` (one matrix shared by all followers: the
    paper's functional; for one undirected topology and one group it is the
    per-eigenvalue LMI at the actual Laplacian eigenvalues). For Wirtinger each
    :math:`n\times n` sub-block of the slack :math:`X_l` (size 2n) has the structure.
    A structured solution is a point of the free LMI, so every certificate is checked in
    numpy on the full matrices exactly as a free one.

    Attributes
    ----------
    full : dict of str to cvxpy.Expression
        Matrices of size ``N q`` (``X{l}``: ``2 N q`` for Wirtinger).
    parts : dict of str to list of cvxpy.Variable
        The free unknowns of each matrix (per follower for "agent").
    n_scalars : int
        Number of scalar unknowns.
    """

    def __init__(self, method: str, N: int, q: int, deltas, structure: str) -> None:
        self.structure = structure
        self.N, self.q = N, q
        self.spec = _lk_spec(method, N, q, deltas, structure)
        self.symmetric = {name: parts[0][1] for name, parts in self.spec.items()}
        self.parts = {name: [cp.Variable((sz, sz), symmetric=sym, name=f"{name}_{a}")
                             for a, (sz, sym) in enumerate(parts)]
                      for name, parts in self.spec.items()}
        self.full = {name: _structured(vs, structure, N, q, _k_of(method, name), cp.bmat,
                                       cp.kron) for name, vs in self.parts.items()}
        self.n_scalars = _Unknowns(self.spec).size

    def positivity(self, method: str, deltas, t: Any) -> list:
        """``M >= t I`` for the positivity blocks, imposed on the parts (for "agent" the
        full blocks are a permutation of the per-follower ones)."""
        if self.structure == "full":
            n = self.N * self.q
            return [M >> t * np.eye(M.shape[0]) for _, M in
                    _positivity(method, n, self.full, deltas)]
        out = []
        for a in range(len(self.parts["P"])):
            m = {name: vs[a] for name, vs in self.parts.items()}
            out += [M >> t * np.eye(M.shape[0]) for _, M in
                    _positivity(method, self.q, m, deltas)]
        return out

    def bounds(self, first: float, rest: float) -> list:
        """``P <= first I`` and every other symmetric unknown ``<= rest I``."""
        out = []
        for name, vs in self.parts.items():
            if not self.symmetric[name]:
                continue
            rho = first if name == "P" else rest
            out += [v << rho * np.eye(v.shape[0]) for v in vs]
        return out

    def values(self) -> dict[str, np.ndarray] | None:
        if any(v.value is None for vs in self.parts.values() for v in vs):
            return None
        return {k: np.array(e.value, dtype=float) for k, e in self.full.items()}


def _active_groups(sigmas: np.ndarray) -> list[int]:
    return [l for l, s in enumerate(sigmas) if s > 0]


# --------------------------------------------------------------------------- interior point


def _structured(parts: Sequence[Any], structure: str, N: int, q: int, k: int,
                bmat: Any, kron: Any) -> Any:
    """Full matrix (size k N q) of one LK matrix from its parts (see :class:`_LKVariables`)."""
    if structure == "full":
        return parts[0]
    rows = []
    for r in range(k):
        row = []
        for c in range(k):
            blocks = [v[r * q:(r + 1) * q, c * q:(c + 1) * q] for v in parts]
            if structure == "kron":
                row.append(kron(np.eye(N), blocks[0]))
            else:
                Z = np.zeros((q, q))
                row.append(bmat([[blocks[a] if a == b else Z for b in range(N)]
                                 for a in range(N)]))
        rows.append(row)
    return rows[0][0] if k == 1 else bmat(rows)


class _Unknowns:
    """A vector x of scalars parametrizing named matrices (each a list of parts)."""

    def __init__(self, spec: dict[str, list[tuple[int, bool]]]) -> None:
        self.spec = spec  # name -> [(size, symmetric), ...]
        self.index: list[tuple[str, int, int, int]] = []
        for name, parts in spec.items():
            for j, (sz, symmetric) in enumerate(parts):
                for r in range(sz):
                    for c in range(r if symmetric else 0, sz):
                        self.index.append((name, j, r, c))
        self.size = len(self.index)

    def zeros(self) -> dict[str, list[np.ndarray]]:
        return {name: [np.zeros((sz, sz)) for sz, _ in parts] for name, parts in self.spec.items()}

    def unpack(self, x: np.ndarray) -> dict[str, list[np.ndarray]]:
        out = self.zeros()
        for xi, (name, j, r, c) in zip(x, self.index, strict=True):
            out[name][j][r, c] = xi
            if self.spec[name][j][1]:
                out[name][j][c, r] = xi
        return out

    def pack(self, vals: dict[str, list[np.ndarray]]) -> np.ndarray:
        return np.array([vals[name][j][r, c] for name, j, r, c in self.index])

    def basis(self):
        """(i, parts) with the i-th unit vector unpacked."""
        for i, (name, j, r, c) in enumerate(self.index):
            vals = self.zeros()
            vals[name][j][r, c] = 1.0
            if self.spec[name][j][1]:
                vals[name][j][c, r] = 1.0
            yield i, vals


def _affine_blocks(build, unknowns: _Unknowns):
    """Coefficients of the affine blocks ``build(parts) -> [(M, d), ...]`` (M > 0 wanted,
    ``d = 1`` where ``- t I`` is added): returns ``[(B, A, d)]`` with ``A`` of shape
    (m, n, n), ``M(x) = B + sum_i x_i A[i]``."""
    base = build(unknowns.zeros())
    coef = [np.empty((unknowns.size,) + B.shape) for B, _ in base]
    for i, vals in unknowns.basis():
        for k, (M, _) in enumerate(build(vals)):
            coef[k][i] = M - base[k][0]
    return [(B, A, d) for (B, d), A in zip(base, coef, strict=True)]


# the synthesis only has to produce K1 (re-certified afterwards): looser tolerances
_IPM_SYNTHESIS = {"abstol": 1e-6, "reltol": 1e-5, "feastol": 1e-7}


def _row_supports(C: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Group the symmetric coefficient matrices C[i] (n x n) by their nonzero rows:
    ``[(i's, rows, C[i's][:, rows, :])]`` (all-zero C[i] are left out)."""
    nz = np.abs(C).sum(axis=2) > 0                      # (m, n) row supports
    groups: dict[bytes, list[int]] = {}
    for i in range(C.shape[0]):
        if nz[i].any():
            groups.setdefault(np.packbits(nz[i]).tobytes(), []).append(i)
    out = []
    for cols in groups.values():
        cols_a = np.array(cols)
        rho = np.flatnonzero(nz[cols[0]])
        out.append((cols_a, rho, np.ascontiguousarray(C[cols_a][:, rho, :])))
    return out


def _ipm_max_t(blocks, *, options: dict | None = None):
    r"""Maximize t subject to :math:`B_k + \sum_i x_iA_{k,i} - t d_k I \succeq 0` (every k).

    CVXOPT's primal-dual interior-point method for cone programs (``conelp``, Nesterov-Todd
    scaling; Vandenberghe 2010, "The CVXOPT linear and quadratic cone program solvers")
    with a KKT solver written for LMIs with few unknowns and large blocks: the reduced
    system is the Schur complement
    :math:`H_{ij} = \sum_k\langle R_k^TA_{k,i}R_k, R_k^TA_{k,j}R_k\rangle`
    (:math:`R_k` the scaling of block k), formed with two matrix products per block for
    all i at once and one Gram product, :math:`O(mn^3 + m^2n^2)` for m unknowns and a
    block of n rows, then factored by Cholesky. The cone size enters only through n, not
    through the :math:`(n^2/2)^2` dense scaling a KKT system in the cone variables holds.

    Returns ``(x, t, status, iterations)``; status is CVXOPT's (``"optimal"``,
    ``"unknown"``, ``"primal infeasible"``, ...). The numpy check decides feasibility.
    """
    import scipy.linalg as sla
    from cvxopt import matrix, solvers

    m = blocks[0][1].shape[0]
    dims = {"l": 0, "q": [], "s": [B.shape[0] for B, _, _ in blocks]}
    # G z + s = h with s = M_k(z): columns -A_{k,i} and, for t, d_k I
    coef = [np.concatenate([A, (float(d) * np.eye(B.shape[0]))[None]], axis=0) * -1.0
            if d else np.concatenate([A, np.zeros((1,) + B.shape)], axis=0) * -1.0
            for B, A, d in blocks]
    for C, (B, _, d) in zip(coef, blocks, strict=True):  # the t column is +d I
        C[-1] = float(d) * np.eye(B.shape[0])
    import scipy.sparse as sps
    from cvxopt import spmatrix

    # the coefficient matrices are sparse (a few % nonzero): G as a sparse matrix, and one
    # CSR matrix (m + 1, n^2) per block for the solves
    flat = [sps.csr_array(C.reshape(m + 1, -1)) for C in coef]
    Gsp = sps.vstack([F.T for F in flat]).tocoo()
    Gcvx = spmatrix(Gsp.data.tolist(), Gsp.row.tolist(), Gsp.col.tolist(), size=Gsp.shape)
    h = np.concatenate([B.reshape(-1) for B, _, _ in blocks])
    supports = [_row_supports(C) for C in coef]
    c = np.zeros(m + 1)
    c[-1] = -1.0

    def kktsolver(W):
        check_time("the interior point (network LMI)")  # once per iteration
        rti = [np.array(r) for r in W["rti"]]
        H = np.zeros((m + 1, m + 1))
        for groups, R in zip(supports, rti, strict=True):
            n = R.shape[0]
            # V_i = R^T C_i R for every i. C_i is symmetric with nonzero rows (and columns)
            # rho_i only, so with Y_i = C_i[rho_i, :] R: V_i = Y_i^T R[rho_i, :]. The
            # unknowns sharing rho are done by two large products (about 6x fewer flops
            # than dense products for the network blocks, where |rho_i| ~ n / 6).
            V = np.zeros((m + 1, n * n))
            for cols, rho, Csub in groups:
                k, r = cols.size, rho.size
                Y = (Csub.reshape(-1, n) @ R).reshape(k, r, n).transpose(0, 2, 1)
                V[cols] = (np.ascontiguousarray(Y).reshape(-1, r) @ R[rho]).reshape(k, n * n)
            H += sla.blas.dsyrk(1.0, V.T, trans=1)  # upper triangle of V V^T (no copy)
        H = np.triu(H) + np.triu(H, 1).T
        factor = sla.cho_factor(H, check_finite=False)

        def solve(x, y, z):
            # <V_i, Bz> = <C_i, R Bz R^T> and sum_i u_i V_i = R^T (sum_i u_i C_i) R, with the
            # sparse C_i (instead of reading every dense V_i: memory bound)
            zs = np.array(z).ravel()
            rhs = np.array(x).ravel()
            bzs, off = [], 0
            for F, R in zip(flat, rti, strict=True):
                n = R.shape[0]
                Z = zs[off:off + n * n].reshape(n, n, order="F")
                Z = np.tril(Z) + np.tril(Z, -1).T
                Bz = R.T @ Z @ R
                bzs.append(Bz)
                rhs += F @ (R @ Bz @ R.T).reshape(-1)
                off += n * n
            ux = sla.cho_solve(factor, rhs, check_finite=False)
            out = []
            for F, R, Bz in zip(flat, rti, bzs, strict=True):
                n = Bz.shape[0]
                out.append(R.T @ (F.T @ ux).reshape(n, n) @ R - Bz)
            x[:] = matrix(ux)
            z[:] = matrix(np.concatenate([M.reshape(-1, order="F") for M in out]))

        return solve

    opts = {"show_progress": False, "maxiters": 100, **(options or {})}
    try:
        sol = solvers.conelp(matrix(c), Gcvx, matrix(h), dims, kktsolver=kktsolver,
                             options=opts)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:  # singular Schur
        return None, float("nan"), f"ipm failed: {exc}", 0
    if sol["x"] is None:
        return None, float("nan"), str(sol["status"]), int(sol.get("iterations", 0))
    z = np.array(sol["x"]).ravel()
    return z[:m], float(z[m]), str(sol["status"]), int(sol["iterations"])

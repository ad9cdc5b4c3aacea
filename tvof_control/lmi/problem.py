"""One compiled LMI problem over the delay-system vertices (:class:`LMIProblem`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import cvxpy as cp
import numpy as np

from ..errors import LMIError, LMIOptionError, ShapeError
from .blocks import (
    LYAPUNOV,
    RTOL,
    Vertex,
    all_variable_shapes,
    corner_coefficients,
    delay_model,
    method_order,
    n_groups,
    numeric_blocks,
    numpy_margins,
    phi_paper,
    positivity_blocks,
    system_vertices,
    vertex_phi,
)
from .certificate import Certificate
from .core import (
    ORDER_METHODS,
    RHO,
    bmat,
    check_delay,
    check_flag,
    check_method,
    check_number,
    check_square,
    norm_bound,
    solve,
    value_of,
)
from .timevarying import TV_METHODS

__all__ = ["LMIBlock", "DelaySearch", "LMIProblem", "build_analysis_lmi"]


def _phi_paper(n: int, m: dict[str, Any], A: np.ndarray, AdQ: Any, h: float, d: float) -> Any:
    r"""The printed LMI (7), EXPERIMENTAL: :math:`\Pi(\bar\lambda_i)`,
    :math:`-\lambda\bar K_1 = A_dQ`."""
    return phi_paper(n, m, A, AdQ, h, d, bmat)


# --------------------------------------------------------------------------- data types


class LMIBlock(NamedTuple):
    """One block of an LMI problem.

    Attributes
    ----------
    name : str
        ``"LMI[<vertex>]"`` for a negativity block, the matrix name for a
        positivity block.
    kind : {"negative", "positive"}
        ``negative`` means ``expr << -t I``, ``positive`` means ``expr >> t I``.
    vertex : str or None
        Label of the vertex the block belongs to (``None`` for positivity blocks).
    expr : cvxpy.Expression
        The symmetric matrix expression.

    Examples
    --------
    The blocks of the Wirtinger LMI of the classic benchmark at a constant delay
    (one LMI at the delay bound, one at h = 0, and the positivity blocks):

    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> for b in build_analysis_lmi(A, Ad, 4.0, 0.0, "wirtinger").blocks:
    ...     print(b.name, b.kind, b.vertex, b.size)
    LMI[Ad, h=0] negative Ad, h=0 6
    LMI[Ad] negative Ad 6
    P+S/h positive None 4
    S positive None 2
    R positive None 2
    """

    name: str
    kind: str
    vertex: str | None
    expr: Any

    @property
    def size(self) -> int:
        """Number of rows of the (square) block."""
        return int(self.expr.shape[0])


class DelaySearch(NamedTuple):
    """Record of a largest-certified-delay search (``max_certified_delay(full_output=True)``).

    Attributes
    ----------
    sigma : float
        Largest sigma with a numpy-checked certificate (0.0 if none).
    certificate : Certificate or None
        The certificate at ``sigma``.
    solves : int
        Number of SDP solves of the requested LMI (the cheap jensen search that
        supplies the lower end is in ``search_time`` only).
    solve_times : tuple of float
        Wall time of each solve (numpy check included), seconds.
    compile_time : float
        Time to build the parametrized problem (cvxpy compiles it during the first
        solve, which ``solve_times[0]`` includes).
    search_time : float
        Wall time of the whole search, seconds.
    bracket : (float, float)
        Final (certified, not certified) sigmas; their gap is below ``tol``.

    Examples
    --------
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> from tvof_control.lmi import max_certified_delay
    >>> r = max_certified_delay(S, K1, (0.5, 2.0), 0.0, "jensen", tol=1e-2, full_output=True)
    >>> round(r.sigma, 2), r.certificate.feasible, r.certificate.sigma == r.sigma
    (0.69, True, True)
    >>> lo, hi = r.bracket
    >>> lo == r.sigma and hi - lo <= 1e-2 and r.solves == len(r.solve_times)
    True
    """

    sigma: float
    certificate: Certificate | None
    solves: int
    solve_times: tuple[float, ...]
    compile_time: float
    search_time: float
    bracket: tuple[float, float]

    def summary(self) -> str:
        """One line: sigma, solves, time per solve, compile and search times.

        Returns
        -------
        str
        """
        per = np.mean(self.solve_times) if self.solve_times else float("nan")
        return (f"largest certified sigma {self.sigma:.6g} ({self.solves} solves, "
                f"{per * 1e3:.1f} ms per solve, compile {self.compile_time * 1e3:.0f} ms, "
                f"search {self.search_time:.2f} s)")


# --------------------------------------------------------------------------- problem


class LMIProblem:
    """An LMI stability test as an inspectable object (cvxpy model + block list).

    The problem is

    .. math::  \\max t \\ \\text{s.t.}\\ \\Phi_v \\preceq -tI \\ (\\text{every vertex } v),
               \\quad M \\succeq tI \\ (\\text{every positivity block}),

    with the normalization :math:`P \\preceq I` and :math:`\\|\\cdot\\| \\le 10^4` on
    the other LK matrices (the LMIs are homogeneous, so this loses nothing but
    bounds the problem). It is feasible iff :math:`t^\\star > 0`.

    With ``vertex_factory`` (a callable sigma -> vertices) the delay enters as the
    cvxpy Parameters :math:`h` and :math:`h^2` (they only multiply LK matrices,
    so the problem is DPP): :meth:`set_sigma` moves it to another sigma and the
    next :meth:`solve` reuses the compiled problem.

    Parameters
    ----------
    method : str
        ``"jensen"``, ``"wirtinger"``, ``"bessel-legendre"``, ``"generalized-rcc"``,
        ``"delay-product"``, ``"extended-product"`` or ``"paper"``.
    vertices : list of Vertex
        The vertex systems with their delay corners (see
        :func:`build_analysis_lmi`, which makes them).
    sigma : float
        Delay bound.
    delta : float or None
        Delay-rate bound (0: constant; None: unknown).
    alpha : float, default 0
        The decay rate the vertices were shifted for.
    augmented : bool, default True
        Time-varying delay: the augmented functional.
    order : int, optional
        Bessel-Legendre order (``"bessel-legendre"``, ``"generalized-rcc"``,
        ``"delay-product"``).
    system : dict, optional
        What is certified (recorded in the certificate).
    vertex_factory : callable, optional
        sigma -> vertices: makes the problem parametric in sigma (DPP).
    lyapunov : {"common", "parameter-dependent"}

    Raises
    ------
    LMIError
        ``method="paper"`` without a numeric delta.
    LMIOptionError
        An unknown ``lyapunov``, or a parameter-dependent one with ``alpha`` or
        ``"paper"``.

    Attributes
    ----------
    method, delay_model : str
    order : int
        Bessel-Legendre order (jensen 0, wirtinger 1; -1 for paper).
    n : int
        State dimension.
    sigma, delta, alpha : float
    vertices : list of Vertex
        Vertex systems (after the alpha shift) with their delay corner.
    variables : dict of str to cvxpy.Variable
    blocks : list of LMIBlock
    problem : cvxpy.Problem

    Examples
    --------
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> lmi = build_analysis_lmi(A, Ad, 4.0, 0.0, "wirtinger")
    >>> lmi
    LMIProblem(method='wirtinger', delay_model='constant', n=2, sigma=4, delta=0.0, alpha=0,
               2 LMI blocks of size 6 (Ad, h=0, Ad), 3 positivity blocks, 3 variables)
    >>> lmi.size, sorted(lmi.variables)
    (20, ['P', 'R', 'S'])
    >>> cert = lmi.solve()
    >>> cert.feasible, cert.sigma, cert.vertices
    (True, 4.0, ('Ad, h=0', 'Ad'))

    The numpy check rebuilds the same blocks from the solver's matrices:

    >>> [(name, M.shape) for name, kind, M in lmi.numeric_blocks(cert.matrices)][:2]
    [('LMI[Ad, h=0]', (6, 6)), ('LMI[Ad]', (6, 6))]
    """

    def __init__(
        self,
        method: str,
        vertices: list[Vertex],
        sigma: float,
        delta: float | None,
        alpha: float = 0.0,
        augmented: bool = True,
        *,
        order: int | None = None,
        system: dict[str, Any] | None = None,
        vertex_factory: Callable[[float], list[Vertex]] | None = None,
        lyapunov: str = "common",
    ) -> None:
        self.method = method
        self.lyapunov = lyapunov
        self.order = method_order(method, order)
        self.augmented = bool(augmented)
        vertices = [Vertex(*v) for v in vertices]
        self.n = n = vertices[0].A.shape[0]
        self.sigma, self.delta, self.alpha = sigma, delta, alpha
        self.system = dict(system or {})
        model = delay_model(delta)
        self._model = model
        if method == "paper":
            self.delay_model = "time-varying (printed LMI 7)"
        elif model == "constant":
            self.delay_model = "constant"
        else:
            self.delay_model = "time-varying" if delta is not None else "fast-varying"
        if method == "paper" and delta is None:
            raise LMIError("method='paper' needs a numeric delta (LMI (7) contains 1 - delta)")
        self.vertices = vertices
        self._factory = vertex_factory
        self.parametric = vertex_factory is not None and method != "paper" and sigma > 0
        if self.parametric:
            self._h = cp.Parameter(nonneg=True, value=float(sigma), name="h")
            self._h2 = cp.Parameter(nonneg=True, value=float(sigma) ** 2, name="h2")
            self._hinv = cp.Parameter(nonneg=True, value=1.0 / float(sigma), name="hinv")
            self._pattern = _corner_pattern(vertices)
        if lyapunov not in LYAPUNOV:
            raise LMIOptionError(f"unknown lyapunov={lyapunov!r}; choose one of {LYAPUNOV}")
        if lyapunov != "common" and (method == "paper" or alpha != 0):
            raise LMIOptionError("lyapunov='parameter-dependent' needs alpha = 0 and an "
                                 "LK method (not 'paper')")
        if lyapunov != "common" and method in TV_METHODS:
            raise LMIOptionError(f"method={method!r} has a common functional only; "
                                 "lyapunov='parameter-dependent' goes with 'jensen', "
                                 "'wirtinger' or 'bessel-legendre'")
        self.variables = v = _make_variables(method, model, n, delta, self.augmented, self.order,
                                             lyapunov, n_groups(vertices))
        t = cp.Variable(name="t")
        self._t = t
        cons: list = []
        blocks: list[LMIBlock] = []
        for vx in self.vertices:
            phi = vertex_phi(method, self.order, vx, v, delta, self.augmented, lyapunov,
                             self._coefficients(vx), bmat)
            blocks.append(LMIBlock(f"LMI[{vx.label}]", "negative", vx.label, phi))
        pos = positivity_blocks(method, self.order, vertices, v, delta, lyapunov, bmat,
                                self._hinv if self.parametric else None,
                                augmented=self.augmented, h=self._h if self.parametric else None)
        for name, M in pos:
            blocks.append(LMIBlock(name, "positive", None, M))
        for b in blocks:
            eye = np.eye(b.size)
            cons.append(b.expr << -t * eye if b.kind == "negative" else b.expr >> t * eye)
        cons += _normalization(v, method)
        self.blocks = blocks
        self.problem = cp.Problem(cp.Maximize(t), cons)
        self.solves = 0

    def _coefficients(self, vx: Vertex) -> dict[str, Any]:
        if not self.parametric or vx.h == 0:
            return corner_coefficients(vx)
        at_h = vx.tau is not None and vx.tau == vx.h
        return {"h": self._h, "h2": self._h2, "tau": self._h if at_h else 0.0,
                "htau": 0.0 if at_h else self._h}

    def set_sigma(self, sigma: float) -> None:
        """Move a parametrized problem to another delay bound (no rebuild).

        Parameters
        ----------
        sigma : float
            The new delay bound, > 0.

        Raises
        ------
        LMIError
            The problem is not parametrized, ``sigma <= 0``, or the vertex structure
            (which delay corners exist) changes with sigma.
        """
        if not self.parametric:
            raise LMIError("set_sigma needs a parametrized LMIProblem (vertex_factory, sigma > 0)")
        sigma = float(sigma)
        if not sigma > 0:
            raise LMIError("a parametrized LMIProblem needs sigma > 0")
        verts = [Vertex(*v) for v in self._factory(sigma)]
        if _corner_pattern(verts) != self._pattern:
            raise LMIError("the vertex structure changed with sigma; rebuild the problem")
        self.vertices, self.sigma = verts, sigma
        self._h.value, self._h2.value, self._hinv.value = sigma, sigma * sigma, 1.0 / sigma

    @property
    def size(self) -> int:
        """Total number of rows of all LMI blocks."""
        return sum(b.size for b in self.blocks)

    def __repr__(self) -> str:
        neg = [b for b in self.blocks if b.kind == "negative"]
        order = f", order={self.order}" if self.method in ORDER_METHODS else ""
        return (
            f"LMIProblem(method={self.method!r}{order}, delay_model={self.delay_model!r}, "
            f"n={self.n}, sigma={self.sigma:g}, delta={self.delta}, alpha={self.alpha:g}, "
            f"{len(neg)} LMI blocks of size {neg[0].size if neg else 0} "
            f"({', '.join(b.vertex for b in neg)}), "
            f"{len(self.blocks) - len(neg)} positivity blocks, {len(self.variables)} variables)"
        )

    def numeric_blocks(self, mats: dict[str, np.ndarray]) -> list[tuple[str, str, np.ndarray]]:
        """Rebuild every block in numpy from given matrices (the a-posteriori check).

        Parameters
        ----------
        mats : dict of str to ndarray
            The LK matrices, by the names of :attr:`variables`.

        Returns
        -------
        list of (str, str, ndarray)
            ``(name, kind, matrix)`` per block, ``kind`` ``"negative"`` or
            ``"positive"``, in the order of :attr:`blocks`.
        """
        return numeric_blocks(self.method, self.order, self.vertices, mats, self.delta,
                              self.augmented, self.lyapunov)

    def solve(self, solver: str | None = None) -> Certificate:
        """Solve (Clarabel, SCS as fallback) and return the numpy-checked certificate.

        Parameters
        ----------
        solver : str, optional
            A cvxpy SDP solver name.

        Returns
        -------
        Certificate
            ``feasible`` only when the numpy check of every block passes (see the
            module's description).
        """
        t0 = time.perf_counter()
        used, status = solve(self.problem, solver)
        self.solves += 1
        mats = {}
        if all(var.value is not None for var in self.variables.values()):
            mats = {k: np.array(var.value, dtype=float) for k, var in self.variables.items()}
        if mats:
            margins, worst = numpy_margins(self.numeric_blocks(mats), mats)
        else:
            margins, worst = {}, -np.inf
        feasible = bool(worst > RTOL)
        return Certificate(
            feasible=feasible,
            method=self.method,
            solver=used,
            matrices=mats,
            margin=margins,
            vertices=tuple(vx.label for vx in self.vertices),
            sigma=self.sigma,
            delta=self.delta,
            decay_rate=self.alpha if feasible else 0.0,
            solve_time=time.perf_counter() - t0,
            status=status,
            delay_model=self.delay_model,
            details={
                "worst_relative_margin": worst,
                "t": value_of(self._t),
                "functional": "augmented" if self.augmented else "plain",
            },
            order=self.order,
            alpha=float(self.alpha),
            augmented=self.augmented,
            system=dict(self.system),
            lyapunov=self.lyapunov,
        )


def _corner_pattern(vertices: Sequence[Vertex]) -> tuple:
    return tuple((v.h == 0, v.tau is not None and v.tau == v.h and v.h > 0, v.taudot)
                 for v in vertices)


def _make_variables(method: str, model: str, n: int, delta: float | None,
                    augmented: bool = True, order: int = 1, lyapunov: str = "common",
                    groups: int = 1) -> dict:
    if method == "paper":
        return {k: cp.Variable((n, n), symmetric=True, name=k) for k in ("R", "Q", "X")}
    shapes = all_variable_shapes(model, order, n, delta, augmented, lyapunov, groups, method)
    return {k: cp.Variable(shape, symmetric=sym, name=k) for k, (shape, sym) in shapes.items()}


def _normalization(v: dict, method: str) -> list:
    first = "R" if method == "paper" else ("P" if "P" in v else "P@0")
    cons = [v[first] << np.eye(v[first].shape[0])]
    for k, var in v.items():
        if k == first:
            continue
        if var.is_symmetric():
            cons.append(var << RHO * np.eye(var.shape[0]))
        elif k in ("P2", "P3"):  # descriptor slacks of the parameter-dependent functional
            cons.append(norm_bound(var, RHO))
    return cons


# --------------------------------------------------------------------------- public API


def _system_vertex_data(A, Ad, labels):
    A = check_square(A, "A")
    n = A.shape[0]
    Ads = [Ad] if (np.ndim(Ad) == 2 or np.isscalar(Ad)) else list(Ad)
    if not Ads:
        raise ShapeError("Ad must be a matrix or a non-empty list of vertex matrices")
    Ads = [check_square(M, f"Ad[{j}]", n) for j, M in enumerate(Ads)]
    if labels is None:
        labels = [f"Ad[{j}]" for j in range(len(Ads))] if len(Ads) > 1 else ["Ad"]
    labels = [str(lb) for lb in labels]
    if len(labels) != len(Ads):
        raise ShapeError(f"labels: {len(labels)} given for {len(Ads)} Ad vertices")
    system = {"kind": "system", "labels": labels, "A": A,
              "Ad": Ads[0] if len(Ads) == 1 and np.ndim(Ad) == 2 else list(Ads)}
    return A, Ads, labels, system


def build_analysis_lmi(
    A: Any,
    Ad: Any,
    sigma: float,
    delta: float | None,
    method: str = "wirtinger",
    *,
    order: int | None = None,
    alpha: float = 0.0,
    labels: Sequence[str] | None = None,
    augmented: bool = True,
    lyapunov: str = "common",
) -> LMIProblem:
    r"""Build (without solving) the analysis LMI of :func:`certify_delay_system`.

    Parameters
    ----------
    A, Ad, sigma, delta, method, order, alpha, augmented, lyapunov
        As in :func:`certify_delay_system`.
    labels : sequence of str, optional
        Names of the ``Ad`` vertices (default ``"Ad"``, or ``"Ad[k]"`` for a list).

    Returns
    -------
    LMIProblem
        Inspect ``.blocks``, ``.size``, ``.problem``; call ``.solve()``.

    Raises
    ------
    DelayError, ShapeError, LMIOptionError
        As in :func:`certify_delay_system`.

    Examples
    --------
    A time-varying delay (the augmented functional) gives one LMI per corner
    :math:`(\tau, \dot\tau) \in \{0, h\} \times \{-d, d\}` of every vertex, and the
    reciprocally convex lemma adds its positivity block ``RCC``:

    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> lmi = build_analysis_lmi(A, Ad, 2.0, 0.5, "bessel-legendre", order=2)
    >>> lmi.delay_model, lmi.order
    ('time-varying', 2)
    >>> for b in lmi.blocks:
    ...     print(b.name, b.size)
    LMI[Ad, tau=0, tau'=-0.5] 14
    LMI[Ad, tau=0, tau'=0.5] 14
    LMI[Ad, tau=2, tau'=-0.5] 14
    LMI[Ad, tau=2, tau'=0.5] 14
    P+S/h 10
    S 2
    R 2
    Q 2
    RCC 12
    """
    sigma, delta = check_delay(sigma, delta)
    method, N = check_method(method, order)
    alpha = check_number(alpha, "alpha", nonneg=True)
    augmented = check_flag(augmented, "augmented")
    A, Ads, labels, system = _system_vertex_data(A, Ad, labels)
    verts = system_vertices(A, Ads, labels, sigma, delta, alpha, N, augmented, method)
    return LMIProblem(method, verts, sigma, delta, alpha, augmented, order=N, system=system,
                      lyapunov=lyapunov)

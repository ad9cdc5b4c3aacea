"""Observer front-end: certify K1 over the Laplacian range, largest delay, synthesis of K1.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import LMIInfeasibleError, LMIOptionError
from ..spectral import observer_delay_margin
from ..utils.time_limit import report_progress, time_limit
from .blocks import (
    Vertex,
    corner_coefficients,
    delay_corners,
    delay_model,
    observer_vertices,
    phi_lk,
    positivity,
    sym,
)
from .certificate import Certificate
from .core import (
    EPS_GRID,
    GOOD_MARGIN,
    ORDER_METHODS,
    RHO,
    RHO_SYN,
    RHO_X,
    SYNTHESIS_OPTIONS,
    bmat,
    check_delay,
    check_flag,
    check_lambda_range,
    check_method,
    check_number,
    check_solver,
    check_square,
    check_tol,
    eps_search_order,
    norm_bound,
    solve,
    value_of,
)
from .dwell import certify_observer_dwell, check_switching, max_certified_delay_dwell
from .estimates import DEFAULT_MAX_SECONDS, check_search_budget
from .problem import DelaySearch, LMIProblem, _make_variables, _phi_paper
from .search import _bisect, _check_search_options, _max_delay, _run_search, _warm_bracket
from .timevarying import TV_METHODS

__all__ = ["certify_observer_gain", "max_certified_delay", "observer_gain"]


def certify_observer_gain(
    S: Any,
    K1: Any,
    lambda_range: Sequence[float],
    sigma: float,
    delta: float | None,
    method: str = "wirtinger",
    *,
    order: int | None = None,
    alpha: float = 0.0,
    solver: str | None = None,
    augmented: bool = True,
    lyapunov: str = "common",
    switching: str = "arbitrary",
    laplacians: Sequence[Any] | None = None,
    dwell: float | None = None,
    pieces: int | None = None,
) -> Certificate:
    r"""Certify the observer error :math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau)`.

    Vertices :math:`A = S`, :math:`A_d = -\lambda K_1` at :math:`\lambda_{\min}` and
    :math:`\lambda_{\max}` with common LK matrices (:doc:`/theory/observer`). With
    ``alpha > 0`` the delayed coefficient :math:`\lambda e^{\alpha\tau(t)}` ranges over
    :math:`[\lambda_{\min}, \lambda_{\max}e^{\alpha\sigma}]`, whose ends are the vertices.

    Parameters
    ----------
    S : array_like, shape (q, q)
    K1 : array_like, shape (q, q)
    lambda_range : (float, float)
        Smallest and largest eigenvalue of :math:`L^F` over all topologies.
    sigma, delta, method, order, alpha, solver
        As in :func:`certify_delay_system`.
    augmented : bool, default True
        Time-varying ``"wirtinger"``/``"bessel-legendre"`` only: ``False`` uses the
        plain :math:`x^TPx` term instead of the augmented :math:`z^TPz` (one LMI
        per lambda vertex instead of four delay corners, much cheaper, more
        conservative; the Bessel-Legendre + reciprocally convex bound is the
        same). Recorded in ``details["functional"]``.
    lyapunov : {"common", "parameter-dependent"}
        ``"common"`` (default): one functional for every lambda, so the
        certificate holds under arbitrary switching among topologies with
        spectra in the range. ``"parameter-dependent"``: LK matrices affine in
        lambda, less conservative, valid for every FIXED topology with spectrum
        in the range (not under switching); needs ``alpha = 0``.
    switching : {"arbitrary", "dwell"}
        ``"arbitrary"`` (default): the functional above. ``"dwell"``: the
        mode- and clock-dependent functional of
        :func:`~tvof_control.lmi.dwell.certify_observer_dwell` (valid for every
        switching signal among ``laplacians`` with switch instants at least
        ``dwell`` apart; ``lambda_range`` must contain their eigenvalues,
        ``method`` of the Bessel-Legendre family, ``alpha = 0``).
    laplacians : sequence of array_like, optional
        ``switching="dwell"``: :math:`L^F` of every topology.
    dwell : float, optional
        ``switching="dwell"``: the dwell time :math:`T_d > 0`.
    pieces : int, optional
        ``switching="dwell"``: linear pieces of the clock-dependent matrices.

    Returns
    -------
    Certificate

    Raises
    ------
    DelayError, ShapeError, LMIOptionError
        As in :func:`certify_delay_system`; and a lambda range that is not
        ``0 < lambda_min <= lambda_max``; ``laplacians``/``dwell`` without
        ``switching="dwell"`` or the reverse; a Laplacian eigenvalue outside
        ``lambda_range``.

    Examples
    --------
    For :math:`S` a rotation and :math:`K_1 = 0.5I` the exact constant-delay margin
    over :math:`\lambda\in[0.5, 2]` is :math:`\pi/4` (at :math:`\lambda = 2` the root
    :math:`s = 2i` of :math:`s = \pm i - e^{-s\tau}` appears at :math:`\tau = \pi/4`):
    a sound certificate exists below it and none beyond it.

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> cert = certify_observer_gain(S, K1, (0.5, 2.0), 0.5, 0.0)
    >>> cert.feasible, cert.label, cert.vertices
    (True, 'wirtinger', ('lambda=0.5, h=0', 'lambda=0.5', 'lambda=2, h=0', 'lambda=2'))
    >>> certify_observer_gain(S, K1, (0.5, 2.0), 0.8, 0.0).feasible      # 0.8 > pi/4
    False
    """
    solver = check_solver(solver)
    if check_switching(switching, laplacians, dwell, lyapunov, alpha, pieces) == "dwell":
        _check_dwell_range(laplacians, lambda_range)
        return certify_observer_dwell(S, K1, laplacians, dwell, sigma, delta,
                                      method, order=order, pieces=pieces, solver=solver)
    lmi = _observer_problem(S, K1, lambda_range, sigma, delta, method, order, alpha, augmented,
                            lyapunov=lyapunov)
    return lmi.solve(solver)


def _check_dwell_range(laplacians, lambda_range) -> None:
    """The Laplacians' eigenvalues must lie in the lambda range the caller names."""
    lo, hi = check_lambda_range(lambda_range)
    for j, L in enumerate(laplacians):
        w = np.linalg.eigvalsh(0.5 * (np.asarray(L, dtype=float) + np.asarray(L, dtype=float).T))
        if w[0] < lo * (1 - 1e-9) or w[-1] > hi * (1 + 1e-9):
            raise LMIOptionError(f"laplacians[{j}] has eigenvalues in [{w[0]:.6g}, {w[-1]:.6g}], "
                                 f"outside lambda_range [{lo:.6g}, {hi:.6g}]")


def _observer_problem(S, K1, lambda_range, sigma, delta, method, order, alpha, augmented,
                      parametric=False, lyapunov="common") -> LMIProblem:
    sigma, delta = check_delay(sigma, delta)
    method, N = check_method(method, order)
    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    lo, hi = check_lambda_range(lambda_range)
    alpha = check_number(alpha, "alpha", nonneg=True)
    augmented = check_flag(augmented, "augmented")

    def verts(s: float) -> list[Vertex]:
        return observer_vertices(S, K1, lo, hi, s, delta, alpha, N, augmented, method)

    system = {"kind": "observer", "lambda_range": [lo, hi], "S": S, "K1": K1}
    factory = verts if parametric and alpha == 0 else None
    return LMIProblem(method, verts(sigma), sigma, delta, alpha, augmented, order=N,
                      system=system, vertex_factory=factory, lyapunov=lyapunov)


def max_certified_delay(
    S: Any,
    K1: Any,
    lambda_range: Sequence[float],
    delta: float | None,
    method: str = "wirtinger",
    *,
    order: int | None = None,
    tol: float = 1e-4,
    sigma_max: float | None = None,
    solver: str | None = None,
    augmented: bool = True,
    lyapunov: str = "common",
    full_output: bool = False,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
    switching: str = "arbitrary",
    laplacians: Sequence[Any] | None = None,
    dwell: float | None = None,
    pieces: int | None = None,
) -> float | DelaySearch:
    """Largest sigma (to ``tol``, from below) for which the observer LMI is feasible.

    The LMI is built and compiled once with the delay as DPP parameters
    (:class:`LMIProblem` with a ``vertex_factory``); the bisection re-solves it.
    It runs between a cheap lower bound (the jensen LMI's largest sigma: order
    N >= 1 certifies whatever order 0 does) and the exact constant-delay margin
    (no sound certificate exceeds it). The returned value is one at which a
    numpy-checked certificate was obtained (0.0 if none). ``sigma_max`` caps the
    search (default: the exact margin, or doubling from 0.5 if it is infinite).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    lambda_range : (float, float)
    delta : float or None
    method : str
        ``"wirtinger"`` (default), ``"jensen"``, ``"bessel-legendre"``,
        ``"generalized-rcc"``, ``"delay-product"``, ``"extended-product"`` or ``"paper"``.
    order : int, optional
        Bessel-Legendre order (``"bessel-legendre"``, ``"generalized-rcc"``,
        ``"delay-product"``, ``"extended-product"``; default 2).
    tol : float, default 1e-4
        Width of the final bracket, > 0 (at least 1e-9).
    sigma_max : float, optional
        Upper end of the search, > 0.
    solver : str, optional
    augmented : bool, default True
    lyapunov : {"common", "parameter-dependent"}
        See :func:`certify_observer_gain`.
    full_output : bool, default False
        Return the :class:`DelaySearch` record (certificate, solves, time per
        solve and per search) instead of the float.
    max_seconds : float or None, default 600
        Budget of the search: its time is estimated from the size of the SDP
        before anything is built (:mod:`tvof_control.lmi.estimates`) and a search
        estimated above it is refused, and a search that runs past it stops with
        :class:`~tvof_control.errors.LMITimeLimitError` (None: no limit).
    switching, laplacians, dwell, pieces
        ``switching="dwell"``: the dwell-time functional
        (:func:`~tvof_control.lmi.dwell.max_certified_delay_dwell`, capped by the
        exact margin of the topologies' eigenvalues; ``max_seconds`` does not
        apply). See :func:`certify_observer_gain`.

    Returns
    -------
    float or DelaySearch

    Raises
    ------
    LMIOptionError
        Non-finite or non-positive ``tol`` / ``sigma_max``, unknown method, order
        or solver; a search estimated above ``max_seconds`` (with the estimate).

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> s = max_certified_delay(S, K1, (0.5, 2.0), 0.0, "bessel-legendre", order=2, tol=1e-2)
    >>> 0.5 < s < 1.0
    True
    """
    tol, sigma_max = _check_search_options(tol, sigma_max)
    solver = check_solver(solver)
    check_method(method, order)
    check_lambda_range(lambda_range)
    if check_switching(switching, laplacians, dwell, lyapunov, 0.0, pieces) == "dwell":
        _check_dwell_range(laplacians, lambda_range)
        return max_certified_delay_dwell(S, K1, laplacians, dwell, delta, method, order=order,
                                         pieces=pieces, tol=tol, sigma_max=sigma_max,
                                         solver=solver, full_output=full_output)
    augmented = check_flag(augmented, "augmented")
    full_output = check_flag(full_output, "full_output")
    lo_, hi_ = check_lambda_range(lambda_range)
    _, delta_ = check_delay(0.0, delta)
    check_search_budget(max_seconds, check_square(S, "S").shape[0], check_method(method, order)[1],
                        delta_, augmented=augmented, lyapunov=lyapunov,
                        groups=1 if lo_ == hi_ else 2, tol=tol, where="max_certified_delay")

    def make(s, method=method, order=order, augmented=augmented):
        return _observer_problem(S, K1, lambda_range, s, delta, method, order, 0.0, augmented,
                                 parametric=True, lyapunov=lyapunov)

    def margin():

        return observer_delay_margin(check_square(S, "S"), check_square(K1, "K1"),
                                     check_lambda_range(lambda_range))[0]

    def cheap(upper):
        return _run_search(lambda s: make(s, "jensen", None, False), tol, upper, solver)

    with time_limit(max_seconds, stage="max_certified_delay"):  # enforced, too
        lower, upper, extra = _warm_bracket(margin, cheap, sigma_max, method, order, lyapunov)
        if upper == 0.0:  # unstable without delay for some lambda: nothing is certifiable
            res = DelaySearch(0.0, None, 0, (), 0.0, extra, (0.0, 0.0))
        else:
            res = _run_search(make, tol, upper, solver, lower, extra)
    return res if full_output else res.sigma


# --------------------------------------------------------------------------- synthesis


class _SynthesisLMI:
    r"""Congruence-transformed descriptor LMI for K1 (:doc:`/theory/lmi`, section 5).

    With :math:`P_3 = \varepsilon P_2`, :math:`X = P_2^{-1}` and the congruence
    :math:`\mathrm{diag}(X,\dots,X)`, every LK matrix :math:`M` becomes
    :math:`\bar M = X^TMX` and the descriptor products become
    :math:`P_2^TA \to AX`, :math:`P_2^TA_d = -\lambda P_2^TK_1 \to -\lambda Y`,
    :math:`P_2^T \to X`, :math:`P_3^T(\cdot) \to \varepsilon(\cdot)` with
    :math:`Y = K_1X`, i.e. :math:`K_1 = YX^{-1}`. Y is common to all vertices.
    Normalization :math:`X + X^T \succeq 2I` and :math:`\|Y\|_2 \le \kappa` give
    :math:`\|K_1\|_2 \le \kappa`.

    The problem is built once; :math:`\varepsilon` is a ``cp.Parameter`` that enters
    only as parameter x variable products (DPP), so cvxpy compiles it on the first
    solve and every further :math:`\varepsilon` reuses the compiled form. For a
    time-varying delay, ``"wirtinger"`` and ``"bessel-legendre"`` synthesize with
    the plain :math:`x^TPx` functional (one block per lambda vertex instead of
    four delay corners, about 4x cheaper); the returned certificate is an analysis
    LMI.
    """

    def __init__(self, method, order, S, lo, hi, sigma, delta, alpha, gain_bound,
                 rho_x=RHO_X, rho=RHO_SYN):
        n = S.shape[0]
        self.n, self.method, self.order = n, method, order
        model = delay_model(delta)
        self.eps = cp.Parameter(nonneg=True, value=1.0, name="eps")
        self.alpha = alpha
        As = S + alpha * np.eye(n)
        cs = [lo] if hi == lo else [lo, hi * math.exp(alpha * sigma)]
        # plain x'Px for a time-varying delay (see the class docstring)
        augmented = model == "constant"
        if method == "paper":
            v = _make_variables("paper", model, n, delta)
            v["Kbar"] = cp.Variable((n, n), name="Kbar")
        else:
            v = _make_variables(method, model, n, delta, augmented, order)
            v["X"] = cp.Variable((n, n), name="X")
            v["Y"] = cp.Variable((n, n), name="Y")
        self.variables = v
        t = cp.Variable(name="t")
        self._t = t
        self.vertex_labels = [f"lambda={c:.6g}" for c in cs]
        self.vertex_constraints = []
        eps = self.eps
        zero = np.zeros((n, n))
        for c in cs:
            vc = []
            corners = (delay_corners("", As, zero, sigma, delta, order, augmented)
                       if method != "paper" else [Vertex("", As, zero, sigma, None, None)])
            for vx in corners:
                if method == "paper":
                    phi = _phi_paper(n, v, As, -c * v["Kbar"], vx.h, delta)
                else:
                    X, Y = v["X"], v["Y"]
                    Z2 = (As @ X, -c * Y, X)
                    Z3 = (eps * (As @ X), -c * eps * Y, eps * X)
                    phi = phi_lk(model, order, n, v, corner_coefficients(vx), vx.taudot, delta,
                                 bmat=bmat, Z2=Z2, Z3=Z3, augmented=augmented)
                vc.append(phi << -t * np.eye(phi.shape[0]))
            self.vertex_constraints.append(vc)
        if method == "paper":
            pos = [(nm, sym(v[nm])) for nm in ("R", "Q", "X")]
            I = np.eye(n)
            norm = [
                v["R"] << RHO * I,
                v["Q"] >> I,
                v["Q"] << RHO * I,
                v["X"] << RHO * I,
                norm_bound(v["Kbar"], gain_bound),
            ]
        else:
            pos = positivity(model, order, v, delta, bmat, 1.0 / sigma if sigma > 0 else None)
            X = v["X"]
            norm = [
                X + X.T >> 2 * np.eye(n),
                norm_bound(X, rho_x),
                norm_bound(v["Y"], gain_bound),
            ]
            for var in v.values():
                if var.is_symmetric():
                    norm.append(var << rho * np.eye(var.shape[0]))
        self.common = [M >> t * np.eye(M.shape[0]) for _, M in pos] + norm
        self.problem = cp.Problem(
            cp.Maximize(t), self.common + [c for vc in self.vertex_constraints for c in vc]
        )

    def solve(self, eps: float, solver: str | None, only_vertex: int | None = None):
        self.eps.value = float(eps)
        prob = self.problem
        if only_vertex is not None:
            cons = self.common + self.vertex_constraints[only_vertex]
            prob = cp.Problem(cp.Maximize(self._t), cons)
        _, status = solve(prob, solver, SYNTHESIS_OPTIONS)
        tval = value_of(self._t)
        K1 = None
        v = self.variables
        if self.method == "paper":
            if v["Kbar"].value is not None and v["Q"].value is not None:
                # K1 = Kbar Q^{-1}  (paper, below LMI (7))
                K1 = np.linalg.solve(v["Q"].value.T, v["Kbar"].value.T).T
        elif v["X"].value is not None and v["Y"].value is not None:
            # K1 = Y X^{-1}
            K1 = np.linalg.solve(v["X"].value.T, v["Y"].value.T).T
        return K1, tval, status


def observer_gain(
    S: Any,
    lambda_range: Sequence[float],
    sigma: float,
    delta: float | None,
    method: str = "jensen",
    objective: str = "feasibility",
    *,
    order: int | None = None,
    alpha: float = 0.0,
    gain_bound: float = 10.0,
    eps_grid: Sequence[float] = EPS_GRID,
    certify_method: str | None = None,
    tol: float = 1e-3,
    solver: str | None = None,
    switching: str = "arbitrary",
    laplacians: Sequence[Any] | None = None,
    dwell: float | None = None,
    pieces: int | None = None,
) -> tuple[np.ndarray, Certificate]:
    r"""Synthesize the observer gain K1 (Algorithm 1, step 4) and certify it.

    Solves the congruence-transformed descriptor LMI (:doc:`/theory/lmi`, section 5)
    in :math:`(X, Y, \bar P, \bar S, \bar Q, \bar R, \bar S_{12})`, built once with
    :math:`\varepsilon` as a DPP parameter (:math:`P_3 = \varepsilon P_2`), for the
    values of ``eps_grid`` ordered by :math:`|\log\varepsilon|` (1 first). The line
    search stops at the first :math:`\varepsilon` whose margin exceeds ``1e-3`` and
    whose :math:`K_1 = YX^{-1}` re-certifies; otherwise the remaining candidates are
    re-certified in order of decreasing margin. K1 is ALWAYS re-certified with the
    analysis LMI (:func:`certify_observer_gain`, free :math:`P_2, P_3`; for a
    time-varying ``"wirtinger"``/``"bessel-legendre"`` delay the plain functional
    first, the augmented one if that fails); that analysis certificate is
    returned. The cost depends on q and the two lambda vertices only, never on N.

    Parameters
    ----------
    S : array_like, shape (q, q)
    lambda_range : (float, float)
    sigma : float
        Delay bound (for ``objective="max_delay"``: the starting guess, ignored).
    delta : float or None
    method : str
        Synthesis LMI: ``"jensen"`` (default), ``"wirtinger"``, ``"bessel-legendre"``,
        ``"generalized-rcc"``, ``"delay-product"``, ``"extended-product"`` or ``"paper"``.
        ``"paper"`` (EXPERIMENTAL) synthesizes with LMI (7) but the returned certificate
        is the ``"wirtinger"`` analysis. The three time-varying methods
        synthesize K1 with the ``"bessel-legendre"`` LMI of the same order and
        certify it with their own (stronger) analysis LMI.
    objective : {"feasibility", "max_delay", "decay_rate"}
        ``"feasibility"``: largest LMI margin at (sigma, delta, alpha).
        ``"max_delay"``: bisection on sigma (to ``tol``), K1 at the largest sigma.
        ``"decay_rate"``: bisection on alpha (to ``tol``) at the given sigma.
    order : int, optional
        Bessel-Legendre order (``method="bessel-legendre"``, default 2).
    alpha : float
        Decay rate required with ``objective="feasibility"``, >= 0.
    gain_bound : float
        :math:`\|K_1\|_2 \le` ``gain_bound`` (> 0; via :math:`\|Y\| \le \kappa`,
        :math:`X+X^T\succeq 2I`).
    eps_grid : sequence of float
        Positive, finite.
    certify_method : str, optional
        Analysis method for the returned certificate (default: ``method``, or
        ``"wirtinger"`` when ``method="paper"``); it uses ``order`` when it is
        ``"bessel-legendre"``.
    tol : float
        Bisection tolerance for the two optimizing objectives (> 0).
    solver : str, optional
    switching, laplacians, dwell, pieces
        ``switching="dwell"``: K1 is synthesized as above (the common functional)
        and certified with the dwell-time functional
        (:func:`~tvof_control.lmi.dwell.certify_observer_dwell`, for every switching
        signal among ``laplacians`` with switch instants at least ``dwell`` apart),
        whose certificate is returned; ``certify_method`` must then be of the
        Bessel-Legendre family and ``objective`` not ``"decay_rate"``.

    Returns
    -------
    K1 : ndarray, shape (q, q)
    certificate : Certificate
        Analysis certificate of K1 (``feasible`` is True). ``details`` holds
        ``eps``, ``eps_tried``, ``synthesis_margin``, ``synthesis_method``,
        ``synthesis_time`` and ``certification_time`` (seconds, last attempt).

    Raises
    ------
    LMIInfeasibleError
        No eps of the grid gives a certified K1; the message names the vertices
        infeasible on their own, the method, sigma, delta, eps values and status.
    LMIOptionError
        An invalid option (unknown method, order, objective or solver;
        non-finite or non-positive ``gain_bound``, ``tol``, ``eps_grid``;
        negative ``alpha``) -- reported before anything is solved.
    DelayError
        An invalid ``sigma`` or ``delta``.

    Examples
    --------
    A gain for a rotating leader, the delay bound 0.1 s and delta = 0.01, then checked
    independently: the exact constant-delay margin of the synthesized gain lies beyond
    sigma.

    >>> from tvof_control.spectral import observer_delay_margin
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> K1, cert = observer_gain(S, (0.5, 2.0), 0.1, 0.01)
    >>> K1.shape, cert.feasible, cert.label, cert.sigma, cert.delta
    ((2, 2), True, 'jensen', 0.1, 0.01)
    >>> margin, lam = observer_delay_margin(S, K1, (0.5, 2.0))
    >>> bool(margin > 0.1), bool(np.linalg.norm(K1, 2) <= 10.0)
    (True, True)
    """
    spec = _gain_spec(S, lambda_range, sigma, delta, method, objective, order, alpha,
                      gain_bound, eps_grid, certify_method, tol, solver)
    if check_switching(switching, laplacians, dwell, "common", alpha, pieces) == "dwell":
        if spec.objective == "decay_rate":
            raise LMIOptionError("switching='dwell' certifies convergence (alpha = 0); "
                                 "objective='decay_rate' needs switching='arbitrary'")
        _check_dwell_range(laplacians, lambda_range)
        spec = replace(spec, dwell=(tuple(np.asarray(L, dtype=float) for L in laplacians),
                                    dwell, pieces))
    return _OBJECTIVES[spec.objective](spec)


# ------------------------------------------------------ observer_gain, step by step


@dataclass(frozen=True)
class _GainSpec:
    """The validated arguments of one observer_gain call."""

    S: np.ndarray
    lo: float
    hi: float
    sigma: float
    delta: float | None
    method: str
    objective: str
    alpha: float
    gain_bound: float
    tol: float
    solver: str | None
    syn_order: int          # order of the synthesis LMI (the paper's LMI: 1)
    cmethod: str            # method of the returned certificate
    corder: int | None
    cN: int
    eps_order: list[float]  # the eps line search, nearest to 1 first
    dwell: tuple | None = None  # switching="dwell": (laplacians, T_d, pieces)


def _gain_spec(S, lambda_range, sigma, delta, method, objective, order, alpha, gain_bound,
               eps_grid, certify_method, tol, solver) -> _GainSpec:
    """Step 1: check every argument (LMIOptionError / ShapeError before any solve)."""
    sigma, delta = check_delay(sigma, delta)
    method, N = check_method(method, order)
    if objective not in _OBJECTIVES:
        raise LMIOptionError(f"unknown objective {objective!r}; choose 'feasibility', "
                             "'max_delay' or 'decay_rate'")
    alpha = check_number(alpha, "alpha", nonneg=True)
    gain_bound = check_number(gain_bound, "gain_bound", positive=True)
    tol = check_tol(tol)
    solver = check_solver(solver)
    S = check_square(S, "S")
    lo, hi = check_lambda_range(lambda_range)
    cmethod = certify_method or ("wirtinger" if method == "paper" else method)
    if cmethod == "paper":
        raise LMIOptionError("the returned certificate must come from 'jensen', 'wirtinger' or "
                             "'bessel-legendre'")
    corder = order if cmethod in ORDER_METHODS else None
    _, cN = check_method(cmethod, corder)
    return _GainSpec(S, lo, hi, sigma, delta, method, objective, alpha, gain_bound, tol,
                     solver, N if method != "paper" else 1, cmethod, corder, cN,
                     eps_search_order(eps_grid))


def _certify_candidate(g: _GainSpec, s: float, a: float, eps: float, tval: float, K1,
                       tried: list, t_start: float) -> Certificate | None:
    """Step 3: certify a synthesized K1 with the certificate method (None if it fails)."""
    t0 = time.perf_counter()
    cert = None
    if g.dwell is not None:  # the dwell-time certificate of the synthesized K1
        Ls, T_d, pieces = g.dwell
        cert = certify_observer_dwell(g.S, K1, Ls, T_d, s, g.delta, g.cmethod, order=g.corder,
                                      pieces=pieces, solver=g.solver)
    elif g.cN >= 1 and delay_model(g.delta) == "varying" and g.delta is not None:
        # the cheap plain-functional certificate first, the augmented one if needed
        cert = certify_observer_gain(g.S, K1, (g.lo, g.hi), s, g.delta, g.cmethod,
                                     order=g.corder, alpha=a, solver=g.solver, augmented=False)
    if g.dwell is None and (cert is None or not cert.feasible):
        cert = certify_observer_gain(g.S, K1, (g.lo, g.hi), s, g.delta, g.cmethod,
                                     order=g.corder, alpha=a, solver=g.solver)
    if not cert.feasible:
        return None
    cert.details.update(
        eps=eps,
        synthesis_method=g.method,
        synthesis_margin=tval,
        eps_tried=[e for e, *_ in tried],
        synthesis_time=t0 - t_start,
        certification_time=time.perf_counter() - t0,
    )
    return cert


def _attempt(g: _GainSpec, s: float, a: float):
    """Step 2: synthesize K1 at (sigma = s, alpha = a) over the eps line search and certify
    it: (K1, cert, synthesis LMI, tried) with K1 = cert = None when nothing certifies."""
    # the stronger time-varying methods only change the certificate: K1 comes from
    # the Bessel-Legendre synthesis of the same order
    syn_method = "bessel-legendre" if g.method in TV_METHODS else g.method
    syn = _SynthesisLMI(syn_method, g.syn_order, g.S, g.lo, g.hi, s, g.delta, a, g.gain_bound)
    tried: list = []
    rejected: set[float] = set()

    def certified(eps, tval, K1):
        cert = _certify_candidate(g, s, a, eps, tval, K1, tried, t_start)
        if cert is None:
            rejected.add(eps)
        return cert

    t_start = time.perf_counter()
    # line search, nearest to eps = 1 first; stop at the first good certified eps
    for eps in g.eps_order:
        report_progress("observer gain", f"sigma = {s:g}, eps = {eps:g}", len(tried) + 1)
        K1, tval, status = syn.solve(eps, g.solver)
        tried.append((eps, tval, status, K1))
        if K1 is not None and tval > GOOD_MARGIN:
            cert = certified(eps, tval, K1)
            if cert is not None:
                return K1, cert, syn, tried
    # no eps with a good margin: the best remaining ones, largest margin first
    by_margin = sorted(tried, key=lambda r: -np.nan_to_num(r[1], nan=-np.inf))
    for eps, tval, _status, K1 in by_margin:
        if K1 is None or not tval > 0:
            break
        if eps in rejected:
            continue
        cert = certified(eps, tval, K1)
        if cert is not None:
            return K1, cert, syn, tried
    return None, None, syn, tried


def _fail(g: _GainSpec, s: float, a: float, syn, tried):
    """No certified K1: say which vertices are infeasible alone, and the eps tried."""
    best = max(tried, key=lambda r: np.nan_to_num(r[1], nan=-np.inf))
    bad = []
    for j, label in enumerate(syn.vertex_labels):
        _, tv, _ = syn.solve(best[0], g.solver, only_vertex=j)
        if not tv > 0:
            bad.append(label)
    where = (
        f"vertex(es) {', '.join(bad)} infeasible on their own"
        if bad
        else f"each vertex ({', '.join(syn.vertex_labels)}) feasible alone but "
        "not with common matrices"
    )
    eps_txt = ", ".join(f"{e:g}(t={tv:.2e}, {st})" for e, tv, st, _ in tried)
    raise LMIInfeasibleError(
        f"no certified K1: {where}; method={g.method!r}, sigma={s:g}, delta={g.delta}, "
        f"alpha={a:g}, gain_bound={g.gain_bound:g}; eps tried: {eps_txt}"
    )


def _gain_feasibility(g: _GainSpec) -> tuple[np.ndarray, Certificate]:
    K1, cert, syn, tried = _attempt(g, g.sigma, g.alpha)
    if K1 is None:
        _fail(g, g.sigma, g.alpha, syn, tried)
    return K1, cert


def _gain_max_delay(g: _GainSpec) -> tuple[np.ndarray, Certificate]:
    best: dict[str, Any] = {}

    def ok(s: float) -> bool:
        K1, cert, syn, tried = _attempt(g, s, 0.0)
        if K1 is not None:
            best["r"] = (K1, cert)
        else:
            best.setdefault("fail", (s, syn, tried))
        return K1 is not None

    _max_delay(ok, g.tol, None)
    if "r" not in best:
        s, syn, tried = best["fail"]
        _fail(g, s, 0.0, syn, tried)
    # the last success of the bisection is at the largest certified sigma
    return best["r"]


def _gain_decay_rate(g: _GainSpec) -> tuple[np.ndarray, Certificate]:
    best: dict[str, Any] = {}

    def ok_alpha(a: float) -> bool:
        K1, cert, syn, tried = _attempt(g, g.sigma, a)
        if K1 is not None:
            best["r"] = (K1, cert)
        else:
            best.setdefault("fail", (a, syn, tried))
        return K1 is not None

    if not ok_alpha(0.0):
        a, syn, tried = best["fail"]
        _fail(g, g.sigma, a, syn, tried)
    hi_a = 0.5
    while ok_alpha(hi_a):
        hi_a *= 2
        if hi_a > 1e3:
            break
    _bisect(ok_alpha, hi_a / 2 if hi_a > 0.5 else 0.0, hi_a, g.tol)
    return best["r"]


_OBJECTIVES = {"feasibility": _gain_feasibility, "max_delay": _gain_max_delay,
               "decay_rate": _gain_decay_rate}

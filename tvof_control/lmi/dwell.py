r"""Dwell-time certificates of the observer error under switching topologies.

The common functional of :func:`~tvof_control.lmi.certify_observer_gain` holds for
*arbitrary* switching; the paper's switching signals have a dwell time. The
functional here (:doc:`/theory/lmi`, section 6b) is mode dependent and clock
dependent: for every topology p and every distinct eigenvalue :math:`\lambda` of its
:math:`L^F` its own quadratic-term matrices :math:`P_{p,\lambda}(\theta)`, linear in
the time :math:`\theta` since the last switch on K pieces of :math:`[0, T_d]` and
constant afterwards, and the integral terms :math:`S, R\,(Q)` common to all. It
decreases between switches and does not increase at a switch (a stacked jump LMI of
size (zeta blocks) x N x q for every ordered pair of topologies), so it certifies
every switching signal among the topologies whose switch instants are at least
:math:`T_d` apart, and every constant delay in :math:`[0, \sigma]` (``delta = 0``)
or every delay with :math:`0 \le \tau(t) \le \sigma`, :math:`|\dot\tau| \le \delta`.

The blocks are in :mod:`tvof_control.lmi.dwell_blocks` (numpy only), so
:func:`~tvof_control.lmi.verify_certificate` rebuilds them.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import LMIOptionError, TopologyError
from ..spectral import UnstableAtZeroDelayError, observer_delay_margin
from .blocks import RTOL, numpy_margins
from .certificate import Certificate
from .core import (
    RHO,
    bmat,
    check_delay,
    check_method,
    check_number,
    check_solver,
    check_square,
    solve,
    value_of,
)
from .dwell_blocks import (
    DEFAULT_PIECES,
    DWELL_METHODS,
    MAX_JUMP_ROWS,
    MAX_PIECES,
    DwellMode,
    dwell_blocks,
    dwell_modes,
    dwell_variable_shapes,
    jump_rows,
    mode_eigenvalues,
)
from .problem import DelaySearch
from .search import _check_search_options, _run_search

__all__ = ["certify_observer_dwell", "max_certified_delay_dwell"]

#: Switching classes of the observer front-ends: the common functional (any switching)
#: and the dwell-time functional.
SWITCHING = ("arbitrary", "dwell")


def check_switching(switching: Any, laplacians: Any, dwell: Any, lyapunov: str = "common",
                    alpha: float = 0.0, pieces: Any = None) -> str:
    """``switching`` of the observer front-ends, with what it needs (LMIOptionError)."""
    if switching not in SWITCHING:
        raise LMIOptionError(f"unknown switching={switching!r}; choose 'arbitrary' (one "
                             "functional for every topology, any switching) or 'dwell' (the "
                             "dwell-time functional, needs laplacians= and dwell=)")
    if switching == "arbitrary":
        if laplacians is not None or dwell is not None or pieces is not None:
            raise LMIOptionError("laplacians=, dwell= and pieces= are used with "
                                 "switching='dwell' only")
        return switching
    if laplacians is None or dwell is None:
        raise LMIOptionError("switching='dwell' needs laplacians= (L^F of every topology) and "
                             "dwell= (the smallest time between two switches, > 0)")
    if lyapunov != "common":
        raise LMIOptionError("switching='dwell' has its own (mode-dependent) functional; "
                             f"lyapunov={lyapunov!r} does not apply")
    if alpha != 0:
        raise LMIOptionError("switching='dwell' certifies convergence with alpha = 0 (the "
                             "functional never increases at a switch); a decay rate alpha > 0 "
                             "is offered by the common functional (switching='arbitrary')")
    return switching


def _check_dwell_args(S, K1, laplacians, dwell, sigma, delta, method, order, pieces, labels):
    sigma, delta = check_delay(sigma, delta)
    method, N = check_method(method, order)
    if method not in DWELL_METHODS:
        raise LMIOptionError(f"the dwell-time functional is written for {DWELL_METHODS}; "
                             f"got method={method!r}")
    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    dwell = check_number(dwell, "dwell", positive=True)
    if not np.isfinite(dwell):
        raise LMIOptionError(f"dwell must be finite (a signal that never switches needs no "
                             f"dwell-time certificate), got {dwell:g}")
    if pieces is None:
        pieces = DEFAULT_PIECES
    if isinstance(pieces, bool) or not isinstance(pieces, (int, np.integer)) or not (
            1 <= pieces <= MAX_PIECES):
        raise LMIOptionError(f"pieces must be an integer in 1 ... {MAX_PIECES}, got {pieces!r}")
    modes = dwell_modes(laplacians, labels, TopologyError)
    n_f = modes[0].projectors[0].shape[0]
    rows = jump_rows(N, S.shape[0], n_f, delta)
    if rows > MAX_JUMP_ROWS:
        raise LMIOptionError(
            f"the dwell-time functional's jump LMI has {rows} rows for N = {n_f} followers "
            f"(q = {S.shape[0]}, order {N}); more than {MAX_JUMP_ROWS} is refused. Use the "
            "common functional (switching='arbitrary'), whose cost does not depend on N, or "
            "a lower order")
    return S, K1, modes, float(dwell), sigma, delta, method, N, int(pieces)


class DwellLMI:
    """The dwell-time LMI as one cvxpy problem, parametric in sigma (DPP).

    Parameters
    ----------
    S, K1 : ndarray, shape (q, q)
    modes : list of DwellMode
    dwell : float
        The dwell time T_d, > 0.
    sigma : float
        Delay bound, > 0.
    delta : float or None
    method : str
        ``"jensen"``, ``"wirtinger"`` or ``"bessel-legendre"``.
    order : int
        Its Bessel-Legendre order.
    pieces : int
        Linear pieces of the clock-dependent matrices on [0, T_d].
    laplacians : ndarray, shape (P, N, N)
        Recorded in the certificate.

    Attributes
    ----------
    blocks : list of (str, str, cvxpy.Expression)
    variables : dict of str to cvxpy.Variable
    problem : cvxpy.Problem
    parametric : bool
        Always True: :meth:`set_sigma` moves the delay bound without a rebuild.
    """

    parametric = True

    def __init__(self, S: np.ndarray, K1: np.ndarray, modes: list[DwellMode], dwell: float,
                 sigma: float, delta: float | None, method: str, order: int, pieces: int,
                 laplacians: np.ndarray) -> None:
        self.S, self.K1, self.modes, self.dwell = S, K1, modes, dwell
        self.sigma, self.delta, self.method, self.order, self.pieces = (
            sigma, delta, method, order, pieces)
        self.laplacians = laplacians
        q = S.shape[0]
        shapes = dwell_variable_shapes(modes, order, q, delta, pieces)
        self.variables = v = {k: cp.Variable(sh, symmetric=sy, name=k)
                              for k, (sh, sy) in shapes.items()}
        self._h = cp.Parameter(nonneg=True, value=float(sigma), name="h")
        self._h2 = cp.Parameter(nonneg=True, value=float(sigma) ** 2, name="h2")
        self._hinv = cp.Parameter(nonneg=True, value=1.0 / float(sigma), name="hinv")
        self.blocks = dwell_blocks(S, K1, modes, order, delta, pieces, dwell, v, bmat,
                                   self._h, self._h2, self._hinv, cp.kron)
        t = cp.Variable(name="t")
        self._t = t
        cons = []
        for _name, kind, M in self.blocks:
            eye = np.eye(M.shape[0])
            cons.append(M << -t * eye if kind == "negative" else M >> t * eye)
        for k, var in v.items():  # the LMIs are homogeneous: bound the matrices
            if k.startswith("P@"):
                cons.append(var << np.eye(var.shape[0]))
            elif var.is_symmetric():
                cons.append(var << RHO * np.eye(var.shape[0]))
        self.problem = cp.Problem(cp.Maximize(t), cons)

    def set_sigma(self, sigma: float) -> None:
        """Move the delay bound (no rebuild; the next solve reuses the compiled problem)."""
        sigma = float(sigma)
        if not sigma > 0:
            raise LMIOptionError("the dwell-time LMI needs sigma > 0")
        self.sigma = sigma
        self._h.value, self._h2.value, self._hinv.value = sigma, sigma * sigma, 1.0 / sigma

    def numeric_blocks(self, mats: dict[str, np.ndarray]) -> list[tuple[str, str, np.ndarray]]:
        """Every block rebuilt in numpy from given matrices (the a-posteriori check)."""
        h = self.sigma
        return dwell_blocks(self.S, self.K1, self.modes, self.order, self.delta, self.pieces,
                            self.dwell, mats, np.block, h, h * h, 1.0 / h)

    def solve(self, solver: str | None = None) -> Certificate:
        """Solve and return the numpy-checked certificate.

        Parameters
        ----------
        solver : str, optional

        Returns
        -------
        Certificate
            ``switching`` records the class it covers.
        """
        t0 = time.perf_counter()
        used, status = solve(self.problem, solver)
        mats: dict[str, np.ndarray] = {}
        if all(var.value is not None for var in self.variables.values()):
            mats = {k: np.array(var.value, dtype=float) for k, var in self.variables.items()}
        if mats:
            margins, worst = numpy_margins(self.numeric_blocks(mats), mats)
        else:
            margins, worst = {}, -np.inf
        feasible = bool(worst > RTOL)
        allw = [w for m in self.modes for w in m.eigenvalues]
        delay_model = ("constant" if self.delta == 0 else
                       "time-varying" if self.delta is not None else "fast-varying")
        return Certificate(
            feasible=feasible, method=self.method, solver=used, matrices=mats, margin=margins,
            vertices=tuple(f"{m.label}, lambda={w:.6g}" for m in self.modes
                           for w in m.eigenvalues),
            sigma=self.sigma, delta=self.delta, decay_rate=0.0,
            solve_time=time.perf_counter() - t0, status=status, delay_model=delay_model,
            details={"worst_relative_margin": worst, "t": value_of(self._t),
                     "functional": "mode- and clock-dependent"},
            order=self.order, alpha=0.0, augmented=self.delta == 0 and self.order >= 1,
            system={"kind": "observer", "lambda_range": [min(allw), max(allw)], "S": self.S,
                    "K1": self.K1, "L": self.laplacians},
            lyapunov="mode-dependent",
            switching={"class": "dwell", "dwell": self.dwell, "alpha": 0.0, "mu": 1.0,
                       "pieces": self.pieces, "labels": [m.label for m in self.modes],
                       "eigenvalues": mode_eigenvalues(self.modes),
                       "functional": "clock-dependent"},
        )

    def __repr__(self) -> str:
        neg = sum(1 for b in self.blocks if b[1] == "negative")
        return (f"DwellLMI(method={self.method!r}, order={self.order}, dwell={self.dwell:g}, "
                f"pieces={self.pieces}, sigma={self.sigma:g}, delta={self.delta}, "
                f"{len(self.modes)} topologies, {neg} LMI blocks, "
                f"{len(self.blocks) - neg} positivity blocks)")


def certify_observer_dwell(
    S: Any,
    K1: Any,
    laplacians: Sequence[Any],
    dwell: float,
    sigma: float,
    delta: float | None,
    method: str = "bessel-legendre",
    *,
    order: int | None = None,
    pieces: int | None = None,
    labels: Sequence[str] | None = None,
    solver: str | None = None,
) -> Certificate:
    r"""Certify the observer error under switching with a dwell time (mode-dependent LK).

    The observer error :math:`\dot{\tilde\zeta} = (I_N\otimes S)\tilde\zeta -
    (L^F_{\sigma(t)}\otimes K_1)\tilde\zeta(t-\tau(t))` converges for every switching
    signal :math:`\sigma(t)` among the given topologies whose switch instants are at
    least ``dwell`` apart, and every delay with :math:`0\le\tau\le` ``sigma`` (constant
    when ``delta = 0``, else :math:`|\dot\tau|\le` ``delta``), when the LMI of
    :doc:`/theory/lmi` section 6b is feasible: per topology p and eigenvalue
    :math:`\lambda` of :math:`L^F_p` a quadratic term :math:`P_{p,\lambda}(\theta)`,
    piecewise linear in the time :math:`\theta` since the last switch (``pieces``
    pieces on :math:`[0, T_d]`), with

    .. math:: \Phi_\lambda(P_{p,\lambda}(\theta)) + \zeta^T\dot P_{p,\lambda}\zeta \prec 0,
              \qquad \sum_\lambda \Pi_{q,\lambda}\otimes P_{q,\lambda}(0)
              \prec \sum_\lambda \Pi_{p,\lambda}\otimes P_{p,\lambda}(T_d)

    (:math:`\Pi` the eigenprojectors) and common :math:`S, R\,(Q)`.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    laplacians : sequence of array_like, shape (N, N)
        :math:`L^F` of every topology (symmetric positive definite), at least two.
    dwell : float
        The dwell time :math:`T_d > 0`.
    sigma, delta
        Delay bound and rate bound (0: constant delay; None: unknown rate).
    method : {"bessel-legendre", "wirtinger", "jensen"}
        For a time-varying delay the plain functional (``zeta = x``) of that order.
    order : int, optional
        Bessel-Legendre order (default 2).
    pieces : int, optional
        Linear pieces of the clock-dependent matrices (default 2, at most 16).
    labels : sequence of str, optional
        Names of the topologies (default G1, G2, ...).
    solver : str, optional

    Returns
    -------
    Certificate
        ``lyapunov="mode-dependent"``; ``switching`` records the class covered (dwell,
        alpha = 0, mu = 1, pieces, the eigenvalue groups); ``system["L"]`` the
        Laplacians. :func:`~tvof_control.lmi.verify_certificate` rebuilds its blocks.

    Raises
    ------
    LMIOptionError
        A method outside the Bessel-Legendre family, a bad ``dwell``/``pieces``, or a
        jump LMI too large for the number of followers (use the common functional).
    TopologyError
        A Laplacian that is not symmetric positive definite, or of another size.
    DelayError
        An invalid ``sigma`` or ``delta``.

    Examples
    --------
    Two followers, a rotating leader, :math:`K_1 = 0.5I`; the two topologies have the
    spectra :math:`\{2 \mp \sqrt 2\}` and :math:`\{(3 \mp \sqrt 5)/2\}` and
    different eigenvectors. The exact constant-delay margin is 0.5802 (at
    :math:`\lambda = 2 + \sqrt 2`); one functional for all lambda (any switching)
    stops at 0.574 (order 2), the dwell-time one (dwell 5 s) certifies 0.577:

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> L1 = np.array([[2.0, -1.0], [-1.0, 1.0]]); L2 = np.array([[3.0, -1.0], [-1.0, 1.0]])
    >>> cert = certify_observer_dwell(S, K1, [L1, L2], 5.0, 0.577, 0.0, pieces=1)
    >>> cert.feasible, cert.switching_class, cert.lyapunov
    (True, 'dwell >= 5', 'mode-dependent')
    >>> from tvof_control.lmi import certify_observer_gain, verify_certificate
    >>> certify_observer_gain(S, K1, (0.38, 3.42), 0.577, 0.0, "bessel-legendre").feasible
    False
    >>> verify_certificate(cert, S, K1).ok, verify_certificate(cert, S, 1.2 * K1).ok
    (True, False)
    """
    S, K1, modes, dwell, sigma, delta, method, N, pieces = _check_dwell_args(
        S, K1, laplacians, dwell, sigma, delta, method, order, pieces, labels)
    solver = check_solver(solver)
    if not sigma > 0:
        raise LMIOptionError("certify_observer_dwell needs sigma > 0")
    Ls = np.stack([np.asarray(L, dtype=float) for L in laplacians])
    return DwellLMI(S, K1, modes, dwell, sigma, delta, method, N, pieces, Ls).solve(solver)


def dwell_delay_margin(S: np.ndarray, K1: np.ndarray, modes: Sequence[DwellMode]) -> float:
    """The smallest exact constant-delay margin over the topologies' eigenvalues.

    A signal that never switches has every dwell time, so no dwell-time certificate can
    exceed the margin of any frozen topology: this is the upper end of the search.
    """
    out = np.inf
    for m in modes:
        for w in m.eigenvalues:
            out = min(out, float(observer_delay_margin(S, K1, (w, w))[0]))
    return out


def max_certified_delay_dwell(
    S: Any,
    K1: Any,
    laplacians: Sequence[Any],
    dwell: float,
    delta: float | None,
    method: str = "bessel-legendre",
    *,
    order: int | None = None,
    pieces: int | None = None,
    labels: Sequence[str] | None = None,
    tol: float = 1e-4,
    sigma_max: float | None = None,
    solver: str | None = None,
    full_output: bool = False,
) -> float | DelaySearch:
    r"""Largest sigma (to ``tol``, from below) of a dwell-time certificate.

    Bisection on one compiled dwell-time LMI (the delay enters as DPP parameters),
    between 0 and the smallest exact constant-delay margin of the topologies'
    eigenvalues (a signal that never switches is in the class; ``sigma_max`` caps it
    further).

    Parameters
    ----------
    S, K1, laplacians, dwell, delta, method, order, pieces, labels, solver
        As in :func:`certify_observer_dwell`.
    tol : float, default 1e-4
    sigma_max : float, optional
    full_output : bool, default False
        Return the :class:`~tvof_control.lmi.DelaySearch` record.

    Returns
    -------
    float or DelaySearch

    Examples
    --------
    The system of :func:`certify_observer_dwell` (exact margin 0.5802), Wirtinger's LMI
    and a time-varying delay with :math:`|\dot\tau| \le 0.2`:

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> L1 = np.array([[2.0, -1.0], [-1.0, 1.0]]); L2 = np.array([[3.0, -1.0], [-1.0, 1.0]])
    >>> r = max_certified_delay_dwell(S, K1, [L1, L2], 5.0, 0.2, "wirtinger", pieces=1,
    ...                               tol=1e-2, full_output=True)
    >>> 0.3 < r.sigma < 0.5802, r.certificate.switching["dwell"]
    (True, 5.0)
    """
    S, K1, modes, dwell, _, delta, method, N, pieces = _check_dwell_args(
        S, K1, laplacians, dwell, 0.0, delta, method, order, pieces, labels)
    tol, sigma_max = _check_search_options(tol, sigma_max)
    solver = check_solver(solver)
    Ls = np.stack([np.asarray(L, dtype=float) for L in laplacians])
    t0 = time.perf_counter()
    try:
        margin = dwell_delay_margin(S, K1, modes)
    except UnstableAtZeroDelayError:
        margin = 0.0
    upper = sigma_max
    if np.isfinite(margin):
        cap = margin * (1 + 1e-6)
        upper = cap if upper is None else min(upper, cap)
    if upper is not None and upper == 0.0:
        res = DelaySearch(0.0, None, 0, (), 0.0, time.perf_counter() - t0, (0.0, 0.0))
    else:
        res = _run_search(lambda s: DwellLMI(S, K1, modes, dwell, s, delta, method, N, pieces,
                                             Ls),
                          tol, upper, solver, 0.0, time.perf_counter() - t0)
    return res if full_output else res.sigma

"""Front-end for a delay system x' = A x + sum Ad_i x(t - tau(t)): certify, largest delay.
"""

from __future__ import annotations

import math
from typing import Any

from ..spectral import delay_margin
from ..utils.time_limit import time_limit
from .blocks import system_vertices
from .certificate import Certificate
from .core import check_delay, check_flag, check_method, check_solver
from .estimates import DEFAULT_MAX_SECONDS, check_search_budget
from .problem import DelaySearch, LMIProblem, _system_vertex_data, build_analysis_lmi
from .search import _check_search_options, _run_search, _warm_bracket

__all__ = ["certify_delay_system", "max_certified_delay_system"]


def certify_delay_system(
    A: Any,
    Ad: Any,
    sigma: float,
    delta: float | None,
    method: str = "wirtinger",
    *,
    order: int | None = None,
    alpha: float = 0.0,
    solver: str | None = None,
    augmented: bool = True,
    lyapunov: str = "common",
) -> Certificate:
    r"""Certify stability of :math:`\dot x = A x(t) + A_d x(t-\tau(t))` (system (D)).

    The delay satisfies :math:`0\le\tau(t)\le\sigma` and :math:`|\dot\tau|\le\delta`.
    ``delta = 0`` means a constant (unknown) delay :math:`\tau\in[0,\sigma]`;
    ``delta = None`` means a time-varying delay with unknown derivative.
    For ``method="jensen"``, time-varying delay, :math:`\xi = (x, x_\tau, x_h)`,
    :math:`G = Ae_1 + A_de_2`, the LMI (Fridman 2014, sec. 3.8 with Park 2011) is

    .. math::

        \Phi = \mathrm{He}(e_1^T P G) + e_1^T(Q+S)e_1 - (1-d)e_2^TQe_2 - e_3^TSe_3
        + h^2 G^T R G - \Gamma^T\begin{bmatrix}R & S_{12}\\ * & R\end{bmatrix}\Gamma
        \prec 0,

    :math:`\Gamma = [e_1-e_2;\ e_2-e_3]`, :math:`P\succ0`, :math:`Q,S\succeq0`,
    :math:`\left[\begin{smallmatrix}R&S_{12}\\ *&R\end{smallmatrix}\right]\succeq0`.
    ``"wirtinger"`` and ``"bessel-legendre"`` add the Legendre projections of
    :math:`x` on :math:`[t-\tau, t]` and :math:`[t-h, t-\tau]` to :math:`\xi` and
    :math:`\Gamma` (weights :math:`R, 3R, \dots, (2N+1)R`); every formula is in
    :doc:`/theory/lmi`.

    Parameters
    ----------
    A : array_like, shape (n, n)
    Ad : array_like, shape (n, n), or sequence of such
        One delayed matrix, or polytope vertices (common LK matrices).
    sigma : float
        Delay bound, >= 0.
    delta : float or None
        Delay-derivative bound, ``0 <= delta < 1``, or None (unknown).
    method : str
        ``"wirtinger"`` (default), ``"jensen"``, ``"bessel-legendre"``,
        ``"generalized-rcc"``, ``"delay-product"``, ``"extended-product"`` or ``"paper"``.
    order : int, optional
        Bessel-Legendre order N (``method="bessel-legendre"``, ``"generalized-rcc"``,
        ``"delay-product"``, ``"extended-product"``; default 2; 0..8). ``jensen`` is N = 0 and
        ``wirtinger`` N = 1.
    alpha : float, optional
        Requested exponential decay rate (alpha-shift, :doc:`/theory/lmi`).
    solver : str, optional
        cvxpy SDP solver name; default Clarabel with SCS as fallback.
    augmented : bool, default True
        Time-varying delay, order >= 1: the augmented functional (four delay
        corners per vertex) or the plain :math:`x^TPx` one (one block per vertex).
    lyapunov : {"common", "parameter-dependent"}
        ``"common"``: one LK functional for all vertices (valid for an ``Ad``
        that moves in the polytope over time, and for switching topologies).
        ``"parameter-dependent"``: LK matrices affine in the polytope parameter
        (one set per vertex, common descriptor slacks; :doc:`/theory/lmi`,
        section 6), valid for every FIXED ``Ad`` of the polytope; needs
        ``alpha = 0``.

    Returns
    -------
    Certificate

    Raises
    ------
    DelayError
        ``delta >= 1``, negative ``delta`` or ``sigma``.
    ShapeError
        Non-square or mismatched matrices.
    LMIOptionError
        Unknown method, order or solver; non-finite or negative alpha.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> certify_delay_system(A, Ad, 6.1, 0.0, "bessel-legendre", order=2).feasible
    True
    >>> certify_delay_system(A, Ad, 6.1, 0.0, "wirtinger").feasible
    False
    """
    solver = check_solver(solver)
    lmi = build_analysis_lmi(A, Ad, sigma, delta, method, order=order, alpha=alpha,
                             augmented=augmented, lyapunov=lyapunov)
    return lmi.solve(solver)


def max_certified_delay_system(
    A: Any,
    Ad: Any,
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
) -> float | DelaySearch:
    """Largest sigma (to ``tol``, from below) certified for system (D).

    Same search as :func:`max_certified_delay`; ``Ad`` may be a list of polytope
    vertices.

    Parameters
    ----------
    A : array_like, shape (n, n)
    Ad : array_like, shape (n, n), or sequence of such
    delta, method, order, tol, sigma_max, solver, augmented, lyapunov, full_output, max_seconds
        As in :func:`max_certified_delay`.

    Returns
    -------
    float or DelaySearch

    Raises
    ------
    LMIOptionError, DelayError, ShapeError
        As in :func:`max_certified_delay` and :func:`certify_delay_system`.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> round(max_certified_delay_system(A, Ad, 0.0, "jensen", tol=1e-3, sigma_max=5.0), 2)
    4.47
    """
    tol, sigma_max = _check_search_options(tol, sigma_max)
    solver = check_solver(solver)
    method, N = check_method(method, order)
    augmented = check_flag(augmented, "augmented")
    full_output = check_flag(full_output, "full_output")
    sysA, Ads, labels, system = _system_vertex_data(A, Ad, None)
    _, delta = check_delay(0.0, delta)
    check_search_budget(max_seconds, sysA.shape[0], N, delta, augmented=augmented,
                        lyapunov=lyapunov, groups=len(Ads), tol=tol,
                        where="max_certified_delay_system")

    def verts(s):
        return system_vertices(sysA, Ads, labels, s, delta, 0.0, N, augmented, method)

    def make(s):
        return LMIProblem(method, verts(s), s, delta, 0.0, augmented, order=N, system=system,
                          vertex_factory=verts, lyapunov=lyapunov)

    def margin():

        if len(Ads) > 1:  # a polytope: the vertices' margins do not bound its margin
            return math.inf
        return delay_margin(sysA, Ads[0])

    def cheap(upper):
        def vj(s):
            return system_vertices(sysA, Ads, labels, s, delta, 0.0, 0, False)

        return _run_search(lambda s: LMIProblem("jensen", vj(s), s, delta, 0.0, False, order=0,
                                                system=system, vertex_factory=vj),
                           tol, upper, solver)

    with time_limit(max_seconds, stage="max_certified_delay_system"):  # enforced, too
        lower, upper, extra = _warm_bracket(margin, cheap, sigma_max, method, N, lyapunov)
        if upper == 0.0:
            res = DelaySearch(0.0, None, 0, (), 0.0, extra, (0.0, 0.0))
        else:
            res = _run_search(make, tol, upper, solver, lower, extra)
    return res if full_output else res.sigma

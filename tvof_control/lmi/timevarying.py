r"""Stronger time-varying-delay LMIs: generalized reciprocal convexity and delay-product terms.

Three methods extend the Bessel--Legendre hierarchy of order N for
:math:`\dot x = Ax(t) + A_dx(t-\tau(t))`, :math:`0\le\tau\le h`, :math:`|\dot\tau|\le d`
(the derivation is in :doc:`/theory/lmi`, section 3b):

``"generalized-rcc"``
    The same functional as ``"bessel-legendre"`` (S&G 2018), but the two Bessel
    bounds of :math:`h\int\dot x^TR\dot x` are combined with the reciprocally
    convex inequality with slack matrices of Zhang, Han, Seuret & Yang
    (Automatica 84, 2017) / Seuret, Liu & Gouaisbaut (Automatica 95, 2018),

    .. math::  \tfrac1\alpha u^TR_Nu + \tfrac1{1-\alpha}v^TR_Nv \ge
               \begin{bmatrix}u\\ v\end{bmatrix}^T
               \begin{bmatrix}R_N + (1-\alpha)X_1 & \alpha Y_1 + (1-\alpha)Y_2\\
               * & R_N + \alpha X_2\end{bmatrix}
               \begin{bmatrix}u\\ v\end{bmatrix},

    valid when :math:`\left[\begin{smallmatrix}R_N - X_1 & Y_1\\ * & R_N
    \end{smallmatrix}\right]\succeq0` and :math:`\left[\begin{smallmatrix}R_N & Y_2\\
    * & R_N - X_2\end{smallmatrix}\right]\succeq0`, :math:`\alpha = \tau/h`.
    :math:`X_1 = X_2 = 0`, :math:`Y_1 = Y_2` is Park's lemma, so it certifies at
    least what ``"bessel-legendre"`` of the same order certifies.
``"delay-product"``
    ``"generalized-rcc"`` plus the delay-product term :math:`\tau(t)\,\zeta^TP_1\zeta`
    in the functional (:math:`\zeta = (x, \tau U, (h-\tau)V)`, so :math:`V_1 =
    \zeta^T(P + \tau P_1)\zeta`). The LMI becomes quadratic in :math:`\tau`; it is
    handled by the quadratic negative-determination lemma (Zhang, Long, He, Wu,
    Wu et al.): :math:`f(0) < 0`, :math:`f(h) < 0` and :math:`f(0) - h^2 f_2 < 0`
    imply :math:`f < 0` on :math:`[0, h]`. Three blocks per :math:`\dot\tau` corner.
``"extended-product"``
    ``"delay-product"`` with one set of slack matrices per sign of :math:`\dot\tau`
    (:math:`X_1, X_2, Y_1, Y_2` at :math:`-d`, ``X1+``... at :math:`+d`): the LMI and
    the two GRCC blocks are affine in the slacks and, for fixed tau, in
    :math:`\dot\tau`, so the affine interpolation of the two sets serves every rate in
    between (the slacks become polytopic in :math:`\dot\tau`); and :math:`S + Q
    \succeq 0` instead of :math:`Q \succeq 0` (positivity only uses the former).
    Setting the two sets equal gives ``"delay-product"``: it certifies at least as much.

This module is numpy only (``bmat`` is passed in: ``np.block`` for the numpy
check, ``cvxpy.bmat`` for the solver), so :mod:`tvof_control.lmi.certificate`
verifies the new certificates without cvxpy. It is self-contained on purpose:
its selectors, Legendre coefficients and Bessel rows are computed here, and with
the slack matrices set to Park's values (and :math:`P_1 = 0`) its blocks equal
those of ``"bessel-legendre"`` built by :func:`tvof_control.lmi.blocks.phi_lk`
to round-off (tested: an independent implementation of the shared part).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["TV_METHODS", "DEFAULT_ORDER", "corner_specs", "monomials", "phi_tv",
           "park_embedding"]

#: The stronger time-varying methods (each takes ``order=N``).
TV_METHODS = ("generalized-rcc", "delay-product", "extended-product")
#: Order used when none is given (as for ``"bessel-legendre"``).
DEFAULT_ORDER = 2


def is_tv_method(method: str, delta: float | None) -> bool:
    """True when ``method`` is one of :data:`TV_METHODS` and the delay varies.

    A constant delay (``delta == 0``) has nothing time-varying to bound: the
    methods then are the ``"bessel-legendre"`` constant-delay LMI of their order.
    """
    return method in TV_METHODS and delta != 0


def _augmented(order: int, delta: float | None, augmented: bool) -> bool:
    return order >= 1 and bool(augmented) and delta is not None


def _product(method: str, order: int, delta: float | None, augmented: bool) -> bool:
    return method in ("delay-product", "extended-product") and _augmented(order, delta,
                                                                           augmented)


def _extended(method: str, order: int, delta: float | None, augmented: bool) -> bool:
    """``"extended-product"``: rate-dependent slack matrices, S + Q >= 0 for Q >= 0."""
    return method == "extended-product" and _augmented(order, delta, augmented)


# --------------------------------------------------------------------------- corners


def corner_specs(method: str, sigma: float, delta: float | None, order: int,
                 augmented: bool = True) -> list[tuple[str, float | None, float | None]]:
    """The delay corners ``(label suffix, tau, taudot)`` of one system vertex.

    ``tau`` is 0 or sigma (the ends of the delay interval; the LMI is affine in
    tau, or quadratic for ``"delay-product"``) or None for the tangent block
    :math:`\\Phi(0) - h^2\\Phi_2` of the quadratic lemma. ``taudot`` is
    :math:`\\pm d` (augmented functional: the LMI is affine in it), ``d`` (plain
    functional: only the Q term sees it, worst at +d) or None (unknown rate).

    Parameters
    ----------
    method : str
        One of :data:`TV_METHODS`.
    sigma : float
        Delay bound h.
    delta : float or None
        Rate bound d (None: unknown).
    order : int
        Bessel-Legendre order N.
    augmented : bool, default True
        The augmented functional (projections in the quadratic term).

    Returns
    -------
    list of (str, float or None, float or None)

    Examples
    --------
    >>> [s for s, _, _ in corner_specs("delay-product", 2.0, 0.5, 2)]
    ["tau=0, tau'=-0.5", "tau=0, tau'=0.5", "tau=2, tau'=-0.5", "tau=2, tau'=0.5", \
"tangent, tau'=-0.5", "tangent, tau'=0.5"]
    >>> corner_specs("generalized-rcc", 2.0, None, 1)
    [('tau=0', 0.0, None), ('tau=2', 2.0, None)]
    """
    taus: list[float | None] = [0.0, float(sigma)] if sigma > 0 else [0.0]
    if _product(method, order, delta, augmented) and sigma > 0:
        taus.append(None)
    if _augmented(order, delta, augmented):
        tds: list[float | None] = [-float(delta), float(delta)]
    else:
        tds = [None if delta is None else float(delta)]
    out = []
    for tau in taus:
        for td in tds:
            t = "tangent" if tau is None else f"tau={tau:g}"
            out.append((f"{t}, tau'={td:g}" if td is not None and len(tds) > 1 else t, tau, td))
    return out


def corner_kind(tau: float | None, h: float) -> str:
    """``"0"``, ``"h"`` or ``"tangent"``: which evaluation of the tau-polynomial."""
    if tau is None:
        return "tangent"
    return "h" if h > 0 and tau == h else "0"


def monomials(kind: str | float, h: Any, h2: Any) -> dict[str, Any]:
    r"""Values of the monomials of :math:`\Phi(\tau)` at a corner.

    Keys: ``t`` = :math:`\tau`, ``s`` = :math:`h - \tau`, ``tt`` = :math:`\tau^2`,
    ``ts`` = :math:`\tau(h-\tau)`, ``ss`` = :math:`(h-\tau)^2`, ``a`` =
    :math:`\tau/h`, ``b`` = :math:`1 - \tau/h`. ``"tangent"`` evaluates
    :math:`\Phi(0) - h^2\Phi_2` (:math:`\Phi_2` the coefficient of :math:`\tau^2`):
    each monomial's value at 0 minus :math:`h^2` times its :math:`\tau^2`
    coefficient, e.g. :math:`(h-\tau)^2 = h^2 - 2h\tau + \tau^2 \to h^2 - h^2 = 0`.
    ``h``, ``h2`` may be cvxpy Parameters (each value is one of them, its negative
    or a constant: the expression stays DPP). A number ``kind`` = tau in [0, h]
    (numeric h) evaluates the polynomial at that delay (used by the tests, which
    check the blocks between the corners).

    Parameters
    ----------
    kind : {"0", "h", "tangent"} or float
    h, h2 : float or cvxpy.Parameter
        :math:`h` and :math:`h^2`.

    Returns
    -------
    dict of str to value

    Examples
    --------
    >>> m = monomials("tangent", 2.0, 4.0)
    >>> m["tt"], m["ts"], m["ss"], m["s"]
    (-4.0, 4.0, 0.0, 2.0)
    >>> monomials(0.5, 2.0, 4.0)["ts"]  # tau (h - tau) at tau = 0.5
    0.75
    """
    if not isinstance(kind, str):
        tau, hh = float(kind), float(h)
        return {"t": tau, "s": hh - tau, "tt": tau * tau, "ts": tau * (hh - tau),
                "ss": (hh - tau) ** 2, "a": tau / hh, "b": 1.0 - tau / hh}
    if kind == "h":
        return {"t": h, "s": 0.0, "tt": h2, "ts": 0.0, "ss": 0.0, "a": 1.0, "b": 0.0}
    if kind == "tangent":
        return {"t": 0.0, "s": h, "tt": -h2, "ts": h2, "ss": 0.0, "a": 0.0, "b": 1.0}
    return {"t": 0.0, "s": h, "tt": 0.0, "ts": 0.0, "ss": h2, "a": 0.0, "b": 1.0}


# --------------------------------------------------------------------------- algebra


def _legendre(N: int) -> tuple[np.ndarray, np.ndarray]:
    """``c``: :math:`p_k' = \\sum_j c_{kj}p_j`; ``d``: :math:`u p_k' = \\sum_j d_{kj}p_j`."""
    from numpy.polynomial import legendre as L

    c = np.zeros((N + 1, N + 1))
    d = np.zeros((N + 1, N + 1))
    for k in range(1, N + 1):
        e = np.zeros(k + 1)
        e[k] = 1.0
        dk = 2.0 * L.legder(e)  # d/du with x = 2u - 1
        c[k, : dk.size] = dk
        ud = L.legadd(L.legmulx(dk / 2.0), dk / 2.0)  # u p_k'(u) = (x + 1) P_k'(x)
        d[k, : ud.size] = ud[: N + 1]
    c[np.abs(c) < 1e-12] = 0.0
    d[np.abs(d) < 1e-12] = 0.0
    return c, d


def _is_zero(c: Any) -> bool:
    return isinstance(c, (int, float)) and c == 0.0


def _he(E1: np.ndarray, M: Any, E2: np.ndarray) -> Any:
    T = E1.T @ M @ E2
    return T + T.T


def _bessel(Eb, Ea, Om, N, c) -> list[np.ndarray]:
    # Gamma_k = x(b) - (-1)^k x(a) - sum_{j<k} c_kj Omega_j
    rows = []
    for k in range(N + 1):
        g = Eb - (-1) ** k * Ea
        for j in range(k):
            g = g - c[k, j] * Om[j]
        rows.append(g)
    return rows


def _rates(Eb, Ea, Om, N, c, d, ra, rb) -> list[np.ndarray]:
    # d/dt (L Omega_k) = rb x(b) - ra (-1)^k x(a) - sum_j (ra c_kj + (rb - ra) d_kj) Omega_j
    rows = []
    for k in range(N):
        g = rb * Eb - ra * (-1) ** k * Ea
        for j in range(k + 1):
            g = g - (ra * c[k, j] + (rb - ra) * d[k, j]) * Om[j]
        rows.append(g)
    return rows


def _weights(R: Any, N: int, bmat: Callable) -> Any:
    n = R.shape[0]
    Z = np.zeros((n, n))
    return bmat([[(2 * i + 1) * R if i == j else Z for j in range(N + 1)] for i in range(N + 1)])


def grcc_bound(R: Any, m: dict[str, Any], N: int, a: float, b: float, bmat: Callable) -> Any:
    r"""The bound matrix :math:`\begin{bmatrix}R_N + bX_1 & aY_1 + bY_2\\ * & R_N +
    aX_2\end{bmatrix}` at :math:`\alpha = a`, :math:`1 - \alpha = b` (0 or 1)."""
    RN = _weights(R, N, bmat)
    off = a * m["Y1"] + b * m["Y2"]
    return bmat([[RN + b * m["X1"], off], [off.T, RN + a * m["X2"]]])


#: The slack matrices of the generalized reciprocally convex bound.
SLACKS = ("X1", "X2", "Y1", "Y2")


def rate_slacks(m: dict[str, Any], taudot: float | None, ext: bool) -> dict[str, Any]:
    r"""The slack matrices at a rate corner.

    ``"extended-product"`` has one set per sign of :math:`\dot\tau` (``X1``... at
    :math:`-d`, ``X1+``... at :math:`+d`; in between their affine interpolation,
    :doc:`/theory/lmi` section 3b); the other methods one set.
    """
    if ext and taudot is not None and taudot > 0:
        return {k: m[k + "+"] for k in SLACKS}
    return m


def phi_tv(method: str, order: int, n: int, m: dict[str, Any], h: Any, h2: Any,
           kind: str | float, taudot: float | None, d: float | None, *, bmat: Callable,
           A: np.ndarray, Ad: np.ndarray, augmented: bool = True) -> Any:
    r"""The LMI matrix of ``"generalized-rcc"`` / ``"delay-product"`` at one corner.

    Coordinates :math:`\xi = (x, x_\tau, x_h, U_0..U_{N-1}, V_0..V_{N-1})` (the
    block of :math:`U_j` holds :math:`2(2j+1)U_j`, as in ``"bessel-legendre"``).
    ``h``, ``h2`` = :math:`h, h^2` (floats or cvxpy Parameters); ``kind`` the
    tau corner (:func:`corner_kind`) or a delay value in [0, h] (see
    :func:`monomials`); ``taudot`` the rate corner. Every term and its derivation:
    :doc:`/theory/lmi`, section 3b.

    Parameters
    ----------
    method : str
        One of :data:`TV_METHODS`.
    order : int
        Bessel-Legendre order N.
    n : int
        State dimension.
    m : dict of str to matrix
        The LK matrices (numpy arrays or cvxpy variables).
    h, h2, kind, taudot
        The corner.
    d : float or None
        Rate bound.
    bmat : callable
        ``np.block`` or ``cvxpy.bmat``.
    A, Ad : ndarray
        The (vertex) system.
    augmented : bool, default True

    Returns
    -------
    matrix
        Symmetric, size :math:`(2N + 3)n` (``"generalized-rcc"``) or
        :math:`(2N + 5)n` (``"delay-product"``, which adds
        :math:`\dot x(t-\tau)`, :math:`\dot x(t-h)`).

    Examples
    --------
    A certificate of the classic benchmark, re-checked between its corners:

    >>> from tvof_control.lmi import certify_delay_system
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> cert = certify_delay_system(A, Ad, 2.5, 0.5, "delay-product", order=1)
    >>> M = phi_tv("delay-product", 1, 2, cert.matrices, 2.5, 6.25, 1.2, 0.3, 0.5,
    ...            bmat=np.block, A=A, Ad=Ad)
    >>> M.shape, bool(np.linalg.eigvalsh(M).max() < 0)
    ((14, 14), True)
    """
    N = order
    dstate = _product(method, N, d, augmented)  # zeta also holds x(t - tau), x(t - h)
    names = (["x", "xt", "xh"] + [f"u{k}" for k in range(N)] + [f"v{k}" for k in range(N)]
             + (["dxt", "dxh"] if dstate else []))
    k = len(names)
    E = {nm: np.kron(np.eye(k)[i : i + 1], np.eye(n)) for i, nm in enumerate(names)}
    ex, xt, xh = E["x"], E["xt"], E["xh"]
    exd = A @ ex + Ad @ xt
    c, dd = _legendre(max(N, 1))
    U = [E[f"u{j}"] / (2.0 * (2 * j + 1)) for j in range(N)]
    V = [E[f"v{j}"] / (2.0 * (2 * j + 1)) for j in range(N)]
    mono = monomials(kind, h, h2)
    P, S, R = m["P"], m["S"], m["R"]
    if _augmented(N, d, augmented):
        g = 1.0 - taudot
        head = [ex, xt, xh] if dstate else [ex]
        dhead = [exd, g * E["dxt"], E["dxh"]] if dstate else [exd]
        rates = np.vstack(dhead + _rates(ex, xt, U, N, c, dd, g, 1.0)
                          + _rates(xt, xh, V, N, c, dd, 1.0, g))
        zero_u = np.zeros((N * n, k * n))
        zero_h = np.zeros((len(head) * n, k * n))
        Zx = np.vstack(head + [zero_u, zero_u])
        Zu = np.vstack([zero_h, np.vstack(U), zero_u])
        Zv = np.vstack([zero_h, zero_u, np.vstack(V)])
        # d/dt zeta'P zeta, zeta = Zx xi + tau Zu xi + (h - tau) Zv xi
        phi = _he(Zx, P, rates)
        for key, Z in (("t", Zu), ("s", Zv)):
            if not _is_zero(mono[key]):
                phi = phi + mono[key] * _he(Z, P, rates)
        if _product(method, N, d, augmented):
            P1 = m["P1"]
            # tau' zeta'P1 zeta + 2 tau zeta'P1 zeta'
            quad = {"1": Zx.T @ P1 @ Zx, "t": _he(Zx, P1, Zu), "s": _he(Zx, P1, Zv),
                    "tt": Zu.T @ P1 @ Zu, "ts": _he(Zu, P1, Zv), "ss": Zv.T @ P1 @ Zv}
            phi = phi + taudot * quad["1"]
            for key in ("t", "s", "tt", "ts", "ss"):
                if not _is_zero(mono[key]):
                    phi = phi + (taudot * mono[key]) * quad[key]
            for key, Z in (("t", Zx), ("tt", Zu), ("ts", Zv)):
                if not _is_zero(mono[key]):
                    phi = phi + mono[key] * _he(Z, P1, rates)
        if dstate:
            # int_{t-tau}^t x''T1x' + int_{t-h}^{t-tau} x''T2x'
            T1, T2 = m["T1"], m["T2"]
            dxt, dxh = E["dxt"], E["dxh"]
            phi = (phi + exd.T @ T1 @ exd - g * (dxt.T @ T1 @ dxt) + g * (dxt.T @ T2 @ dxt)
                   - dxh.T @ T2 @ dxh)
    else:
        phi = _he(ex, P, exd)
    if d is not None:
        Q = m["Q"]
        g = 1.0 - (taudot if taudot is not None else d)
        phi = phi + ex.T @ Q @ ex - g * (xt.T @ Q @ xt)
    G = np.vstack(_bessel(ex, xt, U, N, c) + _bessel(xt, xh, V, N, c))
    phi = phi + ex.T @ S @ ex - xh.T @ S @ xh + h2 * (exd.T @ R @ exd)
    ms = rate_slacks(m, taudot, _extended(method, N, d, augmented))
    phi = phi - G.T @ grcc_bound(R, ms, N, mono["a"], mono["b"], bmat) @ G
    return 0.5 * (phi + phi.T)


def positivity_tv(method: str, order: int, m: dict[str, Any], d: float | None,
                  augmented: bool, bmat: Callable, h: Any = None, hinv: Any = None) -> list:
    r"""Positivity blocks (name, matrix) of the two methods.

    ``P+S/h`` (:math:`P + \mathrm{diag}(0, (S+Q)_N, S_N)/h`, as for
    ``"bessel-legendre"``), for ``"delay-product"`` also ``P+S/h, tau=h`` with
    :math:`P + hP_1` (the quadratic term is affine in tau, so its two ends cover
    [0, h]); ``S``, ``R``, ``Q``; ``GRCC1`` = :math:`\left[\begin{smallmatrix}R_N
    - X_1 & Y_1\\ * & R_N\end{smallmatrix}\right]`, ``GRCC2`` =
    :math:`\left[\begin{smallmatrix}R_N & Y_2\\ * & R_N - X_2\end{smallmatrix}\right]`;
    ``"extended-product"``: ``S+Q`` in place of ``Q`` and also ``GRCC1, tau'=+d``,
    ``GRCC2, tau'=+d`` (the slacks of the rate corner +d).
    """
    N = order
    P, S, R = m["P"], m["S"], m["R"]
    out = []
    ext = _extended(method, N, d, augmented)
    if _augmented(N, d, augmented) and hinv is not None:
        n = S.shape[0]
        Z = np.zeros((n, n))
        SQ = S + m["Q"]
        head = 3 if _product(method, N, d, augmented) else 1
        weights = ([None] * head + [(2 * k + 1) * SQ for k in range(N)]
                   + [(2 * k + 1) * S for k in range(N)])
        kk = len(weights)
        D = bmat([[hinv * weights[i] if i == j and weights[i] is not None else Z
                   for j in range(kk)]
                  for i in range(kk)])
        out.append(("P+S/h", P + D))
        if _product(method, N, d, augmented):
            out.append(("P+S/h, tau=h", P + h * m["P1"] + D))
    else:
        out.append(("P", P))
    out += [("S", S), ("R", R)]
    if _product(method, N, d, augmented):
        out += [("T1", m["T1"]), ("T2", m["T2"])]
    if ext:
        # Q enters V only through int_{t-tau}^t x'(S+Q)x: S + Q >= 0 is what positivity uses
        out.append(("S+Q", S + m["Q"]))
    elif d is not None:
        out.append(("Q", m["Q"]))
    RN = _weights(R, N, bmat)
    for sfx, td in ([("", -d), (", tau'=+d", d)] if ext else [("", None)]):
        ms = rate_slacks(m, td, ext)
        out.append(("GRCC1" + sfx, bmat([[RN - ms["X1"], ms["Y1"]], [ms["Y1"].T, RN]])))
        out.append(("GRCC2" + sfx, bmat([[RN, ms["Y2"]], [ms["Y2"].T, RN - ms["X2"]]])))
    return [(name, 0.5 * (M + M.T)) for name, M in out]


def variable_shapes_tv(method: str, order: int, n: int, delta: float | None,
                       augmented: bool) -> dict[str, tuple[tuple[int, int], bool]]:
    """Shapes of the LK matrices: name -> ((rows, cols), symmetric)."""
    aug = _augmented(order, delta, augmented)
    prod = _product(method, order, delta, augmented)
    np_ = (2 * order + (3 if prod else 1)) * n if aug else n
    r = (order + 1) * n
    out = {"P": ((np_, np_), True), "S": ((n, n), True), "R": ((n, n), True)}
    if delta is not None:
        out["Q"] = ((n, n), True)
    out.update({"X1": ((r, r), True), "X2": ((r, r), True), "Y1": ((r, r), False),
                "Y2": ((r, r), False)})
    if prod:
        out["P1"] = ((np_, np_), True)
        out["T1"] = ((n, n), True)
        out["T2"] = ((n, n), True)
    if _extended(method, order, delta, augmented):
        out.update({"X1+": ((r, r), True), "X2+": ((r, r), True), "Y1+": ((r, r), False),
                    "Y2+": ((r, r), False)})
    return out


def park_embedding(mats: dict[str, np.ndarray], order: int) -> dict[str, np.ndarray]:
    """The ``"generalized-rcc"`` matrices equivalent to a ``"bessel-legendre"`` solution.

    ``X1 = X2 = 0``, ``Y1 = Y2 = R12`` (Park's lemma is the special case), every
    other matrix kept: the blocks are those of the original certificate.

    Parameters
    ----------
    mats : dict of str to ndarray
        The matrices of a ``"bessel-legendre"`` time-varying certificate.
    order : int
        Its order.

    Returns
    -------
    dict of str to ndarray

    Examples
    --------
    >>> from tvof_control.lmi import certify_delay_system
    >>> from tvof_control.lmi.certificate import Certificate, verify_certificate
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> c = certify_delay_system(A, Ad, 2.0, 0.5, "bessel-legendre", order=1)
    >>> mats = park_embedding(c.matrices, 1)
    >>> sorted(set(mats) - set(c.matrices))
    ['X1', 'X2', 'Y1', 'Y2']
    >>> g = Certificate(True, "generalized-rcc", "hand", mats, {}, c.vertices, 2.0, 0.5,
    ...                 order=1, system=c.system)
    >>> verify_certificate(g, A, Ad).ok
    True
    """
    out = {k: np.array(v, dtype=float) for k, v in mats.items() if k != "R12"}
    R12 = np.asarray(mats["R12"], dtype=float)
    out.update(X1=np.zeros_like(R12), X2=np.zeros_like(R12), Y1=R12.copy(), Y2=R12.copy())
    return out

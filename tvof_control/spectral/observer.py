"""Observer error systems eta' = S eta(t) - lambda K1 eta(t - tau): roots, spectral
abscissa and delay margin over a Laplacian range."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tvof_control.errors import ShapeError

from . import batched as _batched
from .engine import (
    SpectralError,
    _check_lambda_range,
    _check_matrices,
    _check_tau,
    _frequency_scale,
)
from .system import _abscissa_batch, _delay_margin, characteristic_roots

__all__ = ["observer_error_roots", "observer_spectral_abscissa", "observer_delay_margin"]

# ---------------------------------------------------------------- observer


def _check_observer(S, K1) -> tuple[np.ndarray, np.ndarray]:
    """S and K1 as real q x q arrays (the exosystem and the observer gain are real: a
    complex entry is refused, not cast; complex matrices belong to the engine itself)."""
    for name, M in (("S", S), ("K1", K1)):
        if np.iscomplexobj(np.asarray(M)) and np.any(np.imag(np.asarray(M)) != 0):
            raise ShapeError(f"{name} has complex entries; it must be a real matrix (complex "
                             "values are refused, not cast to their real parts)")
    try:
        S, K1 = _check_matrices(np.real_if_close(np.asarray(S)), np.real_if_close(np.asarray(K1)))
    except ShapeError as exc:
        raise ShapeError(f"S and K1 must both be q x q: {exc}") from None
    return S, K1


def observer_error_roots(S: ArrayLike, K1: ArrayLike, lam: complex, tau: float,
                         **kwargs: Any) -> np.ndarray:
    r"""Characteristic roots of the observer error system for one Laplacian eigenvalue.

    The decoupled error system of :doc:`/theory/observer` (equation (10) after the
    orthogonal diagonalization of :math:`L^F_\sigma`) is

    .. math::

        \eta'(t) = S\eta(t) - \lambda K_1 \eta(t - \tau),

    i.e. :func:`characteristic_roots` with ``A0 = S``, ``A1 = -lam * K1``.

    Parameters
    ----------
    S : array_like, shape (q, q)
        Leader matrix.
    K1 : array_like, shape (q, q)
        Observer gain.
    lam : float or complex
        Eigenvalue of a follower Laplacian block :math:`L^F`; complex for a directed
        graph (the factor :math:`\det(sI - S + \lambda K_1 e^{-s\tau})` of the network
        characteristic equation, :doc:`/theory/generalized`), solved on the complex
        ``q``-dimensional system. A complex ``lam`` with zero imaginary part is real.
    tau : float
        Constant delay, ``tau >= 0``.
    **kwargs
        Passed to :func:`characteristic_roots` (``n_nodes``, ``region``, ``refine``).

    Returns
    -------
    roots : ndarray of complex, shape (r,)
        Sorted by real part, descending. For complex ``lam`` they are not symmetric
        about the real axis; those of ``conj(lam)`` are their conjugates.

    Raises
    ------
    ShapeError
        S and K1 are not both q x q.
    SpectralError, DelayError
        ``lam`` not a finite scalar, or a bad ``tau`` (as :func:`characteristic_roots`).

    Examples
    --------
    ``S`` a rotation, ``K1 = I / 2`` and ``lam = 2``: at ``tau = pi/4`` a pair of roots
    sits on the imaginary axis at ``+-2i`` (``2i = i - exp(-2i tau)``):

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> r = observer_error_roots(S, 0.5 * np.eye(2), 2.0, np.pi / 4)
    >>> np.round(r[:2], 8) + 0.0
    array([0.+2.j, 0.-2.j])
    """
    S, K1 = _check_observer(S, K1)
    try:
        lam_c = complex(lam)
    except (TypeError, ValueError):
        raise SpectralError(f"lam must be a real or complex scalar, got {lam!r}") from None
    if not np.isfinite(lam_c):
        raise SpectralError(f"lam must be finite, got {lam!r}")
    if lam_c.imag == 0.0:
        return characteristic_roots(S, -lam_c.real * K1, tau, **kwargs)
    return characteristic_roots(S, -lam_c * K1, tau, **kwargs)


def _lambda_grid(lambda_range, n_lambda: int) -> np.ndarray:
    lo, hi = _check_lambda_range(lambda_range)
    if int(n_lambda) != n_lambda or n_lambda < 1:
        raise SpectralError(f"n_lambda must be a positive integer, got {n_lambda!r}")
    if lo == hi or n_lambda == 1:
        return np.unique([lo, hi])
    return np.linspace(lo, hi, int(max(n_lambda, 2)))


def observer_spectral_abscissa(
    S: ArrayLike,
    K1: ArrayLike,
    lambda_range: Sequence[float],
    tau_values: ArrayLike,
    *,
    n_lambda: int = 41,
) -> float:
    r"""Worst spectral abscissa of the observer error family.

    .. math::

        \max_{\lambda \in [\lambda_{\min}, \lambda_{\max}],\ \tau \in \mathcal{T}}
        \alpha\bigl(S, -\lambda K_1, \tau\bigr)

    over an evenly spaced grid of ``n_lambda`` values of :math:`\lambda`
    including both endpoints (all eigenvalues of all follower Laplacians lie in
    the interval), followed by a bounded local maximization in :math:`\lambda`
    (``scipy.optimize.minimize_scalar``) around the worst grid point, at the
    worst delay. The grid is evaluated as one batch per delay (one batched
    eigenvalue problem and one vectorized Newton iteration).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_range : (float, float)
        ``(lambda_min, lambda_max)`` with ``0 <= lambda_min <= lambda_max``.
    tau_values : float or array_like, shape (k,)
        Constant delays ``>= 0`` (e.g. ``np.linspace(0, sigma, 7)``).
    n_lambda : int, default 41
        Number of grid points in ``lambda``.

    Returns
    -------
    alpha : float
        Worst (largest) spectral abscissa; negative iff every member of the
        family is exponentially stable for every given delay.

    Raises
    ------
    ShapeError
        S and K1 are not both q x q.
    SpectralError, DelayError
        A bad ``lambda_range`` or ``n_lambda``, an empty or negative ``tau_values``.

    Examples
    --------
    Without delay the worst member is ``lambda_min = 0.5``, where
    ``eig(S - 0.25 I) = -0.25 +- i``; a delay of 0.3 s stays below it:

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> round(observer_spectral_abscissa(S, 0.5 * np.eye(2), (0.5, 2.0), [0.0, 0.3]), 8)
    -0.25
    """
    S, K1 = _check_observer(S, K1)
    lams = _lambda_grid(lambda_range, n_lambda)
    taus = np.atleast_1d(np.asarray(tau_values, dtype=float)).ravel()
    if taus.size == 0:
        raise SpectralError("tau_values is empty")
    taus = np.array([_check_tau(t, "tau_values") for t in taus])
    A1s = -lams[:, None, None] * K1
    worst, worst_tau, worst_i = -np.inf, 0.0, 0
    for tau in taus:
        rho = _frequency_scale(S, lams[-1] * K1, tau)
        alpha = _abscissa_batch(S, A1s, tau, rho)
        i = int(np.argmax(alpha))
        if alpha[i] > worst:
            worst, worst_tau, worst_i = float(alpha[i]), float(tau), i
    if lams.size > 2:
        from scipy.optimize import minimize_scalar

        lo = lams[max(worst_i - 1, 0)]
        hi = lams[min(worst_i + 1, lams.size - 1)]
        rho = _frequency_scale(S, lams[-1] * K1, worst_tau)

        def negative_alpha(lam):
            return -float(_abscissa_batch(S, (-lam * K1)[None], worst_tau, rho)[0])

        res = minimize_scalar(
            negative_alpha, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * (hi - lo)}
        )
        if np.isfinite(res.fun):
            worst = max(worst, -float(res.fun))
    return worst


def observer_delay_margin(
    S: ArrayLike,
    K1: ArrayLike,
    lambda_range: Sequence[float],
    *,
    n_lambda: int = 25,
) -> tuple[float, float]:
    r"""Smallest delay margin of the observer error family and where it occurs.

    .. math::

        \tau^* = \min_{\lambda \in [\lambda_{\min}, \lambda_{\max}]}
        \operatorname{delay\_margin}(S, -\lambda K_1)

    on an evenly spaced grid of ``n_lambda`` points (endpoints included), all grid
    points in one batch (:mod:`tvof_control.spectral.batched`), then located exactly
    in the two grid cells around the best grid point: the minimum is at an endpoint
    or at a stationary point of a crossing branch, the root of the exact slope
    :math:`d\tau/d\lambda` (implicit differentiation of the crossing condition,
    :doc:`/theory/observer`); where no exact slope exists (a defective root) a
    bounded scalar minimization (``scipy.optimize.minimize_scalar``) on those cells
    is used instead. The best of grid and refinement is returned; margins are cached
    per (S, K1, grid). Every member must be stable at ``tau = 0``
    (``S - lam K1`` Hurwitz for every ``lam`` in the range). A constant delay
    below ``tau*`` keeps every member stable; a sound LMI certificate for
    ``K1`` (:doc:`/theory/observer`) can never certify more than this.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_range : (float, float)
        ``(lambda_min, lambda_max)`` with ``0 <= lambda_min <= lambda_max``.
    n_lambda : int, default 25
        Number of grid points in ``lambda``.

    Returns
    -------
    margin : float
        ``np.inf`` if every member is delay-independently stable.
    lam_at_margin : float
        The ``lambda`` attaining it (``nan`` if the margin is infinite).

    Raises
    ------
    UnstableAtZeroDelayError
        If ``S - lam K1`` is not Hurwitz for some grid value ``lam``.
    ShapeError, SpectralError
        S and K1 not both q x q, a bad ``lambda_range`` or ``n_lambda``.

    Examples
    --------
    For ``S`` a rotation and ``K1 = I / 2`` the worst member is ``lambda = 2``, whose
    roots reach ``s = 2i`` when ``exp(-2i tau) = -i``, i.e. ``tau* = pi/4``:

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> margin, lam = observer_delay_margin(S, 0.5 * np.eye(2), (0.5, 2.0))
    >>> round(margin, 8), round(np.pi / 4, 8), round(lam, 6)
    (0.78539816, 0.78539816, 2.0)
    >>> observer_delay_margin(S, -0.5 * np.eye(2), (0.5, 2.0))
    Traceback (most recent call last):
    ...
    tvof_control.spectral.UnstableAtZeroDelayError: ...
    """
    S, K1 = _check_observer(S, K1)
    lams = _lambda_grid(lambda_range, n_lambda)
    if not (np.iscomplexobj(S) or np.iscomplexobj(K1)):
        # all grid lambdas in one batch, the minimum located exactly, cached
        return _batched.observer_margin(S, K1, lams)
    margins = np.array([_delay_margin(S, -lam * K1, None, verify=False) for lam in lams])
    i = int(np.argmin(margins))
    best, lam_best = float(margins[i]), float(lams[i])
    if not np.isfinite(best):
        return np.inf, np.nan
    if lams.size > 2:
        from scipy.optimize import minimize_scalar

        lo = lams[max(i - 1, 0)]
        hi = lams[min(i + 1, lams.size - 1)]
        res = minimize_scalar(
            lambda lam: _delay_margin(S, -lam * K1, None, verify=False),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-7 * (hi - lo)},
        )
        if np.isfinite(res.fun) and res.fun < best:
            best, lam_best = float(res.fun), float(res.x)
    # The a-posteriori check of delay_margin, once, at the minimizer.
    _delay_margin(S, -lam_best * K1, None, verify=True)
    return best, lam_best

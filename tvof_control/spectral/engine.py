r"""The collocation + Newton engine for characteristic roots of delay systems (internal).

Chebyshev collocation of the infinitesimal generator (Breda, Maset and Vermiglio 2005, 2015)
gives candidate roots of :math:`\det(sI - A_0 - \sum_k A_k e^{-s\tau_k}) = 0`; Newton's
method on the exact characteristic equation refines them to rounding. The front-ends
(:mod:`~tvof_control.spectral.system`, :mod:`~tvof_control.spectral.observer`,
:mod:`~tvof_control.spectral.network`) call it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import DelayError, ShapeError, TVOFError, TVOFWarning

__all__ = ["SpectralError", "UnstableAtZeroDelayError", "SpectralAccuracyWarning"]


class SpectralError(TVOFError, ValueError):
    """A spectral computation got invalid data (non-finite matrices, a bad
    lambda range or delay grid)."""


class UnstableAtZeroDelayError(SpectralError):
    """:func:`delay_margin` needs a system that is stable at ``tau = 0``
    (``A0 + A1`` Hurwitz); this one is not."""


class SpectralAccuracyWarning(TVOFWarning):
    """A spectral result could not be confirmed to the advertised accuracy
    (collocation not converged at the largest resolution, or a margin that
    fails its a-posteriori check)."""


# Public at tvof_control.spectral: tracebacks, pickles and the docs name them there.
for _cls in (SpectralError, UnstableAtZeroDelayError, SpectralAccuracyWarning):
    _cls.__module__ = "tvof_control.spectral"
del _cls


# Newton acceptance: sigma_min(M(s)) <= _RESIDUAL_TOL * scale(s) (see _residual).
_RESIDUAL_TOL = 1e-11


# Candidates with -Re(s) tau beyond this are discarded (e^{s tau} underflows; see docstring).
_EXP_LIMIT = 700.0


_NEWTON_MAXIT = 40


# Newton steps below this (relative) size that stop shrinking are rounding noise (see _newton).
_NOISE_STEP = 1e-6


# Resolutions tried by the adaptive default: consecutive pairs must agree.
_ADAPTIVE_NODES = (12, 20, 32, 48, 64, 96, 128)


_AGREE_TOL = 1e-9
# Resolutions tried by the adaptive multi-delay collocation (matrices are (N+1) n wide).
_NET_NODES = (10, 16, 24, 32, 48, 64, 96)


# --------------------------------------------------------------------------- checks


def _check_matrices(A0, A1) -> tuple[np.ndarray, np.ndarray]:
    A0 = np.asarray(A0)
    A1 = np.asarray(A1)
    if A0.ndim == 0:
        A0 = A0.reshape(1, 1)
    if A1.ndim == 0:
        A1 = A1.reshape(1, 1)
    for name, A in (("A0", A0), ("A1", A1)):
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise ShapeError(f"{name} must be a non-empty square matrix, got shape {A.shape}")
        if not np.issubdtype(A.dtype, np.number):
            raise SpectralError(f"{name} must be numeric, got dtype {A.dtype}")
        if not np.all(np.isfinite(A)):
            raise SpectralError(f"{name} has non-finite entries")
    if A0.shape != A1.shape:
        raise ShapeError(f"A0 and A1 must have the same shape, got {A0.shape} and {A1.shape}")
    dtype = np.result_type(A0, A1, np.float64)
    A0 = A0.astype(dtype)
    A1 = A1.astype(dtype)
    # Entries below eps^2 times the data norm change nothing an eigensolver can see, but
    # their products underflow to subnormals, which makes LAPACK up to 100x slower.
    floor = np.finfo(float).eps ** 2 * max(np.abs(A0).max(), np.abs(A1).max())
    A0[np.abs(A0) < floor] = 0.0
    A1[np.abs(A1) < floor] = 0.0
    return A0, A1


def _check_tau(tau, name: str = "tau") -> float:
    try:
        if isinstance(tau, (str, bytes, bool, np.bool_, complex, np.complexfloating)):
            raise TypeError  # float() would read a string or the real part of nothing
        value = float(tau)
    except (TypeError, ValueError):
        raise DelayError(f"{name} must be a real scalar, got {tau!r}") from None
    if not np.isfinite(value) or value < 0.0:
        raise DelayError(f"{name} must be finite and >= 0, got {value}")
    return value


def _check_lambda_range(lambda_range) -> tuple[float, float]:
    try:
        if isinstance(lambda_range, (str, bytes)) or np.iscomplexobj(np.asarray(lambda_range)):
            raise TypeError
        lam = np.asarray(lambda_range, dtype=float).ravel()
    except (TypeError, ValueError):
        lam = np.full(1, np.nan)  # refused below, naming what was given
    if lam.size != 2 or not np.all(np.isfinite(lam)) or lam[0] > lam[1] or lam[0] < 0.0:
        raise SpectralError(
            "lambda_range must be (lambda_min, lambda_max) with 0 <= lambda_min <= lambda_max,"
            f" got {lambda_range!r}"
        )
    return float(lam[0]), float(lam[1])


def _frequency_scale(A0: np.ndarray, A1: np.ndarray, tau: float) -> float:
    """Natural size of the roots, used to make tolerances scale-invariant."""
    rho = np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2) + (1.0 / tau if tau > 0 else 0.0)
    return float(rho) if rho > 0 else 1.0


def _sort_roots(roots: np.ndarray) -> np.ndarray:
    roots = np.asarray(roots, dtype=complex)
    return roots[np.lexsort((-roots.imag, -roots.real))]


# ---------------------------------------------------------------- collocation


def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev extremal points x_j = cos(j pi / N), j = 0..N, and the
    differentiation matrix D (Trefethen, *Spectral Methods in MATLAB*, cheb.m)."""
    j = np.arange(N + 1)
    x = np.cos(np.pi * j / N)
    c = np.where((j == 0) | (j == N), 2.0, 1.0) * (-1.0) ** j
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))  # negative-sum trick: exact derivative of constants
    return x, D


def _delays(A: np.ndarray, tau: Any, several: bool) -> tuple[np.ndarray, np.ndarray]:
    """The delay terms in one layout, ``(As, taus)``: As (..., m, n, n), taus (..., m).

    The engine takes the delayed matrices in either of two layouts. One delay
    (``several=False``, the case m = 1): ``A`` (n, n) or one matrix per candidate
    (k, n, n), ``tau`` a number or one delay per candidate (k,). Several delays
    (``several=True``): ``A`` (m, n, n) and ``tau`` (m,), shared by every candidate.
    """
    if not several:
        return A[..., None, :, :], np.asarray(tau, dtype=float)[..., None]
    return A, np.asarray(tau, dtype=float)


def _weighted(c: np.ndarray, As: np.ndarray) -> np.ndarray:
    """sum_l c[k, l] As[(k,) l] for candidates k: (k, n, n). One delay is a product (the
    matrices may be one per candidate), several a contraction over the shared matrices."""
    if As.shape[-3] == 1:
        return c[:, 0, None, None] * As[..., 0, :, :]
    if As.ndim == 4:
        return np.einsum("kl,klij->kij", c, As)
    return np.einsum("kl,lij->kij", c, As)


def _generator_matrix(A0: np.ndarray, A: np.ndarray, tau: Any, N: int, *,
                      several: bool = False) -> np.ndarray:
    r"""Collocation matrix of the infinitesimal generator of x' = A0 x + sum_l A_l x(t - tau_l).

    On the mesh theta_j = tau_max (x_j - 1) / 2 (theta_0 = 0, theta_N = -tau_max) the
    generator phi -> phi' with domain condition phi'(0) = A0 phi(0) + sum_l A_l
    phi(-tau_l) becomes: block row 0 = [A0, 0, ..., 0] plus, for every delay, A_l times
    the value of the collocation polynomial at -tau_l (the Lagrange row ell_l; at
    -tau_max it is the last node, [0, ..., 0, A_l]); block rows 1..N = (2/tau_max) D[1:, :]
    (x) I_n (Breda, Maset & Vermiglio 2005, section 3, for several discrete delays).
    ``A`` and ``tau`` in either layout of :func:`_delays`: one delay (``tau`` a number,
    ``A`` (..., n, n) with leading batch dimensions: G is (..., (N+1)n, (N+1)n)), or
    ``several`` delays (``tau`` (m,), ``A`` (m, n, n)).
    """
    n = A0.shape[-1]
    x, D = _cheb(N)
    m = (N + 1) * n
    if not several:
        tmax = float(tau)
        batch = np.broadcast_shapes(A0.shape[:-2], A.shape[:-2])
        G = np.zeros(batch + (m, m), dtype=np.result_type(A0, A))
        G[..., :n, :n] = A0
        G[..., :n, N * n :] = A
    else:
        taus = np.asarray(tau, dtype=float)
        tmax = float(taus.max())
        G = np.zeros((m, m), dtype=np.result_type(A0, A))
        G[:n, :n] = A0
        for Al, t in zip(A, taus, strict=True):
            ell = _cheb_interpolation_row(x, 1.0 - 2.0 * t / tmax)
            G[:n, :] += np.kron(ell[None, :], Al)
    G[..., n:, :] = np.kron((2.0 / tmax) * D[1:, :], np.eye(n))
    return G


# --------------------------------------------------------------------- Newton


def _scaled_matrix(A0, A, tau, s, several=False):
    """M_hat(s) = w(s) Delta(s) = w (sI - A0) - sum_l v_l A_l, batched over s (k,), without
    overflow (``A``, ``tau`` in either layout of :func:`_delays`).

    w = e^{s tau_max} where Re s < 0, else 1, so that every factor v_l = w e^{-s tau_l}
    has modulus <= 1. Returns M_hat (k, n, n), P = sI - A0, w (k,), v (k, m),
    w'/w (k,), v_l'/v_l (k, m) and the delay terms ``(As, taus)``.
    """
    As, taus = _delays(A, tau, several)
    n = A0.shape[-1]
    tmax = taus.max(axis=-1)           # a number, or one per candidate (k,)
    scaled = s.real < 0
    w = np.exp(np.where(scaled, s * tmax, 0.0))
    expo = np.where(scaled[:, None], s[:, None] * (tmax[..., None] - taus),
                    -s[:, None] * taus)
    v = np.exp(expo)
    dw = np.where(scaled, tmax, 0.0)
    dv = dw[:, None] - taus
    P = s[:, None, None] * np.eye(n) - A0
    M = w[:, None, None] * P - _weighted(v, As)
    return M, P, w, v, dw, dv, As


def _log_derivatives(A0, A, tau, s, several=False):
    """t(s) = d/ds log det Delta(s) = tr(Delta^{-1} Delta') and
    t'(s) = tr(Delta^{-1} Delta'' - (Delta^{-1} Delta')^2), batched over s (k,).

    Computed on M_hat = w Delta (:func:`_scaled_matrix`): t = tr(M_hat^{-1} M_hat') - n w'/w,
    t' = tr(M_hat^{-1} M_hat'' - (M_hat^{-1} M_hat')^2) (w'/w = tau_max or 0 is constant).
    ``A``, ``tau`` in either layout of :func:`_delays` (one delay: ``A`` (k, n, n), one
    matrix per candidate). Returns t, tp (k,) and a mask of exactly singular Delta(s)
    (s is then a root to machine precision).
    """
    n = A0.shape[-1]
    eye = np.eye(n)
    M, P, w, v, dw, dv, As = _scaled_matrix(A0, A, tau, s, several)
    w3, dw3 = w[:, None, None], dw[:, None, None]
    M1 = w3 * (dw3 * P + eye) - _weighted(v * dv, As)
    M2 = w3 * (dw3**2 * P + 2 * dw3 * eye) - _weighted(v * dv**2, As)
    rhs = np.concatenate([M1, M2], axis=-1)
    try:
        X = np.linalg.solve(M, rhs)
        exact = np.zeros(s.shape, dtype=bool)
    except np.linalg.LinAlgError:
        # One exactly singular M (s is a root to the last bit, common for decoupled
        # blocks) fails the whole batch; LU gives det == 0 exactly for those.
        exact = np.linalg.det(M) == 0
        M[exact] = eye
        X = np.linalg.solve(M, rhs)
    Y = X[..., :n]
    Z = X[..., n:]
    t = np.trace(Y, axis1=-2, axis2=-1) - n * dw
    tp = np.trace(Z, axis1=-2, axis2=-1) - np.einsum("kij,kji->k", Y, Y)
    return t, tp, exact


def _residual(A0, A, tau, s, several=False):
    """Relative residual sigma_min(Delta(s)) / (|s| + |A0|_F + sum_l |A_l|_F |e^{-s tau_l}|),
    shape (k,); ``A``, ``tau`` in either layout of :func:`_delays`.

    Evaluated on M_hat = w Delta with the scale multiplied by |w| (the ratio is the same).
    """
    if s.size == 0:
        return np.zeros(0)
    M, _, w, v, _, _, As = _scaled_matrix(A0, A, tau, s, several)
    smin = np.linalg.svd(M, compute_uv=False)[..., -1]
    # Frobenius norms: cheaper than 2-norms and at most sqrt(n) larger.
    norms = np.linalg.norm(As, axis=(-2, -1))
    if As.shape[-3] == 1:
        delayed = np.abs(v[:, 0]) * norms[..., 0]
    elif As.ndim == 4:
        delayed = np.sum(np.abs(v) * norms, axis=-1)
    else:
        delayed = np.abs(v) @ norms
    scale = np.abs(w) * (np.abs(s) + np.linalg.norm(A0)) + delayed
    return smin / np.maximum(scale, np.finfo(float).tiny)


def _chunks(k: int, n: int) -> list[slice]:
    """Slices of k candidates of order n, each batch of solves within about 100 MB."""
    step = max(1, int(4_000_000 // max(3 * n * n, 1)))
    return [slice(a, min(a + step, k)) for a in range(0, k, step)]


def _stop_at_noise_floor(step, prev, idx, s, rho, done, residual, floored=None) -> None:
    """Newton's noise floor: end the iteration of the candidates ``idx`` whose step is small
    (<= _NOISE_STEP relative) and no longer shrinking (quadratic convergence at least halves
    it) at a point that already passes the acceptance test ``residual(j) <= _RESIDUAL_TOL``.

    At a defective (non-semisimple) multiple root s is determined only to about
    eps^(1/m) (a Jordan chain of length m); the steps then random-walk instead of
    shrinking, and without this test every such root costs _NEWTON_MAXIT iterations.
    Updates ``step`` (zeroed where stopped), ``prev`` (|step|), ``done`` and ``floored``
    (when given: True where stopped here) in place.
    """
    size = np.abs(step)
    floor = (size >= 0.5 * prev[idx]) & (size <= _NOISE_STEP * (np.abs(s[idx]) + rho))
    prev[idx] = size
    if np.any(floor):
        f = np.flatnonzero(floor)
        fin = f[residual(idx[f]) <= _RESIDUAL_TOL]
        step[fin] = 0.0
        done[idx[fin]] = True
        if floored is not None:
            floored[idx[fin]] = True


def _newton(A0, A, tau, s0, rho, floored=None, several=False):
    r"""Refine candidates s0 (k,) on det Delta(s) = 0, for one delay or several.

    ``A``, ``tau`` in either layout of :func:`_delays`: one delay with ``A`` (k, n, n),
    one matrix per candidate, and ``tau`` a number or one per candidate (k,); or
    ``several`` delays, ``tau`` (m,) and ``A`` (m, n, n) shared by the candidates.
    ``rho`` is a number or one scale per candidate (k,). Newton's method applied to g = f / f' with
    f = det Delta (Ralston-Rabinowitz), whose zeros are the zeros of f, all simple:

        s <- s + t(s) / t'(s),   t = tr(Delta^{-1} Delta'),
        t' = tr(Delta^{-1} Delta'') - tr((Delta^{-1} Delta')^2),

    with Delta' = I + sum_l tau_l A_l e^{-s tau_l}, Delta'' = -sum_l tau_l^2 A_l
    e^{-s tau_l}. It converges quadratically also at multiple roots (e.g. the
    structurally double roots of Kronecker-structured systems such as the paper's
    Example 2), where the plain step s <- s - 1/t(s) is only linear. Returns
    (s, accepted): a candidate is accepted iff its relative residual
    (:func:`_residual`) is <= _RESIDUAL_TOL. ``floored`` (bool (k,), optional) is set
    where the iteration ended at the noise floor of a defective multiple root
    (:func:`_stop_at_noise_floor`). The candidates go through the linear algebra in
    chunks (:func:`_chunks`).
    """
    s = np.array(s0, dtype=complex)
    n = A0.shape[-1]
    tmax = float(np.max(tau)) if several else np.asarray(tau, dtype=float)
    kw = {"several": True} if several else {}
    per_tau = not several and np.ndim(tau) > 0

    def part(j):  # the delayed matrices and delays of the candidates j
        return (A, tau) if several else (A[j], tau[j] if per_tau else tau)

    def rk(j):  # the scales of the candidates j
        return rho[j] if np.ndim(rho) else rho

    def residual(j):
        return np.concatenate([np.zeros(0)] + [_residual(A0, *part(j[sl]), s[j[sl]], **kw)
                                               for sl in _chunks(j.size, n)])

    with np.errstate(all="ignore"):
        alive = np.isfinite(s) & (-s.real * tmax < _EXP_LIMIT)
        done = np.zeros(s.shape, dtype=bool)
        prev = np.full(s.shape, np.inf)  # |step| of the previous iteration
        for _ in range(_NEWTON_MAXIT):
            idx = np.flatnonzero(alive & ~done)
            if idx.size == 0:
                break
            step = np.empty(idx.size, dtype=complex)
            for sl in _chunks(idx.size, n):
                t, tp, exact = _log_derivatives(A0, *part(idx[sl]), s[idx[sl]], **kw)
                step[sl] = np.where(exact, 0.0, t / tp)
            # A non-finite step means Delta(s) is numerically singular: stop and let the
            # residual test below decide whether s is a root.
            stuck = ~np.isfinite(step)
            step[stuck] = 0.0
            done[idx[stuck]] = True
            # a defective multiple root: rounding noise, not convergence (see the helper)
            _stop_at_noise_floor(step, prev, idx, s, rk(idx), done, residual, floored)
            s_new = s[idx] + step
            ok = (np.isfinite(s_new) & (-s_new.real * (tmax[idx] if per_tau else tmax)
                                        < _EXP_LIMIT) & (np.abs(s_new) < 1e12 * rk(idx)))
            alive[idx[~ok]] = False
            s[idx[ok]] = s_new[ok]
            small = ok & (np.abs(step) <= 1e-14 * (np.abs(s_new) + rk(idx)))
            done[idx[small]] = True
        accepted = np.zeros(s.shape, dtype=bool)
        idx = np.flatnonzero(alive)
        if idx.size:
            accepted[idx] = residual(idx) <= _RESIDUAL_TOL
    return s, accepted


def _refined_candidates(A0, A1, tau, N, rho):
    """Collocation eigenvalues and their Newton refinements, batched over A1.

    A1: (L, n, n). Returns mu (L, m) candidates, s (L, m) refined, accepted (L, m)
    with m = (N+1)n. Only trusted candidates are refined and, for real data, only
    those with Im >= 0 (the rest are conjugates); other entries are nan / False.
    """
    L, n, _ = A1.shape
    mu = np.linalg.eigvals(_generator_matrix(A0, A1, tau, N))
    real = not (np.iscomplexobj(A0) or np.iscomplexobj(A1))
    use = mu.imag >= 0 if real else np.ones(mu.shape, dtype=bool)
    # Degree-N collocation resolves e^{s theta} on [-tau, 0] only for |s| tau <~ 2N
    # (relative eigenvalue errors there <~ 1e-2; beyond, O(1) and spurious); the 2n
    # rightmost candidates are always tried (e.g. stiff modes A1 does not see).
    trusted = np.abs(mu) * tau <= 2 * N
    rightmost = np.argsort(-mu.real, axis=1)[:, : 2 * n]
    trusted[np.arange(L)[:, None], rightmost] = True
    use &= trusted
    li, ci = np.nonzero(use)
    s_ref, ok = _newton(A0, A1[li], tau, mu[li, ci], rho)
    s = np.full(mu.shape, np.nan, dtype=complex)
    accepted = np.zeros(mu.shape, dtype=bool)
    s[li, ci] = s_ref
    accepted[li, ci] = ok
    if real:
        # Newton may cross the real axis: keep refined roots in the upper half-plane.
        s = np.where(use & (s.imag < 0), s.conj(), s)
    return mu, s, accepted


def _multiplicity(A0, A, tau, root, rho, several=False) -> int:
    """Estimate the multiplicity m of a root from t(s) ~ m / (s - root) near it:
    m = t^2 / (-t') evaluated at root + h, |h| = 1e-5 (|root| + rho). One delay: ``A``
    (n, n); ``several``: ``A`` (m, n, n) with ``tau`` (m,)."""
    h = 1e-5 * (abs(root) + rho) * np.exp(1j * np.pi / 5)
    with np.errstate(all="ignore"):
        if several:
            t, tp, _ = _log_derivatives(A0, A, tau, np.array([root + h]), several=True)
        else:
            t, tp, _ = _log_derivatives(A0, A[None], tau, np.array([root + h]))
        m = (t[0] ** 2 / -tp[0]).real
    return int(max(1, round(m))) if np.isfinite(m) else 1


def _collect(A0, A1, tau, mu, s, accepted, rho, real) -> np.ndarray:
    """Merge refined candidates into a multiset of roots.

    Candidates converging to the same root (within 1e-8 (|s| + rho)) are one
    cluster; the cluster is kept min(#candidates, multiplicity) times, where the
    multiplicity is estimated by :func:`_multiplicity`. This removes duplicates
    that come from an inaccurate collocation eigenvalue falling onto a
    neighbouring root while keeping genuine multiple roots. For real data the
    refined upper half-plane is mirrored to keep exact conjugate symmetry.
    """
    return _merge_roots(s[accepted], mu[accepted], rho, real,
                        lambda r: _multiplicity(A0, A1, tau, r, rho))


def _merge_roots(roots: np.ndarray, cand: np.ndarray, rho: float, real: bool,
                 multiplicity: Callable[[complex], int]) -> np.ndarray:
    """Refined roots (from the candidates ``cand``) as a multiset: clusters within
    1e-8 (|s| + rho) kept min(#candidates, ``multiplicity(root)``) times; for real data
    roots near the axis made real and the upper half-plane mirrored."""
    if roots.size == 0:
        return np.zeros(0, dtype=complex)
    weights = np.ones(roots.size, dtype=int)
    if real:
        near_axis = np.abs(roots.imag) <= 1e-9 * (np.abs(roots) + rho)
        roots = np.where(near_axis, roots.real + 0j, roots)
        # A real root reached from a complex candidate (a split multiple real root)
        # stands for that candidate and its unrefined conjugate.
        weights[near_axis & (cand.imag > 0)] = 2
    order = np.lexsort((-roots.imag, -roots.real))
    roots, weights = roots[order], weights[order]
    reps: list[complex] = []
    counts: list[int] = []
    for r, w in zip(roots, weights, strict=True):
        tol = 1e-8 * (abs(r) + rho)
        for k, q in enumerate(reps):
            if abs(r - q) <= tol:
                counts[k] += w
                break
        else:
            reps.append(complex(r))
            counts.append(int(w))
    out: list[complex] = []
    for r, c in zip(reps, counts, strict=True):
        copies = c if c == 1 else min(c, multiplicity(r))
        out.extend([r] * copies)
        if real and r.imag != 0:
            out.extend([r.conjugate()] * copies)
    return _sort_roots(np.array(out))


def _agree(coarse: np.ndarray, fine: np.ndarray, k: int, rho: float) -> bool:
    """The rightmost k roots of each set appear in the other (to _AGREE_TOL)."""
    if coarse.size == 0 or fine.size == 0:
        return coarse.size == fine.size
    for a, b in ((coarse, fine), (fine, coarse)):
        head = a[: min(k, a.size)]
        dist = np.min(np.abs(head[:, None] - b[None, :]), axis=1)
        if np.any(dist > _AGREE_TOL * (np.abs(head) + rho)):
            return False
    return True


def _roots_fixed(A0, A, tau, N, rho, real, several=False):
    """Collocation candidates at resolution N, Newton-refined and merged into a multiset;
    one delay (``A`` (n, n)) or ``several`` (``A`` (m, n, n), ``tau`` (m,))."""
    if not several:
        mu, s, accepted = _refined_candidates(A0, A[None], tau, N, rho)
        return _collect(A0, A, tau, mu[0], s[0], accepted[0], rho, real)
    n = A0.shape[0]
    mu = np.linalg.eigvals(_generator_matrix(A0, A, tau, N, several=True))
    use = mu.imag >= 0 if real else np.ones(mu.shape, dtype=bool)
    trusted = np.abs(mu) * float(np.max(tau)) <= 2 * N
    trusted[np.argsort(-mu.real)[: 2 * n]] = True
    use &= trusted
    cand = mu[use]
    s, ok = _newton(A0, A, tau, cand, rho, several=True)
    if real:
        s = np.where(s.imag < 0, s.conj(), s)
    return _merge_roots(s[ok], cand[ok], rho, real,
                        lambda r: _multiplicity(A0, A, tau, r, rho, several=True))


# ------------------------------------------------------------- network checks


def _dense(M, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    if hasattr(M, "toarray"):  # scipy.sparse
        M = M.toarray()
    M = np.asarray(M)
    if not np.issubdtype(M.dtype, np.number):
        raise SpectralError(f"{name} must be numeric, got dtype {M.dtype}")
    M = M.astype(np.result_type(M, np.float64))
    if shape is not None and M.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise SpectralError(f"{name} has non-finite entries")
    return M


# ----------------------------------------------- multi-delay collocation (BMV)


def _cheb_interpolation_row(x: np.ndarray, x0: float) -> np.ndarray:
    """Lagrange basis polynomials on the Chebyshev extremal points x evaluated at x0
    (barycentric formula, weights (-1)^j halved at the ends; Berrut & Trefethen 2004)."""
    diff = x0 - x
    hit = np.flatnonzero(np.abs(diff) <= 4 * np.finfo(float).eps)
    if hit.size:
        row = np.zeros(x.size)
        row[hit[0]] = 1.0
        return row
    w = (-1.0) ** np.arange(x.size)
    w[0] *= 0.5
    w[-1] *= 0.5
    t = w / diff
    return t / t.sum()


def _md_scale(A0, As, taus) -> float:
    rho = np.linalg.norm(A0, 2) + sum(np.linalg.norm(A, 2) for A in As)
    tmax = float(taus.max()) if taus.size else 0.0
    rho += 1.0 / tmax if tmax > 0 else 0.0
    return float(rho) if rho > 0 else 1.0


def _md_roots(A0, As, taus, n_nodes, k_agree):
    """Roots of x' = A0 x + sum A_l x(t - tau_l) (all tau_l > 0): adaptive resolution.

    Returns (roots, N used, converged)."""
    rho = _md_scale(A0, As, taus)
    real = not (np.iscomplexobj(A0) or np.iscomplexobj(As))
    if n_nodes is not None:
        return (_roots_fixed(A0, As, taus, int(n_nodes), rho, real, several=True),
                int(n_nodes), True)
    roots = _roots_fixed(A0, As, taus, _NET_NODES[0], rho, real, several=True)
    for N in _NET_NODES[1:]:
        finer = _roots_fixed(A0, As, taus, N, rho, real, several=True)
        same = _agree(roots, finer, k_agree, rho)
        roots = finer
        if same:
            return roots, N, True
    return roots, _NET_NODES[-1], False


def _fold_zero_delays(A0, As, taus):
    """Move the groups with tau = 0 into A0 and drop zero matrices."""
    A0 = A0 + sum((A for A, t in zip(As, taus, strict=True) if t == 0.0), np.zeros_like(A0))
    keep = [l for l, t in enumerate(taus) if t > 0.0 and np.any(As[l])]
    return A0, As[keep], taus[keep]


def _check_multi(A0, A_delayed, taus):
    A0 = np.asarray(A0)
    if A0.ndim == 0:
        A0 = A0.reshape(1, 1)
    n = A0.shape[0] if A0.ndim == 2 else 0
    if A0.ndim != 2 or A0.shape != (n, n) or n == 0:
        raise ShapeError(f"A0 must be a non-empty square matrix, got shape {A0.shape}")
    As = [np.asarray(A).reshape(1, 1) if np.ndim(A) == 0 else np.asarray(A) for A in A_delayed]
    if not As:
        raise ShapeError("A_delayed is empty: give one (n, n) matrix per delay")
    for l, A in enumerate(As):
        if A.shape != (n, n):
            raise ShapeError(f"A_delayed[{l}] must be {n} x {n}, got shape {A.shape}")
    dtype = np.result_type(A0, *As, np.float64)
    A0 = A0.astype(dtype)
    As = np.stack([A.astype(dtype) for A in As])
    if not (np.all(np.isfinite(A0)) and np.all(np.isfinite(As))):
        raise SpectralError("A0 / A_delayed have non-finite entries")
    tv = np.atleast_1d(np.asarray(taus, dtype=float)).ravel()
    if tv.size != As.shape[0]:
        raise ShapeError(f"taus must hold one delay per matrix ({As.shape[0]}), got {tv.size}")
    tv = np.array([_check_tau(t, f"taus[{l}]") for l, t in enumerate(tv)])
    return A0, As, tv

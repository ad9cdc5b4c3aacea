"""Followers and leaders: python-control ``StateSpace`` objects, validated.

Follower i (paper eq. (1), :doc:`/theory/model`)::

    x_i' = A_i x_i + B_i u_i,   y_i = C_i x_i,   x_i in R^{n_i}, u_i in R^{m_i}, y_i in R^p

Leader k (paper eq. (2)), all leaders sharing S and U::

    z_k' = S z_k,   y_k = U z_k,   z_k in R^q

This module turns user input into validated, read-only matrices and holds the
linear-algebra tests the assumptions need (rank, and scale-invariant stabilizability and
detectability tests that report their margin), so that every message names the agent and
the matrix at fault.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import math
import re
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..errors import AgentError, ShapeError, TVOFError

_AUTO_NAME = re.compile(r"sys\[\d+\]")

__all__ = [
    "FollowerData",
    "LeaderData",
    "ModeTest",
    "RANK_RTOL",
    "agent_label",
    "agent_numbers",
    "as_follower",
    "as_leader",
    "controllability_test",
    "numerical_rank",
    "observability_test",
    "uncontrollable_modes",
    "unobservable_modes",
]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _finite(a: np.ndarray, what: str) -> None:
    if not np.isfinite(a).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ShapeError(f"{what} contains NaN or infinite entries (first at index "
                         f"{bad if len(bad) != 1 else bad[0]}: {a[bad]}); every entry must be "
                         "a finite real number")


def _real_matrix(M: Any, what: str) -> np.ndarray:
    """``M`` as a real float array; complex entries with a non-zero imaginary part are refused
    (numpy would drop them with only a ComplexWarning)."""
    if type(M) is np.ndarray and M.dtype == np.float64:  # the common case, as is
        return M
    a = np.asarray(M)
    if np.iscomplexobj(a):
        if np.any(a.imag != 0):
            raise ShapeError(f"{what} has complex entries; the model is real (give real "
                             "matrices, e.g. a real modal form for complex eigenvalues)")
        a = a.real
    return np.asarray(a, dtype=float)


def numerical_rank(M: np.ndarray, rtol: float | None = None) -> int:
    """Rank of ``M`` from its singular values.

    A singular value counts when it exceeds ``rtol * max(shape) * s_max`` with
    ``rtol`` defaulting to machine epsilon (numpy's ``matrix_rank`` rule), and an
    all-zero or empty matrix has rank 0.

    Parameters
    ----------
    M : array_like, shape (r, c)
    rtol : float, optional
        Relative threshold (default machine epsilon).

    Returns
    -------
    int

    Examples
    --------
    >>> numerical_rank([[1.0, 2.0], [2.0, 4.0]]), numerical_rank(np.diag([1.0, 1e-20]))
    (1, 1)
    >>> numerical_rank(np.zeros((2, 3))), numerical_rank(np.diag([1.0, 1e-20]), rtol=1e-30)
    (0, 2)
    """
    M = np.atleast_2d(np.asarray(M))
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    if s[0] == 0.0:
        return 0
    eps = np.finfo(float).eps if rtol is None else rtol
    return int(np.sum(s > eps * max(M.shape) * s[0]))


# -- scale-invariant controllability ----------------------------------------------------------
#
# PBH with an absolute-scale threshold is not invariant under a change of state units: the
# controllable double integrator in the coordinates T = diag(1e4, 1e-4),
# A = [[0, 1e8], [0, 0]], B = [[0], [1e-4]], has sigma_min[A - 0 I, B] = 1e-4 = 1e-12 ||A||.
# The test below is invariant under diagonal scaling of the states and the inputs and under
# orthogonal changes of coordinates: (1) balance [[A, B], [0, 0]] by an exact diagonal
# similarity (powers of 2, LAPACK gebal via scipy), (2) reduce the balanced pair to the
# orthogonal controllability staircase (upper block Hessenberg form, Householder
# reflections), deciding each rank with the threshold rtol * ||[A_b, B_b]||_F, (3) the
# eigenvalues of the block left over are the uncontrollable modes. The margin reported is
# the PBH distance at the unstable eigenvalues, sigma_n([A_b - s I, B_b]) / ||[A_b, B_b]||_2:
# the relative size of the smallest perturbation of the balanced pair that makes s an
# uncontrollable mode. See :doc:`/theory/model`.

#: Default relative rank threshold of the staircase.
RANK_RTOL = 1e-9
# A mode counts as unstable when Re s >= -_RE_TOL * ||A_b||_F (scale-relative).
_RE_TOL = 1e-9


@dataclass(frozen=True)
class ModeTest:
    """Result of a scale-invariant controllability or observability test.

    Attributes
    ----------
    kind : str
        ``"controllability"`` of (A, B) or ``"observability"`` of (C, A).
    n : int
        State dimension.
    rank : int
        Dimension of the controllable (observable) subspace found by the staircase.
    modes : tuple of complex
        Eigenvalues of the uncontrollable (unobservable) part, all of them.
    defects : tuple of complex
        Those with ``Re s >= 0`` (up to a relative 1e-9): non-empty means (A, B) is not
        stabilizable ((C, A) not detectable).
    margin : float
        Smallest relative PBH distance over the unstable eigenvalues of A, in balanced
        coordinates (``inf`` when A has no unstable eigenvalue); ~0 for a defect.
    threshold : float
        The relative rank threshold used.
    mode_scale : float
        The size of A the test worked at (Frobenius norm of the balanced A, in the units
        of the given A): eigenvalues closer than 1e-8 of it count as one mode.

    Examples
    --------
    The double integrator seen through its velocity: the position is not observable,
    and its mode s = 0 is not stable, so (C, A) is not even detectable:

    >>> T = observability_test([[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0]])
    >>> T
    <ModeTest observability: NOT detectable at 0, rank 1/2, margin 0>
    >>> T.complete, T.ok, T.defects
    (False, False, (0j,))
    >>> observability_test([[0.0, 1.0], [0.0, 0.0]], [[1.0, 0.0]]).ok
    True
    """

    kind: str
    n: int
    rank: int
    modes: tuple[complex, ...]
    defects: tuple[complex, ...]
    margin: float
    threshold: float
    mode_scale: float = field(default=1.0, repr=False, compare=False)

    @property
    def complete(self) -> bool:
        """Controllable (observable): no uncontrollable (unobservable) mode at all."""
        return self.rank == self.n

    @property
    def ok(self) -> bool:
        """Stabilizable (detectable): no uncontrollable (unobservable) mode with Re >= 0."""
        return not self.defects

    def __repr__(self) -> str:
        what = {"controllability": ("controllable", "stabilizable"),
                "observability": ("observable", "detectable")}[self.kind]
        state = what[0] if self.complete else (what[1] if self.ok else f"NOT {what[1]}")
        extra = "" if not self.defects else " at " + ", ".join(fmt_complex(s)
                                                              for s in self.defects)
        return (f"<ModeTest {self.kind}: {state}{extra}, rank {self.rank}/{self.n}, "
                f"margin {self.margin:.3g}>")


def _balance_pair(A: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D^-1 A D, D^-1 X E)`` with D and E diagonal: states and inputs rescaled.

    D balances ``[[A, X E], [0, 0]]`` (LAPACK dgebal, powers of 2, no rounding);
    E scales each column of ``D^-1 X`` to the typical column norm of ``D^-1 A D``, so that
    neither the units of the inputs nor an overall factor of D (which leaves A unchanged)
    affect the result. The two alternate until D no longer changes (a few rounds).
    """
    from scipy.linalg.lapack import dgebal

    n, m = X.shape
    Ab, Xb = A.copy(), X.copy()
    M = np.zeros((n + m, n + m))
    for _ in range(_BALANCE_ROUNDS):
        norms = np.linalg.norm(Xb, axis=0)
        target = float(np.linalg.norm(Ab)) / np.sqrt(n) or 1.0
        Xb = Xb * np.where(norms > 0, target / np.where(norms > 0, norms, 1.0), 1.0)
        M[:n, :n], M[:n, n:] = Ab, Xb
        Mb, _, _, scale, info = dgebal(M, scale=1, permute=0)
        if info != 0:  # pragma: no cover - only for an invalid argument
            raise np.linalg.LinAlgError(f"LAPACK dgebal failed (info = {info})")
        Ab, Xb = Mb[:n, :n].copy(), Mb[:n, n:] / scale[n:]
        if np.all(scale[:n] == 1.0):
            break
    return Ab, Xb


# Rounds of state balancing and input normalization (they usually settle in 2 or 3).
_BALANCE_ROUNDS = 8


def _staircase(A: np.ndarray, B: np.ndarray, tol: float) -> tuple[int, np.ndarray]:
    """Orthogonal controllability staircase of (A, B): ``(n_c, A_u)``.

    ``Q^T A Q = [[A_c, *], [0, A_u]]`` with (A_c, B_c) controllable; ``A_u`` (the last
    ``n - n_c`` rows and columns) holds the uncontrollable modes. Each rank is decided
    on the singular values of the current block against ``tol``; the transformation is
    a product of Householder reflections, O(n^3) in all.
    """
    A = np.array(A, dtype=float, copy=True)
    n = A.shape[0]
    k, Z = 0, np.asarray(B, dtype=float)
    while k < n and Z.size:
        U, s, _ = np.linalg.svd(Z, full_matrices=False)
        rho = int(np.sum(s > tol))
        if rho == 0:
            break
        W = U[:, :rho].copy()  # orthonormal basis of the numerically controllable directions
        for j in range(rho):
            x = W[j:, j]
            nx = float(np.linalg.norm(x))
            v = x.copy()
            v[0] += np.copysign(nx, x[0]) if x[0] != 0 else nx
            vv = float(v @ v)
            if vv == 0.0:
                continue
            r0 = k + j
            # H = I - 2 v v^T / (v^T v) on rows / columns r0:, applied from both sides.
            A[r0:, :] -= np.outer(v, (2.0 / vv) * (v @ A[r0:, :]))
            A[:, r0:] -= np.outer(A[:, r0:] @ v, (2.0 / vv) * v)
            W[j:, j:] -= np.outer(v, (2.0 / vv) * (v @ W[j:, j:]))
        Z = A[k + rho:, k:k + rho]
        k += rho
    return k, A[k:, k:]


def _exponent(M: np.ndarray) -> int:
    """e with ``2**e <= max|M| < 2**(e+1)`` (0 for a zero or empty M); exact, no overflow."""
    top = float(np.max(np.abs(M))) if M.size else 0.0
    return int(np.frexp(top)[1]) - 1 if top > 0 else 0


def _unit_columns(X: np.ndarray) -> np.ndarray:
    """X with every non-zero column scaled by a power of 2 to a largest entry in [1, 2).

    Exact (no rounding), and neither overflows nor underflows for any finite X, unlike
    dividing by a 2-norm (whose squares overflow beyond ~1e154 and vanish below ~1e-154).
    """
    if not X.size:
        return X.copy()
    top = np.max(np.abs(X), axis=0)
    e = np.where(top > 0, np.frexp(top)[1] - 1, 0)
    return np.ldexp(X, -e[None, :])


def _safe_norm(M: np.ndarray) -> float:
    """Frobenius norm of M without overflow or underflow of the squares (inf only when the
    norm itself exceeds the floating-point range)."""
    e = _exponent(M)
    with np.errstate(over="ignore"):
        return float(np.ldexp(np.linalg.norm(np.ldexp(M, -e)), e))


def _check_range(M: np.ndarray, what: str) -> None:
    """Refuse a finite matrix whose norm overflows (its eigenvalues may not be representable)."""
    if not math.isfinite(_safe_norm(M)):
        raise ShapeError(f"{what} is too large for floating point: its norm exceeds "
                         f"{np.finfo(float).max:.3g} (largest entry {np.max(np.abs(M)):.3g}); "
                         "express the model in other units (rescale the states)")


def _mode_test(A: np.ndarray, X: np.ndarray, kind: str, rtol: float,
               with_margin: bool) -> ModeTest:
    """The test of (A, X) for controllability; observability is passed transposed.

    Every decision of the test is invariant under ``(A, X) -> (c A, c X)`` and
    ``X -> X E``, so both are normalized first, exactly (powers of 2): A to a largest
    entry in [1/2, 1) and every column of X likewise. Entries of any finite size
    (1e300, 1e-300) then give the answer of the same pair in reasonable units, the
    modes scaled back by the same power of 2.
    """
    n = A.shape[0]
    if n == 0:
        return ModeTest(kind, 0, 0, (), (), float("inf"), rtol)
    e = _exponent(A)
    Ab, Xb = _balance_pair(np.ldexp(A, -e), _unit_columns(X))
    scale = float(np.linalg.norm(np.hstack([Ab, Xb])))
    if scale == 0.0:  # A = 0 and X = 0: nothing is controllable, every mode sits at 0
        modes = tuple(complex(0.0) for _ in range(n))
        return ModeTest(kind, n, 0, modes, modes[:1], 0.0, rtol)
    rank, Au = _staircase(Ab, Xb, rtol * scale)
    modes = np.linalg.eigvals(Au) if Au.size else np.zeros(0, dtype=complex)
    a_scale = float(np.linalg.norm(Ab))
    unstable = _unique_complex([complex(s) for s in modes if s.real >= -_RE_TOL * a_scale],
                               scale=a_scale)
    margin = _pbh_margin(Ab, Xb, a_scale) if with_margin else float("inf")

    def back(s: complex) -> complex:  # the eigenvalue of the given A
        return complex(np.ldexp(s.real, e), np.ldexp(s.imag, e))
    with np.errstate(over="ignore"):  # the norm of A is representable (_check_range)
        mode_scale = min(float(np.ldexp(a_scale, e)), float(np.finfo(float).max))
    return ModeTest(kind, n, rank, tuple(back(s) for s in modes),
                    tuple(back(s) for s in unstable), margin, rtol, mode_scale)


def _pbh_margin(Ab: np.ndarray, Xb: np.ndarray, a_scale: float) -> float:
    """min over unstable eigenvalues s of sigma_n([Ab - s I, Xb]) / ||[Ab, Xb]||_2.

    Every unstable eigenvalue is evaluated when that costs at most ~1e8 flops; beyond, the
    :data:`_MARGIN_EVALS` ones with the smallest modal input gain ``|w^H Xb| / |w|`` (w a
    left eigenvector; an upper bound of the PBH distance at s) are.
    """
    from scipy.linalg import eig

    n = Ab.shape[0]
    vals, left = eig(Ab, left=True, right=False)
    keep = vals.real >= -_RE_TOL * a_scale
    if not keep.any():
        return float("inf")
    vals, left = vals[keep], left[:, keep]
    budget = max(_MARGIN_EVALS, int(1e8 // max(1, n) ** 3))
    if vals.size > budget:
        gain = np.linalg.norm(left.conj().T @ Xb, axis=1) / np.linalg.norm(left, axis=0)
        vals = vals[np.argsort(gain)[:budget]]
    two_norm = float(np.linalg.norm(np.hstack([Ab, Xb]), 2))
    margin = float("inf")
    for s in _unique_complex([complex(v) for v in vals], scale=a_scale):
        P = np.hstack([Ab - s * np.eye(n), Xb])
        margin = min(margin, float(np.linalg.svd(P, compute_uv=False)[n - 1]) / two_norm)
    return margin


_MARGIN_EVALS = 8


def _unique_complex(values: Sequence[complex], tol: float = 1e-8, *,
                    scale: float = 1.0) -> list[complex]:
    """``values`` without near-repeats: closer than ``tol * max(scale, |w|)`` to an earlier
    w. ``scale`` is the size of the matrix they are eigenvalues of (the default 1 suits a
    matrix of norm about 1; a relative scale keeps the decision unit-independent)."""
    out: list[complex] = []
    for v in values:
        if all(abs(v - w) > tol * max(scale, abs(w)) for w in out):
            out.append(v)
    return out


def _pair(A: Any, X: Any, names: str, x_rows: bool) -> tuple[np.ndarray, np.ndarray]:
    A = np.atleast_2d(_real_matrix(A, f"matrix {names[0]}"))
    X = np.atleast_2d(_real_matrix(X, f"matrix {names[1]}"))
    n = A.shape[0]
    if A.shape != (n, n) or (X.shape[1] if x_rows else X.shape[0]) != n:
        raise ShapeError(f"{names[0]} must be n x n and {names[1]} must have n = {n} "
                         f"{'columns' if x_rows else 'rows'}; got {A.shape} and {X.shape}")
    _finite(A, f"matrix {names[0]}")
    _finite(X, f"matrix {names[1]}")
    _check_range(A, f"matrix {names[0]}")
    return A, X


def controllability_test(A: Any, B: Any, *, rtol: float = RANK_RTOL) -> ModeTest:
    """Scale-invariant controllability and stabilizability test of (A, B), with its margin.

    (A, B) is balanced by an exact diagonal similarity of the states and a scaling of the
    inputs, reduced to the orthogonal staircase form with the relative rank threshold
    ``rtol``, and the eigenvalues of the uncontrollable block are the uncontrollable
    modes. The decision does not change when the states or the inputs are rescaled
    (``A -> D A D^-1``, ``B -> D B E``) or the states rotated. The margin is
    ``min sigma_n([A_b - s I, B_b]) / ||[A_b, B_b]||_2`` over the eigenvalues s of A with
    Re s >= 0, in the balanced coordinates (B's columns scaled to the typical column norm
    of A): the relative size of the smallest perturbation that makes such an s an
    uncontrollable mode. It is exactly invariant under input scaling and, balancing being
    done in powers of 2 by an iterative method, invariant under state scaling up to a
    small factor (at most about 4 in the tests).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    rtol : float
        Relative rank threshold (default :data:`RANK_RTOL`).

    Returns
    -------
    ModeTest

    Raises
    ------
    ShapeError
        Wrong shapes, complex or non-finite entries.

    Examples
    --------
    >>> T = controllability_test([[0, 1e8], [0, 0]], [[0], [1e-4]])
    >>> T.complete, T.ok, round(T.margin, 4)    # the same as for [[0, 1], [0, 0]], [[0], [1]]
    (True, True, 0.7071)
    """
    A, B = _pair(A, B, "AB", x_rows=False)
    return _mode_test(A, B, "controllability", _check_rtol(rtol), with_margin=True)


def observability_test(A: Any, C: Any, *, rtol: float = RANK_RTOL) -> ModeTest:
    """Scale-invariant observability and detectability test of (C, A), with its margin.

    The controllability test of the dual pair (A^T, C^T); see
    :func:`controllability_test`: the unobservable modes are the eigenvalues s of A
    with ``rank [A - sI; C] < n``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    rtol : float
        Relative rank threshold (default :data:`RANK_RTOL`).

    Returns
    -------
    ModeTest

    Raises
    ------
    ShapeError
        Wrong shapes, complex or non-finite entries, or ``rtol`` outside (0, 1).

    Examples
    --------
    Position measured: observable, whatever the units (here meters and micrometers):

    >>> T = observability_test([[0.0, 1e6], [0.0, 0.0]], [[1.0, 0.0]])
    >>> T.complete, T.ok, round(T.margin, 4)
    (True, True, 0.7071)
    """
    A, C = _pair(A, C, "AC", x_rows=True)
    return _mode_test(A.T, C.T, "observability", _check_rtol(rtol), with_margin=True)


def _check_rtol(rtol: Any) -> float:
    try:
        r = float(rtol)
    except (TypeError, ValueError):
        raise ShapeError(f"rtol must be a number in (0, 1), got {rtol!r}") from None
    if not 0.0 < r < 1.0:
        raise ShapeError(f"rtol must be a number in (0, 1), got {rtol!r}")
    return r


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, *, unstable_only: bool = True,
                         rtol: float = RANK_RTOL) -> list[complex]:
    """Uncontrollable modes of (A, B): eigenvalues s of A with ``rank [A - sI, B] < n``.

    Decided by the scale-invariant staircase test of :func:`controllability_test`. With
    ``unstable_only=True`` (the default) only modes with Re s >= 0 are returned, so an
    empty list means (A, B) is stabilizable.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    unstable_only : bool, default True
    rtol : float
        Relative rank threshold (default :data:`RANK_RTOL`).

    Returns
    -------
    list of complex

    Raises
    ------
    ShapeError
        Wrong shapes, complex or non-finite entries, or ``rtol`` outside (0, 1).

    Examples
    --------
    >>> A = [[1.0, 0.0], [0.0, -2.0]]
    >>> uncontrollable_modes(A, [[1.0], [0.0]])             # only the stable mode is lost
    []
    >>> uncontrollable_modes(A, [[1.0], [0.0]], unstable_only=False)
    [(-2+0j)]
    >>> uncontrollable_modes(A, [[0.0], [1.0]])             # the unstable one: not stabilizable
    [(1+0j)]
    """
    A, B = _pair(A, B, "AB", x_rows=False)
    t = _mode_test(A, B, "controllability", _check_rtol(rtol), with_margin=False)
    return list(t.defects) if unstable_only else _unique_complex(list(t.modes),
                                                                 scale=t.mode_scale)


def unobservable_modes(A: np.ndarray, C: np.ndarray, *, unstable_only: bool = True,
                       rtol: float = RANK_RTOL) -> list[complex]:
    """Unobservable modes of (C, A): eigenvalues s of A with ``rank [A - sI; C] < n``.

    With ``unstable_only=True`` an empty list means (C, A) is detectable; with
    ``unstable_only=False`` it means (C, A) is observable.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    unstable_only : bool, default True
    rtol : float
        Relative rank threshold (default :data:`RANK_RTOL`).

    Returns
    -------
    list of complex

    Raises
    ------
    ShapeError
        Wrong shapes, complex or non-finite entries, or ``rtol`` outside (0, 1).

    Examples
    --------
    >>> unobservable_modes([[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0]])
    [0j]
    >>> unobservable_modes([[-1.0, 0.0], [0.0, 2.0]], [[0.0, 1.0]], unstable_only=False)
    [(-1+0j)]
    """
    A, C = _pair(A, C, "AC", x_rows=True)
    t = _mode_test(A.T, C.T, "observability", _check_rtol(rtol), with_margin=False)
    return list(t.defects) if unstable_only else _unique_complex(list(t.modes),
                                                                 scale=t.mode_scale)


def _as_statespace(sys: Any, what: str) -> ct.StateSpace:
    if isinstance(sys, ct.StateSpace):
        return sys
    if isinstance(sys, (tuple, list)) and len(sys) in (3, 4):
        A, B, C = (np.atleast_2d(_real_matrix(m, f"{what}: matrix {nm}"))
                   for m, nm in zip(sys[:3], "ABC", strict=True))
        try:
            D = (np.zeros((C.shape[0], B.shape[1])) if len(sys) == 3
                 else np.atleast_2d(_real_matrix(sys[3], f"{what}: matrix D")))
            return ct.ss(A, B, C, D)
        except (ValueError, TypeError, IndexError) as exc:
            raise ShapeError(
                f"{what}: cannot build a StateSpace from (A, B, C[, D]): {exc}") from exc
    raise ShapeError(
        f"{what} must be a python-control StateSpace (ct.ss(A, B, C, D)) or a tuple (A, B, C), "
        f"got {type(sys).__name__}"
    )


def agent_label(kind: str, index: int, name: str | None = None, *, offset: int = 0) -> str:
    """How every text meant for people names an agent: 1-based number and name.

    The API counts from 0 (follower ``i`` is ``x0[i]``, ``design.K2[i]``); reports,
    figures and error messages number the agents as the paper does, followers 1..N and
    leaders N+1..N+M, and add the name the user gave (not python-control's automatic
    ``sys[k]``). ``offset`` is the number of agents before this kind: 0 for followers,
    N for leaders.

    Parameters
    ----------
    kind : str
        ``"follower"`` or ``"leader"`` (any word: it is written as given).
    index : int
        0-based API index within its kind.
    name : str, optional
        The agent's name; None, empty or ``"sys[k]"`` writes none.
    offset : int, default 0

    Returns
    -------
    str

    Examples
    --------
    >>> agent_label("follower", 0, "di0"), agent_label("follower", 3)
    ("follower 1 ('di0')", 'follower 4')
    >>> agent_label("leader", 0, "leader5", offset=4)   # Example 1: N = 4
    "leader 5 ('leader5')"
    """
    number = int(offset) + int(index) + 1
    if name and not _AUTO_NAME.fullmatch(str(name)):
        return f"{kind} {number} ({str(name)!r})"
    return f"{kind} {number}"


def agent_numbers(indices: Any, *, offset: int = 0) -> str:
    """A list of agents in a message: their 1-based numbers (:func:`agent_label`), "1, 3".

    Parameters
    ----------
    indices : iterable of int
        0-based API indices.
    offset : int, default 0
        N for leaders.

    Returns
    -------
    str

    Examples
    --------
    >>> agent_numbers([0, 2]), agent_numbers([1], offset=4)
    ('1, 3', '6')
    """
    return ", ".join(str(int(offset) + int(i) + 1) for i in indices)


def _label(kind: str, index: int, sys: ct.StateSpace, offset: int = 0) -> str:
    return agent_label(kind, index, getattr(sys, "name", "") or None, offset=offset)


def _check_continuous(sys: ct.StateSpace, label: str) -> None:
    dt = getattr(sys, "dt", 0)
    if dt not in (0, None):
        raise AgentError(
            f"{label} is a discrete-time system (dt={dt}); the model is continuous-time")


@dataclass(frozen=True, slots=True)   # N of them: no per-instance dict
class FollowerData:
    """Validated matrices of one follower (read-only arrays).

    Attributes
    ----------
    index : int
        0-based follower index.
    label : str
        Name used in messages: 1-based with the agent's name (:func:`agent_label`),
        e.g. ``"follower 3 ('ugv3')"`` for index 2.
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    observable : bool
        Whether (C, A) is observable (informational: only an output-feedback
        variant needs it).

    Examples
    --------
    Made by :func:`as_follower` (and held by ``TVOFProblem.follower_data``):

    >>> import control as ct
    >>> sys = ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0, name="cart")
    >>> _, fd = as_follower(sys, 0)
    >>> fd.label, (fd.n, fd.m, fd.p), fd.observable, fd.A.flags.writeable
    ("follower 1 ('cart')", (2, 1, 1), True, False)
    >>> fd.stabilizability
    <ModeTest controllability: controllable, rank 2/2, margin 0.707>
    """

    index: int
    label: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    observable: bool

    @property
    def n(self) -> int:
        """State dimension n_i."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Input dimension m_i."""
        return self.B.shape[1]

    @property
    def p(self) -> int:
        """Output dimension p."""
        return self.C.shape[0]

    @property
    def stabilizability(self) -> ModeTest:
        """The scale-invariant test of (A, B) with its margin (:func:`controllability_test`)."""
        return _memo(("ctrb-margin", *_digest(self.A, self.B)),
                     lambda: controllability_test(self.A, self.B))

    @property
    def detectability(self) -> ModeTest:
        """The scale-invariant test of (C, A) with its margin (:func:`observability_test`)."""
        return _memo(("obsv-margin", *_digest(self.A, self.C)),
                     lambda: observability_test(self.A, self.C))


@dataclass(frozen=True)
class LeaderData:
    """Validated matrices of one leader: ``S`` (q, q), ``U`` (p, q).

    Attributes
    ----------
    index : int
        0-based leader index.
    label : str
        Name used in messages, e.g. ``"leader 1 ('uav')"`` (1-based, :func:`agent_label`).
    S : ndarray, shape (q, q)
        The leaders' common dynamics, ``z_k' = S z_k`` (read-only).
    U : ndarray, shape (p, q)
        The output map, ``y_k = U z_k`` (read-only).

    Examples
    --------
    >>> import control as ct
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> _, ld = as_leader(ct.ss(S, np.zeros((2, 0)), np.eye(2), np.zeros((2, 0)), name="uav"), 0)
    >>> ld.label, ld.S.shape, ld.U.shape
    ("leader 1 ('uav')", (2, 2), (2, 2))
    """

    index: int
    label: str
    S: np.ndarray
    U: np.ndarray


def as_follower(sys: Any, index: int, *,
                cache: dict[Any, Any] | None = None) -> tuple[ct.StateSpace, FollowerData]:
    """Validate follower ``index`` and return it with its read-only matrices.

    Checks: continuous time, no feedthrough (the model has ``y = C x``), real and finite
    entries, ``rank B = m`` and stabilizability of (A, B) by the scale-invariant test of
    :func:`controllability_test`. The rank and stabilizability tests run once per distinct
    (A, B, C) (a bounded memo keyed by the matrices' bytes), so a swarm of a few types
    costs a few tests. With a ``cache`` dict shared over the followers of one problem,
    followers with equal matrices also share one set of read-only arrays (so per-type
    work downstream recognizes them by identity).

    Parameters
    ----------
    sys : control.StateSpace or (A, B, C) or (A, B, C, D)
        The follower, shapes A (n, n), B (n, m), C (p, n), D (p, m) zero.
    index : int
        0-based follower index (for the messages).
    cache : dict, optional
        Per-problem memo: validation results and the read-only (A, B, C) of every
        distinct follower seen so far.

    Returns
    -------
    sys : control.StateSpace
        A private copy (later changes to the user's system cannot reach the problem).
    data : FollowerData

    Raises
    ------
    ShapeError
        Complex or non-finite entries, a non-zero D, or no inputs.
    AgentError
        Discrete time, rank-deficient B, or an uncontrollable unstable mode
        (the message gives the eigenvalue and the margin).

    Examples
    --------
    >>> own, fd = as_follower(([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]), 2)
    >>> type(own).__name__, fd.label, fd.observable
    ('StateSpace', 'follower 3', True)
    >>> as_follower(([[1.0, 0.0], [0.0, -2.0]], [[0.0], [1.0]], np.eye(2)), 3)
    Traceback (most recent call last):
    ...
    tvof_control.errors.AgentError: follower 4: (A, B) is not stabilizable; uncontrollable
    mode(s) with Re >= 0 at 1 (scale-invariant staircase test, relative rank threshold
    1e-09; PBH margin 0)
    """
    data, meta = check_follower(sys, index, cache=cache)
    return private_copy(data, meta, cache), data


#: What a follower's StateSpace carries besides its matrices: its name (python-control's
#: automatic ``sys[k]`` included) and its signal labels (inputs, outputs, states), None
#: where they are python-control's defaults ``u[j]``, ``y[j]``, ``x[j]``.
AgentMeta = tuple[str | None, tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]] | None]


_INDEX_ATTRS = ("input_index", "output_index", "state_index")


@functools.lru_cache(maxsize=256)
def _default_labels(m: int, p: int, n: int) -> tuple[tuple[str, ...], ...]:
    return (tuple(f"u[{j}]" for j in range(m)), tuple(f"y[{j}]" for j in range(p)),
            tuple(f"x[{j}]" for j in range(n)))


def _meta(sys: ct.StateSpace, m: int, p: int, n: int) -> AgentMeta:
    """The name and (non-default) signal labels of a validated system, as plain data."""
    # the signal-index dicts (label -> index, in order) that python-control's *_labels
    # properties are built from: 1 us here against ~8 us through the properties
    labels = tuple(tuple(getattr(sys, attr, None) or ()) for attr in _INDEX_ATTRS)
    default = _default_labels(m, p, n)
    if labels == default or tuple(len(v) for v in labels) != (m, p, n):
        return getattr(sys, "name", None), None
    return getattr(sys, "name", None), labels


def check_follower(sys: Any, index: int, *, cache: dict[Any, Any] | None = None,
                   name: str | None = None) -> tuple[FollowerData, AgentMeta]:
    """:func:`as_follower` without the private copy: the validated read-only matrices and
    the system's name and signal labels as plain data (what a problem keeps; it builds
    its StateSpace copies from them when asked, see :func:`private_copy`).

    Parameters
    ----------
    sys, index, cache
        As in :func:`as_follower`.
    name : str, optional
        The follower's name, in place of the system's own (one system can then stand
        for many followers of a type, each with its name).

    Returns
    -------
    data : FollowerData
    meta : (str or None, labels or None)
        The name, and the (input, output, state) labels where they are not
        python-control's defaults.

    Raises
    ------
    ShapeError, AgentError
        As :func:`as_follower`.

    Examples
    --------
    >>> import control as ct
    >>> car = ct.ss([[0.0]], [[1.0]], [[1.0]], 0, name="car", inputs="v", outputs="pos")
    >>> data, (name, labels) = check_follower(car, 0)
    >>> data.label, name, labels
    ("follower 1 ('car')", 'car', (('v',), ('pos',), ('x[0]',)))
    """
    given = name                        # (`name` is reused by the loop below)
    sys = _as_statespace(sys, agent_label("follower", index))
    label = (_label("follower", index, sys) if given is None
             else agent_label("follower", index, given or None))
    _check_continuous(sys, label)
    A, B, C, D = (_real_matrix(M, f"{label}: matrix {nm}")
                  for M, nm in zip((sys.A, sys.B, sys.C, sys.D), "ABCD", strict=True))
    key = ("follower", *_digest(A, B, C))
    # (A, B, C) with the bytes and shapes of an already validated follower (a swarm of
    # few types): finite, and of valid shapes, without testing again
    known = cache is not None and key in cache
    if not known:
        for name, M in (("A", A), ("B", B), ("C", C)):
            _finite(M, f"{label}: matrix {name}")
    zero_d = D.size == 0 or bool((D == 0).all())     # zero: finite as well
    if not zero_d:
        _finite(D, f"{label}: matrix D")
    n, m = B.shape
    if n == 0:
        raise ShapeError(f"{label} has no states")
    if m == 0:
        raise ShapeError(f"{label} has no inputs (B is {n}x0); a follower must be actuated")
    if not zero_d:
        raise ShapeError(
            f"{label} has a non-zero feedthrough D; the model is y_i = C_i x_i (D = 0)")
    if known:
        observable = cache[key]
    else:
        observable = _memo(key, lambda: _validate_follower(A, B, C, label))
        if cache is not None:
            cache[key] = observable
    shared = None if cache is None else cache.get(("arrays", *key))
    if shared is not None:    # equal matrices (same digest): one set of read-only arrays
        A, B, C = shared
    else:
        A, B, C = _readonly(A), _readonly(B), _readonly(C)
        if cache is not None:
            cache[("arrays", *key)] = (A, B, C)
    meta = _meta(sys, m, C.shape[0], n)
    if given is not None:
        meta = (given, meta[1])
    return FollowerData(index, label, A, B, C, observable), meta


def private_copy(data: FollowerData, meta: AgentMeta,
                 cache: dict[Any, Any] | None = None) -> ct.StateSpace:
    """A python-control StateSpace of a validated follower: ``ct.ss(A, B, C, 0)`` with
    the user's name and signal labels, its matrices the read-only arrays of ``data``.

    python-control's constructor costs ~20 us (signal-name processing); a swarm of
    10,000 followers of a few types paid it once per follower. With a ``cache`` dict,
    one template per distinct set of arrays (followers of one type share them, see
    :func:`check_follower`) is built and each follower gets a shallow copy of it with
    its own name and its own signal-index dicts, which is what ``ct.ss`` would have
    produced. Later changes to the user's system cannot reach the copy.

    Parameters
    ----------
    data : FollowerData
    meta : (str or None, labels or None)
        From :func:`check_follower`.
    cache : dict, optional
        Templates per distinct (A, B, C) arrays, keyed by identity (the entry keeps
        the arrays, so an id cannot be reused while the cache lives).

    Returns
    -------
    control.StateSpace

    Examples
    --------
    >>> import control as ct
    >>> car = ct.ss([[0.0]], [[1.0]], [[1.0]], 0, name="car", inputs="v", outputs="pos")
    >>> own = private_copy(*check_follower(car, 0), cache={})
    >>> own.name, own.input_labels, own.output_labels, own.A.flags.writeable
    ('car', ['v'], ['pos'], False)
    """
    A, B, C = data.A, data.B, data.C
    name, labels = meta
    D = np.zeros((C.shape[0], B.shape[1]))
    if cache is None:
        if labels is None:
            return ct.ss(A, B, C, D, name=name)
        return ct.ss(A, B, C, D, name=name, inputs=list(labels[0]), outputs=list(labels[1]),
                     states=list(labels[2]))
    tkey = ("template", id(A), id(B), id(C))
    hit = cache.get(tkey)
    if hit is not None and hit[0] is A and hit[1] is B and hit[2] is C:
        template = hit[3]
    else:
        template = ct.ss(A, B, C, D)
        for M in (template.A, template.B, template.C, template.D):
            M.setflags(write=False)  # shared by the copies: read-only, like FollowerData's
        cache[tkey] = (A, B, C, template)   # the arrays kept: their ids stay theirs
    own = copy.copy(template)
    for attr, lab in zip(_INDEX_ATTRS, labels or (None,) * 3, strict=True):
        setattr(own, attr, dict(getattr(template, attr)) if lab is None
                else {s: j for j, s in enumerate(lab)})
    for attr in ("params", "_current_params"):
        if isinstance(getattr(template, attr, None), dict):
            setattr(own, attr, dict(getattr(template, attr)))
    own.name = name if name else template._name_or_default(None)
    return own


# -- memo of the per-type tests ---------------------------------------------------------------
_MEMO: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_MEMO_SIZE = 512
_MEMO_LOCK = threading.Lock()


def _digest(*arrays: np.ndarray) -> tuple[Any, ...]:
    """Shapes and a BLAKE2 digest of the bytes: equal keys mean equal float matrices."""
    h = hashlib.blake2b(digest_size=20)
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return (*(np.shape(a) for a in arrays), h.hexdigest())


def _memo(key: tuple[Any, ...], compute: Callable[[], Any]) -> Any:
    """``compute()`` once per key (bounded LRU); failures are not remembered."""
    with _MEMO_LOCK:
        if key in _MEMO:
            _MEMO.move_to_end(key)
            return _MEMO[key]
    value = compute()  # outside the lock: threads may test different systems at once
    with _MEMO_LOCK:
        _MEMO[key] = value
        while len(_MEMO) > _MEMO_SIZE:
            _MEMO.popitem(last=False)
    return value


def _validate_follower(A: np.ndarray, B: np.ndarray, C: np.ndarray, label: str) -> bool:
    """Rank and stabilizability tests of one follower; returns whether (C, A) is observable."""
    try:
        with np.errstate(over="raise", invalid="raise"):
            return _rank_and_pbh(A, B, C, label)
    except TVOFError:
        raise
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        raise AgentError(f"{label}: the rank and stabilizability tests failed numerically "
                         f"({exc}); are the entries of A, B, C of reasonable size?") from exc


def _rank_and_pbh(A: np.ndarray, B: np.ndarray, C: np.ndarray, label: str) -> bool:
    """rank B = m and stabilizability (raising), then whether (C, A) is observable."""
    m = B.shape[1]
    _check_range(A, f"{label}: matrix A")
    # The rank of B does not depend on the units of the inputs: test unit columns.
    r = numerical_rank(_unit_columns(B))
    if r < m:
        raise AgentError(
            f"{label}: rank B = {r} < m = {m}; the inputs are not independent "
            "(the paper assumes rank B_i = m_i)"
        )
    test = _mode_test(A, B, "controllability", RANK_RTOL, with_margin=False)
    if not test.ok:
        margin = controllability_test(A, B).margin
        raise AgentError(
            f"{label}: (A, B) is not stabilizable; uncontrollable mode(s) with Re >= 0 at "
            + ", ".join(fmt_complex(s) for s in test.defects)
            + f" (scale-invariant staircase test, relative rank threshold {RANK_RTOL:g}; "
            f"PBH margin {margin:.2g})"
        )
    return _mode_test(A.T, C.T, "observability", RANK_RTOL, with_margin=False).complete


def as_leader(sys: Any, index: int, *, offset: int = 0) -> tuple[ct.StateSpace, LeaderData]:
    """Validate leader ``index``: autonomous (zero inputs), continuous, finite.

    A leader is ``ct.ss(S, np.zeros((q, 0)), U, np.zeros((p, 0)))``. Input
    columns that are identically zero are tolerated: python-control 0.10.2
    cannot build a zero-input system with a single output (its issue #1176), so
    a single-output leader may be given as ``ct.ss(S, np.zeros((q, 1)), U, 0)``.

    Parameters
    ----------
    sys : control.StateSpace or (S, B, U) or (S, B, U, D)
        The leader, S (q, q), U (p, q), B zero (or with no columns).
    index : int
        0-based leader index.
    offset : int, default 0
        The number of followers N: messages number the leader ``offset + index + 1``,
        as the paper does (:func:`agent_label`).

    Returns
    -------
    sys : control.StateSpace
        The system as given (a tuple becomes a StateSpace).
    data : LeaderData

    Raises
    ------
    ShapeError
        A leader with inputs, non-finite entries or no states.
    AgentError
        Discrete time.

    Examples
    --------
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> _, ld = as_leader((S, np.zeros((2, 1)), [[1.0, 0.0]]), 4)  # one zero input column
    >>> ld.label, ld.U.tolist()
    ('leader 5', [[1.0, 0.0]])
    >>> as_leader((S, [[0.0], [1.0]], [[1.0, 0.0]]), 5)
    Traceback (most recent call last):
    ...
    tvof_control.errors.ShapeError: leader 6 has 1 input(s); leaders are autonomous:
    ct.ss(S, np.zeros((q, 0)), U, np.zeros((p, 0)))
    """
    sys = _as_statespace(sys, agent_label("leader", index, offset=offset))
    label = _label("leader", index, sys, offset)
    _check_continuous(sys, label)
    S, B, U = (_real_matrix(M, f"{label}: matrix {nm}")
               for M, nm in zip((sys.A, sys.B, sys.C), "SBU", strict=True))
    _finite(S, f"{label}: matrix S")
    _finite(U, f"{label}: matrix U")
    if S.shape[0] == 0:
        raise ShapeError(f"{label} has no states")
    if B.shape[1] != 0 and np.any(B != 0):
        raise ShapeError(
            f"{label} has {B.shape[1]} input(s); leaders are autonomous: "
            "ct.ss(S, np.zeros((q, 0)), U, np.zeros((p, 0)))"
        )
    return sys, LeaderData(index, label, _readonly(S), _readonly(U))


def fmt_complex(s: complex) -> str:
    s = complex(s)
    if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
        return f"{s.real:.6g}"
    return f"{s.real:.6g}{s.imag:+.6g}j"

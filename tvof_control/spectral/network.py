"""Network spectra: link-delay groups, several delays per agent, the group and network
roots, abscissae and delay margins."""

from __future__ import annotations

import dataclasses as _dataclasses
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from tvof_control.errors import DelayError, ShapeError, TopologyError
from tvof_control.model.agents import agent_label, agent_numbers
from tvof_control.utils.resources import check_memory

from .engine import (
    SpectralAccuracyWarning,
    SpectralError,
    UnstableAtZeroDelayError,
    _check_matrices,
    _check_multi,
    _check_tau,
    _dense,
    _fold_zero_delays,
    _frequency_scale,
    _md_roots,
    _md_scale,
    _newton,
    _residual,
    _sort_roots,
)
from .limits import check_collocation_size, check_count, check_delays, check_theta_range
from .observer import _check_observer
from .system import _abscissa_batch, _delay_margin, _secant_at_noise_floor, characteristic_roots

__all__ = [
    "NetworkRoots",
    "link_delay_groups",
    "multi_delay_roots",
    "group_characteristic_roots",
    "group_spectral_abscissa",
    "group_delay_margin",
    "network_characteristic_roots",
    "network_spectral_abscissa",
    "network_delay_margin",
]

# Above this size the residual of a factored root is computed on its q x q factor only.
_NET_RESIDUAL_DENSE_MAX = 400


def _check_collocation_size(n: int, n_nodes: int | None, G: int, what: str) -> None:
    """Refuse (ResourceError) a collocation whose dense matrices exceed the memory budget.

    The generator of :func:`multi_delay_roots` is dense of order ``(N + 1) n`` (N up to
    96 adaptively, or ``n_nodes``); LAPACK's eigenvalue solver holds about three such
    arrays, the delayed matrices ``G n^2`` doubles; ~10 (N+1)^3 n^3 flops per resolution.
    The budget: :func:`tvof_control.utils.resources.default_max_memory` (environment
    variable ``TVOF_MAX_MEMORY``)."""
    Nmax = int(n_nodes) if n_nodes is not None else 96
    m = (Nmax + 1) * n
    est = 3.0 * m * m * 8.0 + G * n * n * 8.0
    check_memory(est, f"the exact roots of {what} (Chebyshev collocation)",
                 {"state size n": n, "collocation nodes": Nmax, "matrix order": m,
                  "delay groups": G},
                 ["fewer followers in one strongly connected block (the roots factor "
                  "over the strongly connected components)", "fewer distinct delay groups",
                  "a smaller n_nodes"],
                 seconds=15.0 * m**3 / 1e10)


def _check_bnb_size(n: int, what: str) -> None:
    """Refuse (ResourceError) a crossing search whose batched SVDs exceed the budget."""
    est = 4.0 * _BNB_BATCH * n * n * 16.0
    check_memory(est, f"the exact delay margin of {what} (crossing search)",
                 {"state size n": n, "cells per batch": _BNB_BATCH},
                 ["fewer followers in one strongly connected block",
                  "one delay group per block (then the margin factors per eigenvalue)"])


# Branch-and-bound crossing search: relative size at which a cell is tracked by Newton,
# relative theta resolution of the margin, number of cells evaluated per batch.
_BNB_TRACK = 1e-3


_BNB_RTOL = 1e-10


_BNB_BATCH = 512


_BNB_MAX_CELLS = 2_000_000


@_dataclasses.dataclass(frozen=True, eq=False)
class NetworkRoots:
    r"""Rightmost characteristic roots of a multi-delay (network) system.

    Attributes
    ----------
    roots : ndarray of complex, shape (r,)
        Roots of :math:`\det\Delta(s) = 0`, sorted by real part, descending (ties:
        imaginary part descending), repeated by multiplicity.
    residuals : ndarray of float, shape (r,)
        Relative residual of each root: :math:`\sigma_{\min}(\Delta_b(s))` divided by
        :math:`|s| + \|A_0\|_F + \sum_l \|A_l\|_F |e^{-s\tau_l}|` on the diagonal block
        ``b`` the root belongs to (:math:`\det\Delta = \prod_b \det\Delta_b`), or on its
        ``q x q`` factor when the block is larger than 400 rows.
    taus : ndarray of float, shape (G,)
        The distinct delays (ascending; 0 included if a group has no delay).
    blocks : tuple of ndarray of int
        Follower indices of the diagonal blocks (strongly connected components of the
        union of the groups' graphs); ``(arange(n),)`` for a plain multi-delay system.
    factored : tuple of bool
        Per block: True if it has one delay group only and its roots were computed
        factor by factor over the eigenvalues of the block's Laplacian (Schur form).
    n_nodes : int
        Largest number of Chebyshev intervals used by the multi-delay collocation
        (0 if no block needed it).
    converged : bool
        Every block's rightmost roots agreed between two consecutive resolutions
        (to 1e-9 relative), or were computed at the fixed resolution asked for.

    Examples
    --------
    Returned by :func:`network_characteristic_roots` and
    :func:`group_characteristic_roots`; a directed ring of scalar agents with three
    link delays:

    >>> W_F = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    >>> tau_F = np.array([[0, 0, 0.2], [0.1, 0, 0], [0, 0.3, 0]])
    >>> r = network_characteristic_roots([[0.0]], [[1.0]], W_F, [[1.0], [0], [0]],
    ...                                  tau_F, [0.1, 0, 0])
    >>> round(r.abscissa, 6), r.taus.tolist(), len(r.blocks), r.converged
    (-0.253074, [0.1, 0.2, 0.3], 1, True)
    >>> bool(r.max_residual < 1e-12), np.round(r.roots[1], 4)
    (True, np.complex128(-1.8971+2.0797j))
    """

    roots: np.ndarray
    residuals: np.ndarray
    taus: np.ndarray
    blocks: tuple[np.ndarray, ...]
    factored: tuple[bool, ...]
    n_nodes: int
    converged: bool

    @property
    def abscissa(self) -> float:
        """Largest real part (``-inf`` if no root was found)."""
        return float(self.roots.real.max()) if self.roots.size else -np.inf

    @property
    def max_residual(self) -> float:
        return float(self.residuals.max()) if self.residuals.size else 0.0

    def summary(self) -> str:
        """Multi-line human-readable summary (the rightmost roots and their residuals)."""
        lines = [
            f"{self.roots.size} rightmost roots, abscissa {self.abscissa:.12g}, delays "
            f"{np.array2string(self.taus, precision=6)}, {len(self.blocks)} block(s) "
            f"({sum(self.factored)} factored), N = {self.n_nodes}, "
            f"{'converged' if self.converged else 'NOT converged'}",
        ]
        for r, e in zip(self.roots[:12], self.residuals[:12], strict=True):
            lines.append(f"  {r.real: .12e} {r.imag:+.12e}j   residual {e:.1e}")
        if self.roots.size > 12:
            lines.append(f"  ... ({self.roots.size - 12} more)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"NetworkRoots(n={self.roots.size}, abscissa={self.abscissa:.6g}, "
            f"max_residual={self.max_residual:.1e}, delays={self.taus.size}, "
            f"blocks={len(self.blocks)}, n_nodes={self.n_nodes}, converged={self.converged})"
        )


def _check_groups(S, K1, L_groups, taus, structure: object = True):
    if not isinstance(structure, (bool, np.bool_)):
        raise ShapeError(f"structure must be True or False, got {structure!r}")
    S, K1 = _check_observer(S, K1)
    S, K1 = np.real_if_close(S), np.real_if_close(K1)
    if isinstance(L_groups, (str, bytes)) or not np.iterable(L_groups):
        raise ShapeError(f"L_groups must be a sequence of (N, N) matrices, one per delay group, "
                         f"got {type(L_groups).__name__}")
    L_list = list(L_groups) if not isinstance(L_groups, np.ndarray) or L_groups.ndim == 3 \
        else [L_groups]
    if not L_list:
        raise ShapeError("L_groups is empty: give one (N, N) matrix per delay group")
    first = _dense(L_list[0], "L_groups[0]")
    if first.ndim != 2 or first.shape[0] != first.shape[1] or first.shape[0] == 0:
        raise ShapeError(f"L_groups[0] must be a non-empty square (N, N) matrix, got {first.shape}")
    N = first.shape[0]
    Ls = np.stack([first] + [_dense(L, f"L_groups[{l}]", (N, N))
                             for l, L in enumerate(L_list[1:], start=1)])
    tv = check_delays(taus, "taus")
    if tv.size != Ls.shape[0]:
        raise ShapeError(f"taus must hold one delay per group ({Ls.shape[0]}), got {tv.size}")
    tv = np.array([_check_tau(t, f"taus[{l}]") for l, t in enumerate(tv)])
    return S, K1, Ls, tv


def _check_nodes(n_nodes, Ls, q, structure, S, K1, where):
    """A fixed resolution is an integer >= 2 whose largest collocation fits in memory."""
    if n_nodes is None:
        return
    n_nodes = check_count(n_nodes, "n_nodes", minimum=2)
    N = Ls.shape[-1]
    blocks = _strong_blocks(Ls) if structure else [np.arange(N)]
    cplx = bool(np.iscomplexobj(S) or np.iscomplexobj(K1) or np.iscomplexobj(Ls))
    for idx in blocks:
        active, _sub = _block_parts(Ls, idx)
        states = q if (structure and len(active) == 1) else q * len(idx)
        check_collocation_size(n_nodes, states, complex_=cplx, where=where)


def link_delay_groups(W_F: ArrayLike, W_FE: ArrayLike, tau_F: ArrayLike,
                      tau_E: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    r"""Group the links of one topology by their constant delay (``docs/theory/generalized``).

    The observer of follower ``i`` uses the message of follower ``j`` (link
    ``j -> i``, weight ``W_F[i, j] > 0``) delayed by ``tau_F[i, j]`` and the leaders'
    messages (weights ``W_FE[i, :]``) delayed by ``tau_E[i]``. For every distinct delay
    value :math:`\tau_l` the group matrix :math:`L_l` holds :math:`+w_{ij}` at
    ``(i, i)`` and :math:`-w_{ij}` at ``(i, j)`` for each follower link with that delay
    and :math:`\sum_k W^{FE}_{ik}` at ``(i, i)`` for each follower whose leader delay it
    is, so that :math:`\sum_l L_l = L^F`. Links of equal delay value form one group.

    Parameters
    ----------
    W_F : array_like or sparse, shape (N, N)
        ``W_F[i, j] >= 0``: weight with which follower ``i`` receives from ``j``
        (need not be symmetric); zero diagonal.
    W_FE : array_like or sparse, shape (N, M)
        Leader weights, ``>= 0``.
    tau_F : array_like, shape (N, N)
        Constant delay of link ``j -> i`` at ``(i, j)``; ignored where ``W_F == 0``.
    tau_E : array_like, shape (N,)
        Delay of the leader links of each follower; ignored for uninformed followers.

    Returns
    -------
    L_groups : ndarray, shape (G, N, N)
    taus : ndarray, shape (G,)
        The distinct delays used, ascending.

    Raises
    ------
    ShapeError
        Mismatched shapes.
    TopologyError
        A negative weight or a nonzero diagonal of ``W_F``.
    DelayError
        A used delay that is negative or not finite (the message names the link).

    Examples
    --------
    >>> import numpy as np
    >>> W_F = np.array([[0.0, 0.0], [1.0, 0.0]])        # follower 0 -> follower 1
    >>> Ls, taus = link_delay_groups(W_F, [[1.0], [0.0]], [[0, 0], [0.2, 0]], [0.1, 0])
    >>> taus.tolist(), Ls[0].tolist(), Ls[1].tolist()
    ([0.1, 0.2], [[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [-1.0, 1.0]])
    """

    WF = _dense(W_F, "W_F")
    if WF.ndim != 2 or WF.shape[0] != WF.shape[1] or WF.shape[0] == 0:
        raise ShapeError(f"W_F must be a non-empty square (N, N) matrix, got shape {WF.shape}")
    N = WF.shape[0]
    WE = _dense(W_FE, "W_FE")
    if WE.ndim == 1 and WE.size == N:
        WE = WE[:, None]
    if WE.ndim != 2 or WE.shape[0] != N:
        raise ShapeError(f"W_FE must have shape ({N}, M), got {WE.shape}")
    if np.iscomplexobj(WF) or np.iscomplexobj(WE) or WF.min() < 0 or WE.min(initial=0) < 0:
        raise TopologyError("weights must be real and >= 0 (W_F, W_FE)")
    if np.any(np.diag(WF) != 0):
        i = int(np.flatnonzero(np.diag(WF))[0])
        raise TopologyError(f"W_F has a nonzero diagonal entry at ({i}, {i}): no self-links")
    check_delays(tau_F, "tau_F")  # real numbers (strings, complex refused)
    check_delays(tau_E, "tau_E")
    tF = np.asarray(tau_F, dtype=float)
    if tF.ndim == 0:
        tF = np.full((N, N), float(tF))
    if tF.shape != (N, N):
        raise ShapeError(f"tau_F must have shape ({N}, {N}), got {tF.shape}")
    tE = np.asarray(tau_E, dtype=float)
    if tE.ndim == 0:
        tE = np.full(N, float(tE))
    tE = tE.ravel()
    if tE.shape != (N,):
        raise ShapeError(f"tau_E must have shape ({N},), got {tE.shape}")
    rec, snd = np.nonzero(WF)
    for i, j in zip(rec, snd, strict=True):
        t = tF[i, j]
        if not np.isfinite(t) or t < 0:
            raise DelayError(f"tau_F[{i}, {j}] (link {j} -> {i}) must be finite and >= 0, got {t}")
    lead = WE.sum(axis=1)
    informed = np.flatnonzero(lead > 0)
    for i in informed:
        if not np.isfinite(tE[i]) or tE[i] < 0:
            raise DelayError(
                f"tau_E[{i}] (leader links of {agent_label('follower', i)}) must be finite and "
                f">= 0, got {tE[i]}"
            )
    values = np.unique(np.concatenate([tF[rec, snd], tE[informed]]))
    if values.size == 0:  # no link at all: one (zero) group keeps the shapes regular
        values = np.zeros(1)
    Ls = np.zeros((values.size, N, N))
    g_link = np.searchsorted(values, tF[rec, snd])
    np.add.at(Ls, (g_link, rec, rec), WF[rec, snd])
    np.add.at(Ls, (g_link, rec, snd), -WF[rec, snd])
    g_lead = np.searchsorted(values, tE[informed])
    np.add.at(Ls, (g_lead, informed, informed), lead[informed])
    return Ls, values


def multi_delay_roots(A0: ArrayLike, A_delayed: Sequence[ArrayLike], taus: ArrayLike, *,
                      n_roots: int | None = None, n_nodes: int | None = None) -> NetworkRoots:
    r"""Rightmost roots of :math:`\det(sI - A_0 - \sum_l A_l e^{-s\tau_l}) = 0`.

    The system :math:`x'(t) = A_0 x(t) + \sum_l A_l x(t - \tau_l)` with several constant
    delays. Method: Chebyshev collocation of the infinitesimal generator on
    :math:`[-\tau_{\max}, 0]` (Breda, Maset & Vermiglio 2005, who prove spectral
    convergence of the eigenvalues for any number of discrete delays), the delayed values
    :math:`\varphi(-\tau_l)` taken from the collocation polynomial (barycentric Lagrange
    row); every eigenvalue with :math:`|\mu|\tau_{\max} \le 2N` (and the ``2n``
    rightmost) is refined by Newton's method on the exact characteristic matrix in the
    multiplicity-independent form of :func:`characteristic_roots`, accepted only if its
    relative residual is below 1e-11. Resolutions N = 10, 16, 24, 32, 48, 64, 96 are tried
    until two consecutive ones give the same rightmost ``max(n, 4)`` roots to 1e-9.

    Parameters
    ----------
    A0 : array_like, shape (n, n)
    A_delayed : sequence of array_like, shape (n, n) each
    taus : array_like, shape (G,)
        Constant delays ``>= 0`` (a zero delay is folded into ``A0``).
    n_roots : int, optional
        Return the rightmost ``n_roots`` (default ``max(n, 4)``).
    n_nodes : int, optional
        Fixed number of Chebyshev intervals (default adaptive).

    Returns
    -------
    NetworkRoots

    Raises
    ------
    ShapeError, DelayError, SpectralError

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.special import lambertw
    >>> r = multi_delay_roots([[0.0]], [[[-0.5]], [[-0.5]]], [1.0, 1.0])
    >>> bool(abs(r.roots[0] - lambertw(-1.0, 0)) < 1e-12)
    True
    """
    A0, As, tv = _check_multi(A0, A_delayed, check_delays(taus, "taus"))
    n = A0.shape[0]
    k = check_count(n_roots, "n_roots") if n_roots is not None else max(n, 4)
    if n_nodes is not None:
        check_collocation_size(check_count(n_nodes, "n_nodes", minimum=2), n,
                               complex_=np.iscomplexobj(A0) or np.iscomplexobj(As),
                               where="multi_delay_roots")
    if k < 1:
        raise SpectralError(f"n_roots must be >= 1, got {n_roots!r}")
    B0, Bs, bt = _fold_zero_delays(A0, As, tv)
    if bt.size == 0:
        roots, N, conv = _sort_roots(np.linalg.eigvals(B0)), 0, True
        res = _residual(B0, np.zeros((1, n, n)), np.ones(1), roots[:k], several=True)
    else:
        _check_collocation_size(n, n_nodes, bt.size, "the multi-delay system")
        roots, N, conv = _md_roots(B0, Bs, bt, n_nodes, max(n, 4, min(k, 4 * n)))
        res = _residual(B0, Bs, bt, roots[:k], several=True)
    if not conv:
        warnings.warn(
            f"multi_delay_roots: rightmost roots not converged at N = {N} nodes",
            SpectralAccuracyWarning,
            stacklevel=2,
        )
    return NetworkRoots(roots[:k], res, np.unique(tv), (np.arange(n),), (False,), N, conv)


# ----------------------------------------------------- network structure


def _network_data(S, K1, Ls):
    """A0 = I (x) S and A_l = -(L_l (x) K1) restricted to a follower block."""
    N = Ls.shape[-1]
    A0 = np.kron(np.eye(N), S)
    As = np.stack([-np.kron(L, K1) for L in Ls])
    return A0, As


def _strong_blocks(Ls: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of the graph of sum_l |L_l| (off-diagonal pattern).

    Ordered topologically, every L_l is block lower triangular, hence so is Delta(s), and
    det Delta = prod_b det Delta_b with Delta_b built on the principal sub-blocks L_l[b, b]
    (their diagonals keep the weights of links from outside the block and from leaders).
    """
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    pattern = np.abs(Ls).sum(axis=0) != 0
    np.fill_diagonal(pattern, False)
    _, labels = connected_components(scipy.sparse.csr_array(pattern), directed=True,
                                     connection="strong")
    return [np.flatnonzero(labels == c) for c in np.unique(labels)]


def _schur_eigenvalues(L: np.ndarray) -> np.ndarray:
    """Eigenvalues of L from its Schur form (Hessenberg QR, backward stable also for a
    defective L); for real L, LAPACK geev returns exact conjugate pairs."""
    return np.linalg.eigvals(L).astype(complex)


def _block_parts(Ls, idx):
    """(active groups, sub-Laplacians) of one block."""
    sub = Ls[:, idx][:, :, idx]
    active = [l for l in range(Ls.shape[0]) if np.any(sub[l])]
    return active, sub


def _factor_roots(S, K1, lams, tau, n_nodes, pairs):
    """Roots of prod_i det(sI - S + lambda_i K1 e^{-s tau}) (single-delay engine), sorted,
    with the index of the factor each root belongs to. For real data the factor of a
    conjugate pair lambda, conj(lambda) is solved once (its roots are the conjugates);
    ``pairs``: lams are the eigenvalues of a real matrix (exact conjugate pairs)."""
    real = not (np.iscomplexobj(S) or np.iscomplexobj(K1)) and pairs
    out, owner = [], []
    for i, lam in enumerate(lams):
        if real and lam.imag < 0:
            continue  # the conjugate of a factor solved below
        A1 = -(lam.real if real and lam.imag == 0 else lam) * K1
        if tau == 0.0:
            r = np.linalg.eigvals(S + A1)
        else:
            r = characteristic_roots(S, A1, tau, n_nodes=n_nodes)
        out.append(r)
        owner.append(np.full(r.size, i))
        if real and lam.imag > 0:
            j = int(np.flatnonzero(lams == np.conj(lam))[0])
            out.append(r.conj())
            owner.append(np.full(r.size, j))
    roots, owner = np.concatenate(out), np.concatenate(owner)
    order = np.lexsort((-roots.imag, -roots.real))
    return roots[order], owner[order]


def _factor_residuals(S, K1, lams, owner, tau, roots):
    """Relative residual of each root on its own q x q factor sI - S + lambda K1 e^{-s tau}."""
    A1s = -lams[owner][:, None, None] * K1
    if tau > 0:
        out = np.empty(roots.size)
        for i, (x, A1) in enumerate(zip(roots, A1s, strict=True)):
            out[i] = _residual(S, A1[None], np.array([tau]), np.array([x]), several=True)[0]
        return out
    M = roots[:, None, None] * np.eye(S.shape[0]) - S - A1s
    smin = np.linalg.svd(M, compute_uv=False)[..., -1]
    return smin / (np.abs(roots) + np.linalg.norm(S) + np.linalg.norm(A1s, axis=(-2, -1)))


def _block_roots(S, K1, sub, active, tv, k, n_nodes, structure):
    """Roots of one diagonal block: (roots, residuals, factored, N used, converged)."""
    nb, q = sub.shape[-1], S.shape[0]
    A0, As = _network_data(S, K1, sub)
    B0, Bs, bt = _fold_zero_delays(A0, As, tv)
    if bt.size == 0:  # no delayed coupling: Delta(s) = sI - B0
        Bs, bt = np.zeros((1,) + B0.shape), np.ones(1)
    if structure and len(active) <= 1:
        if not active:
            r = _sort_roots(np.tile(np.linalg.eigvals(S), nb))[:k]
            return r, _residual(B0, Bs, bt, r, several=True), True, 0, True
        lams = _schur_eigenvalues(sub[active[0]])
        tau = float(tv[active[0]])
        r, owner = _factor_roots(S, K1, lams, tau, n_nodes, not np.iscomplexobj(sub))
        r, owner = r[:k], owner[:k]
        if nb * q <= _NET_RESIDUAL_DENSE_MAX:
            res = _residual(B0, Bs, bt, r, several=True)
        else:
            res = _factor_residuals(S, K1, lams, owner, tau, r)
        return r, res, True, 0, True
    if not np.any(Bs):
        r = _sort_roots(np.linalg.eigvals(B0))[:k]
        return r, _residual(B0, Bs, bt, r, several=True), False, 0, True
    kb = max(nb * q, 4, min(k, 4 * nb * q))
    _check_collocation_size(nb * q, n_nodes, bt.size, f"a block of {nb} followers")
    r, Nb, cv = _md_roots(B0, Bs, bt, n_nodes, kb)
    r = r[:k]
    return r, _residual(B0, Bs, bt, r, several=True), False, Nb, cv


def group_characteristic_roots(
    S: ArrayLike,
    K1: ArrayLike,
    L_groups: Sequence[ArrayLike] | np.ndarray,
    taus: ArrayLike,
    *,
    n_roots: int | None = None,
    n_nodes: int | None = None,
    structure: bool = True,
) -> NetworkRoots:
    r"""Rightmost roots of the network characteristic equation for given delay groups.

    .. math::

        \det\Delta(s) = 0, \qquad
        \Delta(s) = sI - I_N\otimes S + \sum_l (L_l\otimes K_1)\,e^{-s\tau_l},

    the characteristic matrix of the stacked observer error
    :math:`\tilde\zeta' = (I_N\otimes S)\tilde\zeta - \sum_l (L_l\otimes K_1)
    \tilde\zeta(t-\tau_l)` for one topology and constant group delays (see
    :doc:`/theory/generalized`).

    Structure (``structure=True``). The followers are split into the strongly connected
    components of the union of the groups' graphs; in topological order every
    :math:`L_l` is block triangular, so :math:`\det\Delta = \prod_b\det\Delta_b`
    exactly. A block on which only one group acts factors further, through the complex
    Schur form :math:`L_b = UTU^H`, into
    :math:`\prod_i\det(sI - S + \lambda_i K_1 e^{-s\tau})` over the (possibly
    complex) eigenvalues :math:`\lambda_i` of :math:`L_b`, each solved by
    :func:`characteristic_roots`. Any other block is solved as a whole by the
    multi-delay collocation of :func:`multi_delay_roots`. ``structure=False`` solves
    the whole ``N q`` system by the multi-delay collocation (the reference path).

    Parameters
    ----------
    S : array_like, shape (q, q)
    K1 : array_like, shape (q, q)
    L_groups : sequence of array_like or sparse, shape (N, N) each; or ndarray (G, N, N)
        Group Laplacian parts, ``sum_l L_l = L^F`` (:func:`link_delay_groups`).
    taus : array_like, shape (G,)
        Constant delay of each group, ``>= 0``.
    n_roots : int, optional
        Number of rightmost roots returned (default ``max(N q, 4)``).
    n_nodes : int, optional
        Fixed collocation resolution (default adaptive).
    structure : bool, default True
        Use the block and factor structure described above.

    Returns
    -------
    NetworkRoots

    Raises
    ------
    ShapeError, DelayError, SpectralError

    Examples
    --------
    >>> import numpy as np
    >>> L = np.array([[1.0, 0.0, -1.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 2.0]])  # directed
    >>> r = group_characteristic_roots([[0.0]], [[1.0]], [L], [0.3])
    >>> bool(r.abscissa < 0 and r.max_residual < 1e-11)
    True
    """
    S, K1, Ls, tv = _check_groups(S, K1, L_groups, taus, structure)
    N, q = Ls.shape[-1], S.shape[0]
    k = check_count(n_roots, "n_roots") if n_roots is not None else max(N * q, 4)
    _check_nodes(n_nodes, Ls, q, structure, S, K1, "group_characteristic_roots")
    if k < 1:
        raise SpectralError(f"n_roots must be >= 1, got {n_roots!r}")
    blocks = _strong_blocks(Ls) if structure else [np.arange(N)]
    all_roots, all_res, factored = [], [], []
    n_used, converged = 0, True
    for idx in blocks:
        active, sub = _block_parts(Ls, idx)
        r, res, fac, Nb, cv = _block_roots(S, K1, sub, active, tv, k, n_nodes, structure)
        all_roots.append(r)
        all_res.append(res)
        factored.append(fac)
        n_used, converged = max(n_used, Nb), converged and cv
    roots = np.concatenate(all_roots)
    res = np.concatenate(all_res)
    order = np.lexsort((-roots.imag, -roots.real))[:k]
    if not converged:
        warnings.warn(
            f"group_characteristic_roots: rightmost roots not converged at N = {n_used} nodes",
            SpectralAccuracyWarning,
            stacklevel=2,
        )
    return NetworkRoots(roots[order], res[order], np.unique(tv),
                        tuple(blocks), tuple(factored), n_used, converged)


def network_characteristic_roots(
    S: ArrayLike,
    K1: ArrayLike,
    W_F: ArrayLike,
    W_FE: ArrayLike,
    tau_F: ArrayLike,
    tau_E: ArrayLike,
    *,
    n_roots: int | None = None,
    n_nodes: int | None = None,
    structure: bool = True,
) -> NetworkRoots:
    r"""Rightmost roots of the observer error of one topology with per-link constant delays.

    The links are grouped by delay value (:func:`link_delay_groups`) and the roots of
    :math:`\det(sI - I_N\otimes S + \sum_l (L_l\otimes K_1) e^{-s\tau_l}) = 0` are
    computed by :func:`group_characteristic_roots` (see there for the method, and
    :doc:`/theory/generalized`). The error is exponentially stable iff every root has
    a negative real part.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    W_F : array_like or sparse, shape (N, N)
        ``W_F[i, j] > 0``: follower ``i`` receives from follower ``j`` (link ``j -> i``).
    W_FE : array_like or sparse, shape (N, M)
        Leader weights.
    tau_F : array_like, shape (N, N)
        Constant delay of link ``j -> i`` at ``(i, j)`` (ignored where ``W_F = 0``).
    tau_E : array_like, shape (N,)
        Leader-link delay of each follower.
    n_roots, n_nodes, structure
        As in :func:`group_characteristic_roots`.

    Returns
    -------
    NetworkRoots

    Examples
    --------
    >>> import numpy as np
    >>> W_F = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])   # directed ring
    >>> tau_F = np.array([[0, 0, 0.2], [0.1, 0, 0], [0, 0.3, 0]])
    >>> r = network_characteristic_roots([[0.0]], [[1.0]], W_F, [[1.0], [0], [0]],
    ...                                  tau_F, [0.1, 0, 0])
    >>> bool(r.abscissa < 0), r.taus.tolist()
    (True, [0.1, 0.2, 0.3])
    """
    Ls, tv = link_delay_groups(W_F, W_FE, tau_F, tau_E)
    return group_characteristic_roots(S, K1, Ls, tv, n_roots=n_roots, n_nodes=n_nodes,
                                      structure=structure)


# ------------------------------------------------------------ network abscissa


def _block_abscissa(S, K1, sub, active, tv, n_nodes, structure) -> float:
    nb, q = sub.shape[-1], S.shape[0]
    if structure and len(active) == 1 and tv[active[0]] > 0:
        lams = _schur_eigenvalues(sub[active[0]])
        tau = float(tv[active[0]])
        if not np.iscomplexobj(sub):
            lams = lams[lams.imag >= 0]  # conjugate factors have conjugate roots
        rho = _frequency_scale(S, np.max(np.abs(lams)) * K1, tau)
        worst = -np.inf
        real = lams.imag == 0
        for part in (lams[real].real, lams[~real]):
            if part.size:
                alpha = _abscissa_batch(S, -part[:, None, None] * K1, tau, rho, n_nodes=n_nodes)
                worst = max(worst, float(np.max(alpha)))
        return worst
    k = max(nb * q, 4) if not structure or active else 4
    r, *_ = _block_roots(S, K1, sub, active, tv, k, n_nodes, structure)
    return float(r.real.max()) if r.size else -np.inf


def group_spectral_abscissa(
    S: ArrayLike,
    K1: ArrayLike,
    L_groups: Sequence[ArrayLike] | np.ndarray,
    taus: ArrayLike,
    *,
    n_nodes: int | None = None,
    structure: bool = True,
) -> float:
    r"""Spectral abscissa :math:`\max\{\operatorname{Re}s : \det\Delta(s) = 0\}` of the network.

    Same method and structure as :func:`group_characteristic_roots` (blocks on which
    one group acts are solved as one batched single-delay problem over the
    eigenvalues of their Laplacian). The observer error of the topology is
    exponentially stable at these constant delays iff the result is negative.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    L_groups : sequence of array_like, shape (N, N) each
    taus : array_like, shape (G,)
    n_nodes : int, optional
    structure : bool, default True

    Returns
    -------
    alpha : float

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.special import lambertw
    >>> a = group_spectral_abscissa([[0.0]], [[1.0]], [np.array([[1.0]])], [1.0])
    >>> bool(abs(a - lambertw(-1.0).real) < 1e-12)
    True
    """
    S, K1, Ls, tv = _check_groups(S, K1, L_groups, taus, structure)
    N = Ls.shape[-1]
    _check_nodes(n_nodes, Ls, S.shape[0], structure, S, K1, "group_spectral_abscissa")
    blocks = _strong_blocks(Ls) if structure else [np.arange(N)]
    worst = -np.inf
    for idx in blocks:
        active, sub = _block_parts(Ls, idx)
        worst = max(worst, _block_abscissa(S, K1, sub, active, tv, n_nodes, structure))
    return float(worst)


def network_spectral_abscissa(
    S: ArrayLike,
    K1: ArrayLike,
    W_F: ArrayLike,
    W_FE: ArrayLike,
    tau_F: ArrayLike,
    tau_E: ArrayLike,
    *,
    n_nodes: int | None = None,
    structure: bool = True,
) -> float:
    r"""Spectral abscissa of the observer error of one topology with per-link constant delays.

    :func:`link_delay_groups` followed by :func:`group_spectral_abscissa`; negative iff
    the error :math:`\tilde\zeta` decays exponentially (see :doc:`/theory/generalized`).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    W_F : array_like or sparse, shape (N, N)
    W_FE : array_like or sparse, shape (N, M)
    tau_F : array_like, shape (N, N)
    tau_E : array_like, shape (N,)
    n_nodes, structure
        As in :func:`group_characteristic_roots`.

    Returns
    -------
    alpha : float

    Examples
    --------
    >>> import numpy as np
    >>> W_F = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    >>> tau_F = np.array([[0, 0, 0.2], [0.1, 0, 0], [0, 0.3, 0]])
    >>> a = network_spectral_abscissa([[0.0]], [[1.0]], W_F, [[1.0], [0], [0]], tau_F,
    ...                               [0.1, 0, 0])
    >>> bool(a < 0)
    True
    """
    Ls, tv = link_delay_groups(W_F, W_FE, tau_F, tau_E)
    return group_spectral_abscissa(S, K1, Ls, tv, n_nodes=n_nodes, structure=structure)


# ----------------------------------------------- delay margin along a ray


def _md_track_crossing(A0, As, taus, omega, theta0, theta_cap, rho):
    """Root tracked from i omega at delays theta0 taus, then a secant iteration in theta on
    its real part; returns (theta*, s*) with Re s* ~ 0 (a genuine crossing) or None."""

    def root(theta, s0):
        s, ok = _newton(A0, As, theta * taus, np.array([s0], dtype=complex), rho,
                        several=True)
        return complex(s[0]), bool(ok[0])

    t_a = max(theta0, 1e-300)
    s_a, ok = root(t_a, 1j * omega)
    if not ok:
        return None
    t_b = t_a * (1.0 + 1e-7)
    s_b, ok = root(t_b, s_a)
    if not ok:
        return None
    best = (t_b, s_b)
    for k in range(60):
        r_a, r_b = s_a.real, s_b.real
        if abs(r_b) <= 1e-14 * rho or r_b == r_a or _secant_at_noise_floor(k, r_a, r_b, rho):
            break
        t_c = t_b - r_b * (t_b - t_a) / (r_b - r_a)
        if not np.isfinite(t_c) or t_c <= 0.0 or t_c > theta_cap:
            return None
        # keep the step moderate so that Newton follows the same root
        t_c = min(max(t_c, 0.5 * t_b), 2.0 * t_b)
        s_c, ok = root(t_c, s_b)
        if not ok:
            return None
        t_a, s_a, t_b, s_b = t_b, s_b, t_c, s_c
        if abs(s_b.real) < abs(best[1].real):
            best = (t_b, s_b)
        if abs(t_b - t_a) <= 1e-15 * t_b:
            break
    if abs(best[1].real) <= 1e-9 * rho:
        return best
    return None


def _md_ray_margin(A0, As, taus, theta_max):
    r"""Smallest theta in (0, theta_max] with a root of Delta(s; theta taus) on the
    imaginary axis, by branch and bound on g(omega, theta) = sigma_min(Delta(i omega;
    theta taus)) (see :func:`group_delay_margin` for the argument). Returns
    (theta*, unresolved) with theta* = inf if no crossing; unresolved is True if the
    search had to stop at its cell budget (theta* is then a lower bound)."""
    n = A0.shape[0]
    eye = np.eye(n)
    real = not (np.iscomplexobj(A0) or np.iscomplexobj(As))
    rho = _md_scale(A0, As, taus)
    nA = np.array([np.linalg.norm(A, 2) for A in As])
    Omega = (np.linalg.norm(A0, 2) + nA.sum()) * (1 + 1e-9) + 1e-300
    slack = 64 * n * np.finfo(float).eps * 2 * Omega  # rounding of the computed sigma_min
    w_lo = 0.0 if real else -Omega
    nw, nt = 16, 32
    we = np.linspace(w_lo, Omega, nw + 1)
    te = np.linspace(0.0, theta_max, nt + 1)
    W0, T0 = np.meshgrid(0.5 * (we[:-1] + we[1:]), 0.5 * (te[:-1] + te[1:]), indexing="ij")
    wc, tc = W0.ravel(), T0.ravel()
    aw = np.full(wc.size, 0.5 * (we[1] - we[0]))
    bt = np.full(tc.size, 0.5 * (te[1] - te[0]))
    best = np.inf
    crossings: list[tuple[float, float]] = []
    attempts = 0
    evaluated = 0
    while wc.size:
        keep = tc - bt < best * (1.0 - _BNB_RTOL)
        wc, tc, aw, bt = wc[keep], tc[keep], aw[keep], bt[keep]
        if wc.size == 0:
            break
        if evaluated > _BNB_MAX_CELLS:
            return float(np.min(tc - bt)), True
        take = np.argsort(tc - bt, kind="stable")[:_BNB_BATCH]
        rest = np.ones(wc.size, dtype=bool)
        rest[take] = False
        cw, ct, ca, cb = wc[take], tc[take], aw[take], bt[take]
        E = np.exp(-1j * cw[:, None] * ct[:, None] * taus[None, :])
        D = 1j * cw[:, None, None] * eye - A0 - np.einsum("kl,lij->kij", E, As)
        g = np.linalg.svd(D, compute_uv=False)[:, -1]
        evaluated += cw.size
        phase = ca * (ct + cb) + np.abs(cw) * cb
        bound = ca + np.minimum(2.0, phase[:, None] * taus[None, :]) @ nA + slack
        alive = g <= bound
        cw, ct, ca, cb, g = cw[alive], ct[alive], ca[alive], cb[alive], g[alive]
        # Newton tracking from small surviving cells not already explained by a crossing
        small = (ca <= _BNB_TRACK * Omega) & (cb <= _BNB_TRACK * np.maximum(ct, 1e-3 * theta_max))
        for i in np.flatnonzero(small)[np.argsort(g[small])][:4]:
            if attempts >= 400:
                break
            if any(abs(cw[i] - w) <= 8 * ca[i] + 1e-9 * Omega and abs(ct[i] - t) <= 8 * cb[i]
                   + 1e-9 * t for w, t in crossings):
                continue
            attempts += 1
            hit = _md_track_crossing(A0, As, taus, cw[i], ct[i], 2.0 * theta_max, rho)
            if hit is not None:
                crossings.append((abs(hit[1].imag) if real else hit[1].imag, hit[0]))
                best = min(best, hit[0])
        tiny = (ca <= 1e-13 * Omega) & (cb <= 1e-13 * np.maximum(ct, 1.0))
        if np.any(tiny):  # cannot be resolved in floating point: count as a crossing
            best = min(best, float(np.min(ct[tiny] - cb[tiny])))
            keepc = ~tiny
            cw, ct, ca, cb = cw[keepc], ct[keepc], ca[keepc], cb[keepc]
        # bisect each surviving cell along the dimension that dominates its bound
        lip_w = 1.0 + (ct + cb) * (taus @ nA)
        lip_t = np.abs(cw) * (taus @ nA)
        split_w = ca * lip_w >= cb * lip_t
        nw_c = np.where(split_w, 0.5 * ca, ca)
        nt_c = np.where(split_w, cb, 0.5 * cb)
        dw = np.where(split_w, 0.5 * ca, 0.0)
        dt = np.where(split_w, 0.0, 0.5 * cb)
        wc = np.concatenate([wc[rest], cw - dw, cw + dw])
        tc = np.concatenate([tc[rest], ct - dt, ct + dt])
        aw = np.concatenate([aw[rest], nw_c, nw_c])
        bt = np.concatenate([bt[rest], nt_c, nt_c])
    return (best if best <= theta_max else np.inf), False


def _check_theta_max(theta_max) -> float:
    value = _check_tau(theta_max, "theta_max")
    if value == 0.0 or not np.isfinite(value):
        raise SpectralError(f"theta_max must be a finite number > 0, got {theta_max!r}")
    return value


def group_delay_margin(
    S: ArrayLike,
    K1: ArrayLike,
    L_groups: Sequence[ArrayLike] | np.ndarray,
    taus: ArrayLike,
    *,
    theta_max: float = 100.0,
    structure: bool = True,
) -> float:
    r"""Delay margin of the network along the ray :math:`\theta\,(\tau_1, \dots, \tau_G)`.

    .. math::

        \theta^* = \min\{\theta > 0 : \det\Delta(i\omega; \theta\tau) = 0
        \text{ for some } \omega\in\mathbb{R}\}, \qquad
        \Delta(s; \tau) = sI - I_N\otimes S + \sum_l (L_l\otimes K_1) e^{-s\tau_l}.

    The system must be stable without delay (:math:`\theta = 0`). Roots move
    continuously with :math:`\theta` and enter from :math:`\operatorname{Re}s=-\infty`
    (retarded equation), so the error is stable for every constant delay vector
    :math:`\theta\tau`, :math:`0 \le \theta < \theta^*`.

    Method. Per diagonal block (as in :func:`group_characteristic_roots`): a block on
    which one delayed group acts gives :math:`\min_i` of the exact single-delay margins
    of :math:`\eta' = S\eta - \lambda_i K_1\eta(t-\tau)` (:func:`delay_margin`, Kronecker
    sum, no frequency grid) divided by its delay. Any other block is searched by a branch
    and bound that cannot skip a crossing:

    1. *Frequency bound.* :math:`\sigma_{\min}(\Delta(i\omega)) \ge |\omega| - \|A_0\|
       - \sum_l\|A_l\| > 0` for :math:`|\omega| > \Omega := \|A_0\| + \sum_l \|A_l\|`,
       so every crossing has :math:`|\omega| \le \Omega` (:math:`0 \le \omega` for real
       data, whose roots are symmetric).
    2. *Lipschitz exclusion.* :math:`g(\omega, \theta) = \sigma_{\min}(\Delta(i\omega;
       \theta\tau))` satisfies :math:`|g(p) - g(p_c)| \le \|\Delta(p) - \Delta(p_c)\|
       \le |\omega-\omega_c| + \sum_l\|A_l\|\min(2, \tau_l|\omega\theta -
       \omega_c\theta_c|)` (Weyl), so a cell :math:`|\omega-\omega_c|\le a`,
       :math:`|\theta-\theta_c|\le b` has no crossing if :math:`g(p_c) > a +
       \sum_l\|A_l\|\min(2, \tau_l(a(\theta_c+b) + |\omega_c|b))` plus a rounding
       allowance of :math:`128\,n\,\epsilon\,\Omega`.
    3. Cells of :math:`[0,\Omega]\times[0,\theta_{\max}]` are processed in increasing
       :math:`\theta`, excluded or bisected; small surviving cells are tracked by Newton's
       method (root from :math:`i\omega_c` at :math:`\theta_c`, secant in
       :math:`\theta` on its real part) to an exact crossing, which prunes every cell
       above it; the search ends when every cell below the best crossing (to 1e-10
       relative) is excluded. Every point below :math:`\theta^*` has then been shown to
       be no crossing.

    The result is checked a posteriori: the spectral abscissa must be negative at
    :math:`\theta^*(1 - 10^{-5})` and zero (to 1e-8 relative) at :math:`\theta^*`;
    otherwise a :class:`SpectralAccuracyWarning` is issued.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    L_groups : sequence of array_like, shape (N, N) each
    taus : array_like, shape (G,)
        The direction of the ray (the delays at :math:`\theta = 1`).
    theta_max : float, default 100
        Search :math:`\theta \in (0, \theta_{\max}]`; ``inf`` is returned if no root
        reaches the axis there (for non-commensurate delays no finite search can rule
        out a crossing at arbitrarily large :math:`\theta`; a block with one group is
        exact for every :math:`\theta`).
    structure : bool, default True

    Returns
    -------
    theta_star : float

    Raises
    ------
    UnstableAtZeroDelayError
        If the network is not stable at :math:`\theta = 0` (the message names the
        followers of the unstable block).

    Examples
    --------
    >>> import numpy as np
    >>> m = group_delay_margin([[0.0]], [[1.0]], [np.array([[2.0]])], [0.5])
    >>> bool(abs(m - np.pi / 2) < 1e-10)      # tau* = pi / (2 * 2) = 0.5 theta*
    True
    """
    S, K1, Ls, tv = _check_groups(S, K1, L_groups, taus, structure)
    theta_max = _check_theta_max(theta_max)
    omega = float(np.linalg.norm(S, 2) + sum(np.linalg.norm(L, 2) for L in Ls)
                  * np.linalg.norm(K1, 2))
    check_theta_range(theta_max, tv, omega)  # bounded work: see spectral/limits.py
    N = Ls.shape[-1]
    blocks = _strong_blocks(Ls) if structure else [np.arange(N)]
    parts = []
    for idx in blocks:
        active, sub = _block_parts(Ls, idx)
        A0, As = _network_data(S, K1, sub)
        alpha0 = float(np.max(np.linalg.eigvals(A0 + As.sum(axis=0)).real))
        if alpha0 >= 0.0:
            raise UnstableAtZeroDelayError(
                f"the network is not stable without delay (max Re eig = {alpha0:.6g} on the"
                f" block of followers {agent_numbers(idx)}); the delay margin is defined only for"
                " systems stable at theta = 0"
            )
        parts.append((idx, active, sub, A0, As))
    best = np.inf
    for idx, active, sub, A0, As in parts:
        B0, Bs, bt = _fold_zero_delays(A0, As, tv)
        if bt.size == 0:
            continue
        if structure and len(active) == 1:
            tau = float(bt[0])
            lams = _schur_eigenvalues(sub[active[0]])
            if not np.iscomplexobj(sub):
                lams = lams[lams.imag >= 0]
            for lam in lams:
                a0, a1 = _check_matrices(S, -(lam.real if lam.imag == 0 else lam) * K1)
                m = _delay_margin(a0, a1, theta_max * tau, verify=False) / tau
                best = min(best, m)
            continue
        _check_bnb_size(B0.shape[0], f"the block of followers {agent_numbers(idx)}")
        m, unresolved = _md_ray_margin(B0, Bs, bt, theta_max)
        if unresolved:
            warnings.warn(
                f"group_delay_margin: crossing search stopped at its cell budget on the block"
                f" of followers {agent_numbers(idx)}; theta = {m:.6g} is a lower bound",
                SpectralAccuracyWarning,
                stacklevel=2,
            )
        best = min(best, m)
    if np.isfinite(best):
        below = group_spectral_abscissa(S, K1, Ls, tv * best * (1.0 - 1e-5), structure=structure)
        at = group_spectral_abscissa(S, K1, Ls, tv * best, structure=structure)
        rho = _md_scale(*_network_data(S, K1, Ls), tv * best)
        if not (below < 0.0 and abs(at) <= 1e-8 * rho):
            warnings.warn(
                f"group_delay_margin: a-posteriori check failed at theta* = {best:.12g}"
                f" (abscissa {below:.3e} just below, {at:.3e} at theta*)",
                SpectralAccuracyWarning,
                stacklevel=2,
            )
    return float(best)


def network_delay_margin(
    S: ArrayLike,
    K1: ArrayLike,
    W_F: ArrayLike,
    W_FE: ArrayLike,
    tau_F: ArrayLike,
    tau_E: ArrayLike,
    *,
    theta_max: float = 100.0,
    structure: bool = True,
) -> float:
    r"""Delay margin along a ray: the smallest :math:`\theta` such that the network with
    every link delay scaled by :math:`\theta` (``theta * tau_F``, ``theta * tau_E``) has a
    characteristic root on the imaginary axis.

    :func:`link_delay_groups` followed by :func:`group_delay_margin` (see there for the
    crossing search and its argument, and :doc:`/theory/generalized`).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
    W_F : array_like or sparse, shape (N, N)
    W_FE : array_like or sparse, shape (N, M)
    tau_F : array_like, shape (N, N)
    tau_E : array_like, shape (N,)
    theta_max : float, default 100
    structure : bool, default True

    Returns
    -------
    theta_star : float
        ``inf`` if no root reaches the imaginary axis for ``theta <= theta_max``.

    Examples
    --------
    >>> import numpy as np
    >>> W_F = np.array([[0.0, 0.0], [1.0, 0.0]])
    >>> m = network_delay_margin([[0.0]], [[1.0]], W_F, [[1.0], [0.0]], [[0, 0], [1.0, 0]],
    ...                          [1.0, 0.0])
    >>> bool(abs(m - np.pi / 2) < 1e-10)
    True
    """
    Ls, tv = link_delay_groups(W_F, W_FE, tau_F, tau_E)
    return group_delay_margin(S, K1, Ls, tv, theta_max=theta_max, structure=structure)

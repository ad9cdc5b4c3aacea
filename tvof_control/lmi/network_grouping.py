r"""Sound merging of delay groups for the network LMI (:doc:`/theory/network`, section 6).

A network problem with many delay groups (one per link delay) gives LMI blocks of
:math:`(1 + 2G)Nq` rows and :math:`O(G q^2)` unknowns. Merging the groups into
:math:`K < G` *merged groups* :math:`\mathcal M_1, \dots, \mathcal M_K` keeps **one
delayed state per original group** (the links of different groups keep their own delays)
and restricts the Lyapunov--Krasovskii functional:

* every original group :math:`l \in \mathcal M` is given the envelope bounds
  :math:`\sigma_{\mathcal M} = \max_{l\in\mathcal M}\sigma_l`,
  :math:`\delta_{\mathcal M} = \max_{l\in\mathcal M}\delta_l` (None, "derivative
  unknown", if any is None): a larger delay class, containing the original one;
* the LK matrices are shared within a merged group, :math:`S_l = S_{\mathcal M}`,
  :math:`R_l = R_{\mathcal M}`, :math:`Q_l = Q_{\mathcal M}`, :math:`X_l = X_{\mathcal M}`:
  a restriction of the feasible set;
* the states :math:`x(t - \sigma_l)`, :math:`l \in \mathcal M`, are then one signal
  :math:`x(t - \sigma_{\mathcal M})`: the LMI is taken on the subspace where those
  coordinates coincide, :math:`\Phi_{red} = T^T\Phi T` with the 0/1 matrix :math:`T` that
  copies the merged coordinate :math:`h_{\mathcal M}` into every :math:`h_l` (exactly the
  quadratic form :math:`\dot V` is bounded by along the trajectories).

So a certificate of the merged LMI is a certificate of the *original* LMI at the
envelope bounds with equal matrices inside each merged group, and that certifies the
original system (its delays lie in the envelope class); the proof is in
:doc:`/theory/network`. The Jensen blocks have :math:`(1 + G + K)Nq` rows, Wirtinger
:math:`(1 + 3G + K)Nq`; the unknowns are those of K groups.

The partition is chosen by :func:`merge_delay_groups`: the groups with
:math:`\sigma > 0` sorted by :math:`\sigma`, split into at most K consecutive runs that
minimize the total inflation :math:`\sum_l (\sigma_{\mathcal M(l)} - \sigma_l)` (dynamic
programming, exact).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sps

from ..errors import LMIError, TVOFWarning
from .network_blocks import _names, _phi

__all__ = ["GroupMerge", "DelayGroupMergeWarning", "merge_delay_groups"]


class DelayGroupMergeWarning(TVOFWarning):
    """``merge_groups="auto"`` merged the delay groups: the exact grouping's estimate
    exceeded ``max_memory`` or ``max_seconds``; the message says which and the merge
    used (also recorded as ``certificate.grouping`` and
    ``certificate.details["grouping_choice"]``)."""

_LK = ("S", "R", "Q", "X")


@dataclass(frozen=True)
class GroupMerge:
    r"""A partition of the delayed groups into merged groups with envelope bounds.

    Attributes
    ----------
    partition : tuple of tuple of int
        ``partition[c]``: the original delay-group indices (0-based, among all groups of
        the problem) held by merged group c; every group with :math:`\sigma_l > 0`
        appears once; undelayed groups (:math:`\sigma_l = 0`) are never merged.
    sigmas : tuple of float
        Envelope bound :math:`\max_{l\in\mathcal M_c}\sigma_l` of every merged group.
    deltas : tuple of (float or None)
        Envelope rate bound (None if any group of it has None).

    Examples
    --------
    >>> gm = merge_delay_groups([0.1, 0.12, 0.3, 0.31], [0.0, 0.1, 0.0, 0.0], 2)
    >>> gm.partition, gm.sigmas, gm.deltas
    (((0, 1), (2, 3)), (0.12, 0.31), (0.1, 0.0))
    >>> gm                                  # doctest: +ELLIPSIS
    GroupMerge(4 delay groups -> 2 merged: [1, 2] sigma<=0.12 delta<=0.1; [3, 4] ...)
    """

    partition: tuple[tuple[int, ...], ...]
    sigmas: tuple[float, ...]
    deltas: tuple[float | None, ...]

    @property
    def n_groups(self) -> int:
        """Number of original (delayed) groups."""
        return sum(len(c) for c in self.partition)

    @property
    def n_merged(self) -> int:
        """Number of merged groups K."""
        return len(self.partition)

    def cluster_of(self) -> dict[int, int]:
        """Original group index -> merged group index."""
        return {l: c for c, ls in enumerate(self.partition) for l in ls}

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON description (stored in certificates)."""
        return {"partition": [list(c) for c in self.partition],
                "sigmas": list(self.sigmas), "deltas": list(self.deltas)}

    @classmethod
    def from_json(cls, data: Any) -> GroupMerge:
        try:
            return cls(tuple(tuple(int(l) for l in c) for c in data["partition"]),
                       tuple(float(s) for s in data["sigmas"]),
                       tuple(None if d is None else float(d) for d in data["deltas"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise LMIError(f"not a delay-group merge description: {data!r} ({exc})") from None

    def __repr__(self) -> str:
        parts = "; ".join(f"{[l + 1 for l in c]} sigma<={s:g} delta<="
                          f"{'None' if d is None else f'{d:g}'}"
                          for c, s, d in zip(self.partition, self.sigmas, self.deltas,
                                             strict=True))
        return (f"GroupMerge({self.n_groups} delay groups -> {self.n_merged} merged: "
                f"{parts})")


def _envelope(part, sig, dl) -> GroupMerge:
    part = tuple(tuple(sorted(int(l) for l in c)) for c in part)
    sigmas = tuple(float(max(sig[l] for l in c)) for c in part)
    deltas = tuple(None if any(dl[l] is None for l in c) else float(max(dl[l] for l in c))
                   for c in part)
    return GroupMerge(part, sigmas, deltas)


def merge_delay_groups(sigmas: Any, deltas: Any, max_groups: int | Sequence[Sequence[int]]
                       ) -> GroupMerge:
    r"""Merge the delayed groups into at most ``max_groups`` merged groups.

    Parameters
    ----------
    sigmas : array_like, shape (G,)
        Delay bounds of the groups (groups with ``sigma = 0`` are undelayed: left out).
    deltas : sequence of (float or None), length G
    max_groups : int or sequence of sequences of int
        K >= 1: the partition of the sorted sigmas into at most K consecutive runs with
        the least total inflation :math:`\sum_l(\sigma_{\mathcal M(l)} - \sigma_l)`, ties
        broken by the smallest largest rate bound. Or an explicit partition of the
        indices of the delayed groups (0-based; each exactly once).

    Returns
    -------
    GroupMerge

    Raises
    ------
    LMIError
        ``max_groups`` not an integer >= 1 nor a partition of the delayed groups.

    Examples
    --------
    >>> merge_delay_groups([0.01, 0.02, 0.05, 0.0], [0.0] * 4, 1).partition
    ((0, 1, 2),)
    >>> merge_delay_groups([0.01, 0.02, 0.05], [0.0] * 3, [[0, 2], [1]]).sigmas
    (0.05, 0.02)
    """
    sig = np.atleast_1d(np.asarray(sigmas, dtype=float)).ravel()
    dl = list(deltas)
    live = [l for l in range(sig.size) if sig[l] > 0]
    if isinstance(max_groups, (int, np.integer)) and not isinstance(max_groups, bool):
        K = int(max_groups)
        if K < 1:
            raise LMIError(f"merge_groups must be an integer >= 1 or a partition of the delay "
                           f"groups, got {max_groups!r}")
        if not live:
            return GroupMerge((), (), ())
        order = sorted(live, key=lambda l: (sig[l], -1 if dl[l] is None else dl[l]))
        g = len(order)
        K = min(K, g)
        s = np.array([sig[l] for l in order])
        # cost[i][j]: inflation of the run order[i..j] (inclusive) merged
        csum = np.concatenate([[0.0], np.cumsum(s)])

        def cost(i, j):
            return s[j] * (j - i + 1) - (csum[j + 1] - csum[i])

        best = np.full((K + 1, g + 1), np.inf)
        cut = np.zeros((K + 1, g + 1), dtype=int)
        best[0, 0] = 0.0
        for k in range(1, K + 1):
            for j in range(1, g + 1):
                for i in range(k - 1, j):
                    v = best[k - 1, i] + cost(i, j - 1)
                    if v < best[k, j] - 1e-15:
                        best[k, j], cut[k, j] = v, i
        k = int(np.argmin(best[1:, g])) + 1
        # prefer the most merged groups among equal inflation (more freedom)
        for kk in range(K, 0, -1):
            if best[kk, g] <= best[k, g] + 1e-15:
                k = kk
                break
        runs, j = [], g
        while k > 0:
            i = cut[k, j]
            runs.append(order[i:j])
            j, k = i, k - 1
        return _envelope(runs[::-1], sig, dl)
    try:
        part = [[int(l) for l in c] for c in max_groups]  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise LMIError(f"merge_groups must be an integer >= 1 or a partition (a sequence of "
                       f"sequences of delay-group indices), got {max_groups!r}") from None
    flat = sorted(l for c in part for l in c)
    if flat != live or any(not c for c in part):
        raise LMIError(f"merge_groups {max_groups!r} is not a partition of the delayed groups "
                       f"{live} (0-based; every group with sigma > 0 exactly once, no empty "
                       "merged group)")
    return _envelope(part, sig, dl)


def expanded(grouping: GroupMerge, act: Sequence[int], m: dict[str, Any]) -> dict[str, Any]:
    """The per-group LK matrices (names of the active groups, j = 0..G'-1) from the
    merged ones (names of the merged groups, c = 0..K-1)."""
    of = grouping.cluster_of()
    out = {"P": m["P"]}
    for j, l in enumerate(act):
        c = of[l]
        for base in _LK:
            if f"{base}{c}" in m:
                out[f"{base}{j}"] = m[f"{base}{c}"]
    return out


class Collapse:
    """The 0/1 matrix T (full rows x reduced rows) that copies the merged coordinate
    ``h_c`` into every ``h_j`` of its merged group, as a sparse matrix (``T``, for cvxpy)
    and as the index map ``full row -> reduced row`` (for numpy: ``T' M T`` is a sum of
    the rows and columns of M with the same image)."""

    def __init__(self, image: np.ndarray, n_reduced: int) -> None:
        self.image = image
        self.T = sps.csr_array((np.ones(image.size), (np.arange(image.size), image)),
                               shape=(image.size, n_reduced))
        self.perm = np.argsort(image, kind="stable")
        self.starts = np.flatnonzero(np.r_[True, np.diff(image[self.perm]) != 0])

    def reduce(self, M: Any) -> Any:
        """``T' M T`` (numpy: by index sums, exact; cvxpy: by the sparse T)."""
        if isinstance(M, np.ndarray):
            Mp = M[np.ix_(self.perm, self.perm)]
            Mp = np.add.reduceat(Mp, self.starts, axis=0)
            return np.add.reduceat(Mp, self.starts, axis=1)
        return self.T.T @ M @ self.T


def collapse(method: str, grouping: GroupMerge, act: Sequence[int], n: int,
             descriptor: bool = False) -> Collapse:
    """The :class:`Collapse` of a merged LMI (see the module docstring);
    ``descriptor``: the synthesis LMI's extra coordinate x' (kept)."""
    full = _names(method, len(act), descriptor)
    of = grouping.cluster_of()
    red = ["x"]
    for j in range(len(act)):
        red += [f"t{j}"] + ([f"w{j}", f"v{j}"] if method == "wirtinger" else [])
    red += [f"H{c}" for c in range(grouping.n_merged)] + (["d"] if descriptor else [])
    pos = {name: i for i, name in enumerate(red)}
    coord = np.array([pos[f"H{of[act[int(name[1:])]]}"] if name.startswith("h") else pos[name]
                      for name in full])
    image = (coord[:, None] * n + np.arange(n)[None, :]).ravel()
    return Collapse(image, len(red) * n)


def rows_per_block(method: str, n_links: int, n_merged: int, n: int) -> int:
    """Rows of one topology block of the merged LMI."""
    return (1 + (1 if method == "jensen" else 3) * n_links + n_merged) * n


def reduce_block(full: Any, T: Collapse) -> Any:
    """``T' M T`` for a symmetric numpy or cvxpy block M."""
    return T.reduce(full)


def merged_phi(method: str, n: int, m: dict[str, Any], grouping: GroupMerge,
               act: Sequence[int], g_sigmas: Any, g_deltas: Any, xdot: dict[str, Any],
               T: Any = None, *, descriptor: Any = None) -> Any:
    """Topology block of the merged LMI: ``T' Phi T`` with Phi the network LMI of the
    active groups at their envelope bounds and the shared matrices (numpy or cvxpy);
    ``descriptor`` as in :func:`tvof_control.lmi.network_blocks._phi`."""
    if T is None:
        T = collapse(method, grouping, act, n, descriptor is not None)
    full = _phi(method, n, expanded(grouping, act, m), g_sigmas, g_deltas, xdot,
                descriptor=descriptor)
    return T.reduce(full)

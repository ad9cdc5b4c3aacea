r"""Memory and time estimates of the network LMIs, checked before anything is assembled.

For ``P`` topologies, ``G`` active delay groups, ``N`` followers of observer order ``q``
and ``m`` scalar unknowns (the LK matrices of the chosen structure, plus the slack and
gain for the synthesis), one topology block has :math:`r = (1 + kG + s)Nq` rows
(:math:`k = 2` Jensen, 4 Wirtinger; :math:`s = 1` for the descriptor synthesis; merged
groups, :mod:`tvof_control.lmi.network_grouping`: :math:`(1 + k'L + K + s)Nq` for L
links in K merged groups, :math:`k' = 1` Jensen, 3 Wirtinger). The dominant allocations
are

* the in-house interior point (``solver=None`` or ``"ipm"``,
  :mod:`tvof_control.lmi.network_ipm`): the sparse coefficients (about
  :math:`m\bar\rho` stacked rows per block, :math:`\bar\rho` the average row support
  of a coefficient, modelled as :math:`0.6\,Nq(1 + L/K)`, a few nonzeros each), about
  :math:`(13P + 2)r^2` doubles of dense blocks (the solver's iterates and scalings, one
  evaluation of the blocks), the stacked rows :math:`m\bar\rho r` of one block, one
  chunk of the pairwise products and at most 256 MiB of the Gram form: no dense
  :math:`(m, r, r)` tensor;
* Clarabel through cvxpy: its KKT holds the dense scaling of every semidefinite cone,
  :math:`P\,(r(r+1)/2)^2` doubles, plus cvxpy's sparse coefficients (about
  :math:`0.1\,P m r^2` doubles); SCS only the latter; cvxpy's CVXOPT holds dense
  coefficient tensors, :math:`(2P + 2)\,m r^2` doubles.

Time (rough, calibrated on this project's 2-core machine): the sparse assembly evaluates
the blocks once per unknown (:math:`7\cdot10^{-8}` s per :math:`r^2` entry and block),
then about 30 interior-point iterations, each the cheaper of the Gram form
(:math:`m^2r^2` flops per block at :math:`10^{10}` flops/s) and the pairwise form
(:math:`5\cdot10^{-8}` s per pair of stacked rows), plus :math:`10r^3` flops per block.
"""

from __future__ import annotations

from typing import Any

from ..errors import LMISizeError
from ..utils.resources import check_memory, default_max_memory, format_bytes, parse_memory
from .network_blocks import _lk_spec, _Unknowns
from .network_grouping import GroupMerge, merge_delay_groups
from .network_ipm import CHUNK_ENTRIES, GRAM_BYTES, PAIR_SECONDS

__all__ = ["network_lmi_estimate", "check_network_lmi_size", "fitting_grouping"]

_FLOPS_PER_SECOND = 1e10
_ITERATIONS = 30
#: Average row support of a coefficient matrix, in units of N q (times 1 + links/groups).
_RHO_FACTOR = 0.6
#: Stored nonzeros per stacked coefficient row (measured 2.1).
_NNZ_PER_ROW = 4.0
#: Seconds per r^2 entry of one evaluation of one block during the sparse assembly.
_BUILD_SECONDS = 7e-8


def network_lmi_estimate(method: str, P: int, N: int, q: int, deltas: Any, structure: str,
                         *, synthesis: bool = False, solver: str | None = None,
                         n_links: int | None = None) -> tuple[float, float, dict[str, Any]]:
    r"""Estimated peak bytes, rough seconds and the driving sizes of one network LMI.

    Parameters
    ----------
    method : {"jensen", "wirtinger"}
    P, N, q : int
        Topologies, followers, observer order.
    deltas : sequence of (float or None)
        Derivative bounds of the *active* delay groups (one per group with sigma > 0),
        or of the merged groups when ``n_links`` is given.
    structure : {"kron", "agent", "full"}
    synthesis : bool
        The descriptor synthesis LMI (gain and slack unknowns, one more block row).
    solver : str, optional
        None / ``"ipm"`` (in-house interior point), or a cvxpy solver name.
    n_links : int, optional
        Merged delay groups (:mod:`tvof_control.lmi.network_grouping`): the number of
        original delayed groups, each keeping its delayed state; ``deltas`` then lists
        the merged groups.

    Returns
    -------
    bytes : float
    seconds : float
    sizes : dict

    Examples
    --------
    >>> from tvof_control.lmi.network_budget import network_lmi_estimate
    >>> b, s, sizes = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 17, "kron")
    >>> sizes["unknowns"], sizes["rows per block"], round(b / 2**20)     # MiB, sparse
    (792, 840, 463)
    >>> b, s, sizes = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 3, "kron", n_links=17)
    >>> sizes["unknowns"], sizes["rows per block"], sizes["merged groups"]
    (148, 504, 3)
    """
    K = len(deltas)
    L = K if n_links is None else int(n_links)
    n = N * q
    syn = 1 if synthesis else 0
    if n_links is None:
        r = (1 + (2 if method == "jensen" else 4) * K + syn) * n
    else:  # merged groups: one delayed state per original group, one sigma-state per merged
        r = (1 + (1 if method == "jensen" else 3) * L + K + syn) * n
    m = _Unknowns(_lk_spec(method, N, q, list(deltas), structure)).size + (
        2 * q * q if synthesis else 0)
    name = (solver or "ipm").upper()
    dense = float(m + 1) * r * r * 8.0  # a dense (m, r, r) coefficient tensor (cvxpy paths)
    # average row support of one coefficient matrix (measured: 28 rows for the 17-group
    # problem of issue 20, n = 24; a merged group's matrix meets all its links)
    rho = min(float(r), _RHO_FACTOR * n * (1.0 + L / max(K, 1)))
    stacked = m * rho                                  # stacked rows of one block
    builds = (2 if synthesis else 1) * m * P * _BUILD_SECONDS * r * r
    if name == "IPM":
        sparse = P * stacked * _NNZ_PER_ROW * 16.0 * (2 if synthesis else 1)
        est = (sparse + 12.0 * P * r * r * 8.0 + (P + 2) * r * r * 8.0
               + stacked * r * 8.0 + 3.0 * min(CHUNK_ENTRIES, stacked**2) * 8.0
               + ((m + 1) * r * r * 8.0 if (m + 1) * r * r * 8.0 <= GRAM_BYTES else 0.0))
        per_block = min(float(m) ** 2 * r * r / 5e9 if (m + 1) * r * r * 8.0 <= GRAM_BYTES
                        else float("inf"),
                        PAIR_SECONDS * stacked ** 2)
        seconds = builds + _ITERATIONS * P * (per_block + 10.0 * r**3 / _FLOPS_PER_SECOND)
    elif name == "CVXOPT":
        est = (2 * P + 2) * dense * (2 if synthesis else 1)
        seconds = _ITERATIONS * P * (4.0 * m * r**3 + float(m) ** 2 * r**2) / _FLOPS_PER_SECOND
    elif name == "SCS":
        est = 0.1 * P * dense * 3
        seconds = 2000 * P * 10.0 * r**3 / _FLOPS_PER_SECOND   # eigendecompositions
    else:  # Clarabel and the other cvxpy interior points: dense cone scaling in the KKT
        est = P * (r * (r + 1) / 2.0) ** 2 * 8.0 + 0.1 * P * dense * 3
        seconds = _ITERATIONS * P * (r * (r + 1) / 2.0) ** 3 / 3.0 / _FLOPS_PER_SECOND
    sizes = {"unknowns": m, "rows per block": r, "followers N": N, "q": q,
             "delay groups": L, "topologies": P, "structure": structure,
             "solver": solver or "ipm"}
    if n_links is not None:
        sizes["merged groups"] = K
    return est, seconds, sizes


def check_network_lmi_size(method: str, P: int, N: int, q: int, deltas: Any, structure: str,
                           *, synthesis: bool = False, solver: str | None = None,
                           max_memory: Any = None, n_links: int | None = None) -> float:
    """Raise :class:`~tvof_control.errors.LMISizeError` when the network LMI of these sizes
    would exceed ``max_memory`` (see :func:`network_lmi_estimate`); returns the estimate.

    Examples
    --------
    >>> from tvof_control.lmi.network_budget import check_network_lmi_size
    >>> check_network_lmi_size("jensen", 3, 6, 4, [0.0] * 17, "kron", max_memory="200MB")
    Traceback (most recent call last):
    ...
    tvof_control.errors.LMISizeError: the network jensen analysis LMI needs about ...
    """
    est, sec, sizes = network_lmi_estimate(method, P, N, q, deltas, structure,
                                           synthesis=synthesis, solver=solver,
                                           n_links=n_links)
    hints = [
        f"fewer than {sizes['delay groups']} delay groups (links given one shared Delay "
        "object form one group; the unknowns and the block rows grow with the groups)",
        f"fewer topologies than {P}",
    ]
    if structure != "kron":
        hints.append("structure='kron' (fewest unknowns)")
    if solver is not None and solver.upper() not in ("IPM", "CVXOPT"):
        hints.append("solver=None (the in-house interior point, no dense cone scaling)")
    hints.append("the exact ray margin instead of a certificate "
                 "(tvof_control.spectral.group_delay_margin)")
    kind = "synthesis" if synthesis else "analysis"
    check_memory(est, f"the network {method} {kind} LMI", sizes, hints,
                 max_memory=max_memory, seconds=sec, error=LMISizeError)
    return est


#: Default time budget (seconds) of the estimate with which ``merge_groups="auto"`` keeps
#: the exact grouping.
DEFAULT_MAX_SECONDS = 300.0


def fitting_grouping(method: str, P: int, N: int, q: int, sigmas: Any, deltas: Any,
                     structure: str = "kron", *, synthesis: bool = False,
                     solver: str | None = None, max_memory: Any = None,
                     max_seconds: float | None = DEFAULT_MAX_SECONDS
                     ) -> tuple[GroupMerge | None, dict[str, Any]]:
    """The grouping of ``merge_groups="auto"``: the exact one when its estimate fits
    ``max_memory`` and ``max_seconds``, else the merge into the most groups K that fits
    (:func:`tvof_control.lmi.network_grouping.merge_delay_groups`).

    Returns ``(grouping, record)``: ``grouping`` None for the exact grouping; ``record``
    says what was estimated (``exact_bytes``, ``exact_seconds``, ``budget_bytes``,
    ``budget_seconds``, ``merged_to``, ``reason``).

    Examples
    --------
    >>> from tvof_control.lmi.network_budget import fitting_grouping
    >>> sig = [0.01 + 0.002 * k for k in range(17)]
    >>> gm, rec = fitting_grouping("jensen", 3, 6, 4, sig, [0.0] * 17, max_memory="2GiB",
    ...                            max_seconds=120)
    >>> gm.n_merged < 17, rec["reason"].startswith("the exact grouping")
    (True, True)
    """
    sig = [float(s) for s in sigmas]
    dl = list(deltas)
    budget = default_max_memory() if max_memory is None else parse_memory(max_memory)
    live = [l for l, s in enumerate(sig) if s > 0]
    est, sec, _ = network_lmi_estimate(method, P, N, q, [dl[l] for l in live], structure,
                                       synthesis=synthesis, solver=solver)
    rec: dict[str, Any] = {"exact_bytes": est, "exact_seconds": sec, "budget_bytes": budget,
                           "budget_seconds": max_seconds, "merged_to": None,
                           "reason": "the exact grouping fits"}
    limit = float("inf") if max_seconds is None else float(max_seconds)
    if (est <= budget and sec <= limit) or len(live) <= 1:
        return None, rec
    over = []
    if est > budget:
        over.append(f"needs about {format_bytes(est)} > max_memory {format_bytes(budget)}")
    if sec > limit:
        over.append(f"is estimated at {sec:.0f} s > max_seconds {limit:g} s")
    for K in range(len(live) - 1, 0, -1):
        gm = merge_delay_groups(sig, dl, K)
        e, s_, _ = network_lmi_estimate(method, P, N, q, list(gm.deltas), structure,
                                        synthesis=synthesis, solver=solver,
                                        n_links=len(live))
        if (e <= budget and s_ <= limit) or K == 1:
            rec.update(merged_to=K, merged_bytes=e, merged_seconds=s_,
                       reason=(f"the exact grouping ({len(live)} delay groups) "
                               + " and ".join(over)
                               + f"; merged into {K} groups with envelope bounds "
                               f"(estimate {format_bytes(e)}, {s_:.0f} s)"))
            return gm, rec
    return None, rec  # pragma: no cover - K == 1 returns

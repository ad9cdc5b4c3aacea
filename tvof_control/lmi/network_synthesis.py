"""Network observer-gain synthesis: one K1 for every delay group (:func:`network_observer_gain`)."""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import LMIInfeasibleError, LMISizeError
from ..spectral import UnstableAtZeroDelayError, group_delay_margin
from ..utils.time_limit import report_progress
from .blocks import RTOL
from .blocks import numpy_margins as _numpy_margins
from .core import (
    EPS_GRID,
    GOOD_MARGIN,
    RHO_SYN,
    RHO_X,
    check_flag,
    check_number,
    check_square,
    eps_search_order,
    norm_bound,
)
from .network import (
    NetworkCertificate,
    NetworkLMIProblem,
    _finish,
    _labels,
    certify_network,
    resolve_grouping,
)
from .network_blocks import (
    _IPM_SYNTHESIS,
    _NET_SYNTHESIS_OPTIONS,
    STRUCTURES,
    _active_groups,
    _Blocks,
    _check_groups_delays,
    _check_method,
    _check_solver,
    _check_structure,
    _check_topologies,
    _k_of,
    _lk_spec,
    _LKVariables,
    _names,
    _net_solve,
    _one_blas_thread,
    _phi,
    _positivity,
    _structured,
    _structures_for,
    _Unknowns,
    _use_ipm,
)
from .network_budget import DEFAULT_MAX_SECONDS, check_network_lmi_size
from .network_grouping import collapse, merged_phi, reduce_block
from .network_ipm import ipm_max_t_sparse, sparse_affine_blocks

__all__ = ["network_observer_gain"]


def _from_synthesis(S, K1, Ls, sig, dl, labels, method, structure, X0, lk, exact_check,
                    grouping=None):
    r"""The analysis certificate of K1 read off the synthesis solution, or None.

    The synthesis LMI at (X0, Y, M~) is the descriptor LMI of K1 = Y X0^{-1} after the
    congruence by :math:`T = I_N\otimes X_0`, so :math:`M = T^{-T}\tilde MT^{-1}` (every LK
    matrix; :math:`I_k\otimes T` for the k n-row Wirtinger slack) satisfy the descriptor
    LMI with :math:`P_2 = I_N\otimes X_0^{-1}`, :math:`P_3 = \varepsilon P_2`. The analysis
    block of :func:`certify_network` is :math:`[I; G_p]^T\Phi^{desc}_p[I; G_p]` (the
    descriptor term vanishes on :math:`\dot x = G_p\xi`), so the same M satisfy it. They are
    checked in numpy like any certificate; None if the check fails (then the analysis LMI
    is solved).
    """
    t0 = time.perf_counter()
    N, q = Ls.shape[2], S.shape[0]
    Ti = np.kron(np.eye(N), np.linalg.inv(X0))  # T^{-1}; X0 is q x q and well conditioned
    mats = {}
    for name, M in lk.items():
        k = M.shape[0] // (N * q)
        Tk = np.kron(np.eye(k), Ti)
        B = Tk.T @ M @ Tk
        mats[name] = 0.5 * (B + B.T) if name[0] != "X" else B
    # scale: the LMIs are homogeneous in the LK matrices; P <= I as in the analysis LMI
    scale = 1.0 / max(float(np.linalg.eigvalsh(mats["P"])[-1]), 1e-300)
    mats = {k: v * scale for k, v in mats.items()}
    prob = NetworkLMIProblem(method, S, K1, Ls, sig, dl, labels, structure, grouping)
    margins, worst = _numpy_margins(prob.numeric_blocks(mats), mats)
    if not worst > RTOL:
        return None
    return _finish(prob, S, K1, Ls, sig, dl, labels, mats, margins, worst,
                   "ipm (synthesis LMI)", "optimal", float("nan"), t0, exact_check,
                   {"from_synthesis": True})


# --------------------------------------------------------------------------- synthesis


class _NetworkSynthesisLMI:
    r"""Descriptor LMI in (X0, Y, LK matrices) with P2 = I_N (x) P20, P3 = eps P2.

    After the congruence by I_N (x) X0 (X0 = P20^{-1}) the descriptor row of topology p
    is (I_N (x) S X0) e_x - sum_l (L_{l,p} (x) Y) e_{tau_l} - (I_N (x) X0) e_d, linear in
    (X0, Y); K1 = Y X0^{-1}. The LK matrices have the given structure (the congruence
    keeps block-diagonal and I_N (x) M forms). cvxpy: eps is a DPP parameter (compiled
    once); in-house interior point: the blocks are affine in eps, their coefficients are
    built once for eps = 0 and eps = 1.
    """

    def __init__(self, method, S, Ls, sigmas, deltas, gain_bound, structure="kron",
                 grouping=None):
        P_, G, N, _ = Ls.shape
        q = S.shape[0]
        self.method, self.n, self.N, self.q = method, N * q, N, q
        self.S, self.Ls, self.sigmas_all = S, Ls, sigmas
        self.act = _active_groups(sigmas)
        self.sig = sigmas[self.act]
        self.dl = tuple(deltas[l] for l in self.act)
        self.gain_bound = gain_bound
        self.structure = structure
        self.grouping = grouping  # merged delay groups (network_grouping)
        if grouping is not None:
            of = grouping.cluster_of()
            self.g_sig = np.array([grouping.sigmas[of[l]] for l in self.act])
            self.g_dl = tuple(grouping.deltas[of[l]] for l in self.act)
            self.sig, self.dl = np.array(grouping.sigmas), tuple(grouping.deltas)
            self._T = collapse(method, grouping, self.act, N * q, True)
        self.spec = _lk_spec(method, N, q, self.dl, structure)
        self.unknowns = _Unknowns({**self.spec, "slack X0": [(q, False)], "gain Y": [(q, False)]})
        self._cvx = None
        self._ipm = None

    def _rows(self, X0, Y, kron):
        """Descriptor rows of every topology (block vectors; see the class docstring)."""
        N, Ls = self.N, self.Ls
        IX, ASX = kron(np.eye(N), X0), kron(np.eye(N), self.S @ X0)
        rows = []
        for p in range(Ls.shape[0]):
            row = {"x": ASX, "d": -IX}
            for l in range(Ls.shape[1]):
                if self.sigmas_all[l] == 0:
                    row["x"] = row["x"] - kron(Ls[p, l], Y)
            for j, l in enumerate(self.act):
                row[f"t{j}"] = -kron(Ls[p, l], Y)
            rows.append(row)
        return rows

    # ---- cvxpy model
    def _model(self):
        if self._cvx is None:
            lk = _LKVariables(self.method, self.N, self.q, self.dl, self.structure)
            q = self.q
            X0 = cp.Variable((q, q), name="X0")
            Y = cp.Variable((q, q), name="Y")
            eps = cp.Parameter(nonneg=True, value=1.0, name="eps")
            t = cp.Variable(name="t")
            vertex = []
            for row in self._rows(X0, Y, cp.kron):
                phi = self._block(lk.full, row, eps)
                vertex.append([phi << -t * np.eye(phi.shape[0])])
            common = lk.positivity(self.method, self.dl, t) + lk.bounds(RHO_SYN, RHO_SYN)
            common += [X0 + X0.T >> 2 * np.eye(q), norm_bound(X0, RHO_X),
                       norm_bound(Y, self.gain_bound)]
            prob = cp.Problem(cp.Maximize(t), common + [c for vc in vertex for c in vc])
            self._cvx = (X0, Y, eps, t, common, vertex, prob)
        return self._cvx

    # ---- in-house interior point
    def _ipm_blocks(self, parts, eps, only=None):
        q = self.q
        X0, Y = parts["slack X0"][0], parts["gain Y"][0]
        lkp = {k: v for k, v in parts.items() if k not in ("slack X0", "gain Y")}
        full = {name: _structured(vs, self.structure, self.N, q, _k_of(self.method, name),
                                  np.block, np.kron) for name, vs in lkp.items()}
        out = []
        for p, row in enumerate(self._rows(X0, Y, np.kron)):
            if only is None or p == only:
                out.append((-self._block(full, row, eps), 1))
        sz = self.n if self.structure == "full" else q
        for a in range(len(lkp["P"])):
            m = {name: vs[a] for name, vs in lkp.items()}
            out += [(M, 1) for _, M in _positivity(self.method, sz, m, self.dl)]
        for name, vs in lkp.items():
            if not name.startswith("X"):
                out += [(RHO_SYN * np.eye(v.shape[0]) - v, 0) for v in vs]
        I = np.eye(q)
        out += [(X0 + X0.T - 2.0 * I, 0),
                (np.block([[RHO_X * I, X0], [X0.T, RHO_X * I]]), 0),
                (np.block([[self.gain_bound * I, Y], [Y.T, self.gain_bound * I]]), 0)]
        return out

    def _ipm_eps_blocks(self, parts, only=None):
        """d/d eps of the topology blocks of :meth:`_ipm_blocks` (they come first):
        ``-He(e_d^T row)``, the eps term of the descriptor LMI (linear in X0, Y)."""
        X0, Y = parts["slack X0"][0], parts["gain Y"][0]
        names = _names(self.method, len(self.act), True)
        out = []
        for p, row in enumerate(self._rows(X0, Y, np.kron)):
            if only is None or p == only:
                B = _Blocks(names, self.n)
                for a, ca in row.items():
                    B.quad({"d": 1.0}, ca, {a: 1.0}, he=True)
                M = B.matrix()
                out.append((-(M if self.grouping is None else reduce_block(M, self._T)), 1))
        return out

    def _block(self, lkfull, row, eps):
        """Topology block of the descriptor LMI (merged: T' Phi T, network_grouping)."""
        if self.grouping is None:
            return _phi(self.method, self.n, lkfull, self.sig, self.dl, {"d": 1.0},
                        descriptor=(row, eps))
        return merged_phi(self.method, self.n, lkfull, self.grouping, self.act, self.g_sig,
                          self.g_dl, {"d": 1.0}, self._T, descriptor=(row, eps))

    def _solve_ipm(self, eps, only):
        key = only
        if self._ipm is None:
            self._ipm = {}
        if key not in self._ipm:  # affine in eps: the blocks at eps = 0 and the eps term
            b0 = sparse_affine_blocks(lambda v: self._ipm_blocks(v, 0.0, only), self.unknowns)
            be = sparse_affine_blocks(lambda v: self._ipm_eps_blocks(v, only), self.unknowns)
            self._ipm[key] = (b0, be)
        b0, be = self._ipm[key]
        blocks = [(B0 + eps * be[k][0], A0 + eps * be[k][1], d) if k < len(be) else (B0, A0, d)
                  for k, (B0, A0, d) in enumerate(b0)]
        x, t, status, _ = ipm_max_t_sparse(blocks, options=_IPM_SYNTHESIS)
        if x is None:
            return None, None, t, status, None
        vals = self.unknowns.unpack(x)
        lk = {name: _structured(vs, self.structure, self.N, self.q, _k_of(self.method, name),
                                np.block, np.kron)
              for name, vs in vals.items() if name not in ("slack X0", "gain Y")}
        return vals["slack X0"][0], vals["gain Y"][0], t, status, lk

    def solve(self, eps: float, solver: str | None, only: int | None = None):
        lk = None
        if _use_ipm(solver):
            X0, Y, tval, status, lk = self._solve_ipm(float(eps), only)
        else:
            X0v, Yv, epsp, t, common, vertex, prob = self._model()
            epsp.value = float(eps)
            if only is not None:
                prob = cp.Problem(cp.Maximize(t), common + vertex[only])
            _, status = _net_solve(prob, solver, _NET_SYNTHESIS_OPTIONS)
            tval = float(t.value) if t.value is not None else float("nan")
            X0, Y = X0v.value, Yv.value
        K1 = None
        if X0 is not None and Y is not None:
            K1 = np.linalg.solve(X0.T, Y.T).T  # K1 = Y X0^{-1}
        self.last = (X0, lk)
        return K1, tval, status


def _best_exact_margin(S, K1, Ls, sig):
    """Smallest exact delay margin theta* along the ray of the sigmas over the topologies
    (theta* >= 1 means every topology is stable at the constant delays theta sigma,
    theta < theta*)."""

    if not np.any(sig > 0):
        return np.inf
    worst = np.inf
    for groups in Ls:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                worst = min(worst, group_delay_margin(S, K1, groups, sig, theta_max=20.0))
        except UnstableAtZeroDelayError:
            return 0.0
    return worst


@_one_blas_thread
def _no_certified_gain(S, Ls, sig, dl, labels, method, gain_bound, solver, syn,
                       tried) -> LMIInfeasibleError:
    """The error of network_observer_gain when nothing certifies: the topologies at fault,
    every structure/eps tried and the exact margin of the best candidate (it carries
    ``best_K1`` and ``exact_margin``)."""
    best = max(tried, key=lambda r: np.nan_to_num(r[2], nan=-np.inf))
    bad = []
    if len(labels) > 1 and syn is not None:
        for p, label in enumerate(labels):
            _, tv, _ = syn.solve(best[1], solver, only=p)
            if not tv > 0:
                bad.append(label)
    where = (f"topolog{'ies' if len(bad) > 1 else 'y'} {', '.join(bad)} infeasible on "
             f"{'their' if len(bad) > 1 else 'its'} own" if bad else
             ("each topology feasible alone but not with common matrices" if len(labels) > 1
              else "the topology is infeasible"))
    K1b = best[4]
    margin = _best_exact_margin(S, K1b, Ls, sig) if K1b is not None else float("nan")
    eps_txt = ", ".join(f"{st}/{e:g}(t={tv:.2e}, {stat})" for st, e, tv, stat, _ in tried)
    exc = LMIInfeasibleError(
        f"no certified network K1: {where}; method={method!r}, sigmas={sig.tolist()}, "
        f"deltas={list(dl)}, gain_bound={gain_bound:g}; "
        + ("" if syn is None or syn.grouping is None else
           f"delay grouping {syn.grouping!r} (merged: more conservative); ")
        + f"structure/eps tried: {eps_txt}; "
        f"best exact margin of the best candidate K1: theta* = {margin:.4g} along the ray of "
        f"the sigmas (constant delays theta * sigmas are stable for theta < theta*). To try: "
        + _infeasible_hint(method, {st for st, *_ in tried})
        + ("" if syn is None or syn.grouping is None else
           "; or less merging: merge_groups=None (exact) or a larger integer, with a larger "
           "max_seconds / max_memory")
    )
    exc.best_K1 = K1b
    exc.exact_margin = margin
    return exc


def network_observer_gain(
    S: Any,
    topologies_groups: Any,
    sigmas: Any,
    deltas: Any,
    method: str = "jensen",
    *,
    topology_labels: Sequence[str] | None = None,
    gain_bound: float = 10.0,
    eps_grid: Sequence[float] = EPS_GRID,
    exact_check: bool = True,
    solver: str | None = None,
    structure: str | Sequence[str] = "auto",
    certify_structure: str | Sequence[str] = "auto",
    max_memory: Any = None,
    merge_groups: Any = None,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
) -> tuple[np.ndarray, NetworkCertificate]:
    r"""Synthesize one observer gain K1 for switching directed topologies and delay groups.

    Solves the descriptor form of the LMI of :func:`certify_network` (``docs/theory``:
    :doc:`/theory/generalized`) with :math:`\dot x` as a coordinate and the zero term
    :math:`2(x^TP_2^T + \dot x^TP_3^T)(Ax + \sum_lA_{l,p}x_{\tau_l} - \dot x)`, the slack
    restricted to :math:`P_2 = I_N\otimes P_{20}`, :math:`P_3 = \varepsilon P_2`. The
    congruence by :math:`\mathrm{diag}(I_N\otimes X_0, \dots)`, :math:`X_0 = P_{20}^{-1}`,
    maps :math:`P_2^TA \to I_N\otimes SX_0`, :math:`P_2^TA_{l,p} \to -(L_{l,p}\otimes Y)`,
    :math:`Y = K_1X_0`, and every LK matrix :math:`M \to (I_N\otimes X_0)^TM(I_N\otimes X_0)`
    (still free), so the LMI is linear; :math:`K_1 = YX_0^{-1}` (a solve). As in
    :func:`tvof_control.lmi.observer_gain`: :math:`X_0 + X_0^T\succeq2I`,
    :math:`\|X_0\|\le3`, :math:`\|Y\|\le` ``gain_bound``, eps line search nearest to 1
    first, stopping at the first eps with margin > 1e-3 whose K1 re-certifies. K1 is
    always re-certified by :func:`certify_network` (free matrices, :math:`\dot x`
    substituted, numpy check, exact roots); that certificate is returned.

    Parameters
    ----------
    S : array_like, shape (q, q)
    topologies_groups : sequence (P) of sequences (G) of array_like (N, N)
    sigmas : array_like, shape (G,)
    deltas : float, None or sequence of length G
    method : {"jensen", "wirtinger"}
    topology_labels : sequence of str, optional
    gain_bound : float, default 10
    eps_grid : sequence of float, default (0.1, 0.3, 1, 3)
    exact_check : bool, default True
    solver : str, optional
        As in :func:`certify_network`.
    structure : "auto" or a structure or sequence of them, default "auto"
        Structures of the LK matrices of the synthesis LMI, tried in order.
    certify_structure : "auto" or a structure or sequence of them, default "auto"
        Structures of the analysis LMI when the synthesis solution does not certify.
    max_memory : int, str or None
        Memory budget (None: half the available memory,
        :func:`tvof_control.utils.resources.default_max_memory`); the synthesis and
        analysis LMIs are sized before assembly and refused with
        :class:`~tvof_control.errors.LMISizeError` when they do not fit.
    merge_groups : None, "auto", int, partition or GroupMerge
        As in :func:`tvof_control.lmi.certify_network`: None the exact grouping, an
        integer K or a partition the sound merge of the delay groups (envelope bounds,
        shared LK matrices; :doc:`/theory/network` section 6), ``"auto"`` the exact
        grouping when its estimate fits ``max_memory`` and ``max_seconds``, else the
        merge into the most groups that fits. The synthesis and the certificate use the
        same grouping (``certificate.grouping``).
    max_seconds : float or None, default 300
        Time budget of the estimate for ``merge_groups="auto"`` (rough estimates,
        :mod:`tvof_control.lmi.network_budget`).

    Returns
    -------
    K1 : ndarray, shape (q, q)
    certificate : NetworkCertificate
        ``feasible`` is True; ``details`` adds ``eps``, ``eps_tried``,
        ``synthesis_margin``, ``synthesis_time``, ``certification_time``.

    Raises
    ------
    LMIInfeasibleError
        No eps gives a certified K1. The message names the topologies infeasible on
        their own (or says each is feasible alone but not jointly), the eps tried with
        their margins, and the best exact margin: for the K1 of the largest synthesis
        margin, the smallest :math:`\theta^*` over the topologies such that constant delays
        :math:`\theta\sigma`, :math:`\theta<\theta^*`, are stable
        (:func:`tvof_control.spectral.group_delay_margin`). The exception carries
        ``best_K1`` and ``exact_margin``.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> L_a = np.array([[1.0, 0.0], [-1.0, 1.0]])
    >>> L_b = np.array([[1.0, -1.0], [0.0, 1.0]])
    >>> K1, cert = network_observer_gain(S, [[L_a], [L_b]], [0.2], [0.1])
    >>> cert.feasible and cert.worst_exact_abscissa < 0
    True
    """
    t_start = time.perf_counter()
    method = _check_method(method)
    solver = _check_solver(solver)
    S = check_square(S, "S")
    Ls = _check_topologies(topologies_groups)
    sig, dl = _check_groups_delays(sigmas, deltas, Ls.shape[1], certify=True)
    labels = _labels(topology_labels, Ls.shape[0])
    gain_bound = check_number(gain_bound, "gain_bound", positive=True)
    exact_check = check_flag(exact_check, "exact_check")
    certify_structure = _check_structure(certify_structure)
    order = eps_search_order(eps_grid)
    structures = _structures_for(_check_structure(structure), method, Ls.shape, S.shape[0],
                                 synthesis=True)
    tried: list[tuple[str, float, float, str, np.ndarray | None]] = []
    rejected: set[tuple[str, float]] = set()

    solutions: dict[tuple[str, float], tuple[Any, Any]] = {}

    def certified(struct, eps, tval, K1):
        t0 = time.perf_counter()
        cert = None
        X0, lk = solutions.get((struct, eps), (None, None))
        if X0 is not None and lk:  # the synthesis solution itself, checked in numpy
            cert = _from_synthesis(S, K1, Ls, sig, dl, labels, method, struct, X0, lk,
                                   exact_check, grouping)
        if cert is None:  # else solve the analysis LMI with K1 fixed
            cert = certify_network(S, K1, Ls, sig, dl, method, topology_labels=labels,
                                   exact_check=exact_check, solver=solver,
                                   structure=certify_structure, max_memory=max_memory,
                                   merge_groups=grouping)
        if not cert.feasible:
            rejected.add((struct, eps))
            return None
        cert.details.update(
            eps=eps, eps_tried=[(st, e) for st, e, *_ in tried], synthesis_margin=tval,
            synthesis_method=method, synthesis_structure=struct,
            synthesis_time=t0 - t_start, certification_time=time.perf_counter() - t0,
        )
        if choice is not None:
            cert.details["grouping_choice"] = choice
        return cert

    syn = None
    act = _active_groups(sig)
    grouping, choice = resolve_grouping(merge_groups, method, Ls.shape, S.shape[0], sig, dl,
                                        structures[0], synthesis=True, solver=solver,
                                        max_memory=max_memory, max_seconds=max_seconds)
    size_deltas = [dl[l] for l in act] if grouping is None else list(grouping.deltas)
    for i, struct in enumerate(structures):
        try:
            check_network_lmi_size(method, Ls.shape[0], Ls.shape[2], S.shape[0],
                                   size_deltas, struct, synthesis=True,
                                   solver=solver, max_memory=max_memory,
                                   n_links=None if grouping is None else len(act))
        except LMISizeError:
            if i == 0 or len(structures) == 1:
                raise
            continue  # a larger structure of the "auto" cascade does not fit: skip it
        syn = _NetworkSynthesisLMI(method, S, Ls, sig, dl, float(gain_bound), struct, grouping)
        mine = []
        for eps in order:
            report_progress("network synthesis", f"structure {struct!r}, eps = {eps:g}",
                            len(tried) + 1)
            K1, tval, status = syn.solve(eps, solver)
            solutions[(struct, eps)] = syn.last
            tried.append((struct, eps, tval, status, K1))
            mine.append(tried[-1])
            if K1 is not None and tval > GOOD_MARGIN:
                cert = certified(struct, eps, tval, K1)
                if cert is not None:
                    return K1, cert
        for st, eps, tval, _status, K1 in sorted(
                mine, key=lambda r: -np.nan_to_num(r[2], nan=-np.inf)):
            if K1 is None or not tval > 0:
                break
            if (st, eps) in rejected:
                continue
            cert = certified(st, eps, tval, K1)
            if cert is not None:
                return K1, cert

    raise _no_certified_gain(S, Ls, sig, dl, labels, method, gain_bound, solver, syn, tried)


def _infeasible_hint(method: str, structures_tried: set[str]) -> str:
    """What else to try after a failed synthesis: only options that exist (keywords of
    :func:`network_observer_gain`, the same keys of ``lmi_options`` in ``design()``) and
    that were not already used."""
    opts = []
    if method != "wirtinger":
        opts.append("method='wirtinger'")
    opts.append("a larger gain_bound")
    # each structure restricts the previous one: only a more general one can add freedom
    general = min((STRUCTURES.index(s) for s in structures_tried), default=len(STRUCTURES))
    more = list(STRUCTURES[:general])[::-1]
    if more:
        opts.append(" or ".join(f"structure={s!r}" for s in more) + " (more freedom, slower)")
    return ("smaller delay bounds (below theta* * sigmas), a given K1, or the options "
            + ", ".join(opts) + " (keywords of network_observer_gain; in design(), keys of "
            "lmi_options)")

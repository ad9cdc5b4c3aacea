"""Scenario files: a whole TVOF problem, its gains and initial states in TOML.

A scenario file is parsed with :mod:`tomllib` and validated field by field;
formations and delays are expressions in t parsed by
:mod:`tvof_control.io.expressions` (no ``eval``). Everything is then built
through the public API (:class:`~tvof_control.model.TVOFProblem` and friends),
so their checks apply too. Every error is a
:class:`~tvof_control.errors.ScenarioError` whose message starts with the field
path, e.g. ``followers[2].B: expected 3 x m matrix (3 rows, as A), got 2 x 2``.
Unknown keys are refused (a typo must not pass silently).

Schema (indices 0-based; ``[[x]]`` is a TOML array of tables)::

    name = "my-scenario"              # optional (default: file stem or "scenario")
    description = "..."               # optional
    t_final = 50.0                    # horizon, s

    [leaders]                         # all leaders share S and U
    S = [[0, -1], [1, 0]]             # q x q
    U = [[1, 0]]                      # p x q
    z0 = [[1, 0], [0, 1]]             # one row per leader: M x q
    names = ["l1", "l2"]              # optional, M strings

    [[followers]]                     # one table per follower (or per group)
    A = [[0]]                         # n x n
    B = [[1]]                         # n x m
    C = [[1]]                         # p x n
    name = "f1"                       # optional; a list of k names with copies = k
    copies = 1                        # optional: k identical followers

    [[topologies]]
    name = "G1"                       # optional
    directed = false                  # optional; true: edges are [sender, receiver]
    edges = [[0, 1], [1, 2]]          # follower pairs, or [i, j, weight]
    informed = [0]                    # followers that hear every leader
    weights = [1.0, 1.0]              # optional, one per edge (default 1)
    leader_weights = [1.0, 1.0]       # optional: M weights, or one row per informed follower

    [switching]                       # optional with a single topology
    dwell = 10.0                      # periodic switching ...
    order = ["G1", "G2"]              # ... cycling through these (names or indices)
    # or: switch_times = [0, 10, 25] and sequence = [0, 1, 0]

    [delay]
    tau = "0.05 + 0.01*cos(t)"        # expression in t, or a number (every link not listed)
    bound = 0.06                      # sigma (optional for a constant tau)
    rate_bound = 0.01                 # delta (optional for a constant tau)
    [[delay.link]]                    # optional: the link from follower 0 to follower 1
    from = 0
    to = 1
    tau = 0.02                        # (and bound, rate_bound as above)
    [[delay.leader]]                  # optional: the leader links of one informed follower
    follower = 0
    tau = 0.01

    [formation]
    h = [["cos(t)", "sin(t)"], ...]   # N rows of q expressions (or numbers)

    [initial]
    x0 = [[0.1], [0.2], ...]          # one vector per follower (length n_i)
    zeta0 = [[0, 0], ...]             # optional, N x q (default 0)

    [design]                          # optional: Algorithm 1 options
    K2 = "place"                      # "place" | "lqr" | matrix | list of matrices
    poles = [-1, -2]                  # with "place": one list, or one per follower;
                                      #   complex poles as strings "-1+2j"
    Q = [[1]]                         # with "lqr": matrix or one per follower (optional)
    R = [[1]]                         # with "lqr" (optional)
    K1 = [[0.3, 0], [0, 0.3]]         # matrix, or "lmi" (certified synthesis)
    G = ["none", "place", "lqe"]      # output feedback: "place" | "lqe" | "none" | matrix,
                                      #   one for all or one per follower
    observer_poles = [[], [-4, -5], []]   # with "place" ([] for the other followers)
    QN = [[1, 0], [0, 1]]             # with "lqe": process noise (optional)
    RN = [[1]]                        # with "lqe": measurement noise (optional)
    [design.lmi]                      # options of tvof_control.lmi.observer_gain with K1 = "lmi"
    method = "jensen"
    structure = ["kron", "agent"]     # directed / per-link delays only: "auto", "kron",
                                      #   "agent", "full" or a list tried in order

    [extras]                          # optional presentation data (numbers, strings)
    leader_height = 5.0

    [communication]                   # optional: real links in simulations (default continuous)
    period = 0.1                      # sampled: every agent sends at m*T ...
    # check_period = 0.01             # ... or event-triggered: checks at l*h with
    # [communication.trigger]         #   a send when |v - v_last| >= c0 + c1 exp(-alpha t)
    # c0 = 0.5
    # c1 = 2.0
    # alpha = 0.1
    loss = 0.2                        # optional: loss probability per packet and link
    seed = 3                          # optional (with loss; default 0)
    quantization = 0.01               # optional: step of the uniform quantizer

:func:`load_scenario` returns a :class:`FileScenario` (a
:class:`tvof_control.Scenario` that remembers its design options);
:func:`dump_scenario` writes one back as TOML.
"""

from __future__ import annotations

import math
import pathlib
import tomllib
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..errors import LMIOptionError, ScenarioError, UnusedDelayWarning
from ..model.agents import as_follower
from ..model.delay import Delay, LinkDelays
from ..model.formation import Formation
from ..model.problem import TVOFProblem
from ..model.switching import SwitchingSignal
from ..model.topology import Topology
from ..simulation.communication import Communication, EventTrigger
from ..synthesis.algorithm import Design, design
from ..synthesis.gains import check_k2, check_observer_gain
from ..synthesis.options import check_network_structure, network_only_message, weight
from .expressions import Expression, parse_expression
from .files import describe_path, read_regular_file
from .scenario_fields import (  # noqa: F401 - the field validators, used below
    LIMITS,
    _bool,
    _dim,
    _fail,
    _int,
    _join,
    _kind,
    _list,
    _matrix,
    _real,
    _show_int,
    _string,
    _system_name,
    _table,
    _too_large,
    _vector,
    _wrap,
)
from .scenario_type import Scenario
from .toml_text import _is_table_array, _toml_key, _toml_table, _toml_value

__all__ = ["FileScenario", "load_scenario", "dump_scenario", "data_path", "LIMITS"]

# Horizon of the delay-bound check at load time (the simulator re-checks its own horizon).
_DELAY_CHECK_HORIZON = 1000.0
_LMI_OPTIONS = ("method", "objective", "order", "alpha", "gain_bound", "eps_grid",
                "certify_method", "tol", "solver", "switching", "pieces", "structure",
                "merge_groups", "max_seconds")


def data_path(name: str) -> pathlib.Path:
    """Path of a scenario file shipped with the package, e.g. ``data_path("example1")``.

    Parameters
    ----------
    name : str
        The file's stem, with or without ``.toml`` (``tvof-control examples`` lists
        them).

    Returns
    -------
    pathlib.Path
        Inside the installed package's ``data`` folder; it need not exist (check
        ``.is_file()``).

    Examples
    --------
    >>> data_path("example1").name, data_path("example1.toml").is_file()
    ('example1.toml', True)
    >>> data_path("no_such_scenario").is_file()
    False
    """
    stem = name[:-5] if name.endswith(".toml") else name
    return pathlib.Path(__file__).resolve().parent.parent / "data" / f"{stem}.toml"


# --------------------------------------------------------------------------- scenario type


@dataclass(frozen=True, eq=False, repr=False)
class FileScenario(Scenario):
    """A :class:`~tvof_control.Scenario` loaded from a file.

    Attributes
    ----------
    design_options : dict
        Keyword arguments of :func:`tvof_control.design` (``K2``, ``poles``,
        ``Q``, ``R``, ``K1``, ``lmi_options``, ``G``, ``observer_poles``, ``QN``,
        ``RN``), as given in the file (a ``"none"`` G is None, a ``[]`` entry
        of a per-follower list is None).
        When ``K1`` or ``K2`` are not matrices, :attr:`K1` is None and
        :attr:`K2` is empty; :meth:`design` computes them.
    data : dict
        The validated TOML document (used by :func:`dump_scenario`).
    source : str
        Where the scenario came from (a path, or ``"<text>"``).

    Examples
    --------
    >>> sc = load_scenario(data_path("example1"))
    >>> type(sc).__name__, sc.name, sc.t_final, sorted(sc.design_options)
    ('FileScenario', 'example1', 50.0, ['K1', 'K2'])
    >>> sc.design()
    <Design: N=4, K2 by given, K1 set, beta=[0.3333, 0.3333, 0.3333], lambda in [0.6972, 6]>
    """

    design_options: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict, repr=False)
    source: str = "<text>"

    def design(self, **overrides: Any) -> Design:
        """Run Algorithm 1 with the file's design options; keyword arguments override.

        Overriding a method drops the file's options that only the file's method used
        (e.g. ``design(K1=matrix)`` on a file with ``K1 = "lmi"`` and ``[design.lmi]``
        drops the LMI options, ``design(K2="lqr")`` drops the file's poles), unless
        they are given again.

        Parameters
        ----------
        **overrides
            Keyword arguments of :func:`tvof_control.design`.

        Returns
        -------
        Design
        """
        kw = dict(self.design_options)
        for key, uses in _DEPENDENT_OPTIONS.items():
            if key in overrides:
                methods = _methods(overrides[key])
                for dep, method in uses:
                    if dep not in overrides and method not in methods:
                        kw.pop(dep, None)
        kw.update(overrides)
        return design(self.problem, **kw)


# Options of design() that only one method of another option uses.
_DEPENDENT_OPTIONS = {"K2": (("poles", "place"), ("Q", "lqr"), ("R", "lqr")),
                      "K1": (("lmi_options", "lmi"),),
                      "G": (("observer_poles", "place"), ("QN", "lqe"), ("RN", "lqe"))}


def _methods(value: Any) -> set[str]:
    """The method names in an option value ("place", or a per-follower list of them)."""
    if isinstance(value, str):
        return {value.lower()}
    if isinstance(value, (list, tuple)):
        return {v.lower() for v in value if isinstance(v, str)}
    return set()


# --------------------------------------------------------------------------- sections


def _leaders(doc: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    sec = _table(doc["leaders"], "leaders", ("S", "U", "z0"), ("names",))
    S = _matrix(sec["S"], "leaders.S", names=("q", "q"))
    q = S.shape[0]
    if S.shape[1] != q:
        raise _fail("leaders.S", f"expected a square q x q matrix, got {q} x {S.shape[1]}")
    U = _matrix(sec["U"], "leaders.U", None, q, names=("p", "q"), note=" (q columns, as S)")
    z0 = _matrix(sec["z0"], "leaders.z0", None, q, names=("M", "q"),
                 note=" (one row per leader)", max_rows="agents")
    M = z0.shape[0]
    if M > LIMITS["agents"]:
        raise _fail("leaders.z0", f"too many leaders ({M})")
    names = [f"leader{k + 1}" for k in range(M)]
    if "names" in sec:
        raw = _list(sec["names"], "leaders.names", M)
        names = [_system_name(s, f"leaders.names[{k}]") for k, s in enumerate(raw)]
    return S, U, z0, names


def _followers(doc: dict[str, Any], p: int) -> tuple[list[ct.StateSpace], list[str]]:
    groups = _list(doc["followers"], "followers", limit=LIMITS["agents"])
    if not groups:
        raise _fail("followers", "expected at least one follower")
    systems: list[ct.StateSpace] = []
    paths: list[str] = []
    for g, entry in enumerate(groups):
        path = f"followers[{g}]"
        sec = _table(entry, path, ("A", "B", "C"), ("name", "copies"))
        A = _matrix(sec["A"], f"{path}.A", names=("n", "n"))
        n = A.shape[0]
        if A.shape[1] != n:
            raise _fail(f"{path}.A", f"expected a square n x n matrix, got {n} x {A.shape[1]}")
        B = _matrix(sec["B"], f"{path}.B", n, None, names=("n", "m"),
                    note=f" ({n} rows, as A)")
        C = _matrix(sec["C"], f"{path}.C", p, n, names=("p", "n"),
                    note=f" (p = {p} outputs as the leaders' U, n = {n} as A)")
        k = _int(sec.get("copies", 1), f"{path}.copies", 1, int(LIMITS["agents"]))
        if len(systems) + k > LIMITS["agents"]:
            raise _fail(f"{path}.copies", f"too many followers (at most {int(LIMITS['agents'])})")
        if "name" not in sec:
            names = [f"follower{len(systems) + c + 1}" for c in range(k)]
        elif isinstance(sec["name"], list):
            raw = _list(sec["name"], f"{path}.name", k)
            names = [_system_name(s, f"{path}.name[{c}]") for c, s in enumerate(raw)]
        else:
            base = _system_name(sec["name"], f"{path}.name")
            names = [base] if k == 1 else [f"{base}{c + 1}" for c in range(k)]
        for c in range(k):
            index = len(systems)
            sys_ = ct.ss(A, B, C, np.zeros((p, B.shape[1])), name=names[c])
            if c == 0:  # the copies are the same system: its rank and PBH tests run once
                _wrap(path, lambda s=sys_, i=index: as_follower(s, i))
            systems.append(sys_)
            paths.append(path)
    return systems, paths


def _leader_systems(S: np.ndarray, U: np.ndarray, names: list[str]) -> list[ct.StateSpace]:
    q, p = S.shape[0], U.shape[0]
    out = []
    for nm in names:
        try:
            out.append(ct.ss(S, np.zeros((q, 0)), U, np.zeros((p, 0)), name=nm))
        except (ValueError, IndexError):
            # python-control 0.10.2 cannot build a zero-input single-output system
            # (its issue #1176); a zero input column is tolerated by the model.
            out.append(ct.ss(S, np.zeros((q, 1)), U, np.zeros((p, 1)), name=nm))
    return out


def _topologies(doc: dict[str, Any], N: int, M: int) -> list[Topology]:
    entries = _list(doc["topologies"], "topologies", limit=LIMITS["topologies"])
    if not entries:
        raise _fail("topologies", "expected at least one topology")
    tops: list[Topology] = []
    for j, entry in enumerate(entries):
        path = f"topologies[{j}]"
        sec = _table(entry, path, ("edges", "informed"),
                     ("name", "directed", "weights", "leader_weights"))
        name = _string(sec["name"], f"{path}.name") if "name" in sec else f"G{j + 1}"
        directed = _bool(sec.get("directed", False), f"{path}.directed")
        pair = "[sender, receiver]" if directed else "[i, j]"
        raw_edges = _list(sec["edges"], f"{path}.edges", limit=LIMITS["edges"])
        weights = None
        if "weights" in sec:
            wl = _list(sec["weights"], f"{path}.weights", len(raw_edges))
            weights = [_real(w, f"{path}.weights[{e}]", nonnegative=True)
                       for e, w in enumerate(wl)]
        edges: list[tuple[int, int, float]] = []
        for e, raw in enumerate(raw_edges):
            ep = f"{path}.edges[{e}]"
            if not isinstance(raw, list) or len(raw) not in (2, 3):
                raise _fail(ep, f"expected {pair} or {pair[:-1]}, weight], got {_kind(raw)}"
                            + (f" of length {len(raw)}" if isinstance(raw, list) else ""))
            i = _int(raw[0], f"{ep}[0]", 0, N - 1)
            k = _int(raw[1], f"{ep}[1]", 0, N - 1)
            if i == k:
                raise _fail(ep, f"self-loop [{i}, {k}]")
            w = _real(raw[2], f"{ep}[2]", nonnegative=True) if len(raw) == 3 else 1.0
            if weights is not None:
                if len(raw) == 3:
                    raise _fail(ep, "weight given both in the edge and in 'weights'")
                w = weights[e]
            edges.append((i, k, w))
        informed_raw = _list(sec["informed"], f"{path}.informed", limit=N)
        informed = [_int(v, f"{path}.informed[{k}]", 0, N - 1)
                    for k, v in enumerate(informed_raw)]
        if len(set(informed)) != len(informed):
            raise _fail(f"{path}.informed", "a follower is listed twice")
        lw: Any = None
        if "leader_weights" in sec:
            raw = sec["leader_weights"]
            lp = f"{path}.leader_weights"
            if isinstance(raw, list) and raw and all(isinstance(r, list) for r in raw):
                mat = _matrix(raw, lp, len(informed), M, names=("informed", "M"),
                              note=" (one row per informed follower)")
                lw = {i: mat[r] for r, i in enumerate(informed)}
            else:
                lw = _vector(raw, lp, M)
            if np.any(np.asarray(list(lw.values()) if isinstance(lw, dict) else lw) < 0):
                raise _fail(lp, "leader weights must be >= 0")
        tops.append(_wrap(path, lambda ed=edges, inf=informed, lw=lw, nm=name, di=directed:
                          Topology.from_edges(N, M, ed, inf, leader_weights=lw, name=nm,
                                              directed=di)))
    return tops


def _topology_index(v: Any, path: str, tops: list[Topology]) -> int:
    if isinstance(v, str):
        names = [G.name for G in tops]
        if v not in names:
            raise _fail(path, f"no topology named {v[:40]!r} (names: {', '.join(map(str, names))})")
        if names.count(v) > 1:
            raise _fail(path, f"topology name {v!r} is not unique; use an index")
        return names.index(v)
    return _int(v, path, 0, len(tops) - 1)


def _switching(doc: dict[str, Any], tops: list[Topology], t_final: float) -> SwitchingSignal:
    if "switching" not in doc:
        if len(tops) > 1:
            raise _fail("switching", f"missing required field ({len(tops)} topologies need a "
                        "switching signal: dwell or switch_times)")
        return SwitchingSignal.constant(tops[0])
    sec = _table(doc["switching"], "switching", (),
                 ("dwell", "order", "switch_times", "sequence"))
    has_dwell, has_times = "dwell" in sec, "switch_times" in sec
    if has_dwell == has_times:
        raise _fail("switching", "give exactly one of 'dwell' (periodic switching) and "
                    "'switch_times'")
    if has_dwell:
        if "sequence" in sec:
            raise _fail("switching.sequence", "goes with 'switch_times'; with 'dwell' use "
                        "'order'")
        dwell = _real(sec["dwell"], "switching.dwell", positive=True)
        ratio = t_final / dwell  # inf for a subnormal dwell such as 1e-320
        if not ratio <= LIMITS["intervals"]:
            raise _fail("switching.dwell", f"dwell = {dwell:g} s gives {ratio:.3g} switching "
                        f"intervals up to t_final = {t_final:g}; at most "
                        f"{int(LIMITS['intervals'])} (dwell >= "
                        f"{t_final / LIMITS['intervals']:g} s)")
        n = math.ceil(ratio - 1e-12)
        n = max(n, 1)
        if "order" in sec:
            raw = _list(sec["order"], "switching.order", limit=LIMITS["intervals"])
            if not raw:
                raise _fail("switching.order", "expected at least one topology")
            order = [_topology_index(v, f"switching.order[{k}]", tops) for k, v in enumerate(raw)]
        else:
            order = list(range(len(tops)))
        times = dwell * np.arange(n)
        seq = [order[k % len(order)] for k in range(n)]
        return _wrap("switching", lambda: SwitchingSignal(tops, times, seq))
    if "order" in sec:
        raise _fail("switching.order", "goes with 'dwell'; with 'switch_times' use 'sequence'")
    raw_t = _list(sec["switch_times"], "switching.switch_times", limit=LIMITS["intervals"])
    if not raw_t:
        raise _fail("switching.switch_times", "expected at least one time (the first is 0)")
    times = np.array([_real(v, f"switching.switch_times[{k}]") for k, v in enumerate(raw_t)])
    if "sequence" in sec:
        raw_s = _list(sec["sequence"], "switching.sequence", len(raw_t))
        seq = [_topology_index(v, f"switching.sequence[{k}]", tops) for k, v in enumerate(raw_s)]
    else:
        seq = None
    return _wrap("switching", lambda: SwitchingSignal(tops, times, seq))


_DELAY_KEYS = ("tau", "bound", "rate_bound", "link", "leader")


def _one_delay(sec: dict[str, Any], path: str, t_final: float,
               cache: dict[tuple[Any, ...], Delay]) -> Delay:
    """The Delay of ``tau``, ``bound``, ``rate_bound`` in ``sec`` (a table at ``path``).

    Equal entries (the same expression text, bounds and rate bounds) give one Delay
    object, so that their links form one delay group.
    """
    tau = parse_expression(sec["tau"], f"{path}.tau", probe=(0.0, t_final))
    if tau.is_constant:
        c = float(tau(0.0))
        bound = _real(sec.get("bound", c), f"{path}.bound", nonnegative=True)
        rate = _real(sec.get("rate_bound", 0.0), f"{path}.rate_bound", nonnegative=True)
        key: tuple[Any, ...] = ("constant", c, bound, rate)
        if key not in cache:
            cache[key] = _wrap(path, lambda: Delay(c, bound, rate))
        return cache[key]
    for k in ("bound", "rate_bound"):
        if k not in sec:
            raise _fail(f"{path}.{k}", "missing required field (needed for a time-varying "
                        "tau; it is the bound used by the LMI)")
    bound = _real(sec["bound"], f"{path}.bound", nonnegative=True)
    rate = _real(sec["rate_bound"], f"{path}.rate_bound", nonnegative=True)
    key = ("expression", "".join(tau.text.split()), bound, rate)
    if key not in cache:
        horizon = min(t_final, _DELAY_CHECK_HORIZON)
        cache[key] = _wrap(path, lambda: Delay(tau, bound, rate, derivative=tau.derivative(),
                                               check_horizon=horizon))
    return cache[key]


def _links(tops: list[Topology]) -> set[tuple[int, int]]:
    """Every follower link ``(receiver, sender)`` of any topology (W_F[i, j] > 0)."""
    out: set[tuple[int, int]] = set()
    for G in tops:
        W = G.W_F_sparse
        rows = np.repeat(np.arange(W.shape[0]), np.diff(W.indptr))
        out.update(zip(rows.tolist(), W.indices.tolist(), strict=True))
    return out


def _delay(doc: dict[str, Any], t_final: float, tops: list[Topology]) -> Delay | LinkDelays:
    sec = _table(doc["delay"], "delay", (), _DELAY_KEYS)
    cache: dict[tuple[Any, ...], Delay] = {}
    raw_links = _list(sec.get("link", []), "delay.link", limit=LIMITS["edges"])
    raw_leader = _list(sec.get("leader", []), "delay.leader", limit=LIMITS["agents"])
    if not raw_links and not raw_leader:      # one delay on every link (the paper's case)
        if "tau" not in sec:
            raise _fail("delay.tau", "missing required field")
        return _one_delay(sec, "delay", t_final, cache)
    N = tops[0].n_followers
    default = None
    if "tau" in sec:
        default = _one_delay(sec, "delay", t_final, cache)
    else:
        for key in ("bound", "rate_bound"):
            if key in sec:
                raise _fail(f"delay.{key}", "goes with delay.tau (the delay of every link not "
                            "listed), which is not given")
    links = _links(tops)
    follower: dict[tuple[int, int], Delay] = {}
    unused: set[Any] = set()
    for k, entry in enumerate(raw_links):
        p = f"delay.link[{k}]"
        ent = _table(entry, f"delay.link[{k}]", ("from", "to", "tau"),
                     ("bound", "rate_bound"))
        j = _int(ent["from"], f"{p}.from", 0, N - 1)
        i = _int(ent["to"], f"{p}.to", 0, N - 1)
        if i == j:
            raise _fail(p, f"from = to = {i}: a follower does not send to itself")
        if (i, j) in follower or (i, j) in unused:
            raise _fail(p, f"the link from follower {j} to follower {i} is listed twice")
        delay_ij = _one_delay(ent, p, t_final, cache)
        if (i, j) not in links:
            unused.add((i, j))
            warnings.warn(f"{p}: no topology has the link from follower {j} to follower {i} "
                          f"(an edge [{j}, {i}] of a directed topology, or [{j}, {i}] / "
                          f"[{i}, {j}] of an undirected one); its delay is ignored",
                          UnusedDelayWarning, stacklevel=2)
            continue
        follower[(i, j)] = delay_ij
    informed = {i for G in tops for i in G.informed}
    leader: dict[int, Delay] = {}
    for k, entry in enumerate(raw_leader):
        p = f"delay.leader[{k}]"
        ent = _table(entry, f"delay.leader[{k}]", ("follower", "tau"), ("bound", "rate_bound"))
        i = _int(ent["follower"], f"{p}.follower", 0, N - 1)
        if i in leader or ("leader", i) in unused:
            raise _fail(f"{p}.follower", f"the leader links of follower {i} are listed twice")
        delay_i = _one_delay(ent, p, t_final, cache)
        if i not in informed:
            unused.add(("leader", i))
            warnings.warn(f"{p}.follower: follower {i} hears no leader in any topology "
                          f"(informed followers: {sorted(informed)}); its delay is ignored",
                          UnusedDelayWarning, stacklevel=2)
            continue
        leader[i] = delay_i
    ld = _wrap("delay", lambda: LinkDelays(follower=follower, leader=leader, default=default))
    # every link not listed needs the default (a message with the field, not the model's)
    if default is None:
        missing = sorted(links - set(follower))
        orphans = sorted(informed - set(leader))
        if missing:
            i, j = missing[0]
            raise _fail("delay.tau", f"missing required field: the link from follower {j} to "
                        f"follower {i} is not listed in [[delay.link]] ({len(missing)} link(s) "
                        "are not); tau is the delay of every link not listed")
        if orphans:
            raise _fail("delay.tau", f"missing required field: the leader links of follower "
                        f"{orphans[0]} are not listed in [[delay.leader]]; tau is the delay of "
                        "every link not listed")
    return ld


class _ExpressionMatrix:
    """h(t) from an N x q array of expressions: (N, q) for scalar t, (..., N, q) otherwise."""

    def __init__(self, exprs: list[list[Expression]]) -> None:
        self.exprs = exprs
        self.shape = (len(exprs), len(exprs[0]))

    def __call__(self, t: Any) -> np.ndarray:
        t = np.asarray(t)
        dtype = complex if np.iscomplexobj(t) else float
        out = np.empty(t.shape + self.shape, dtype=dtype)
        for i, row in enumerate(self.exprs):
            for j, e in enumerate(row):
                out[..., i, j] = e(t)
        return out


def _formation(doc: dict[str, Any], N: int, q: int, t_final: float
               ) -> tuple[Formation, list[list[Expression]]]:
    sec = _table(doc["formation"], "formation", ("h",))
    rows = _list(sec["h"], "formation.h", limit=LIMITS["agents"])
    if len(rows) != N:
        raise _fail("formation.h", f"expected {N} rows (one per follower), got {len(rows)}")
    exprs: list[list[Expression]] = []
    for i, row in enumerate(rows):
        vals = _list(row, f"formation.h[{i}]", limit=LIMITS["matrix_dim"])
        if len(vals) != q:
            raise _fail(f"formation.h[{i}]", f"expected {q} expressions (q = {q}, the leader "
                        f"state size), got {len(vals)}")
        exprs.append([parse_expression(v, f"formation.h[{i}][{j}]", probe=(0.0, t_final))
                      for j, v in enumerate(vals)])
    h = _ExpressionMatrix(exprs)
    hdot = _ExpressionMatrix([[e.derivative() for e in row] for row in exprs])
    return _wrap("formation", lambda: Formation(h, hdot, vectorized=True)), exprs


def _initial(doc: dict[str, Any], n: list[int], q: int) -> tuple[list[np.ndarray], np.ndarray]:
    sec = _table(doc["initial"], "initial", ("x0",), ("zeta0",))
    raw = _list(sec["x0"], "initial.x0", len(n))
    x0 = [_vector(v, f"initial.x0[{i}]", n[i]) for i, v in enumerate(raw)]
    N = len(n)
    if "zeta0" in sec:
        zeta0 = _matrix(sec["zeta0"], "initial.zeta0", N, q, names=("N", "q"),
                        max_rows="agents")
    else:
        zeta0 = np.zeros((N, q))
    return x0, zeta0


def _poles(v: Any, path: str) -> list[complex]:
    vals = _list(v, path, limit=LIMITS["matrix_dim"])
    out: list[complex] = []
    for k, x in enumerate(vals):
        p = f"{path}[{k}]"
        if isinstance(x, str):
            if len(x) > 60:
                raise _fail(p, "pole string too long")
            try:
                z = complex(x.replace(" ", ""))  # complex() parses, it does not evaluate
            except ValueError:
                raise _fail(p, f"expected a number or a complex string like '-1+2j', got "
                            f"{x[:40]!r}") from None
            if not (math.isfinite(z.real) and math.isfinite(z.imag)):
                raise _fail(p, "pole is not finite")
            out.append(z)
        else:
            out.append(complex(_real(x, p)))
    return out


def _per_follower(v: Any, path: str, N: int, single: Callable[[Any, str, int], Any],
                  is_single: Callable[[Any], bool]) -> list[Any]:
    if is_single(v):
        return [single(v, path, i) for i in range(N)]
    vals = _list(v, path)
    if len(vals) != N:
        raise _fail(path, f"expected one value for all followers or a list of N = {N}, got a "
                    f"list of {len(vals)}")
    return [single(x, f"{path}[{i}]", i) for i, x in enumerate(vals)]


def _depth(v: Any) -> int:
    d = 0
    while isinstance(v, list) and v:
        d, v = d + 1, v[0]
    return d


def _design_options(doc: dict[str, Any], problem: TVOFProblem
                    ) -> tuple[dict[str, Any], np.ndarray | None, list[np.ndarray]]:
    sec = _table(doc.get("design", {}), "design", (), ("K1", "K2", "poles", "Q", "R", "lmi",
                                                       "G", "observer_poles", "QN", "RN"))
    fdata = problem.follower_data
    N, q = problem.N, problem.q
    opts: dict[str, Any] = {}
    K2v = sec.get("K2", "place" if "poles" in sec else "lqr")
    K2_mats: list[np.ndarray] = []
    if isinstance(K2v, str):
        method = K2v.lower()
        if method not in ("place", "lqr"):
            raise _fail("design.K2", f'expected "place", "lqr" or matrices, got {K2v[:40]!r}')
        opts["K2"] = method
        if method == "place":
            if "poles" not in sec:
                raise _fail("design.poles", 'missing required field (K2 = "place" needs poles)')

            def one_poles(v: Any, path: str, i: int) -> list[complex]:
                pl = _poles(v, path)
                if len(pl) != fdata[i].n:
                    raise _fail(path, f"expected {fdata[i].n} poles for {fdata[i].label} "
                                f"(n = {fdata[i].n}), got {len(pl)}")
                return pl

            opts["poles"] = _per_follower(sec["poles"], "design.poles", N, one_poles,
                                          lambda v: _depth(v) == 1)
        else:
            for key, dim in (("Q", "n"), ("R", "m")):
                if key in sec:
                    def one(v: Any, path: str, i: int, dim: str = dim, key: str = key
                            ) -> np.ndarray:
                        k = fdata[i].n if dim == "n" else fdata[i].m
                        return _weight(v, path, k, dim, key, definite=key == "R")

                    opts[key] = _per_follower(sec[key], f"design.{key}", N, one,
                                              lambda v: _depth(v) == 2)
        for key in ("poles", "Q", "R"):
            if key in sec and key not in opts:
                raise _fail(f"design.{key}", f'not used with K2 = "{method}"')
    else:
        for key in ("poles", "Q", "R"):
            if key in sec:
                raise _fail(f"design.{key}", "not used when K2 is given as matrices")

        def one_k2(v: Any, path: str, i: int) -> np.ndarray:
            d = fdata[i]
            K = _matrix(v, path, d.m, d.n, names=("m", "n"), note=f" for {d.label}")

            return _wrap(path, lambda: check_k2(d.A, d.B, K, who=d.label))

        K2_mats = _per_follower(K2v, "design.K2", N, one_k2, lambda v: _depth(v) == 2)
        opts["K2"] = K2_mats
    K1_mat: np.ndarray | None = None
    if "K1" in sec:
        K1v = sec["K1"]
        if isinstance(K1v, str):
            if K1v.lower() != "lmi":
                raise _fail("design.K1", f'expected a q x q matrix or "lmi", got {K1v[:40]!r}')
            opts["K1"] = "lmi"
        else:
            K1_mat = _matrix(K1v, "design.K1", q, q, names=("q", "q"))
            opts["K1"] = K1_mat
    if "lmi" in sec:
        if not isinstance(opts.get("K1"), str):
            raise _fail("design.lmi", 'LMI options are used only with K1 = "lmi"')
        lmi = _table(sec["lmi"], "design.lmi", (), _LMI_OPTIONS)
        lopts: dict[str, Any] = {}
        for key, v in lmi.items():
            p = f"design.lmi.{key}"
            if key in ("method", "objective", "certify_method", "solver", "switching"):
                lopts[key] = _string(v, p)
            elif key == "pieces":
                lopts[key] = _int(v, p, 1, 16)
            elif key == "order":
                lopts[key] = _int(v, p, 0, 1000)
            elif key == "eps_grid":
                lopts[key] = tuple(_real(x, f"{p}[{k}]", positive=True)
                                   for k, x in enumerate(_list(v, p, limit=100)))
            elif key == "structure":
                lopts[key] = _lmi_structure(v, p, problem)
            elif key == "merge_groups":
                lopts[key] = _merge_groups(v, p)
            elif key == "max_seconds":
                lopts[key] = _real(v, p, positive=True)
            else:
                lopts[key] = _real(v, p, nonnegative=True)
        opts["lmi_options"] = lopts
    opts.update(_observer_options(sec, problem))
    return opts, K1_mat, K2_mats


def _merge_groups(v: Any, path: str) -> Any:
    """``merge_groups``: "auto", a number of groups K >= 1, or a partition of the 0-based
    delay-group indices (a list of lists); LMIOptions checks it further."""
    if isinstance(v, str):
        if v != "auto":
            raise _fail(path, f'expected "auto", a number of groups or a partition, got {v!r}')
        return v
    if isinstance(v, list):
        return [[_int(i, f"{path}[{a}][{b}]", 0, LIMITS["agents"] ** 2)
                 for b, i in enumerate(_list(part, f"{path}[{a}]", limit=LIMITS["edges"]))]
                for a, part in enumerate(_list(v, path, limit=LIMITS["edges"]))]
    return _int(v, path, 1, LIMITS["edges"])


def _lmi_structure(v: Any, path: str, problem: TVOFProblem) -> Any:
    """``[design.lmi] structure``: the rules (and messages) of ``design(lmi_options=
    {"structure": ...})``, with the file's key in the message."""

    if isinstance(v, str):
        v = _string(v, path)
    elif isinstance(v, list):
        v = _list(v, path, limit=16)
    try:
        out = check_network_structure(v, name=path)
    except LMIOptionError as exc:
        raise ScenarioError(str(exc)) from None
    if not (problem.directed or not problem.uniform_delay):
        name, _, key = path.rpartition(".")
        raise ScenarioError(network_only_message([key], name=name))
    return out


def _is_flat_list(v: Any) -> bool:
    """A list of scalars (one list of poles)."""
    return isinstance(v, list) and not any(isinstance(x, (list, dict)) for x in v)


def _is_matrix_value(v: Any) -> bool:
    """A non-empty list of non-empty rows of scalars (one matrix)."""
    return (isinstance(v, list) and bool(v)
            and all(isinstance(r, list) and r and _is_flat_list(r) for r in v))


def _weight(v: Any, path: str, k: int, dim: str, symbol: str, *, definite: bool) -> np.ndarray:
    """A k x k weight (Q, R) or noise covariance (QN, RN): symmetric, >= 0 or > 0."""
    W = _matrix(v, path, k, k, names=(dim, dim))
    return _wrap(path, lambda: weight(W, symbol, k, symbol, definite=definite))


def _observer_options(sec: dict[str, Any], problem: TVOFProblem) -> dict[str, Any]:
    """``G``, ``observer_poles``, ``QN``, ``RN`` of ``[design]`` as design() options."""
    fdata, N = problem.follower_data, problem.N
    if "G" not in sec:
        for key in ("observer_poles", "QN", "RN"):
            if key in sec:
                raise _fail(f"design.{key}", "not used without G (the local observers of "
                            'output-feedback followers: G = "place", "lqe", a matrix or a list)')
        return {}

    def one_g(v: Any, path: str, i: int) -> str | np.ndarray | None:
        d = fdata[i]
        if isinstance(v, str):
            method = v.lower()
            if method not in ("place", "lqe", "none"):
                raise _fail(path, f'expected "place", "lqe", "none" or an n x p matrix, got '
                            f"{v[:40]!r}")
            return None if method == "none" else method
        Gm = _matrix(v, path, d.n, d.p, names=("n", "p"), note=f" for {d.label}")

        return _wrap(path, lambda: check_observer_gain(d.A, d.C, Gm, who=d.label))

    G = _per_follower(sec["G"], "design.G", N, one_g,
                      lambda v: isinstance(v, str) or _is_matrix_value(v))
    opts: dict[str, Any] = {"G": G}
    users = {m: [i for i, g in enumerate(G) if isinstance(g, str) and g == m]
             for m in ("place", "lqe")}
    if users["place"] and "observer_poles" not in sec:
        raise _fail("design.observer_poles", f'missing required field (G = "place" for '
                    f"follower(s) {users['place']} needs poles)")
    method_of = {"observer_poles": "place", "QN": "lqe", "RN": "lqe"}
    for key, method in method_of.items():
        if key not in sec:
            continue
        if not users[method]:
            raise _fail(f"design.{key}", f'not used: no follower has G = "{method}"')
        uses = users[method]

        def one(v: Any, path: str, i: int, key: str = key, uses: list[int] = uses) -> Any:
            d = fdata[i]
            if v == [] and (i not in uses or key != "observer_poles"):
                return None                              # [] = nothing (or the default I)
            if i not in uses:
                raise _fail(path, f'not used: {d.label} has no G = "{method_of[key]}" (write '
                            "[] for it)")
            if key == "observer_poles":
                pl = _poles(v, path)
                if len(pl) != d.n:
                    raise _fail(path, f"expected {d.n} poles for {d.label} (n = {d.n}), got "
                                f"{len(pl)}")
                return pl
            k, dim = (d.n, "n") if key == "QN" else (d.p, "p")
            return _weight(v, path, k, dim, key, definite=key == "RN")

        raw = sec[key]
        single = (_is_flat_list(raw) and raw != []) if key == "observer_poles" else (
            _is_matrix_value(raw))
        if single:     # one value for every follower that uses it
            opts[key] = [one(raw, f"design.{key}", i) if i in uses else None for i in range(N)]
        else:
            opts[key] = _per_follower(raw, f"design.{key}", N, one, lambda v: False)
    return opts


def _extras(doc: dict[str, Any]) -> dict[str, Any]:
    sec = doc.get("extras", {})
    if not isinstance(sec, dict):
        raise _fail("extras", f"expected a table, got {_kind(sec)}")
    out: dict[str, Any] = {}
    for key, v in sec.items():
        path = f"extras.{key}"
        if isinstance(v, str):
            out[key] = _string(v, path, LIMITS["text_chars"])
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = _real(v, path)
        elif isinstance(v, bool):
            out[key] = v
        elif isinstance(v, list):
            out[key] = _vector(v, path) if _depth(v) == 1 else _matrix(v, path)
        else:
            raise _fail(path, f"expected a number, string, boolean or array, got {_kind(v)}")
    return out


_COMMUNICATION_KEYS = ("period", "check_period", "trigger", "loss", "seed", "quantization")


def _communication(doc: dict[str, Any], t_final: float) -> Communication | None:
    """The ``[communication]`` table: sampled (``period``) or event-triggered
    (``check_period`` with ``[communication.trigger]``) links, loss, quantization."""
    if "communication" not in doc:
        return None
    sec = _table(doc["communication"], "communication", (), _COMMUNICATION_KEYS)
    kw: dict[str, Any] = {}
    for key in ("period", "check_period", "quantization"):
        if key in sec:
            kw[key] = _real(sec[key], f"communication.{key}", positive=True)
    for key in ("period", "check_period"):
        if key in kw and kw[key] > t_final:
            raise _fail(f"communication.{key}", f"{kw[key]:g} s is longer than t_final "
                        f"({t_final:g} s): only the send at t = 0 would happen")
    if "loss" in sec:
        p = _real(sec["loss"], "communication.loss", nonnegative=True)
        if p >= 1:
            raise _fail("communication.loss", f"expected a probability in [0, 1), got {p:g}")
        kw["loss"] = p
    if "seed" in sec:
        if "loss" not in sec:
            raise _fail("communication.seed", "a seed is used only with a loss probability "
                        "(communication.loss)")
        kw["seed"] = _int(sec["seed"], "communication.seed", lo=0)
    if "trigger" in sec:
        trig = _table(sec["trigger"], "communication.trigger", (), ("c0", "c1", "alpha"))
        kw["trigger"] = EventTrigger(**{k: _real(v, f"communication.trigger.{k}",
                                                 nonnegative=True) for k, v in trig.items()})
    if ("period" in kw) == ("check_period" in kw):
        raise _fail("communication", "give exactly one sending rule: period = T (sampled) or "
                    "check_period = h with a [communication.trigger] table (event-triggered)")
    if "check_period" in kw and "trigger" not in kw:
        raise _fail("communication.trigger", "missing required table (check_period = h "
                    "needs [communication.trigger] with c0, c1, alpha)")
    if "period" in kw and "trigger" in kw:
        raise _fail("communication.trigger", "a trigger is for event-triggered sending: give "
                    "check_period = h instead of period, or drop the trigger")
    return _wrap("communication", lambda: Communication(**kw))


# --------------------------------------------------------------------------- public API


_TOP_REQUIRED = ("t_final", "leaders", "followers", "topologies", "delay", "formation",
                 "initial")
_TOP_OPTIONAL = ("name", "description", "switching", "design", "extras", "communication")


def _read(path_or_text: str | pathlib.Path) -> tuple[str, str, str]:
    """(text, source, default name) of a path or of TOML text."""
    if isinstance(path_or_text, pathlib.Path):
        candidate: pathlib.Path | None = path_or_text
    elif isinstance(path_or_text, str):
        candidate = None
        looks_like_path = ("\n" not in path_or_text and "=" not in path_or_text
                           and len(path_or_text) < 4096)
        if looks_like_path:
            candidate = pathlib.Path(path_or_text)
    else:
        raise ScenarioError(f"load_scenario needs a path or TOML text, got "
                            f"{type(path_or_text).__name__}")
    if candidate is None:
        return path_or_text, "<text>", "scenario"
    limit = int(LIMITS["file_chars"]) * 4  # UTF-8: at most 4 bytes per character
    data = read_regular_file(candidate, limit=limit, error=ScenarioError, what="scenario file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{describe_path(candidate)}: not UTF-8 text (byte {exc.start}): "
                            "a scenario file is TOML text") from None
    return text, str(candidate), candidate.stem


def load_scenario(path_or_text: str | pathlib.Path) -> FileScenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path_or_text : str or pathlib.Path
        A path to a TOML file, or the TOML text itself (a string containing a
        newline or an ``=`` is taken as text).

    Returns
    -------
    FileScenario
        ``.design()`` runs Algorithm 1 with the file's design options.

    Raises
    ------
    ScenarioError
        Invalid TOML, a missing or unknown field, a wrong type or shape, an
        unsafe or invalid expression, or a model check that fails (the message
        starts with the field path).

    Examples
    --------
    >>> sc = load_scenario(data_path("example1"))
    >>> sc.problem
    <TVOFProblem: N=4 followers (n=[3, 3, 3, 3], m=[2, 2, 2, 2]), M=3 leaders (q=3), p=3,
    3 topologies, <Delay time-varying: 0 <= tau <= 0.06, |tau'| <= 0.01>>
    >>> load_scenario("a = 1")
    Traceback (most recent call last):
    ...
    tvof_control.errors.ScenarioError: a: unknown key 'a' (allowed: t_final, leaders, ...)
    """
    text, source, default_name = _read(path_or_text)
    if len(text) > LIMITS["file_chars"]:
        raise ScenarioError(f"scenario: text too long ({len(text)} characters, at most "
                            f"{int(LIMITS['file_chars'])})")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario: invalid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError("scenario: invalid TOML: nested too deeply") from None
    try:
        return _build(doc, source, default_name)
    except RecursionError:  # pragma: no cover - defensive; depth is bounded everywhere
        raise ScenarioError("scenario: nested too deeply") from None


def _build(doc: dict[str, Any], source: str, default_name: str) -> FileScenario:
    _table(doc, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = _string(doc.get("name", default_name), "name")
    description = _string(doc.get("description", ""), "description", LIMITS["text_chars"])
    t_final = _real(doc["t_final"], "t_final", positive=True)
    if t_final > LIMITS["t_final"]:
        raise _fail("t_final", f"{t_final:g} s is too long (at most {LIMITS['t_final']:g})")
    if t_final < LIMITS["t_final_min"]:
        raise _fail("t_final", f"{t_final:g} s is too short (at least "
                    f"{LIMITS['t_final_min']:g} s)")
    S, U, z0, lnames = _leaders(doc)
    q, p = S.shape[0], U.shape[0]
    followers, _ = _followers(doc, p)
    N, M = len(followers), z0.shape[0]
    tops = _topologies(doc, N, M)
    switching = _switching(doc, tops, t_final)
    delay = _delay(doc, t_final, tops)
    formation, _ = _formation(doc, N, q, t_final)
    n = [int(f.nstates) for f in followers]
    x0, zeta0 = _initial(doc, n, q)
    leaders = _leader_systems(S, U, lnames)
    problem = _wrap("scenario", lambda: TVOFProblem(followers, leaders, switching, delay,
                                                    formation))
    opts, K1, K2 = _design_options(doc, problem)
    extras = _extras(doc)
    communication = _communication(doc, t_final)
    return FileScenario(
        name=name, problem=problem, K1=K1, K2=K2,  # type: ignore[arg-type]
        x0=x0, z0=z0, zeta0=zeta0, t_final=t_final, description=description,
        extras=extras, design_options=opts, data=doc, source=source,
        communication=communication,
    )


# --------------------------------------------------------------------------- writing


def dump_scenario(scenario: Scenario) -> str:
    """Write a scenario loaded from a file back as TOML text.

    Only a :class:`FileScenario` can be written (the formation of a scenario
    built in Python is an arbitrary callable, not an expression). The output
    loads back to the same problem.

    Parameters
    ----------
    scenario : FileScenario

    Returns
    -------
    str
        TOML text (``load_scenario`` accepts it as is).

    Raises
    ------
    ScenarioError
        ``scenario`` is not a :class:`FileScenario`.

    Examples
    --------
    >>> sc = load_scenario(data_path("example1"))
    >>> text = dump_scenario(sc)
    >>> text.splitlines()[0]
    'name = "example1"'
    >>> again = load_scenario(text)
    >>> bool(np.array_equal(again.problem.S, sc.problem.S)), again.problem.N
    (True, 4)
    >>> import tvof_control as tv
    >>> dump_scenario(tv.examples.example1())
    Traceback (most recent call last):
    ...
    tvof_control.errors.ScenarioError: dump_scenario: only a scenario loaded from a file can be
    written (the formation of a Python-built scenario is not an expression)
    """
    if not isinstance(scenario, FileScenario):
        raise ScenarioError("dump_scenario: only a scenario loaded from a file can be written "
                            "(the formation of a Python-built scenario is not an expression)")
    doc = scenario.data
    lines: list[str] = []
    for k, v in doc.items():
        if not isinstance(v, Mapping) and not _is_table_array(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, Mapping):
            _toml_table(lines, _toml_key(k), v, False)
        elif _is_table_array(v):
            for x in v:
                _toml_table(lines, _toml_key(k), x, True)
    return "\n".join(lines).lstrip("\n") + "\n"

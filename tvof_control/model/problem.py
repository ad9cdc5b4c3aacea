"""The TVOF tracking problem: agents, communication, delay and formation together."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..errors import AgentError, DelayError, ShapeError, TVOFError
from . import _validate
from .agents import (
    FollowerData,
    LeaderData,
    ModeTest,
    agent_label,
    as_leader,
    check_follower,
    fmt_complex,
    observability_test,
    private_copy,
    unobservable_modes,
)
from .delay import Delay, DelayGroup, LinkDelays, delay_groups, plan_link_delays
from .display import problem_html, problem_latex
from .formation import Formation
from .naming import agent_names
from .switching import SwitchingSignal
from .topology import Topology

__all__ = ["TVOFProblem", "ProblemReport", "CheckItem"]


@dataclass(frozen=True)
class CheckItem:
    """One line of a :class:`ProblemReport`.

    Attributes
    ----------
    name : str
        The check, prefixed by the follower's label for a per-follower check
        (``"follower 1 ('cart'): rank B = m"``: 1-based with the name, as every message).
    passed : bool
    detail : str
        Figures or the error message.
    required : bool
        Whether a failure makes the problem unsolvable by the method.
    follower : int or None
        0-based index of the follower the check is about (None for the others).
    check : str
        The check without the follower (``"rank B = m"``); empty when ``follower``
        is None.

    Examples
    --------
    >>> import tvof_control as tv
    >>> item = tv.examples.example1().problem.check().items[0]
    >>> item
    CheckItem(name="follower 1 ('follower1'): rank B = m", passed=True, detail='rank B = 2',
    required=True, follower=0, check='rank B = m')
    """

    name: str
    passed: bool
    detail: str = ""
    required: bool = True
    follower: int | None = None
    check: str = ""


@dataclass(frozen=True)
class ProblemReport:
    """Every assumption of the paper, checked, with the spectral range of the Laplacians.

    Attributes
    ----------
    items : tuple of CheckItem
    lambda_range : tuple of float, or None
        ``(lambda_min, lambda_max)`` of spec(L^F) over all topologies (None when
        a topology is directed: its spectrum is complex).
    beta : ndarray, shape (M,)
    follower_names : tuple of str
        How :meth:`summary` names the followers: the name of each follower's
        system, or ``"follower 1"`` .. ``"follower N"`` as the paper numbers them
        (:func:`tvof_control.model.naming.agent_names`, the names figures use). The
        items and the Python API keep 0-based indices.
    directed_topologies : tuple of str
        The names of the directed topologies (why ``lambda_range`` is None).

    Examples
    --------
    Made by :meth:`TVOFProblem.check` (and :func:`tvof_control.check_problem`, which
    adds the checks that need the design):

    >>> import tvof_control as tv
    >>> rep = tv.examples.example1().problem.check()
    >>> rep.ok, rep.failures, np.round(rep.lambda_range, 4), rep.beta.round(4)
    (True, (), array([0.6972, 6.    ]), array([0.3333, 0.3333, 0.3333]))
    >>> print(rep.summary().splitlines()[0])
    TVOF problem check: all assumptions hold
    """

    items: tuple[CheckItem, ...]
    lambda_range: tuple[float, float] | None
    beta: np.ndarray = field(repr=False)
    follower_names: tuple[str, ...] = ()
    directed_topologies: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Whether every required check passed."""
        return all(it.passed for it in self.items if it.required)

    @property
    def failures(self) -> tuple[CheckItem, ...]:
        """The required checks that failed."""
        return tuple(it for it in self.items if it.required and not it.passed)

    def _title(self, it: CheckItem) -> str:
        if it.follower is not None and it.follower < len(self.follower_names):
            return f"{self.follower_names[it.follower]}: {it.check}"
        return it.name

    def summary(self) -> str:
        """The report as a table, one line per check.

        Followers are named as in figures and in the paper: by their system's name,
        or ``follower 1`` .. ``follower N``; the messages of exceptions quoted in the
        details number them 1..N too (only the Python API counts from 0).
        """
        titles = [self._title(it) for it in self.items]
        width = max(len(t) for t in titles)
        lines = ["TVOF problem check: " + ("all assumptions hold" if self.ok else
                                           f"{len(self.failures)} check(s) FAILED")]
        for it, title in zip(self.items, titles, strict=True):
            mark = "ok  " if it.passed else ("FAIL" if it.required else "note")
            lines.append(f"  [{mark}] {title:<{width}}  {it.detail}")
        if self.lambda_range is None:
            which = ", ".join(repr(n) for n in self.directed_topologies[:5]) or "a topology"
            more = (f" and {len(self.directed_topologies) - 5} more"
                    if len(self.directed_topologies) > 5 else "")
            lines.append(f"  lambda range: none -- {which}{more} "
                         f"{'is' if len(self.directed_topologies) <= 1 else 'are'} directed: "
                         "L^F has a complex spectrum, so the observer error does not "
                         "decouple into scalar systems over a real interval [lambda_min, "
                         "lambda_max]; the network-level analysis applies instead "
                         "(docs/theory/generalized)")
        else:
            lo, hi = self.lambda_range
            lines.append(f"  lambda range over all topologies: [{lo:.6g}, {hi:.6g}]")
        lines.append(f"  beta = {np.array2string(self.beta, precision=6)}")
        if self.follower_names and any(it.follower is not None for it in self.items):
            lines.append("  (followers are numbered 1..N as in the paper, here and in error "
                         "messages; Python indices count from 0)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return self.summary()

    __str__ = __repr__


def _follower_names(names: Any, n: int) -> list[str | None]:
    """``follower_names`` of :class:`TVOFProblem`: None (the systems' own names) or N strings."""
    if names is None:
        return [None] * n
    if isinstance(names, (str, bytes)) or not isinstance(names, Sequence):
        raise ShapeError(f"follower_names must be a list of {n} strings (one per follower), "
                         f"got {type(names).__name__}")
    if len(names) != n:
        raise ShapeError(f"follower_names has {len(names)} names for {n} followers")
    for i, v in enumerate(names):
        if not isinstance(v, str):
            raise AgentError(f"follower_names[{i}] ({agent_label('follower', i)}) must be a "
                             f"string, got {type(v).__name__} {str(v)[:40]!r}")
    return list(names)


class TVOFProblem:
    """A time-varying output formation tracking problem (paper Section 2, see
    :doc:`/theory/model`; directed graphs and per-link delays: :doc:`/theory/generalized`).

    Parameters
    ----------
    followers : sequence of control.StateSpace
        Follower i: ``x_i' = A_i x_i + B_i u_i``, ``y_i = C_i x_i`` (eq. (1)),
        heterogeneous sizes allowed, common output size p.
    leaders : sequence of control.StateSpace
        Leader k: ``z_k' = S z_k``, ``y_k = U z_k`` (eq. (2)) with zero inputs;
        all share S and U.
    switching : SwitchingSignal or Topology
        The communication topologies over time (a single Topology means no
        switching); undirected or directed.
    delay : Delay, LinkDelays or float
        The communication delay tau(t) of every link (a number: a constant
        delay), or one delay per link (:class:`LinkDelays`, whose keys are
        validated against the topologies).
    formation : Formation or callable
        h(t) of shape (N, q) (a callable is wrapped in :class:`Formation`).
    follower_names : sequence of str, optional
        One name per follower, in place of the systems' own names (in labels,
        messages and the :attr:`followers` copies). With it, one StateSpace can
        stand for every follower of a type (``[cart] * N``) and the names stay
        plain data: a swarm of N followers of a few types needs a few systems,
        not N.

    Raises
    ------
    ShapeError
        Inconsistent sizes: p differs between agents, topologies or formation of
        another N, M or q; ``follower_names`` of another length than ``followers``.
    AgentError
        A follower name that is not a string.
        A follower with rank-deficient B or an unstabilizable (A, B); leaders
        with different S or U; (U, S) not detectable.
    DelayError
        A delay that is neither a Delay, a LinkDelays nor a number; per-link
        delays naming a link that exists in no topology, an index out of range
        or an unlisted link without a default.

    Notes
    -----
    Validated at construction and immutable after. :meth:`check` reports every
    assumption, including those that depend on the design (regulator
    solvability, formation feasibility).

    Examples
    --------
    Three double integrators on a path, two harmonic leaders seen by follower 0, a
    constant delay of 0.1 s and a rotating triangle:

    >>> import control as ct
    >>> import tvof_control as tv
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> leaders = [ct.ss(S, np.zeros((2, 1)), [[1.0, 0.0]], 0) for _ in range(2)]
    >>> cart = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    >>> G = tv.Topology.from_edges(3, 2, [(0, 1), (1, 2)], informed=[0])
    >>> phase = np.array([0.0, 2.1, 4.2])
    >>> h = tv.Formation(lambda t: np.stack([np.cos(t + phase), -np.sin(t + phase)], -1))
    >>> pr = tv.TVOFProblem([cart] * 3, leaders, G, 0.1, h)
    >>> pr
    <TVOFProblem: N=3 followers (n=[2, 2, 2], m=[1, 1, 1]), M=2 leaders (q=2), p=1, 1 topologies,
    <Delay constant 0.1: 0 <= tau <= 0.1, |tau'| <= 0>>
    >>> pr.N, pr.M, pr.q, pr.p, pr.beta, np.round(pr.lambda_range, 4)
    (3, 2, 2, 1, array([0.5, 0.5]), array([0.2679, 3.7321]))
    >>> tv.TVOFProblem([cart] * 2, leaders, G, 0.1, h)
    Traceback (most recent call last):
    ...
    tvof_control.errors.ShapeError: the topologies are on N=3 followers and M=2 leaders, but the
    problem has N=2, M=2
    """

    __slots__ = ("_followers", "_fmeta", "_leaders", "_fdata", "_ldata", "_switching",
                 "_delay", "_formation", "_S", "_U", "_plan", "_groups")

    def __init__(self, followers: Sequence[ct.StateSpace], leaders: Sequence[ct.StateSpace],
                 switching: SwitchingSignal | Topology, delay: Delay | LinkDelays | float,
                 formation: Formation | Any, *,
                 follower_names: Sequence[str] | None = None) -> None:
        followers, leaders = _validate.problem_args(followers, leaders)
        if isinstance(followers, ct.StateSpace) or isinstance(leaders, ct.StateSpace):
            raise ShapeError("followers and leaders must be sequences of StateSpace objects")
        names = _follower_names(follower_names, len(followers))
        validated: dict[Any, Any] = {}
        pairs = [check_follower(f, i, cache=validated, name=names[i])
                 for i, f in enumerate(followers)]
        lpairs = [as_leader(ld, k, offset=len(followers)) for k, ld in enumerate(leaders)]
        if not pairs:
            raise ShapeError("a problem needs at least one follower")
        if not lpairs:
            raise ShapeError("a problem needs at least one leader")
        fdata = tuple(d for d, _ in pairs)
        ldata = tuple(d for _, d in lpairs)
        p = fdata[0].p
        for d in fdata[1:]:
            if d.p != p:
                raise ShapeError(f"{d.label} has {d.p} outputs but {fdata[0].label} has {p}; "
                                 "the output size p must be common")
        S, U = ldata[0].S, ldata[0].U
        for d in ldata[1:]:
            if d.S.shape != S.shape or not np.allclose(d.S, S, rtol=1e-12, atol=1e-12):
                raise AgentError(f"{d.label} has another S than {ldata[0].label}; all leaders "
                                 "share S")
            if d.U.shape != U.shape or not np.allclose(d.U, U, rtol=1e-12, atol=1e-12):
                raise AgentError(f"{d.label} has another U than {ldata[0].label}; all leaders "
                                 "share U")
        if U.shape[0] != p:
            raise ShapeError(
                f"the leaders have {U.shape[0]} outputs but the followers have p = {p}")
        undet = unobservable_modes(S, U)
        if undet:
            raise AgentError(
                "(U, S) is not detectable: unobservable leader mode(s) with Re >= 0 at "
                + ", ".join(fmt_complex(s) for s in undet)
            )
        if isinstance(switching, Topology):
            switching = SwitchingSignal.constant(switching)
        if not isinstance(switching, SwitchingSignal):
            raise ShapeError(f"switching must be a SwitchingSignal or a Topology, got "
                             f"{type(switching).__name__}")
        N, M = len(fdata), len(ldata)
        if (switching.n_followers, switching.n_leaders) != (N, M):
            raise ShapeError(
                f"the topologies are on N={switching.n_followers} followers and "
                f"M={switching.n_leaders} leaders, but the problem has N={N}, M={M}"
            )
        plan = None
        if isinstance(delay, LinkDelays):
            plan = plan_link_delays(delay, switching.topologies)
        elif not isinstance(delay, Delay):
            if isinstance(delay, (bool, np.bool_)) or not isinstance(
                    delay, (int, float, np.integer, np.floating)):
                raise DelayError(f"delay must be a Delay, a LinkDelays or a constant delay in "
                                 f"seconds, got {type(delay).__name__}")
            delay = Delay.constant(float(delay))
        if not isinstance(formation, Formation):
            formation = Formation(formation)
        if formation.shape != (N, S.shape[0]):
            raise ShapeError(f"h(t) has shape {formation.shape}; expected (N, q) = "
                             f"({N}, {S.shape[0]})")
        # The StateSpace copies are built on first use (`followers`): N of them cost
        # ~15 us each and ~7 GC-tracked containers, and the algorithm needs only fdata.
        self._followers: tuple[ct.StateSpace, ...] | None = None
        self._fmeta = tuple(m for _, m in pairs)
        self._leaders = tuple(s for s, _ in lpairs)
        self._fdata, self._ldata = fdata, ldata
        self._switching, self._delay, self._formation = switching, delay, formation
        self._S, self._U = S, U
        self._plan, self._groups = plan, None

    # -- parts ------------------------------------------------------------------------------
    @property
    def followers(self) -> tuple[ct.StateSpace, ...]:
        """The followers as python-control StateSpace objects (private copies).

        Built from the validated read-only matrices with the given systems' names and
        signal labels on first access; later changes to the user's systems cannot
        reach them.
        """
        if self._followers is None:
            cache: dict[Any, Any] = {}
            self._followers = tuple(private_copy(d, m, cache)
                                    for d, m in zip(self._fdata, self._fmeta, strict=True))
        return self._followers

    def _follower_meta(self) -> tuple[Any, ...]:
        """Per follower (name, labels): the name the system had and its (input, output,
        state) labels, None where python-control's defaults (see :func:`.check_follower`)."""
        return self._fmeta

    @property
    def leaders(self) -> tuple[ct.StateSpace, ...]:
        """The leaders as python-control StateSpace objects."""
        return self._leaders

    @property
    def switching(self) -> SwitchingSignal:
        """The switching signal sigma(t)."""
        return self._switching

    @property
    def topologies(self) -> tuple[Topology, ...]:
        """The candidate topologies (``switching.topologies``)."""
        return self._switching.topologies

    @property
    def delay(self) -> Delay | LinkDelays:
        """The communication delay: a :class:`Delay` (one tau(t) on every link) or a
        :class:`LinkDelays`; both give the largest bounds as ``.sigma``, ``.delta``."""
        return self._delay

    @property
    def delay_groups(self) -> tuple[DelayGroup, ...]:
        """The links grouped by delay, with their Laplacian pieces per topology.

        One group (``L = L^F``, ``L_E = L^FE``) for a single :class:`Delay`; see
        :class:`DelayGroup` and :doc:`/theory/generalized`. Built on first use.
        """
        if self._groups is None:
            self._groups = delay_groups(self._delay, self.topologies, self._plan)
        return self._groups

    @property
    def uniform_delay(self) -> bool:
        """Whether all links share one delay (exactly one delay group)."""
        return self._plan is None or len(self._plan.delays) == 1

    @property
    def directed(self) -> bool:
        """Whether any topology is directed."""
        return self._switching.directed

    @property
    def formation(self) -> Formation:
        """The formation h(t)."""
        return self._formation

    @property
    def follower_data(self) -> tuple[FollowerData, ...]:
        """Validated, read-only matrices of every follower."""
        return self._fdata

    @property
    def leader_data(self) -> tuple[LeaderData, ...]:
        """Validated, read-only matrices of every leader."""
        return self._ldata

    # -- sizes and shared data ----------------------------------------------------------------
    @property
    def N(self) -> int:
        """Number of followers."""
        return len(self._fdata)

    @property
    def M(self) -> int:
        """Number of leaders."""
        return len(self._ldata)

    @property
    def p(self) -> int:
        """Common output size."""
        return self._fdata[0].p

    @property
    def q(self) -> int:
        """Leader state size."""
        return self._S.shape[0]

    @property
    def n(self) -> tuple[int, ...]:
        """State sizes n_i."""
        return tuple(d.n for d in self._fdata)

    @property
    def m(self) -> tuple[int, ...]:
        """Input sizes m_i."""
        return tuple(d.m for d in self._fdata)

    @property
    def S(self) -> np.ndarray:
        """Leader dynamics, (q, q)."""
        return self._S

    @property
    def U(self) -> np.ndarray:
        """Leader output matrix, (p, q)."""
        return self._U

    @property
    def beta(self) -> np.ndarray:
        """Convex-combination weights of Lemma 1, (M,)."""
        return self._switching.beta

    @property
    def lambda_range(self) -> tuple[float, float]:
        """``(lambda_min, lambda_max)`` of spec(L^F) over all topologies.

        Raises
        ------
        TopologyError
            When a topology is directed (complex spectrum).
        """
        return self._switching.lambda_range

    def default_check_horizon(self) -> float:
        """The horizon of :meth:`check`: the last switching time plus the dwell time (>= 10 s)."""
        sw = self._switching
        last = float(sw.switch_times[-1])
        dwell = sw.dwell_time if np.isfinite(sw.dwell_time) else 10.0
        return max(10.0, last + dwell)

    def check(self, t_final: float | None = None) -> ProblemReport:
        """Report the standing assumptions of the model.

        Construction already enforces them (rank B_i, stabilizability, common S
        and U, detectability, Assumption 1 -- or 1' for a directed topology: every
        follower reachable from an informed one --, Assumption 3, proportional
        leader weights, equal beta, Assumption 4); they are listed as passed with
        their figures, and every delay (every delay group) is re-checked on
        ``[0, t_final]``. Regulator solvability
        and formation feasibility (21) depend on the design step: they are added
        by :func:`tvof_control.check_problem`, which extends this report.

        Parameters
        ----------
        t_final : float, optional
            Horizon for the delay check; default :meth:`default_check_horizon`.

        Returns
        -------
        ProblemReport
        """
        sw = self._switching
        if t_final is None:
            t_final = self.default_check_horizon()
        items: list[CheckItem] = []
        for d in self._fdata:
            def item(check: str, passed: bool, detail: str, required: bool = True,
                     d: FollowerData = d) -> CheckItem:
                return CheckItem(f"{d.label}: {check}", passed, detail, required,
                                 follower=d.index, check=check)

            items.append(item("rank B = m", True, f"rank B = {d.m}"))
            items.append(item("(A, B) stabilizable", True, _mode_detail(d.stabilizability)))
            items.append(item("(C, A) observable", d.observable,
                              _mode_detail(d.detectability) + "; needed only by output "
                              "feedback", required=False))
        items.append(CheckItem("leaders share S and U", True, f"M = {self.M}, q = {self.q}"))
        items.append(CheckItem("(U, S) detectable", True,
                               _mode_detail(observability_test(self._S, self._U))))
        names = agent_names(self)[0]
        for j, G in enumerate(sw.topologies):
            nm = G.name or f"topology {j}"
            informed = _named(names, G.informed)
            if G.directed:
                items.append(CheckItem(f"{nm}: followers reachable (Assumption 1')", True,
                                       f"every follower reachable by a directed path from "
                                       f"informed {informed}"))
            else:
                lo, hi = G.eigenvalue_bounds
                items.append(CheckItem(f"{nm}: followers connected (Assumption 1)", True,
                                       f"spec(L^F) in [{lo:.4g}, {hi:.4g}]"))
            items.append(CheckItem(f"{nm}: informed followers (Assumption 3)", True,
                                   f"informed {informed}"))
        items.append(CheckItem("same beta in every topology", True,
                               np.array2string(sw.beta, precision=4)))
        items.append(CheckItem("dwell time > 0", sw.dwell_time > 0, f"T_d = {sw.dwell_time:g}"))
        if isinstance(self._delay, Delay):
            named = [("delay bounds (Assumption 4)", self._delay, "")]
        else:
            named = [(f"delay group {g}: bounds (Assumption 4)", grp.delay,
                      f"{len(grp.follower_links)} follower link(s), leader links of "
                      f"{len(grp.leader_followers)} follower(s); ")
                     for g, grp in enumerate(self.delay_groups)]
        for name, d, what in named:
            try:
                d.check(t_final)
                items.append(CheckItem(name, True, f"{what}0 <= tau <= {d.sigma:g}, |tau'| <= "
                                                   f"{d.delta:g} < 1 on [0, {t_final:g}]"))
            except TVOFError as exc:
                items.append(CheckItem(name, False, str(exc)))
        lam = None if sw.directed else self.lambda_range
        directed = tuple(G.name or f"topology {j}" for j, G in enumerate(sw.topologies)
                         if G.directed)
        return ProblemReport(tuple(items), lam, self.beta, follower_names=names,
                             directed_topologies=directed)

    def _repr_html_(self) -> str:
        """Notebook view: agents, topologies, delay, formation, S and U (capped size)."""
        return problem_html(self)

    def _repr_latex_(self) -> str:
        """LaTeX view of :meth:`_repr_html_`."""
        return problem_latex(self)

    def __repr__(self) -> str:
        kind = " directed" if self.directed else ""
        return (f"<TVOFProblem: N={self.N} followers (n={_short(self.n)}, m={_short(self.m)}), "
                f"M={self.M} leaders (q={self.q}), p={self.p}, "
                f"{len(self.topologies)}{kind} topologies, {self._delay!r}>")


def _mode_detail(t: ModeTest) -> str:
    """A scale-invariant controllability / observability test in a few words, with its
    margin (the relative distance of the balanced pair to one with an uncontrollable or
    unobservable unstable mode)."""
    full, weak = {"controllability": ("controllable", "stabilizable"),
                  "observability": ("observable", "detectable")}[t.kind]
    if t.complete:
        state = full
    else:
        modes = ", ".join(fmt_complex(s) for s in t.modes[:4]) + (
            ", ..." if len(t.modes) > 4 else "")
        state = (f"{weak}, not {full} (mode(s) at {modes})" if t.ok else
                 f"NOT {weak} (mode(s) with Re >= 0 at "
                 f"{', '.join(fmt_complex(s) for s in t.defects[:4])})")
    if math.isinf(t.margin):
        return f"{state}; no unstable mode, PBH margin inf (scale-invariant test)"
    return f"{state}; PBH margin {t.margin:.3g} (scale-invariant)"


def _named(names: Sequence[str], indices: Sequence[int], limit: int = 8) -> str:
    """Followers by the names people read (``follower 1, ugv3``), the first ``limit``."""
    v = [names[i] for i in indices]
    if len(v) <= limit:
        return ", ".join(v)
    return ", ".join(v[:limit]) + f", ... ({len(v)} in all)"


def _short(values: Sequence[int], limit: int = 20) -> str:
    """``[a, b, c]``, or the first ``limit`` entries and the count."""
    v = list(values)
    if len(v) <= limit:
        return str(v)
    return "[" + ", ".join(map(str, v[:limit])) + f", ... ({len(v)} in all)]"

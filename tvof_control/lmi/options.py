"""The options of the observer-gain LMI as one typed, validated object.

:class:`LMIOptions` is what ``design(..., K1="lmi", lmi_options=...)`` passes on to
:func:`tvof_control.lmi.observer_gain` (the paper's problem class) or to
:func:`tvof_control.lmi.network_observer_gain` (directed or per-link delay problems).
A dict given as ``lmi_options`` is mapped one-to-one onto it by
:meth:`LMIOptions.from_mapping`.
"""

from __future__ import annotations

import dataclasses
import difflib
import numbers
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import LMIOptionError
from ..utils.time_limit import SolveProgress, check_progress, check_seconds
from .blocks import METHODS
from .core import check_method, check_number, check_solver, check_tol, eps_search_order
from .network_blocks import STRUCTURES
from .observer import _OBJECTIVES

__all__ = ["LMIOptions"]

#: options that only the network LMI (directed / per-link delay problems) has
NETWORK_ONLY = ("structure", "merge_groups")

#: options of the synthesis as a whole (a time limit and progress reports, see
#: :func:`tvof_control.lmi.time_limit`), not keywords of one LMI function
RUN_OPTIONS = ("max_seconds", "progress")

# options whose None is no value of observer_gain (None there would be refused)
_NOT_NONE = ("method", "objective", "alpha", "gain_bound", "eps_grid", "tol", "switching")


def _merge_groups(v: Any) -> Any:
    """The network LMI's ``merge_groups``: "auto", an integer >= 1 or a partition (a
    sequence of sequences of 0-based delay-group indices; checked against the problem's
    groups when the LMI is built)."""
    if isinstance(v, str):
        if v != "auto":
            raise LMIOptionError(f"merge_groups = {v!r}: use 'auto', an integer >= 1 or a "
                                 "partition of the delay groups")
        return v
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        if int(v) < 1:
            raise LMIOptionError(f"merge_groups = {v!r}: the number of merged groups must be "
                                 ">= 1")
        return int(v)
    try:
        ok = all(isinstance(x, numbers.Integral) and not isinstance(x, bool)
                 for c in v for x in c)
    except TypeError:
        ok = False
    part = tuple(tuple(int(x) for x in c) for c in v) if ok else ()
    if not ok:
        raise LMIOptionError(f"merge_groups = {v!r}: use 'auto', an integer >= 1 or a "
                             "partition (sequence of sequences of 0-based delay-group "
                             "indices)")
    return part


def check_structure(structure: Any, name: str) -> str | tuple[str, ...]:
    """The network LMI's ``structure``: "auto", one of :data:`STRUCTURES` or a non-empty
    sequence of them (LMIOptionError otherwise); ``name`` is how the message calls it."""
    valid = (f"use 'auto', one of {', '.join(map(repr, STRUCTURES))} or a non-empty list of "
             "them (tried in order)")
    if isinstance(structure, str):
        if structure != "auto" and structure not in STRUCTURES:
            raise LMIOptionError(f"{name} = {structure!r} is not a structure "
                                 f"of the network LMI's Lyapunov-Krasovskii matrices: {valid}")
        return structure
    if not isinstance(structure, (list, tuple)) or not structure or any(
            not isinstance(x, str) or x not in STRUCTURES for x in structure):
        raise LMIOptionError(f"{name} = {structure!r}: {valid}")
    return tuple(structure)


def _eps_grid(grid: Any) -> tuple[float, ...]:
    bad = LMIOptionError(f"eps_grid must hold positive finite numbers, got {grid!r}")
    if isinstance(grid, (str, bytes, Mapping)):
        raise bad
    try:
        values = tuple(grid)
    except TypeError:
        raise bad from None
    eps_search_order(values)
    return tuple(float(e) for e in values)


@dataclass(frozen=True)
class LMIOptions:
    r"""Options of the LMI synthesis of the observer gain K1 (Algorithm 1, step 4).

    Every field left at None is not given: the function that synthesizes K1 uses its own
    default. The fields are the keyword options of
    :func:`tvof_control.lmi.observer_gain`, in its order, and ``structure`` of
    :func:`tvof_control.lmi.network_observer_gain`. Every given value is checked when
    the object is made (an :class:`~tvof_control.errors.LMIOptionError` naming the
    option and what it accepts), before any LMI is built or solved.

    The synthesis solves, at the vertices :math:`\lambda_{\min}, \lambda_{\max}` and for
    every :math:`\varepsilon` of ``eps_grid``, the descriptor LMI of ``method`` in
    :math:`(X, Y, \dots)` with :math:`\|Y\| \le` ``gain_bound`` and
    :math:`K_1 = Y X^{-1}`, then re-certifies K1 with ``certify_method``.

    Parameters
    ----------
    method : {"jensen", "wirtinger", "bessel-legendre", "paper"}, optional
        The synthesis LMI (default ``"jensen"``). On a directed / per-link delay problem
        the network LMI has ``"jensen"`` and ``"wirtinger"``.
    objective : {"feasibility", "max_delay", "decay_rate"}, optional
        Largest LMI margin at the problem's delay (default), the largest certified delay,
        or the largest decay rate.
    order : int, optional
        The Bessel-Legendre order (``method="bessel-legendre"``, 0..8; default 2).
    alpha : float, optional
        Decay rate required with ``objective="feasibility"``, >= 0 (default 0).
    gain_bound : float, optional
        :math:`\|K_1\|_2 \le` ``gain_bound``, > 0 (default 10).
    eps_grid : sequence of float, optional
        The :math:`\varepsilon` of :math:`P_3 = \varepsilon P_2` tried, positive and
        finite (kept as a tuple of floats).
    certify_method : str, optional
        Method of the returned certificate (default ``method``; ``"wirtinger"`` for
        ``"paper"``); never ``"paper"``.
    tol : float, optional
        Bisection tolerance of the optimizing objectives, > 0.
    solver : str, optional
        An installed semidefinite-programming solver known to cvxpy (kept upper case).
    switching : {"arbitrary", "dwell"}, optional
        ``"dwell"``: certify K1 with the dwell-time functional
        (:func:`tvof_control.lmi.dwell.certify_observer_dwell`); ``design`` passes the
        problem's Laplacians and dwell time. Default ``"arbitrary"`` (the common
        functional, any switching).
    laplacians, dwell : optional
        ``switching="dwell"`` outside ``design``: :math:`L^F` of every topology and the
        dwell time (``design`` takes them from the problem and refuses them here).
    pieces : int, optional
        ``switching="dwell"``: linear pieces of the clock-dependent matrices (1..16).
    structure : str or sequence of str, optional
        Network LMI only: ``"auto"``, one of ``"kron"``, ``"agent"``, ``"full"`` or a
        list of them tried in order (kept as a tuple).
    merge_groups : "auto", int or partition, optional
        Network LMI only: the delay grouping certified (``design()`` default ``"auto"``:
        the exact grouping while its estimate fits, else the sound merge into the most
        groups that fits; an integer K or an explicit partition of the 0-based group
        indices; :func:`tvof_control.lmi.network_grouping.merge_delay_groups`).
    max_seconds : float, optional
        Wall-clock limit of the synthesis in ``design()`` (finite, > 0; default: no
        limit): every solve and search runs within
        :func:`tvof_control.lmi.time_limit`, and past the limit
        :class:`~tvof_control.errors.LMITimeLimitError` says what was running. On a
        network problem it is also the time budget of the estimate that
        ``merge_groups="auto"`` fits the grouping to (default 300 s there).
    progress : callable, optional
        Called with a :class:`tvof_control.lmi.SolveProgress` before each attempt of the
        synthesis (each eps and structure, each bisection step); the same reports go to
        the ``tvof_control.lmi`` logger.

    Raises
    ------
    LMIOptionError
        A given value that the LMI does not accept (an unknown method or objective, an
        order the method does not have, a non-finite or non-positive ``gain_bound`` or
        ``tol``, a negative ``alpha``, an empty or non-positive ``eps_grid``, a solver
        that is not installed, an unknown structure).

    See Also
    --------
    tvof_control.design : takes ``lmi_options=LMIOptions(...)`` (or the same as a dict).
    tvof_control.lmi.observer_gain : the synthesis these options go to.

    Examples
    --------
    >>> import tvof_control as tv
    >>> opts = tv.LMIOptions(method="wirtinger", gain_bound=20)
    >>> opts
    LMIOptions(method='wirtinger', gain_bound=20.0)
    >>> opts.as_dict()
    {'method': 'wirtinger', 'gain_bound': 20.0}
    >>> tv.LMIOptions.from_mapping({"method": "wirtinger", "gain_bound": 20}) == opts
    True

    A value the LMI does not accept is refused at once:

    >>> tv.LMIOptions(method="wirtinger", order=2)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tvof_control.errors.LMIOptionError: method='wirtinger' has no order 2; use method=...

    ``design`` takes it where it takes the dict:

    >>> sc = tv.examples.example1()
    >>> d = tv.design(sc.problem, K2=sc.K2, K1="lmi", lmi_options=opts)
    >>> d.certificate.label, d.certificate.feasible
    ('wirtinger', True)
    """

    method: str | None = None
    objective: str | None = None
    order: int | None = None
    alpha: float | None = None
    gain_bound: float | None = None
    eps_grid: tuple[float, ...] | None = None
    certify_method: str | None = None
    tol: float | None = None
    solver: str | None = None
    switching: str | None = None
    laplacians: Any = None
    dwell: float | None = None
    pieces: int | None = None
    structure: str | tuple[str, ...] | None = None
    merge_groups: Any = None
    max_seconds: float | None = None
    progress: Callable[[SolveProgress], Any] | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.max_seconds is not None:
            set_(self, "max_seconds", check_seconds(self.max_seconds, "max_seconds"))
        check_progress(self.progress)
        if self.method is not None or self.order is not None:
            with warnings.catch_warnings():   # observer_gain itself warns about "paper"
                warnings.filterwarnings("ignore", message="method='paper'")
                if self.method is not None:
                    check_method(self.method, self.order)
                else:
                    check_method("bessel-legendre", self.order)
            if self.order is not None:
                set_(self, "order", int(self.order))
        if self.objective is not None and self.objective not in _OBJECTIVES:
            raise LMIOptionError(f"unknown objective {self.objective!r}; choose 'feasibility', "
                                 "'max_delay' or 'decay_rate'")
        if self.alpha is not None:
            set_(self, "alpha", check_number(self.alpha, "alpha", nonneg=True))
        if self.gain_bound is not None:
            set_(self, "gain_bound", check_number(self.gain_bound, "gain_bound",
                                                  positive=True))
        if self.eps_grid is not None:
            set_(self, "eps_grid", _eps_grid(self.eps_grid))
        if self.certify_method is not None:
            self._check_certify_method()
        if self.tol is not None:
            set_(self, "tol", check_tol(self.tol))
        if self.solver is not None:
            set_(self, "solver", check_solver(self.solver))
        if self.structure is not None:
            set_(self, "structure", check_structure(self.structure, "LMIOptions.structure"))
        if self.laplacians is not None:  # kept as nested tuples (comparable, hashable)
            try:
                Ls = [np.asarray(L, dtype=float) for L in self.laplacians]
            except (TypeError, ValueError) as exc:
                raise LMIOptionError(f"laplacians must be a list of real N x N matrices "
                                     f"({exc})") from None
            if not all(L.ndim == 2 for L in Ls):
                raise LMIOptionError("laplacians must be a list of real N x N matrices")
            set_(self, "laplacians", tuple(tuple(map(tuple, L.tolist())) for L in Ls))
        if self.dwell is not None:
            set_(self, "dwell", check_number(self.dwell, "dwell", positive=True))
        if self.switching is not None and self.switching not in ("arbitrary", "dwell"):
            raise LMIOptionError(f"unknown switching={self.switching!r}; choose 'arbitrary' "
                                 "(the common functional) or 'dwell' (the dwell-time functional)")
        if self.pieces is not None and (isinstance(self.pieces, bool) or not isinstance(
                self.pieces, int) or not 1 <= self.pieces <= 16):
            raise LMIOptionError(f"pieces must be an integer in 1 ... 16, got {self.pieces!r}")
        if self.merge_groups is not None:
            set_(self, "merge_groups", _merge_groups(self.merge_groups))

    def _check_certify_method(self) -> None:
        cm = self.certify_method
        if cm not in METHODS:
            raise LMIOptionError(f"unknown certify_method {cm!r}; choose one of "
                                 f"{tuple(m for m in METHODS if m != 'paper')}")
        if cm == "paper":
            raise LMIOptionError("the returned certificate must come from 'jensen', "
                                 "'wirtinger' or 'bessel-legendre'")
        check_method(cm, self.order if cm == "bessel-legendre" else None)

    def __repr__(self) -> str:
        given = ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items())
        return f"LMIOptions({given})"

    def as_dict(self) -> dict[str, Any]:
        """The given options (the fields that are not None), in the fields' order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) is not None}

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names: those of :func:`observer_gain`, then the network LMI's own."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any] | LMIOptions | None,
                     name: str = "lmi_options") -> LMIOptions:
        """``design``'s ``lmi_options`` (a dict, an LMIOptions or None) as an LMIOptions.

        Every key must be an option name (an unknown one is refused with the closest
        name); a value of None is refused where None is no value of the option.
        ``name`` is how messages call the mapping.
        """
        if isinstance(options, LMIOptions):
            return options
        if options is None:
            return cls()
        single = tuple(n for n in cls.names() if n not in NETWORK_ONLY + RUN_OPTIONS)
        if not isinstance(options, Mapping):
            raise LMIOptionError(f"{name} must be a dict of keyword options of "
                                 f"tvof_control.lmi.observer_gain (e.g. {{'method': "
                                 f"'wirtinger'}}) or an LMIOptions, got a {type(options).__name__}")
        for key in options:
            if not isinstance(key, str) or key not in cls.names():
                close = difflib.get_close_matches(str(key), cls.names(), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise LMIOptionError(f"{name}: unknown option {key!r}{hint}; the options of "
                                     f"tvof_control.lmi.observer_gain are "
                                     f"{', '.join(single)} (directed or per-link delay "
                                     f"problems also take {', '.join(NETWORK_ONLY)}; and "
                                     f"{', '.join(RUN_OPTIONS)} limit and report the whole "
                                     "synthesis)")
        for key in _NOT_NONE:
            if key in options and options[key] is None:
                raise LMIOptionError(f"{name}[{key!r}] = None is not a value of the option; "
                                     "leave the key out for the default")
        if "structure" in options:
            check_structure(options["structure"], f"{name}['structure']")
        return cls(**options)

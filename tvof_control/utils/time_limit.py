r"""Time limits and progress reports for LMI solves and searches.

A long semidefinite program (a network synthesis over many delay groups, a high-order
Bessel-Legendre search) can run for minutes. Within :func:`time_limit` every solve of
this package honours a deadline and reports what it is doing:

* the cvxpy path (:func:`tvof_control.lmi.core.solve`) checks the deadline before each
  solver and passes the remaining time to the solvers that take one (Clarabel's
  ``time_limit``, SCS's ``time_limit_secs``);
* the in-house interior point of the network LMI checks it at every iteration (in its
  KKT solver);
* the searches (the eps grid and the structures of a synthesis, the bisection of a delay
  search) report each attempt to the ``progress`` callback as a :class:`SolveProgress`
  and to the ``tvof_control.lmi`` logger (level INFO).

Past the deadline :class:`~tvof_control.errors.LMITimeLimitError` is raised, naming the
stage that was running, the elapsed time and the limit. Limits nest: an inner limit
never extends an outer one. ``design(..., K1="lmi", lmi_options={"max_seconds": s,
"progress": f})`` runs its step 4 within ``time_limit(s, progress=f)``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import numbers
import time
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

from ..errors import LMIOptionError, LMITimeLimitError

__all__ = ["SolveProgress", "time_limit"]

LOG = logging.getLogger("tvof_control.lmi")


@dataclass(frozen=True)
class SolveProgress:
    """One progress report of an LMI solve or search.

    Attributes
    ----------
    stage : str
        What is being solved, e.g. ``"network synthesis"`` or ``"observer gain"``.
    step : str
        The attempt within the stage, e.g. ``"structure 'kron', eps = 1"``.
    attempt : int
        1-based number of the attempt within the stage.
    elapsed : float
        Seconds since the outermost :func:`time_limit` was entered.
    limit : float or None
        The time limit in seconds (None: no limit).

    Examples
    --------
    >>> from tvof_control.lmi import SolveProgress
    >>> SolveProgress("network synthesis", "structure 'kron', eps = 1", 1, 0.25, 60.0)
    SolveProgress(network synthesis: structure 'kron', eps = 1 (attempt 1, 0.2 s of 60 s))
    """

    stage: str
    step: str
    attempt: int
    elapsed: float
    limit: float | None

    def __repr__(self) -> str:
        of = f" of {self.limit:g} s" if self.limit is not None else ""
        return (f"SolveProgress({self.stage}: {self.step} (attempt {self.attempt}, "
                f"{self.elapsed:.1f} s{of}))")


@dataclass
class _Limit:
    start: float
    deadline: float            # perf_counter seconds; inf without a limit
    seconds: float | None
    progress: Callable[[SolveProgress], Any] | None
    stage: str = "the LMI"


_CURRENT: ContextVar[_Limit | None] = ContextVar("tvof_control_lmi_time_limit", default=None)


def check_seconds(max_seconds: Any, name: str = "max_seconds") -> float | None:
    """A time limit: None or a finite number > 0 (LMIOptionError otherwise)."""
    if max_seconds is None:
        return None
    if isinstance(max_seconds, bool) or not isinstance(max_seconds, numbers.Real) \
            or not math.isfinite(float(max_seconds)) or float(max_seconds) <= 0:
        raise LMIOptionError(f"{name} must be a finite number of seconds > 0 or None (no "
                             f"limit), got {max_seconds!r}")
    return float(max_seconds)


def check_progress(progress: Any, name: str = "progress") -> Callable | None:
    """A progress callback: None or a callable taking one :class:`SolveProgress`."""
    if progress is not None and not callable(progress):
        raise LMIOptionError(f"{name} must be a callable taking a SolveProgress, or None; got "
                             f"a {type(progress).__name__}")
    return progress


@contextlib.contextmanager
def time_limit(seconds: float | None, *, progress: Callable[[SolveProgress], Any] | None = None,
               stage: str = "the LMI") -> Iterator[None]:
    r"""Run the LMI solves and searches of the block within ``seconds`` and report progress.

    Parameters
    ----------
    seconds : float or None
        Wall-clock limit in seconds (None: no limit, only progress reports). A limit inside
        another one never extends it: the deadline is the earlier of the two.
    progress : callable, optional
        Called with a :class:`SolveProgress` before each attempt of a search (the eps grid
        and the structures of a synthesis, each bisection step of a delay search). An
        inner block without a callback keeps the outer one's.
    stage : str
        What the block solves, named in the reports and in the error.

    Raises
    ------
    LMITimeLimitError
        From the solve or search that was running when the limit passed (raised between
        solver iterations or attempts; the message names the stage and the elapsed time).
    LMIOptionError
        ``seconds`` not a finite number > 0 or None; ``progress`` not callable.

    Examples
    --------
    >>> import numpy as np
    >>> import tvof_control as tv
    >>> from tvof_control.lmi import time_limit
    >>> reports = []
    >>> with time_limit(60, progress=reports.append):
    ...     K1, cert = tv.lmi.observer_gain(np.array([[0.0, 1.0], [-1.0, 0.0]]), (0.5, 2.0),
    ...                                     0.1, 0.0)
    >>> cert.feasible, reports[0].stage
    (True, 'observer gain')
    """
    seconds = check_seconds(seconds, "seconds")
    progress = check_progress(progress)
    outer = _CURRENT.get()
    now = time.perf_counter()
    deadline = now + seconds if seconds is not None else math.inf
    if outer is not None:
        deadline = min(deadline, outer.deadline)
        start = outer.start
        limit = outer.seconds if deadline == outer.deadline else seconds
        progress = progress if progress is not None else outer.progress
    else:
        start, limit = now, seconds
    token = _CURRENT.set(_Limit(start, deadline, limit, progress, stage))
    try:
        yield
    finally:
        _CURRENT.reset(token)


def remaining_seconds() -> float | None:
    """Seconds left before the current deadline (None: no limit is active)."""
    cur = _CURRENT.get()
    if cur is None or math.isinf(cur.deadline):
        return None
    return cur.deadline - time.perf_counter()


def check_time(where: str) -> None:
    """Raise :class:`LMITimeLimitError` when the current deadline has passed."""
    cur = _CURRENT.get()
    if cur is None or math.isinf(cur.deadline):
        return
    now = time.perf_counter()
    if now > cur.deadline:
        raise LMITimeLimitError(
            f"{cur.stage}: stopped in {where} after {now - cur.start:.1f} s, past the time "
            f"limit of {cur.seconds:g} s. Give a larger max_seconds (or None for no limit), a "
            "cheaper method or structure, fewer delay groups, or a given K1 to certify")


def report_progress(stage: str, step: str, attempt: int) -> None:
    """Report one attempt (to the callback and the logger) and check the deadline."""
    cur = _CURRENT.get()
    elapsed = time.perf_counter() - cur.start if cur is not None else 0.0
    event = SolveProgress(stage, step, int(attempt), elapsed,
                          cur.seconds if cur is not None else None)
    LOG.info("%r", event)
    if cur is not None and cur.progress is not None:
        cur.progress(event)
    check_time(f"{stage} ({step})")


def solver_time_options(solver: str, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` of one cvxpy solver with the remaining time as its own limit, for the
    solvers that take one (Clarabel ``time_limit``, SCS ``time_limit_secs``)."""
    left = remaining_seconds()
    if left is None:
        return options
    key = {"CLARABEL": "time_limit", "SCS": "time_limit_secs"}.get(str(solver).upper())
    if key is None:
        return options
    return {**options, key: max(float(left), 1e-3)}

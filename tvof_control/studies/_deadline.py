"""The per-point time limit of a study run (``Study.run(timeout=...)``).

A point that runs longer than ``timeout`` seconds is stopped and recorded as failed
(``timeout: ...`` in its ``error``); the study goes on with the next point. How it is
stopped depends on the thread the point runs in:

- in the main thread of a process (a serial run, a ``ProcessPoolExecutor`` worker):
  ``SIGALRM`` from ``setitimer`` (POSIX), whose handler raises :class:`PointTimeout`;
  this also ends a blocking sleep or a wait on a socket;
- in any other thread (a dask worker's task thread, a ``ThreadPoolExecutor``): a timer
  thread raises :class:`PointTimeout` asynchronously in the point's thread
  (``PyThreadState_SetAsyncExc``).

Both are delivered between two Python bytecodes: a single long call into compiled code
(one LAPACK call, one chunk of the compiled simulation kernel, a blocking C call in
another thread) ends first, and the point is stopped right after it. Both repeat every
second until the point has stopped, so a build function's ``except BaseException``
cannot keep it running. :class:`PointTimeout` derives from :class:`BaseException`, so
the ``except Exception`` of a build function or of the study's own per-point handling
does not take it for an ordinary failure of one stage.
"""

from __future__ import annotations

import ctypes
import math
import numbers
import signal
import threading
import time
from types import TracebackType
from typing import Any

import numpy as np

from .errors import StudyError

__all__ = ["PointTimeout", "Deadline", "check_timeout", "stage_of"]

#: Seconds between repeated stops of a point that keeps running after the first.
REPEAT = 1.0
#: The longest accepted limit (a week): longer is a typo, or no limit (None).
MAX_TIMEOUT = 7 * 24 * 3600.0


class PointTimeout(BaseException):
    """Raised inside a point that exceeded its time limit (internal to the runner)."""


def check_timeout(value: Any) -> float | None:
    """``timeout`` of :meth:`Study.run`: None, or a finite number of seconds > 0."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise StudyError(f"timeout must be None or a number of seconds > 0, got "
                         f"{type(value).__name__} {str(value)[:60]!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0 or v > MAX_TIMEOUT:
        raise StudyError(f"timeout must be a finite number of seconds in (0, {MAX_TIMEOUT:.0f}]"
                         f" (or None: no limit), got {value!r}")
    return v


def stage_of(tb: TracebackType | None, code: Any) -> str:
    """The stage (build, design, metric 'name') in which the frame running ``code`` (the
    point's evaluation function) was stopped, read off the traceback of the stop."""
    while tb is not None and tb.tb_frame.f_code is not code:
        tb = tb.tb_next
    if tb is None:
        return "the runner"
    local = tb.tb_frame.f_locals
    if local.get("design") is not None and local.get("m") is not None:
        return f"metric {local['m'].name!r}"
    if local.get("scenario") is not None:
        return "design"
    return "build"


class Deadline:
    """Stop the code run inside ``with Deadline(seconds):`` after ``seconds``.

    ``close()`` (also called by ``__exit__``) disarms it and may be called again; after
    it nothing more is raised.
    """

    def __init__(self, seconds: float) -> None:
        self.seconds = float(seconds)
        self.active = False
        self.fired = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._old: Any = None
        self._thread: threading.Thread | None = None
        self._tid = threading.get_ident()
        self.use_signal = (threading.current_thread() is threading.main_thread()
                           and hasattr(signal, "setitimer")
                           and signal.getitimer(signal.ITIMER_REAL)[0] == 0.0)

    # -- signal (main thread) ------------------------------------------------------------
    def _handler(self, signum: int, frame: Any) -> None:
        if self.active:
            self.fired = True
            raise PointTimeout

    # -- timer thread (any other thread) -------------------------------------------------
    def _watch(self) -> None:
        wait = self.seconds
        while not self._stop.wait(wait):
            with self._lock:
                if not self.active:
                    return
                self.fired = True
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid),
                                                           ctypes.py_object(PointTimeout))
            wait = REPEAT

    def __enter__(self) -> Deadline:
        self.t0 = time.perf_counter()
        self.active = True
        if self.use_signal:
            self._old = signal.signal(signal.SIGALRM, self._handler)
            signal.setitimer(signal.ITIMER_REAL, self.seconds, REPEAT)
        else:
            self._thread = threading.Thread(target=self._watch, daemon=True,
                                            name="tvof-point-timeout")
            self._thread.start()
        return self

    def close(self) -> None:
        """Disarm: nothing is raised after this returns (idempotent)."""
        if self.use_signal:
            self.active = False
            if self._old is not None:
                signal.setitimer(signal.ITIMER_REAL, 0.0)
                signal.signal(signal.SIGALRM, self._old)
                self._old = None
            return
        with self._lock:
            self.active = False
            if self.fired:          # raised but perhaps not delivered yet: withdraw it
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid), None)
        self._stop.set()

    def __exit__(self, *exc: Any) -> None:
        self.close()

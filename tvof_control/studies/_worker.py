"""What runs on a worker: build one point's scenario, design, and evaluate its metrics.

Nothing here imports dask, xarray or zarr, so a worker process pays only for
the toolbox itself. The study's :class:`Task` (the ``build`` function, the
metrics and the options) travels as a cloudpickle payload, unpickled once per
worker process and cached by the study hash; each point then travels as
``(index, params, seed)`` -- plain data. Scenarios, designs and
``control.StateSpace`` objects are built in the worker and never pickled
(python-control's StateSpace cannot be pickled by the standard library).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..io.scenario_type import Scenario
from ..simulation.kernels import available, compile_kernels, kernels_cached
from ._deadline import Deadline, PointTimeout, stage_of
from .errors import SkipPoint
from .metrics import STAGES, Metric, PointContext

__all__ = ["PointResult", "Task", "evaluate_point", "evaluate_within", "pin_blas", "run_batch",
           "warm_worker"]

#: Status codes stored in a study store (0 = not computed yet).
PENDING, OK, FAILED, SKIPPED = 0, 1, 2, 3
STATUS_NAMES = {PENDING: "pending", OK: "ok", FAILED: "failed", SKIPPED: "skipped"}
_MAX_MESSAGE = 2000
_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass(frozen=True)
class Task:
    """Everything a worker needs to evaluate points of one study."""

    key: str
    build: Callable[[dict[str, Any], int], Any]
    metrics: tuple[Metric, ...]
    simulate: Mapping[str, Any] = field(default_factory=dict)
    certify: Mapping[str, Any] = field(default_factory=dict)
    design: Mapping[str, Any] = field(default_factory=dict)
    metric_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


@dataclass
class PointResult:
    """The outcome of one point: status code, messages, wall time and metric values."""

    index: int
    status: int
    values: dict[str, Any]
    error: str = ""
    warning: str = ""
    wall_time: float = float("nan")


def _message(exc: BaseException, stage: str) -> str:
    if isinstance(exc, SystemExit):
        text = (f"{stage}: called sys.exit({exc.code!r}) (SystemExit); the point is recorded "
                "as failed and the study goes on (raise an exception, or SkipPoint to skip "
                "a point)")
    else:
        text = f"{stage}: {type(exc).__name__}: {exc}"
    return text if len(text) <= _MAX_MESSAGE else text[:_MAX_MESSAGE - 3] + "..."


def _as_value(v: Any, name: str) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return float(v)
    arr = np.asarray(v)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number)
                                   or np.issubdtype(arr.dtype, np.bool_)):
        raise TypeError(f"metric {name!r} returned {type(v).__name__}, not a number or an array "
                        "of numbers")
    if np.iscomplexobj(arr):
        raise TypeError(f"metric {name!r} returned a complex value; return its real part, "
                        "modulus or angle")
    arr = arr.astype(float)
    return float(arr) if arr.ndim == 0 else arr


def evaluate_point(task: Task, index: int, params: Mapping[str, Any], seed: int) -> PointResult:
    """Evaluate one point; never raises (except KeyboardInterrupt).

    Stages: ``build(params, seed)`` -> ``scenario.design(**task.design)`` -> the
    metrics, cheapest stage first (design-only, then certification, then
    simulation). A failure in the build or the design fails the point with no
    values; a failure in a metric (or in the simulation it needs) fails the
    point but keeps the values of the metrics computed without it. A stage that
    calls ``sys.exit`` fails the point like an exception. Warnings are recorded in
    ``warning``, not shown.
    """
    t0 = time.perf_counter()
    values: dict[str, Any] = {}
    errors: list[str] = []
    status = OK
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            try:
                scenario = task.build(dict(params), int(seed))
            except SkipPoint as exc:
                return PointResult(index, SKIPPED, {}, error=str(exc) or "skipped",
                                   wall_time=time.perf_counter() - t0)
            if scenario is None:
                return PointResult(index, SKIPPED, {}, error="build returned None",
                                   wall_time=time.perf_counter() - t0)
            if not isinstance(scenario, Scenario):
                raise TypeError(f"build must return a tvof_control.Scenario, got "
                                f"{type(scenario).__name__}")
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a point never ends the study
            errors.append(_message(exc, "build"))
            scenario = None
        if scenario is not None:
            try:
                design = scenario.design(**dict(task.design))
            except (Exception, SystemExit) as exc:  # noqa: BLE001
                errors.append(_message(exc, "design"))
                design = None
            if design is not None:
                ctx = PointContext(scenario, design, simulate=task.simulate,
                                   certify=task.certify, options=task.metric_options)
                for stage in STAGES:
                    for m in task.metrics:
                        if m.needs != stage:
                            continue
                        try:
                            values[m.name] = _as_value(m(ctx), m.name)
                        except (Exception, SystemExit) as exc:  # noqa: BLE001
                            where = "simulate" if (stage == "simulation" and ctx._cache.get(
                                "simulation", (True,))[0] is False) else f"metric {m.name!r}"
                            msg = _message(exc, where)
                            if msg not in errors:
                                errors.append(msg)
    if errors:
        status = FAILED
    seen: list[str] = []
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"
        if text not in seen:
            seen.append(text)
    warn = "; ".join(seen)
    return PointResult(index, status, values, error="; ".join(errors),
                       warning=warn if len(warn) <= _MAX_MESSAGE else warn[:_MAX_MESSAGE - 3]
                       + "...", wall_time=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- workers

_PINNED: list[Any] = []
_TASKS: dict[str, Task] = {}


def pin_blas() -> None:
    """Limit BLAS/OpenMP to one thread in this process, once (environment + threadpoolctl).

    Study points are small dense problems run one per core; threaded BLAS only
    oversubscribes the cores.
    """
    if _PINNED:
        return
    for k in _BLAS_ENV:
        os.environ[k] = "1"
    try:
        from threadpoolctl import threadpool_limits

        _PINNED.append(threadpool_limits(limits=1))
    except Exception:  # noqa: BLE001 - pinning is an optimization; never fail a worker for it
        _PINNED.append(None)


def warm_worker(lmi: bool = False) -> int:
    """Import what points need (cvxpy too when ``lmi``: the study certifies), load the
    compiled kernels when they are cached (never compile here) and pin BLAS (run once on
    every worker, shown as the "warming the workers" phase); returns the pid.

    The simulator, the spectral code and Algorithm 1 are loaded with this module (through
    ``metrics``), so unpickling this function on a worker imports them."""
    pin_blas()
    if lmi:
        import cvxpy  # noqa: F401
    if available() and kernels_cached():     # load them now, not on the first point
        compile_kernels()
    return os.getpid()


def _task(payload: bytes | Task, key: str) -> Task:
    if isinstance(payload, Task):
        return payload
    task = _TASKS.get(key)
    if task is None:
        import cloudpickle

        task = cloudpickle.loads(payload)
        if len(_TASKS) >= 8:
            _TASKS.pop(next(iter(_TASKS)))
        _TASKS[key] = task
    return task


def evaluate_within(task: Task, index: int, params: Mapping[str, Any], seed: int,
                    timeout: float) -> PointResult:
    """:func:`evaluate_point` stopped after ``timeout`` seconds (see ``_deadline``): a
    point that takes longer is a failed point whose error names the limit and the stage
    it was stopped in."""
    guard = Deadline(timeout)
    try:
        with guard:
            return evaluate_point(task, index, params, seed)
    except PointTimeout as exc:
        guard.close()
        took = time.perf_counter() - guard.t0
        where = stage_of(exc.__traceback__, evaluate_point.__code__)
        return PointResult(index, FAILED, {}, error=(
            f"timeout: the point did not finish within timeout={timeout:g} s (stopped in "
            f"{where} after {took:.2f} s)"), wall_time=took)


def run_batch(payload: bytes | Task, key: str,
              points: Sequence[tuple[int, Mapping[str, Any], int]],
              timeout: float | None = None) -> list[PointResult]:
    """Evaluate a batch of points on a worker (BLAS pinned, the task cached by ``key``),
    each within ``timeout`` seconds when given."""
    pin_blas()
    task = _task(payload, key)
    if timeout is None:
        return [evaluate_point(task, i, p, s) for i, p, s in points]
    return [evaluate_within(task, i, p, s, timeout) for i, p, s in points]

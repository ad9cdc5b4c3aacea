"""The :class:`Study`: a definition (build function, parameter space, metrics) and its runner.

A study is data: a ``build(params, seed) -> Scenario`` function, a parameter
space (a full-factorial ``grid``, a list of ``samples`` or ``n_samples`` drawn
by a sampler) crossed with ``seeds``, and the metrics wanted. Where it runs is
an argument of :meth:`Study.run`: serially in-process, on a
``dask.distributed`` ``LocalCluster`` it starts and closes, on an existing
cluster (a ``Client`` or a scheduler address), or on any
``concurrent.futures.Executor``. The result is an :class:`xarray.Dataset` with
one dimension per parameter (and ``seed``), written point by point to an
optional zarr store from which an interrupted run resumes. See :doc:`/studies`.
"""

from __future__ import annotations

import contextlib
import inspect
import itertools
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from .. import __version__
from ._cluster import start_method_config
from ._deadline import check_timeout
from ._definition import callable_identity, canonical_json, definition_hash, jsonable
from ._worker import (
    FAILED,
    PENDING,
    STATUS_NAMES,
    PointResult,
    Task,
    evaluate_point,
    run_batch,
    warm_worker,
)
from .errors import StudyError, StudyInterrupted, StudyStoreError
from .metrics import METRICS, Metric, history_times, resolve_metrics
from .store import FORMAT, StudyStore, _local_path, _zarr
from .store_safety import CREATING
from .validation import (
    MAX_POINTS,
    RESERVED_NAMES,
    check_build,
    check_count,
    check_executor_open,
    check_flag,
    check_grid,
    check_options,
    check_samples,
    check_seeds,
    check_workers,
    connect_scheduler,
    count_points,
    executor_refused,
)

__all__ = ["DEFAULT_METRICS", "Study", "open_study"]

DEFINITION_FORMAT = "tvof_control.study/1"
#: Metrics of a study that names none: cheap ones plus one simulation.
DEFAULT_METRICS = ("tracking_error_final", "settling_time", "delay_margin", "control_effort")
_RESERVED_DIMS = ("seed", "sample", "time", "output", "point", "column")
_BLAS_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                              "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")}
#: dask settings of the LocalClusters a run starts: points are long, pure-Python-and-BLAS
#: tasks, and the workers' periodic helpers (the statistical profiler sampling the task
#: thread every 10 ms, the event-loop tick every 20 ms, the system and memory monitors)
#: take the GIL from the task thread many times a second.
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


#: Worker preload of those LocalClusters: the workers ignore SIGINT, so that a terminal's
#: Ctrl-C (sent to the whole process group) is handled by the client alone.
PRELOAD = "tvof_control.studies._preload"


def _version() -> str:
    return __version__


def _scalar(v: Any) -> bool:
    return isinstance(v, (bool, int, float, str, np.bool_, np.integer, np.floating))


def _coordinate(values: list[Any]) -> tuple[list[Any], bool]:
    """Coordinate values for a list of parameter values and whether they are labels.

    Numbers stay numbers, strings strings; lists (or a mix of kinds) become their
    canonical JSON text.
    """
    kinds = {("b" if isinstance(v, (bool, np.bool_)) else
              "n" if isinstance(v, (int, float, np.integer, np.floating)) else
              "s" if isinstance(v, str) else "o") for v in values}
    if len(kinds) == 1 and kinds != {"o"}:
        return list(values), False
    return [canonical_json(v) for v in values], True


def _draw_samples(sampler: Callable[..., Any], n: int, seed: int) -> list[Any]:
    """``sampler(n, seed=seed)``, its signature checked first, its errors named, and at
    most n + 1 of its items read (an endless generator is not listed)."""
    try:
        inspect.signature(sampler).bind(n, seed=seed)
    except TypeError as exc:
        raise StudyError(f"sampler must be callable as sampler(n, seed=...); "
                         f"{getattr(sampler, '__name__', 'sampler')} cannot be ({exc})") from None
    except ValueError:
        pass  # a builtin without a signature: called as it is
    try:
        drawn = sampler(n, seed=seed)
        if isinstance(drawn, (str, bytes, Mapping)) or not isinstance(drawn, Iterable):
            raise StudyError(f"the sampler returned {type(drawn).__name__} "
                             f"{str(drawn)[:60]!r}, not a list of parameter dicts")
        return list(itertools.islice(drawn, n + 1))
    except (StudyError, KeyboardInterrupt):
        raise
    except Exception as exc:
        raise StudyError(f"the sampler raised {type(exc).__name__}: {exc}") from exc


def _options_mapping(v: Any, name: str) -> dict[str, Any]:
    """An options argument (None or a mapping) as a new dict; anything else is refused."""
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise StudyError(f"{name} must be a dict of options, got {type(v).__name__} "
                         f"{str(v)[:60]!r}")
    return dict(v)


class Study:
    """A design study: a scenario factory evaluated over a parameter space.

    Parameters
    ----------
    build : callable
        ``build(params: dict, seed: int) -> Scenario``. Called in the worker
        for every point (raise :class:`~tvof_control.studies.SkipPoint` or
        return None to skip a point). It travels to the workers with
        cloudpickle, so closures and lambdas work; it is identified in the
        study hash by its qualified name and source text (or its
        ``study_identity()``).
    grid : mapping of str to sequence, optional
        Full factorial: one dimension per key, in the given order.
    samples : sequence of mappings, optional
        Explicit parameter sets (one dimension ``sample``); crossed with the grid.
    n_samples : int, optional
        Draw ``n_samples`` parameter sets with ``sampler(n, seed=sample_seed)``
        (e.g. :class:`~tvof_control.studies.LatinHypercube`).
    sampler : callable, optional
    sample_seed : int, default 0
    seeds : iterable of int, default (0,)
        The ``seed`` dimension: passed to ``build`` (Monte Carlo).
    metrics : names, callables, or mapping name -> name | callable
        Built-in names (:data:`~tvof_control.studies.METRICS`) or callables
        ``metric(scenario, design, simulation) -> float | array`` (see
        :func:`~tvof_control.studies.study_metric` to declare that one needs no
        simulation). Certification and simulation run only if a requested
        metric needs them.
    simulate : mapping, optional
        Options of :func:`tvof_control.simulate` (``t_final`` -- default the
        scenario's --, ``method``, ``dt``, ``rtol``, ``atol``, ``t_eval``).
    certify : mapping, optional
        ``method`` (default ``"wirtinger"``) and ``tol`` (default 1e-3) of the
        certification metrics.
    design : mapping, optional
        Keyword overrides of ``scenario.design(...)`` (e.g. ``{"K1": "lmi"}``).
    metric_options : mapping, optional
        Per-metric options, e.g. ``{"settling_time": {"rtol": 0.05}}``,
        ``{"history": {"n": 101}}``.
    name : str, optional

    Raises
    ------
    StudyError
        An invalid parameter space, metric or option (the message says which).

    Examples
    --------
    >>> import tvof_control as tv
    >>> def build(params, seed):
    ...     sc = tv.examples.example1()
    ...     return sc
    >>> study = tv.Study(build, grid={"pole": [-1.0, -2.0]}, seeds=[0, 1],
    ...                  metrics=["delay_margin", "lambda_max"])
    >>> study.shape, study.dims
    ((2, 2), ('pole', 'seed'))
    >>> ds = study.run()                                   # doctest: +SKIP
    """

    def __init__(self, build: Callable[[dict[str, Any], int], Any],
                 grid: Mapping[str, Sequence[Any]] | None = None, *,
                 samples: Sequence[Mapping[str, Any]] | None = None,
                 n_samples: int | None = None, sampler: Callable[..., Any] | None = None,
                 sample_seed: int = 0, seeds: Iterable[int] = (0,),
                 metrics: Any = DEFAULT_METRICS, simulate: Mapping[str, Any] | None = None,
                 certify: Mapping[str, Any] | None = None,
                 design: Mapping[str, Any] | None = None,
                 metric_options: Mapping[str, Mapping[str, Any]] | None = None,
                 name: str | None = None) -> None:
        if not callable(build):
            raise StudyError(f"build must be a callable build(params, seed) -> Scenario, got "
                             f"{type(build).__name__}")
        check_build(build)  # whole-study validation before the first point (validation.py)
        grid = check_grid(grid)
        if n_samples is not None:
            n_samples = check_count(n_samples, "n_samples", minimum=1, maximum=MAX_POINTS)
        sample_seed = check_count(sample_seed, "sample_seed", minimum=0)
        seeds = check_seeds(seeds)
        self.build = build
        if name is not None and (not isinstance(name, str) or not name or "\x00" in name
                                 or len(name) > 200):
            raise StudyError(f"name must be a non-empty string of at most 200 characters "
                             f"without NUL, got {type(name).__name__} {str(name)[:60]!r}")
        self.name = name if name is not None else str(getattr(build, "__name__", "study"))
        # -- grid
        self.grid: dict[str, list[Any]] = {}
        for k, vals in (grid or {}).items():
            if not isinstance(k, str) or not k:
                raise StudyError(f"grid keys must be non-empty strings, got {k!r}")
            if k in _RESERVED_DIMS:
                raise StudyError(f"grid key {k!r} is reserved (reserved: "
                                 f"{', '.join(_RESERVED_DIMS)})")
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
                raise StudyError(f"grid[{k!r}] must be a list of values, got {vals!r:.60}")
            vals = list(vals.tolist() if isinstance(vals, np.ndarray) else vals)
            if not vals:
                raise StudyError(f"grid[{k!r}] is empty")
            jv = [canonical_json(v) for v in vals]
            if len(set(jv)) != len(jv):
                raise StudyError(f"grid[{k!r}] lists a value twice: {vals}")
            self.grid[k] = vals
        # -- samples
        if samples is not None and n_samples is not None:
            raise StudyError("give samples=[...] or n_samples= with a sampler, not both")
        self._samples_def: Any = None
        self.samples: list[dict[str, Any]] | None = None
        if n_samples is not None:
            if sampler is None or not callable(sampler):
                raise StudyError("n_samples needs sampler=..., a callable sampler(n, seed) -> "
                                 "list of parameter dicts (e.g. LatinHypercube)")
            drawn = _draw_samples(sampler, int(n_samples), int(sample_seed))
            self.samples = self._check_samples(drawn, "sampler output")
            if len(self.samples) != int(n_samples):
                raise StudyError(f"the sampler returned {len(self.samples)} samples for "
                                 f"n_samples = {n_samples}")
            self._samples_def = {"sampler": callable_identity(sampler), "n": int(n_samples),
                                 "seed": int(sample_seed)}
        elif samples is not None:
            self.samples = self._check_samples(samples, "samples")
            self._samples_def = {"given": jsonable(self.samples, "samples")}
        elif sampler is not None:
            raise StudyError("sampler= needs n_samples=")
        # -- seeds
        try:
            self.seeds = [int(s) for s in seeds]
        except (TypeError, ValueError):
            raise StudyError(f"seeds must be integers, got {seeds!r}") from None
        if not self.seeds:
            raise StudyError("seeds is empty (give at least one seed, e.g. seeds=[0])")
        if len(set(self.seeds)) != len(self.seeds):
            raise StudyError(f"seeds lists a seed twice: {self.seeds}")
        # -- metrics and options
        self.metrics: tuple[Metric, ...] = resolve_metrics(metrics)
        clash = [m.name for m in self.metrics if m.name in self.grid]
        if clash:
            raise StudyError(f"metric name(s) {clash} are also grid keys")
        # the options are checked as given (a NaN is reported as the number it is), then
        # kept as plain data
        simulate = _options_mapping(simulate, "simulate")
        certify = {"method": "wirtinger", "tol": 1e-3, **_options_mapping(certify, "certify")}
        unknown = sorted(set(certify) - {"method", "tol"})
        if unknown:
            raise StudyError(f"unknown certify option(s) {unknown} (allowed: method, tol)")
        self.design = _options_mapping(design, "design")
        metric_options = {str(k): _options_mapping(v, f"metric_options[{k!r}]")
                          for k, v in _options_mapping(metric_options, "metric_options").items()}
        check_options(simulate, self.design, certify, metric_options, self.metrics)
        self.simulate = dict(jsonable(simulate, "simulate"))
        self.certify = dict(jsonable(certify, "certify"))
        self.metric_options = metric_options
        jsonable(self.metric_options, "metric_options")
        if count_points(self.shape) > MAX_POINTS:
            raise StudyError(f"the study has {count_points(self.shape)} points; at most "
                             f"{MAX_POINTS} are accepted (refused before allocating)")
        if any(m.dims[:1] == ("time",) for m in self.metrics):
            self._times = history_times(self.simulate, self.metric_options)
        else:
            self._times = None
        # a build that can check the whole space (ScenarioFile: the expressions the grid,
        # the samples and its overrides set) does so before the first point
        check_space = getattr(build, "check_space", None)
        if callable(check_space):
            check_space(self.grid, self.samples)
        self.definition = self._definition()
        self.hash = definition_hash(self.definition)

    # -- definition ----------------------------------------------------------------------
    def _check_samples(self, samples: Any, what: str) -> list[dict[str, Any]]:
        rows = check_samples(samples, what)
        if not rows:
            raise StudyError(f"{what} is empty")
        keys = None
        out = []
        for j, row in enumerate(rows):
            if keys is None:
                keys = list(row)
            elif set(row) != set(keys):
                raise StudyError(f"{what}[{j}] has keys {sorted(row)}; {what}[0] has "
                                 f"{sorted(keys)} (every sample needs the same keys)")
            for k, v in row.items():
                if not _scalar(v):
                    raise StudyError(f"{what}[{j}][{k!r}] must be a number, string or boolean")
            out.append(dict(row))
        both = sorted(set(keys or []) & set(self.grid))
        if both:
            raise StudyError(f"parameter(s) {both} are both grid keys and sampled")
        bad = [k for k in keys or [] if k in _RESERVED_DIMS or k in RESERVED_NAMES]
        if bad:
            raise StudyError(f"sampled parameter(s) {bad} use reserved names")
        return out

    def _definition(self) -> dict[str, Any]:
        mets = []
        for m in self.metrics:
            if m.builtin and METRICS.get(m.name) is m:
                mets.append({"name": m.name})
            else:
                mets.append({"name": m.name, "needs": m.needs, "dims": list(m.dims),
                             "function": m.name if m.builtin else callable_identity(m.fn)})
        return {
            "format": DEFINITION_FORMAT, "name": self.name,
            "build": callable_identity(self.build),
            "grid": [[k, jsonable(v, f"grid[{k!r}]")] for k, v in self.grid.items()],
            "samples": self._samples_def, "seeds": self.seeds, "metrics": mets,
            "simulate": self.simulate, "certify": self.certify,
            "design": jsonable(self.design, "design"), "metric_options": self.metric_options,
        }

    @property
    def dims(self) -> tuple[str, ...]:
        """Dimension names: the grid keys, ``sample`` (if any), ``seed``."""
        return (*self.grid, *(("sample",) if self.samples is not None else ()), "seed")

    @property
    def shape(self) -> tuple[int, ...]:
        """Sizes of :attr:`dims`."""
        return (*(len(v) for v in self.grid.values()),
                *((len(self.samples),) if self.samples is not None else ()), len(self.seeds))

    @property
    def n_points(self) -> int:
        """Number of points (product of :attr:`shape`)."""
        return count_points(self.shape)  # a Python int: no int64 overflow

    def point(self, index: int) -> tuple[dict[str, Any], int]:
        """``(params, seed)`` of the point with flat (C-order) index ``index``.

        Parameters
        ----------
        index : int
            In ``0 .. n_points - 1``.

        Returns
        -------
        params : dict
            The grid values (and the sample's parameters) of the point.
        seed : int

        Raises
        ------
        StudyError
            ``index`` out of range.
        """
        index = check_count(index, "point index")
        if not 0 <= index < self.n_points:
            raise StudyError(f"point index {index} is not in 0..{self.n_points - 1}")
        multi = np.unravel_index(int(index), self.shape)
        params: dict[str, Any] = {k: v[multi[d]] for d, (k, v) in enumerate(self.grid.items())}
        if self.samples is not None:
            params.update(self.samples[multi[len(self.grid)]])
        return params, self.seeds[multi[-1]]

    def layout(self) -> dict[str, Any]:
        """Dimensions, coordinates and metric descriptions, as stored with the results."""
        coords = {}
        for k, v in self.grid.items():
            vals, labels = _coordinate(v)
            coords[k] = {"values": jsonable(vals), "labels": labels}
        return {
            "dims": list(self.dims), "shape": list(self.shape), "coords": coords,
            "samples": jsonable(self.samples) if self.samples is not None else None,
            "seeds": self.seeds, "name": self.name,
            "metrics": [{"name": m.name, "units": m.units, "definition": m.definition,
                         "needs": m.needs, "dims": list(m.dims)} for m in self.metrics],
            "times": None if self._times is None else self._times.tolist(),
        }

    def task(self) -> Task:
        """What the workers run (see ``tvof_control.studies._worker``)."""
        return Task(self.hash, self.build, self.metrics, self.simulate, self.certify,
                    self.design, self.metric_options)

    def evaluate(self, params: Mapping[str, Any], seed: int = 0) -> PointResult:
        """Evaluate one parameter set in this process (for debugging a build function).

        Parameters
        ----------
        params : mapping of str to value
            As the build function receives them.
        seed : int, default 0

        Returns
        -------
        PointResult
            ``status`` (1 ok, 2 failed, 3 skipped), ``values`` (metric name -> value),
            ``error`` and ``warning`` (messages, empty when none) and ``wall_time`` (s).
            A failure is reported there, not raised.
        """
        return evaluate_point(self.task(), -1, params, seed)

    def __repr__(self) -> str:
        dims = ", ".join(f"{d}={n}" for d, n in zip(self.dims, self.shape, strict=True))
        return (f"<Study {self.name!r}: {self.n_points} points ({dims}), metrics "
                f"{[m.name for m in self.metrics]}, hash {self.hash[:12]}>")

    # -- running -------------------------------------------------------------------------
    def run(self, executor: Any = None, *, store: Any = None, progress: bool = False,
            overwrite: bool = False, retry_failed: bool = False,
            batch_size: int | None = None, timeout: float | None = None) -> Any:
        """Evaluate every point not yet finished and return the dataset.

        Parameters
        ----------
        executor : None, int, str, dask.distributed.Client or concurrent.futures.Executor
            None: serially in this process. An int n: a
            ``LocalCluster(n_workers=n, threads_per_worker=1)`` started for this
            run and closed after it. A string: the address of a dask scheduler
            (``"tcp://host:port"``). A ``Client`` or an ``Executor``: used as is
            (not closed).
        store : str, path or zarr store, optional
            Where finished points are written as they arrive. A store of the
            same study is resumed (finished points are not recomputed); a store
            of another study is refused unless ``overwrite``.
        progress : bool
            A tqdm progress bar (stderr) over the points.
        overwrite : bool
            Discard a store written by another study definition.
        retry_failed : bool
            Recompute points that failed in an earlier run of the store.
        batch_size : int, optional
            Points per task (default: 1 serially; with workers, up to 8 so that
            every worker gets at least 16 tasks).
        timeout : float, optional
            Seconds a point may take (build, design and metrics together); a point
            still running then is stopped and recorded as failed (``error`` starts with
            ``timeout:`` and names the stage), and the study goes on. Enforced in every
            executor: by ``SIGALRM`` where the point runs in a process's main thread
            (serially, ``ProcessPoolExecutor``), by an exception raised in the point's
            thread elsewhere (dask workers, thread pools). The stop takes effect between
            two Python bytecodes: one long call into compiled code ends first. None: no
            limit.

        Returns
        -------
        xarray.Dataset
            Dims :attr:`dims`; one variable per metric (float, NaN where not
            computed), ``status`` ("ok", "failed", "skipped"), ``error``,
            ``warning`` (messages) and ``wall_time`` (s); attributes
            ``toolbox_version``, ``study_definition`` (canonical JSON),
            ``study_hash``, ``points_computed`` and ``points_reused`` (this run),
            ``cluster_start_seconds`` (from the start of the run until its workers were
            ready: starting the LocalCluster of ``executor=n`` or connecting to an
            address, then warming the workers; 0 serially).

        Raises
        ------
        StudyStoreError
            The store belongs to another study (and not ``overwrite``).
        StudyInterrupted
            Ctrl-C (a ``KeyboardInterrupt``, also one raised by a build function): the
            cluster this run started is closed quietly, and the exception carries the
            results so far (``.dataset``), the points this run finished (``.computed``,
            all written to the store) and the store's path (``.store``). A store that
            holds no finished point is removed, as after any other error.

        Notes
        -----
        With ``progress``, the bar shows the start-up phases of a cluster ("starting a
        cluster of n workers", "warming the workers") before the first point.
        """
        check_workers(executor)
        timeout = check_timeout(timeout)
        overwrite = check_flag(overwrite, "overwrite")
        retry_failed = check_flag(retry_failed, "retry_failed")
        progress = check_flag(progress, "progress")
        if batch_size is not None:
            batch_size = check_count(batch_size, "batch_size", minimum=1, maximum=MAX_POINTS)
        n = self.n_points
        columns = [m.name for m in self.metrics] + ["wall_time"]
        state = {"status": np.zeros(n, dtype=np.int8),
                 "values": np.full((n, len(columns)), np.nan),
                 "error": np.full(n, "", dtype=object), "warning": np.full(n, "", dtype=object),
                 "arrays": {}}
        st = None
        if store is not None:
            st = StudyStore.open(store, definition_json=canonical_json(self.definition),
                                 definition_hash=self.hash, layout=self.layout(),
                                 columns=columns, version=_version(), overwrite=overwrite)
            state = st.load()
        done = state["status"] != PENDING
        if retry_failed:
            done &= state["status"] != FAILED
        pending = [int(i) for i in np.flatnonzero(~done)]
        shapes = {k: tuple(v.shape[1:]) for k, v in state["arrays"].items()}
        for j, name in enumerate(columns[:-1]):      # scalar metrics already stored
            if name not in shapes and not np.isnan(state["values"][:, j]).all():
                shapes[name] = ()
        dims = {m.name: m.dims for m in self.metrics}
        computed = 0
        start_seconds = 0.0
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=n, initial=n - len(pending), desc=self.name, unit="point",
                       file=sys.stderr, dynamic_ncols=True)
        interrupted = False
        try:
            if pending:
                with _runner(executor, self, bar) as runner:
                    runner.timeout = timeout
                    start_seconds = float(getattr(runner, "start_seconds", 0.0))
                    b = batch_size or (1 if runner.workers == 1 else max(
                        1, min(8, len(pending) // (16 * runner.workers))))
                    batches = [[(i, *self.point(i)) for i in pending[a:a + int(b)]]
                               for a in range(0, len(pending), int(b))]
                    for results in runner.run(batches):
                        results = [self._conform(r, shapes) for r in results]
                        if st is not None:
                            st.write(results, dims)
                        for r in results:
                            _record(state, r, columns)
                        computed += len(results)
                        if bar is not None:
                            bar.update(len(results))
        except KeyboardInterrupt:
            interrupted = True          # raised below, outside this handler: no dask context
        except BaseException:
            _drop_empty_store(st, store, state)
            raise
        finally:
            if bar is not None:
                bar.close()
            if st is not None:
                st.close()  # releases the store's lock
        if interrupted:
            raise _interrupted(self, st, store, state, columns, computed) from None
        ds = assemble(self.layout(), canonical_json(self.definition), self.hash, _version(),
                      state, columns)
        ds.attrs["points_computed"] = computed
        ds.attrs["points_reused"] = n - len(pending)
        ds.attrs["cluster_start_seconds"] = start_seconds
        return ds

    def _conform(self, r: PointResult, shapes: dict[str, tuple[int, ...]]) -> PointResult:
        """Fail a point whose metric changes between scalar and array or changes shape."""
        bad = []
        for name, v in list(r.values.items()):
            shp = tuple(np.shape(v))
            want = shapes.setdefault(name, shp)
            if shp != want:
                bad.append(f"metric {name!r} returned shape {shp}, earlier points {want}")
                del r.values[name]
        if bad:
            r.status = FAILED
            r.error = "; ".join(([r.error] if r.error else []) + bad)
        return r


def _drop_empty_store(st: Any, store: Any, state: dict[str, Any]) -> bool:
    """Remove a local store that holds no finished point (a run stopped before its first
    point, or one that overwrote a store): an interrupted or failed run leaves either
    committed points or nothing. Returns whether it was removed."""
    path = _local_path(store) if st is not None else None
    if path is None or np.any(state["status"] != PENDING) or not path.is_dir():
        return False
    import shutil

    shutil.rmtree(path, ignore_errors=True)
    return not path.exists()


def _interrupted(study: Study, st: Any, store: Any, state: dict[str, Any], columns: list[str],
                 computed: int) -> BaseException:
    """The :class:`~.errors.StudyInterrupted` of a run stopped by Ctrl-C."""
    finished = int(np.sum(state["status"] != PENDING))
    removed = _drop_empty_store(st, store, state)
    where = None if st is None or removed else str(store)
    ds = assemble(study.layout(), canonical_json(study.definition), study.hash, _version(),
                  state, columns)
    ds.attrs["points_computed"] = computed
    ds.attrs["points_reused"] = finished - computed
    n = study.n_points
    if where is not None:
        said = (f"{finished} of {n} points are in {where} ({computed} from this run); "
                "run again with the same store to resume")
    elif st is not None:
        said = f"no point had finished, so the store {store} was removed"
    else:
        said = f"{computed} of {n} points had finished (in .dataset)"
    return StudyInterrupted(f"study {study.name!r} interrupted (Ctrl-C): {said}", dataset=ds,
                            computed=computed, finished=finished, store=where)


def _record(state: dict[str, Any], r: PointResult, columns: list[str]) -> None:
    i = r.index
    state["status"][i] = r.status
    state["error"][i] = r.error
    state["warning"][i] = r.warning
    row = np.full(len(columns), np.nan)
    for j, c in enumerate(columns[:-1]):
        v = r.values.get(c)
        if v is not None and np.ndim(v) == 0:
            row[j] = v
    row[-1] = r.wall_time
    state["values"][i] = row
    for name, v in r.values.items():
        if np.ndim(v):
            arrs = state["arrays"]
            if name not in arrs:
                arrs[name] = np.full((state["status"].size, *np.shape(v)), np.nan)
            arrs[name][i] = v
    for name, arr in state["arrays"].items():
        if name not in r.values:
            arr[i] = np.nan


# ----------------------------------------------------------------------------- executors


class _Serial:
    workers = 1
    timeout: float | None = None

    def __init__(self, study: Study) -> None:
        self.task = study.task()

    def run(self, batches: list[list[Any]]) -> Iterator[list[PointResult]]:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            for b in batches:
                yield run_batch(self.task, self.task.key, b, self.timeout)


def _failed_batch(batch: list[Any], exc: BaseException) -> list[PointResult]:
    msg = f"worker: {type(exc).__name__}: {exc}"
    return [PointResult(i, FAILED, {}, error=msg[:2000]) for i, _, _ in batch]


class _Dask:
    timeout: float | None = None

    def __init__(self, client: Any, study: Study, own: Any = None, bar: Any = None) -> None:
        import cloudpickle

        check_executor_open(client)
        self.client, self.own = client, own
        self.key = study.hash
        _phase(bar, "warming the workers (imports, compiled kernels)")
        lmi = any(m.needs == "certification" for m in study.metrics)
        client.run(warm_worker, lmi)                # imports + BLAS pinning, on every worker
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))
        self.payload = client.scatter(cloudpickle.dumps(study.task()), broadcast=True,
                                      hash=False)
        self.futures: list[Any] = []

    def run(self, batches: list[list[Any]]) -> Iterator[list[PointResult]]:
        import uuid

        from distributed import as_completed

        run = uuid.uuid4().hex[:8]               # keys unique per run: never a stale result
        futs = {}
        for j, b in enumerate(batches):
            f = self.client.submit(run_batch, self.payload, self.key, b, self.timeout,
                                   pure=False,
                                   key=f"tvof-study-{self.key[:10]}-{run}-{j}")
            futs[f] = b
        self.futures = list(futs)
        for f in as_completed(self.futures):
            try:
                out = f.result()
            except Exception as exc:  # noqa: BLE001 - e.g. a worker killed by the point
                out = _failed_batch(futs[f], exc)
            f.release()
            yield out

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.cancel(self.futures)
        with contextlib.suppress(Exception):
            self.client.cancel(self.payload)
        if self.own is not None:
            for obj in self.own:
                with contextlib.suppress(Exception):
                    obj.close()


class _Futures:
    timeout: float | None = None

    def __init__(self, executor: Any, study: Study) -> None:
        import cloudpickle

        check_executor_open(executor)
        self.ex = executor
        self.key = study.hash
        self.payload = cloudpickle.dumps(study.task())
        self.workers = int(getattr(executor, "_max_workers", 1) or 1)
        self.futures: list[Any] = []

    def run(self, batches: list[list[Any]]) -> Iterator[list[PointResult]]:
        import concurrent.futures as cf

        futs = {}
        for b in batches:
            try:
                futs[self.ex.submit(run_batch, self.payload, self.key, b, self.timeout)] = b
            except RuntimeError as exc:         # shut down (or broken) while we submit
                for f in futs:
                    f.cancel()
                raise executor_refused(self.ex, exc) from None
        self.futures = list(futs)
        for f in cf.as_completed(self.futures):
            try:
                out = f.result()
            except Exception as exc:  # noqa: BLE001 - a broken worker process
                out = _failed_batch(futs[f], exc)
            yield out

    def close(self) -> None:
        for f in self.futures:
            f.cancel()


@contextlib.contextmanager
def _quiet_distributed() -> Iterator[None]:
    """Silence dask's loggers (and asyncio's) while a cluster shuts down after an error or
    Ctrl-C: closing the comms of a cluster whose tasks were cancelled logs
    ``CommClosedError`` tracebacks that say nothing to the user."""
    import logging

    names = ("distributed", "tornado", "asyncio")
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, lv in zip(loggers, levels, strict=True):
            lg.setLevel(lv)


def _phase(bar: Any, text: str | None) -> None:
    """Show a start-up phase in the progress bar (``None``: back to the study's name)."""
    if bar is not None:
        base = str(bar.desc).split(": ")[0]
        bar.set_description_str(base if text is None else f"{base}: {text}")


@contextlib.contextmanager
def _runner(executor: Any, study: Study, bar: Any = None) -> Iterator[Any]:
    import concurrent.futures as cf

    started = time.perf_counter()
    if executor is None:
        yield _Serial(study)
        return
    if isinstance(executor, bool):
        raise StudyError(f"executor must be None, an int, an address, a Client or an Executor, "
                         f"got {executor!r}")
    if isinstance(executor, cf.Executor):
        r: Any = _Futures(executor, study)
    elif isinstance(executor, (int, np.integer)):
        if int(executor) < 1:
            raise StudyError(f"executor={executor}: the number of workers must be >= 1")
        import logging

        import dask
        from distributed import Client, LocalCluster

        # no dashboard (the scheduler's HTTP routes on a free port, not 8787 that may be
        # taken), quiet worker helpers (WORKER_CONFIG)
        n_w = int(executor)
        _phase(bar, f"starting a cluster of {n_w} worker{'s' if n_w != 1 else ''}")
        try:
            with dask.config.set({**WORKER_CONFIG, **start_method_config()}):
                cluster = LocalCluster(n_workers=int(executor), threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       env=dict(_BLAS_ENV), silence_logs=logging.ERROR,
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                       preload=[PRELOAD])
        except Exception as exc:  # noqa: BLE001 - say what usually causes it
            raise StudyError(
                f"could not start a LocalCluster of {int(executor)} workers ({exc}); its "
                "workers are spawned processes that re-import the main script: run a study "
                "from a file guarded by if __name__ == '__main__': (or from a notebook)"
            ) from exc
        try:
            client = Client(cluster)
        except BaseException:
            with _quiet_distributed():
                cluster.close()
            raise
        try:
            r = _Dask(client, study, own=(client, cluster), bar=bar)
        except BaseException:
            with _quiet_distributed():
                client.close()
                cluster.close()
            raise
    elif isinstance(executor, str):
        _phase(bar, f"connecting to {executor}")
        client = connect_scheduler(executor)  # the address named in every failure
        try:
            r = _Dask(client, study, own=(client,), bar=bar)
        except BaseException:
            with _quiet_distributed():
                client.close()
            raise
    elif type(executor).__module__.split(".")[0] == "distributed" and hasattr(executor, "submit"):
        r = _Dask(executor, study, bar=bar)
    else:
        raise StudyError(f"executor must be None, an int (LocalCluster workers), a scheduler "
                         f"address, a dask Client or a concurrent.futures.Executor, got "
                         f"{type(executor).__name__}")
    _phase(bar, None)
    r.start_seconds = time.perf_counter() - started   # cluster start + warm-up
    try:
        yield r
    except BaseException:
        with _quiet_distributed():
            r.close()
        raise
    r.close()


# ----------------------------------------------------------------------------- datasets


def assemble(layout: dict[str, Any], definition_json: str, hash_: str, version: str,
             state: dict[str, Any], columns: Sequence[str]) -> Any:
    """The xarray Dataset of a study from its layout and stored (or in-memory) arrays."""
    import xarray as xr

    dims = list(layout["dims"])
    shape = tuple(int(s) for s in layout["shape"])
    coords: dict[str, Any] = {}
    for k, c in layout["coords"].items():
        vals = c["values"]
        arr = np.array(vals, dtype=object if c["labels"] else None)
        if arr.dtype.kind in "US" or arr.dtype == object:
            arr = np.array([str(v) for v in vals], dtype=object)
        coords[k] = (k, arr, {"labels": "canonical JSON of the parameter values"}
                     if c["labels"] else {})
    if layout.get("samples") is not None:
        samples = layout["samples"]
        coords["sample"] = ("sample", np.arange(len(samples)))
        for k in samples[0]:
            coords[k] = ("sample", np.array([s[k] for s in samples]))
    coords["seed"] = ("seed", np.array(layout["seeds"], dtype=np.int64))
    times = layout.get("times")
    if times is not None:
        coords["time"] = ("time", np.array(times), {"units": "s"})
    data_vars: dict[str, Any] = {}
    values = np.asarray(state["values"])
    col = {c: j for j, c in enumerate(columns)}
    for m in layout["metrics"]:
        name = m["name"]
        attrs = {"units": m["units"], "definition": m["definition"], "needs": m["needs"]}
        arrays = state.get("arrays", {})
        if name not in arrays and m["dims"] == ["time"] and times is not None:
            arrays = {**arrays, name: np.full((values.shape[0], len(times)), np.nan)}
        if name in arrays:
            a = np.asarray(arrays[name], dtype=float)
            extra = list(m["dims"]) or [f"{name}_dim{k}" for k in range(a.ndim - 1)]
            data_vars[name] = (dims + extra, a.reshape(shape + a.shape[1:]), attrs)
        else:
            data_vars[name] = (dims, values[:, col[name]].reshape(shape), attrs)
    status = np.array([STATUS_NAMES[int(s)] for s in np.asarray(state["status"])], dtype=object)
    data_vars["status"] = (dims, status.reshape(shape),
                           {"definition": "ok | failed | skipped | pending (not computed)"})
    data_vars["error"] = (dims, np.asarray(state["error"], dtype=object).reshape(shape),
                          {"definition": "the exception of a failed point (stage: type: "
                                         "message), or why it was skipped"})
    data_vars["warning"] = (dims, np.asarray(state["warning"], dtype=object).reshape(shape),
                            {"definition": "warnings raised while evaluating the point"})
    data_vars["wall_time"] = (dims, values[:, col["wall_time"]].reshape(shape),
                              {"units": "s", "definition": "wall-clock time of the point"})
    ds = xr.Dataset(data_vars, coords=coords)
    counts = {k: int(np.sum(status == k)) for k in ("ok", "failed", "skipped", "pending")}
    ds.attrs.update({"title": f"tvof_control study {layout.get('name', '')}".strip(),
                     "toolbox_version": version, "study_definition": definition_json,
                     "study_hash": hash_, **{f"n_{k}": v for k, v in counts.items()}})
    return ds


def open_study(store: Any) -> Any:
    """Read a study store as an :class:`xarray.Dataset` (no Study object needed).

    Points not computed yet have status ``"pending"`` and NaN metrics.

    Parameters
    ----------
    store : str, path or zarr store
        Written by :meth:`Study.run` (``store=``) or ``tvof-control study``.

    Returns
    -------
    xarray.Dataset
        As :meth:`Study.run` returns it.

    Raises
    ------
    StudyStoreError
        ``store`` is not a tvof_control study store.

    Examples
    --------
    Example 1 with ``K1 = c I``: the worst member ``lambda = 6`` loses stability when
    the rotating mode's root reaches ``i (1 + 6c)``, at ``tau* = pi / (2 (1 + 6c))``:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from tvof_control.studies import ScenarioFile, Study, open_study
    >>> study = Study(ScenarioFile("example1"), grid={"design.K1": [np.eye(3).tolist(),
    ...               (0.5 * np.eye(3)).tolist()]}, metrics=["delay_margin"])
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = study.run(store=Path(tmp) / "s.zarr")
    ...     ds = open_study(Path(tmp) / "s.zarr")
    >>> c = np.array([1.0, 0.5])
    >>> ds["delay_margin"].values.ravel().round(6), (np.pi / (2 * (1 + 6 * c))).round(6)
    (array([0.224399, 0.392699]), array([0.224399, 0.392699]))
    >>> ds["status"].values.ravel().tolist(), ds.attrs["n_ok"]
    (['ok', 'ok'], 2)
    """
    zarr = _zarr()
    path = _local_path(store)
    try:
        g = zarr.open_group(str(path) if path is not None else store, mode="r")
        attrs = dict(g.attrs)
    except Exception as exc:  # noqa: BLE001
        raise StudyStoreError(f"{store}: cannot open as a zarr store ({exc})") from None
    if attrs.get("format") != FORMAT:
        raise StudyStoreError(f"{store}: not a tvof_control study store")
    layout, columns = _checked_attributes(attrs, store)
    try:
        st = StudyStore(g, columns, int(np.prod(layout["shape"], dtype=np.int64)))
        return assemble(layout, attrs["definition"], attrs["definition_hash"],
                        attrs["toolbox_version"], st.load(), columns)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise StudyStoreError(f"{store}: the store's layout does not fit its arrays "
                              f"({type(exc).__name__}: {exc}); a damaged or altered store") \
            from None


def _checked_attributes(attrs: Mapping[str, Any], store: Any) -> tuple[dict[str, Any], list[str]]:
    """The attributes :func:`open_study` reads, checked against what :meth:`Study.run`
    writes: a store still marked as being created, a definition that no longer matches
    its hash, or a malformed layout is a StudyStoreError naming the attribute."""
    if CREATING in attrs and attrs[CREATING] is not False:  # older stores have no marker
        raise StudyStoreError(f"{store}: the store was never completed (attribute {CREATING!r} "
                              f"is {attrs.get(CREATING)!r}); run the study again to recreate it")
    definition, hash_ = attrs.get("definition"), attrs.get("definition_hash")
    if not isinstance(definition, str) or not isinstance(hash_, str):
        raise StudyStoreError(f"{store}: attributes 'definition' and 'definition_hash' must be "
                              "text (a damaged or altered store)")
    try:
        same = definition_hash(json.loads(definition)) == hash_
    except (ValueError, TypeError, StudyError):
        same = False
    if not same:
        raise StudyStoreError(f"{store}: attribute 'definition' does not match its "
                              "'definition_hash' (a damaged or altered store)")
    if not isinstance(attrs.get("toolbox_version"), str):
        raise StudyStoreError(f"{store}: attribute 'toolbox_version' must be text")
    layout, columns = attrs.get("layout"), attrs.get("columns")
    shape = layout.get("shape") if isinstance(layout, Mapping) else None
    if not isinstance(layout, Mapping) or not isinstance(shape, list) or not all(
            isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= MAX_POINTS
            for n in shape) or not isinstance(layout.get("dims"), list) \
            or len(layout["dims"]) != len(shape):
        raise StudyStoreError(f"{store}: attribute 'layout' is malformed (a damaged or altered "
                              "store)")
    if not isinstance(columns, list) or not all(isinstance(c, str) for c in columns) \
            or "wall_time" not in columns:
        raise StudyStoreError(f"{store}: attribute 'columns' is malformed (a damaged or "
                              "altered store)")
    return dict(layout), list(columns)

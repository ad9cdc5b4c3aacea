"""Whole-study validation, before the first point is built.

A study that is wrong in a way every point shares (an unknown keyword of
``simulate`` or ``design``, a negative ``t_final``, an unknown certification method,
a build function that cannot take ``(params, seed)``, a grid with NaN or twice the
same value, a billion points) is refused when it is defined, not after ten hours of
failed points. Every refusal is a :class:`~tvof_control.errors.StudyError`
naming the argument and what is accepted.

The rules:

- a grid is a mapping of non-empty string keys, none of them a dimension or a
  variable of the dataset (:data:`RESERVED_NAMES`), each to a non-empty list of
  values; numbers must be finite; two values that compare equal (``1`` and ``1.0``,
  ``0.0`` and ``-0.0``) are a duplicate;
- counts (``n_samples``, ``sample_seed``, ``seeds``, point indices, ``batch_size``,
  a worker count) are integers (Python or numpy; ``2.0``, ``True``, ``"3"`` refused,
  never truncated); ``n_samples``, ``batch_size`` and worker counts are >= 1;
- the number of points is a Python integer (no int64 overflow) and at most
  :data:`MAX_POINTS`; at most :data:`MAX_SEEDS` seeds and :data:`MAX_POINTS` samples,
  sized before anything is drawn;
- a worker count is at most :data:`MAX_WORKERS_PER_CPU` per CPU;
- ``simulate`` keywords are those of :func:`tvof_control.simulate` after its
  positional arguments, ``t_final`` a finite number > 0; ``design`` keywords those
  of :func:`tvof_control.design`; ``certify["method"]`` one of the LMI methods and
  ``certify["tol"]`` a finite number > 0;
- ``metric_options`` name requested metrics that take options, with known option
  names and values of the right kind (finite numbers >= 0; ``history.n`` an integer
  >= 2 and at most :data:`MAX_HISTORY`);
- the build function can be called as ``build(params, seed)``.
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..simulation import simulate as simulate_fn
from ..synthesis import deferred
from ..synthesis import design as design_fn
from .errors import StudyError
from .metrics import DEFAULT_OPTIONS

# The validation helpers below are internal to this package (used by its modules,
# documented in their docstrings, not part of the user API).
__all__ = ["RESERVED_NAMES", "MAX_POINTS", "MAX_SEEDS", "MAX_WORKERS_PER_CPU", "MAX_HISTORY",
           "CONNECT_TIMEOUT", "CLI_OUTPUTS"]

#: Names a grid key or a sampled parameter may not take (dims and dataset variables).
RESERVED_NAMES = ("seed", "sample", "time", "output", "point", "column", "status", "error",
                  "warning", "wall_time")
#: Most points of one study.
MAX_POINTS = 10**7
#: Most seeds of one study.
MAX_SEEDS = 10**6
#: Largest seed (numpy's generators take seeds up to 2**63 - 1 as C longs elsewhere).
MAX_SEED = 2**63 - 1
#: Worker processes per CPU at most (the CLI's cap, now the API's).
MAX_WORKERS_PER_CPU = 8
#: Most samples of a history metric's time grid.
MAX_HISTORY = 10**6

_SIMULATE_POSITIONAL = ("design", "t_final", "x0", "z0", "zeta0")


def check_count(value: Any, name: str, *, minimum: int = 0, maximum: int | None = None) -> int:
    """``value`` as a Python int in ``[minimum, maximum]``; non-integers refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise StudyError(f"{name} must be an integer, got {type(value).__name__} "
                         f"{str(value)[:60]!r} (non-integers are refused, not truncated)")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        rng = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
        raise StudyError(f"{name} must be an integer {rng}, got {v}")
    return v


def check_flag(value: Any, name: str) -> bool:
    """A real boolean (``"no"``, ``1``, ``None`` refused)."""
    if not isinstance(value, (bool, np.bool_)):
        raise StudyError(f"{name} must be True or False, got {type(value).__name__} "
                         f"{str(value)[:60]!r}")
    return bool(value)


def _value_key(v: Any) -> Any:
    """Equality key of a grid value: numbers by value (1 == 1.0, 0.0 == -0.0)."""
    if isinstance(v, (bool, np.bool_)):
        return ("b", bool(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        return ("n", 0.0 if x == 0 else x)
    if isinstance(v, numbers.Complex):
        return ("c", complex(v))
    return ("o", repr(v))


def check_grid(grid: Any) -> dict[str, list[Any]]:
    """The grid as ``{key: [values]}``, every rule of the module docstring checked."""
    if grid is None:
        return {}
    if not isinstance(grid, Mapping):
        raise StudyError(f"grid must be a mapping {{name: [values, ...]}}, got "
                         f"{type(grid).__name__} {str(grid)[:60]!r}")
    out: dict[str, list[Any]] = {}
    total = 1
    for k, vals in grid.items():
        check_key(k, "grid")
        if k in RESERVED_NAMES:
            raise StudyError(f"grid key {k!r} is reserved (reserved: {', '.join(RESERVED_NAMES)})")
        if isinstance(vals, (str, bytes, Mapping)) or not isinstance(vals, Iterable):
            raise StudyError(f"grid[{k!r}] must be a list of values, got {str(vals)[:60]!r}")
        if isinstance(vals, range) and len(vals) > MAX_POINTS:
            raise StudyError(f"grid[{k!r}] has {len(vals)} values; a study has at most "
                             f"{MAX_POINTS} points")
        if isinstance(vals, np.ndarray) and vals.size > MAX_POINTS:
            raise StudyError(f"grid[{k!r}] has {vals.size} values; a study has at most "
                             f"{MAX_POINTS} points")
        vals = list(vals.tolist() if isinstance(vals, np.ndarray) else vals)
        if not vals:
            raise StudyError(f"grid[{k!r}] is empty")
        seen: dict[Any, Any] = {}
        for j, v in enumerate(vals):
            if isinstance(v, numbers.Complex) and not isinstance(v, numbers.Real):
                raise StudyError(f"grid[{k!r}][{j}] = {v!r} is complex; grid values are real "
                                 "numbers, strings or booleans")
            if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) \
                    and not math.isfinite(float(v)):
                raise StudyError(f"grid[{k!r}][{j}] = {v!r} is not finite; grid numbers must "
                                 "be finite")
            key = _value_key(v)
            if key[0] == "b" and any(k[0] == "n" for k in seen) or \
                    key[0] == "n" and any(k[0] == "b" for k in seen):
                raise StudyError(f"grid[{k!r}] mixes booleans and numbers ({v!r} at position "
                                 f"{j}): give one kind per axis (True would equal 1)")
            if key in seen:
                raise StudyError(f"grid[{k!r}] lists a value twice: {seen[key]!r} and {v!r} "
                                 f"(positions {list(vals).index(seen[key])} and {j}; equal "
                                 "numbers such as 1 and 1.0, or 0.0 and -0.0, are one value)")
            seen[key] = v
        total *= len(vals)
        if total > MAX_POINTS:
            raise StudyError(f"the grid has more than {MAX_POINTS} points (at {k!r}: {total}); "
                             "refused before allocating")
        out[k] = vals
    return out


def check_seeds(seeds: Any) -> list[int]:
    """The seeds as a list of Python ints, sized before they are listed."""
    if isinstance(seeds, (str, bytes, Mapping)) or not isinstance(seeds, Iterable):
        raise StudyError(f"seeds must be a list of integers, got {str(seeds)[:60]!r}")
    try:
        size = len(seeds)  # type: ignore[arg-type]
    except TypeError:
        size = None
    if size is not None and size > MAX_SEEDS:
        raise StudyError(f"seeds has {size} seeds; at most {MAX_SEEDS} are accepted")
    out = []
    for j, s in enumerate(seeds):
        if j >= MAX_SEEDS:
            raise StudyError(f"seeds has more than {MAX_SEEDS} seeds; refused")
        out.append(check_count(s, f"seeds[{j}]", minimum=0, maximum=MAX_SEED))
    return out


def check_key(k: Any, where: str) -> str:
    """A grid or sample key: a non-empty string without zarr path characters ('/', NUL,
    a leading '.') or surrounding whitespace (two keys differing only by it would look
    alike in every table)."""
    if not isinstance(k, str) or not k:
        raise StudyError(f"{where} keys must be non-empty strings, got {k!r}")
    if "/" in k or "\x00" in k or k.startswith(".") or k != k.strip() or len(k) > 200:
        raise StudyError(f"{where} key {k!r} is not usable: keys are at most 200 characters, "
                         "without '/', NUL, a leading '.' or surrounding whitespace")
    return k


def check_samples(rows: Any, what: str) -> list[dict[str, Any]]:
    """A list of parameter dicts (at most MAX_POINTS, read lazily), every value a finite
    real number, a string or a boolean, no point twice."""
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Iterable):
        raise StudyError(f"{what} must be a list of parameter dicts, got {str(rows)[:60]!r}")
    out: list[dict[str, Any]] = []
    seen: dict[tuple[Any, ...], int] = {}
    for j, row in enumerate(rows):
        if j >= MAX_POINTS:
            raise StudyError(f"{what} has more than {MAX_POINTS} samples; refused before "
                             "reading the rest")
        if not isinstance(row, Mapping):
            raise StudyError(f"{what}[{j}] must be a dict of parameters, got {row!r:.60}")
        for k, v in row.items():
            check_key(k, f"{what}[{j}]")
            if isinstance(v, numbers.Complex) and not isinstance(v, numbers.Real):
                raise StudyError(f"{what}[{j}][{k!r}] = {v!r} is complex; sampled values are "
                                 "real numbers, strings or booleans")
            if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) \
                    and not math.isfinite(float(v)):
                raise StudyError(f"{what}[{j}][{k!r}] = {v!r} is not finite")
        key = tuple(sorted((k, _value_key(v)) for k, v in row.items()))
        if key in seen:
            raise StudyError(f"{what}[{j}] repeats {what}[{seen[key]}] (equal numbers such as "
                             "1 and 1.0 are one value)")
        seen[key] = j
        out.append(dict(row))
    return out


def count_points(shape: Iterable[int]) -> int:
    """The number of points, a Python int (no int64 overflow)."""
    return math.prod(int(s) for s in shape)


def check_workers(executor: Any) -> None:
    """An integer executor is a worker count in 1 .. MAX_WORKERS_PER_CPU * cpus."""
    if isinstance(executor, (bool, np.bool_)):
        raise StudyError(f"executor must be None, a worker count, an address, a dask Client or "
                         f"an Executor, got {executor!r}")
    if isinstance(executor, numbers.Integral):
        cap = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
        check_count(executor, "executor (the number of workers)", minimum=1, maximum=cap)
    elif isinstance(executor, numbers.Number):
        raise StudyError(f"executor (the number of workers) must be an integer, got "
                         f"{executor!r}")
    elif isinstance(executor, str) and ("\0" in executor or not executor.strip()):
        raise StudyError(f"executor address {executor!r} is not a scheduler address "
                         "(tcp://host:port)")


def _finite_positive(v: Any, name: str, *, allow_zero: bool = False) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) \
            or not math.isfinite(float(v)) or (float(v) < 0 if allow_zero else float(v) <= 0):
        raise StudyError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, "
                         f"got {type(v).__name__} {str(v)[:60]!r}")
    return float(v)


def _keywords(fn: Any, skip: tuple[str, ...]) -> tuple[set[str], bool]:
    sig = inspect.signature(fn)
    names = {p.name for p in sig.parameters.values()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in skip}
    var = any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())
    return names, var


def check_options(simulate: Mapping[str, Any], design: Mapping[str, Any],
                  certify: Mapping[str, Any], metric_options: Mapping[str, Any],
                  metrics: Iterable[Any]) -> None:
    """Keywords and values of ``simulate``, ``design``, ``certify``, ``metric_options``."""
    allowed, _ = _keywords(simulate_fn, ("design", "x0", "z0", "zeta0"))
    unknown = sorted(set(simulate) - allowed)
    if unknown:
        raise StudyError(f"unknown simulate option(s) {unknown}; tvof_control.simulate accepts "
                         f"{sorted(allowed)}")
    if "t_final" in simulate:
        _finite_positive(simulate["t_final"], "simulate['t_final']")
    allowed, var = _keywords(design_fn, ("problem",))
    unknown = sorted(k for k in design if k not in allowed)
    if unknown and not var:
        raise StudyError(f"unknown design option(s) {unknown}; tvof_control.design accepts "
                         f"{sorted(allowed)}")
    method = certify.get("method", "wirtinger")
    METHODS = deferred.load_lmi().blocks.METHODS  # numpy-only, but the package loads cvxpy
    if method not in METHODS:
        raise StudyError(f"unknown certification method certify['method'] = {method!r}; "
                         f"choose one of {METHODS}")
    if "tol" in certify:
        _finite_positive(certify["tol"], "certify['tol']")
    metrics = list(metrics)
    names = {m.name for m in metrics}
    timed = [m.name for m in metrics if tuple(m.dims[:1]) == ("time",)]
    for metric, opts in metric_options.items():
        if metric not in DEFAULT_OPTIONS:
            raise StudyError(f"metric_options[{metric!r}]: metric {metric!r} takes no options "
                             f"(options exist for {sorted(DEFAULT_OPTIONS)})")
        if metric == "history" and not timed:
            raise StudyError("metric_options['history'] is given but no history metric (one "
                             "with a time dimension) is requested")
        if metric != "history" and metric not in names:
            raise StudyError(f"metric_options[{metric!r}]: metric {metric!r} is not requested "
                             f"(requested: {sorted(names)})")
        if not isinstance(opts, Mapping):
            raise StudyError(f"metric_options[{metric!r}] must be a dict of options")
        known = DEFAULT_OPTIONS[metric]
        bad = sorted(set(opts) - set(known))
        if bad:
            raise StudyError(f"metric_options[{metric!r}]: unknown option(s) {bad}; known: "
                             f"{sorted(known)}")
        for k, v in opts.items():
            where = f"metric_options[{metric!r}][{k!r}]"
            if metric == "history" and k == "n":
                check_count(v, where, minimum=2, maximum=MAX_HISTORY)
            elif isinstance(known[k], str):
                if not isinstance(v, str):
                    raise StudyError(f"{where} must be a string, got {v!r}")
            else:
                _finite_positive(v, where, allow_zero=True)
    st = metric_options.get("settling_time", {})
    if "signal" in st and st["signal"] not in ("tracking", "observer", "formation"):
        raise StudyError(f"metric_options['settling_time']['signal'] = {st['signal']!r}; one "
                         "of 'tracking', 'observer', 'formation'")


def check_build(build: Any) -> None:
    """``build`` can be called as ``build(params, seed)``."""
    try:
        sig = inspect.signature(build)
    except (TypeError, ValueError):
        return  # a builtin or C callable: nothing to inspect
    try:
        sig.bind({}, 0)
    except TypeError as exc:
        raise StudyError(f"build must be callable as build(params, seed); "
                         f"{getattr(build, '__name__', 'build')}{sig} cannot be ({exc})") from None


#: Seconds a scheduler address is given to answer.
CONNECT_TIMEOUT = 10.0


def connect_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A dask ``Client`` of the scheduler at ``address``, or a StudyError naming it.

    The address is parsed first (``"tcp://host:port"``, ``"host:port"``); an
    unreachable scheduler is reported after ``timeout`` seconds with the address.
    """
    from distributed import Client
    from distributed.comm import parse_address

    try:
        scheme, loc = parse_address(address)
        if ":" not in loc or not loc.rsplit(":", 1)[1].isdigit():
            raise ValueError("no port")
    except (ValueError, TypeError) as exc:
        raise StudyError(f"executor address {address!r:.80} is not a scheduler address "
                         f"({exc}); give 'tcp://host:port'") from None
    try:
        return Client(address, timeout=f"{timeout:g}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyError(f"could not connect to the dask scheduler at {address!r} within "
                         f"{timeout:g} s ({type(exc).__name__}: {str(exc)[:160]}); is a "
                         "scheduler running there?") from None


#: What ``tvof-control study --out DIR`` writes into DIR.
CLI_OUTPUTS = ("study.zarr", "study.zarr.lock", "summary.csv", "summary.json", "figures")


def check_cli_output(out: Any, resume: bool, overwrite: bool) -> None:
    """``--out`` is an empty (or new) folder, or this command's own earlier output.

    A folder holding anything the command does not write (``study.zarr``,
    ``summary.csv``, ``summary.json``, ``figures/``) is refused; its own earlier output
    is continued only with ``--resume`` or replaced only with ``--overwrite``.
    """
    from pathlib import Path

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out}: exists and is not a folder")
    if not out.exists():
        return
    try:
        entries = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise StudyError(f"--out {out}: cannot list the folder ({exc.strerror or exc})") from None
    if not entries:
        return
    foreign = [e for e in entries if e not in CLI_OUTPUTS]
    if foreign:
        shown = ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else "")
        raise StudyError(f"--out {out}: the folder holds files this command did not write "
                         f"({shown}); give an empty or new folder (the command writes "
                         f"{', '.join(CLI_OUTPUTS[:1] + CLI_OUTPUTS[2:])})")
    if not (resume or overwrite):
        raise StudyError(f"--out {out}: holds the output of an earlier run ({', '.join(entries)}"
                         "); pass --resume to continue it or --overwrite to start over")


def check_executor_open(executor: Any) -> None:
    """A dask Client or a ``concurrent.futures`` executor passed as ``executor=`` must
    still take work: a closed Client, or an executor that was shut down or is broken (a
    worker process died), is refused with a :class:`StudyError` naming it."""
    kind = type(executor).__name__
    if type(executor).__module__.split(".")[0] == "distributed":
        status = str(getattr(executor, "status", "running"))
        if status in ("closing", "closed", "failed"):
            raise StudyError(f"executor: the dask {kind} {getattr(executor, 'id', '')} is "
                             f"{status}; pass an open Client, a scheduler address or a "
                             "number of workers")
        return
    if getattr(executor, "_shutdown", False) or getattr(executor, "_shutdown_thread", False):
        raise StudyError(f"executor: the {kind} was shut down and takes no more work; pass a "
                         "running executor, a dask Client, a scheduler address or a number "
                         "of workers")
    broken = getattr(executor, "_broken", False)
    if broken:
        raise StudyError(f"executor: the {kind} is broken ({broken}) and takes no more work; "
                         "pass a new executor")


def executor_refused(executor: Any, exc: BaseException) -> StudyError:
    """The :class:`StudyError` for an executor whose ``submit`` refused work."""
    return StudyError(f"executor: the {type(executor).__name__} refused work ({exc}); it was "
                      "probably shut down: pass a running executor, a dask Client, a scheduler "
                      "address or a number of workers")

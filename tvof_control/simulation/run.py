"""``simulate``: the one entry point of the simulator.

It validates the arguments, estimates the work and memory of the run (and refuses a
run above the documented limits, see :func:`estimate_work`), checks the delays,
integrates with the chosen method and backend, and assembles the
:class:`~.results.Simulation`. A run that fails part way (divergence, a delay leaving
its bounds, Ctrl-C) keeps what it computed: the exception carries ``.partial``.
"""

from __future__ import annotations

import contextlib
import numbers
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from ..errors import (
    DelayError,
    ShapeError,
    SimulationError,
    SimulationInterrupted,
    UnusedOptionWarning,
)
from ..model.agents import agent_label
from ..model.naming import ProblemInfo
from ..synthesis.algorithm import Design
from ..utils.validate import real_number
from . import kernels as _kernels
from ._packed import compensation_gains
from .cache import KernelCacheWarning, cache_dir
from .closedloop import ClosedLoop, closed_loop
from .communication import Communication
from .integrators import (
    RK4,
    Adaptive,
    accuracy_step,
    group_labels,
    nonfinite_formation,
    problem_delays,
    rk4_chunk_steps,
    rk4_plan,
    step_rate,
)
from .network_links import network_memory
from .output import MemorySink, StreamSink, ZarrOutput
from .results import Simulation
from .steppers import integrate
from .steppers.networked import integrate_networked

__all__ = ["simulate", "estimate_work", "WorkEstimate", "MAX_STEPS", "MAX_MEMORY",
           "LONG_RUN", "AUTO_NUMPY_SECONDS"]

Prehistory = Callable[[float], tuple[np.ndarray, np.ndarray]]

#: Default ``max_steps`` of :func:`simulate`: integration steps (RK4 steps, or adaptive
#: step attempts) a run may take.
MAX_STEPS = 10_000_000
#: Default ``max_memory`` of :func:`simulate` in bytes (2 GiB): delay history, work
#: arrays and kept output samples.
MAX_MEMORY = 2 * 2 ** 30
#: A run estimated to take longer than this many seconds shows a progress bar by default.
LONG_RUN = 30.0
#: ``backend="auto"`` with no compiled kernel cached on this machine runs a simulation
#: whose numpy run is estimated (:func:`estimate_work`) below this many seconds with
#: numpy instead of compiling first. Compiling the kernels costs 29-57 s on a 2-core
#: machine (idle to loaded); measured numpy/numba per-run times (load 3.5 on 2 cores):
#: Example 1, 6050 RK4 steps, 0.16 s / 0.067 s (estimates 0.10 / 0.028 s); Example 2
#: 0.12 / 0.056 s; N = 200, 901 steps, 0.70 / 0.11 s (estimate 0.13 s); N = 2000, 451
#: steps, 2.1 / 0.38 s (estimate 0.58 s). The numpy estimate is low by at most ~4x on a
#: loaded machine, so below 5 estimated seconds numpy finishes (<= ~20 s) before the
#: compiler would; above it, the one-time compilation pays for itself within the run or
#: the next few.
AUTO_NUMPY_SECONDS = 5.0
# Adaptive DP5(4): steps ~ DP5_STEPS * t_final * rho * tol^(-1/5) (measured on the paper's
# examples, see estimate_work) plus the breakpoints.
_DP5_STEPS = 0.5


# ----------------------------------------------------------------------------- arguments
def _real_array(v: Any, name: str, err: type[Exception] = ShapeError) -> np.ndarray:
    """``v`` as a float array; complex (or non-numeric) input is refused, not cast."""
    try:
        a = np.asarray(v)
    except Exception as exc:  # noqa: BLE001 - ragged input and the like
        raise err(f"{name} is not a numeric array ({exc})") from exc
    if np.iscomplexobj(a):
        raise err(f"{name} has complex entries ({a.dtype}); states and times are real: pass "
                  "the real part explicitly if that is what you mean")
    if a.dtype == object or a.dtype.kind not in "biuf":
        try:
            a = a.astype(float)
        except (TypeError, ValueError) as exc:
            raise err(f"{name} is not numeric ({a.dtype}): {exc}") from exc
        if np.iscomplexobj(a):  # pragma: no cover - astype(float) never yields complex
            raise err(f"{name} has complex entries")
    return a.astype(float, copy=False)


def _agent_block(v: Any, count: int, q: int, name: str, agent: str,
                 offset: int = 0) -> np.ndarray:
    """``v`` as a finite (count, q) array: one row per agent (``name[k]`` is ``agent k``).

    Accepts an array of shape (count, q) or a list of ``count`` arrays of shape (q,);
    a wrong shape, a complex or a non-finite entry raises ShapeError naming the agent.
    """
    rows = list(v) if isinstance(v, list | tuple) else None
    if rows is None:
        a = _real_array(v, name)
        if a.ndim != 2:
            raise ShapeError(f"{name} has shape {a.shape}; expected ({count}, {q}): one row of "
                             f"q = {q} entries per {agent}")
        rows = list(a)
    if len(rows) != count:
        raise ShapeError(f"{name} has {len(rows)} {agent} states; expected {count} "
                         f"(shape ({count}, {q}))")
    out = np.empty((count, q))
    for k, r in enumerate(rows):
        who = agent_label(agent, k, offset=offset)       # 1-based, as every message
        rk = _real_array(r, f"{name}[{k}] ({who})")
        if rk.shape != (q,):
            raise ShapeError(f"{name}[{k}] ({who}) has shape {rk.shape}; expected ({q},)")
        if not np.all(np.isfinite(rk)):
            raise ShapeError(f"{name}[{k}] ({who}) contains NaN or infinite entries")
        out[k] = rk
    return out


def _follower_states(v: Any, cl: ClosedLoop, name: str, which: Sequence[int] | None
                     ) -> list[np.ndarray | None]:
    """A list of N follower vectors (n_i,) (an (N, n) array when all n_i are equal).

    ``which``: the followers whose entry may be None (left None); None: none may be."""
    N = cl.N
    if isinstance(v, str | bytes):
        raise ShapeError(f"{name} must be a list of {N} follower states, got a string")
    if isinstance(v, np.ndarray) and v.ndim == 2:
        if np.iscomplexobj(v):
            raise ShapeError(f"{name} has complex entries ({v.dtype}); states are real")
        v = list(v)
    if isinstance(v, np.ndarray) and v.ndim == 0 or not isinstance(
            v, Sequence | np.ndarray) or len(v) != N:
        size = len(v) if isinstance(v, Sequence) or getattr(v, "ndim", 0) else "?"
        raise ShapeError(f"{name} must be a list of {N} follower states (one (n_i,) array each), "
                         f"got {type(v).__name__} of length {size}")
    out: list[np.ndarray | None] = []
    for i, vi in enumerate(v):
        if vi is None and which is not None:
            out.append(None)
            continue
        who = agent_label("follower", i)
        a = _real_array(vi, f"{name}[{i}] ({who})")
        a = a.reshape(1) if a.ndim == 0 else a
        if a.shape != (cl.n[i],):
            raise ShapeError(f"{name}[{i}] ({who}) has shape {a.shape}; expected "
                             f"({cl.n[i]},)")
        if not np.all(np.isfinite(a)):
            raise ShapeError(f"{name}[{i}] ({who}) contains NaN or infinite entries")
        out.append(a)
    return out


def _check_initial(cl: ClosedLoop, x0: Any, z0: Any, zeta0: Any, xhat0: Any = None
                   ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Validate the initial states; every error names the agent at fault.

    Returns the follower blocks ``xb_i(0) = [x_i(0); xhat_i(0)]`` (just x_i(0) for state
    feedback; xhat_i(0) defaults to zeros), ``z0`` (M, q) and ``zeta0`` (N, q).
    """
    N, M, q = cl.N, cl.M, cl.q
    xs = _follower_states(x0, cl, "x0", None)
    xh: list[np.ndarray | None] = [None] * N
    if xhat0 is not None:
        xh = _follower_states(xhat0, cl, "xhat0", range(N))
        unused = [i for i in range(N) if xh[i] is not None and not cl.output_feedback[i]]
        if not any(cl.output_feedback):
            warnings.warn("xhat0 is ignored: no follower uses output feedback (design(..., "
                          "G=...) gives local observers)", UnusedOptionWarning, stacklevel=3)
        elif unused:
            warnings.warn(f"xhat0 is given for state-feedback follower(s) "
                          f"{', '.join(str(i + 1) for i in unused)}, which have "
                          "no local observer: those entries are ignored (pass None for them)",
                          UnusedOptionWarning, stacklevel=3)
    blocks = []
    for i in range(N):
        x = xs[i]
        assert x is not None
        if cl.output_feedback[i]:
            e = xh[i]
            blocks.append(np.concatenate([x, np.zeros(cl.n[i]) if e is None else e]))
        else:
            blocks.append(x)
    z = _agent_block(z0, M, q, "z0", "leader", offset=N)
    zeta = np.zeros((N, q)) if zeta0 is None else _agent_block(
        zeta0, N, q, "zeta0", "observer of follower")
    return blocks, z, zeta


def _wrap_prehistory(pre: Prehistory | None, N: int, M: int, q: int
                     ) -> tuple[Callable | None, Callable | None]:
    """Turn ``prehistory(t) -> (zeta (N, q), z (M, q))`` into vectorized pieces
    ``s (P,) -> (P, N, q)`` and ``s -> (P, M, q)``.

    The user's function is called point by point; an exception it raises, a result of
    the wrong form, shape or type (complex), or a NaN/inf is a SimulationError naming
    ``prehistory`` and t (the original exception as ``__cause__``)."""
    if pre is None:
        return None, None
    if not callable(pre):
        raise ShapeError(f"prehistory must be a callable t -> (zeta (N, q), z (M, q)), got "
                         f"{type(pre).__name__}")
    fname = getattr(pre, "__name__", "") or ""
    who = "prehistory"
    named = "" if fname in ("", "<lambda>", "prehistory") else f" (function {fname})"

    def one(t: float) -> tuple[np.ndarray, np.ndarray]:
        try:
            out = pre(t)
        except Exception as exc:  # noqa: BLE001 - any failure of the user's function
            raise SimulationError(f"{who}(t){named} raised {exc!r} at t = {t:.6g}") from exc
        if not isinstance(out, tuple | list) or len(out) != 2:
            raise ShapeError(f"{who}(t) must return a pair (zeta (N, q), z (M, q)); at "
                             f"t = {t:.6g} it returned {type(out).__name__}")
        a, b = (_real_array(v, f"{who}({t:.6g})[{k}]") for k, v in enumerate(out))
        if a.shape != (N, q) or b.shape != (M, q):
            raise ShapeError(f"{who}({t:.6g}) returned shapes {a.shape}, {b.shape}; "
                             f"expected ({N}, {q}) and ({M}, {q})")
        for v, agent, off in ((a, "observer of follower", 0), (b, "leader", N)):
            if not np.all(np.isfinite(v)):
                k = int(np.argmax(~np.isfinite(v).all(axis=1)))
                raise SimulationError(f"{who}({t:.6g}) is NaN/inf for "
                                      f"{agent_label(agent, k, offset=off)}")
        return a, b

    def both(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zs, ls = [], []
        for t in np.atleast_1d(s):
            a, b = one(float(t))
            zs.append(a)
            ls.append(b)
        return np.stack(zs), np.stack(ls)

    return (lambda s: both(s)[0]), (lambda s: both(s)[1])


def _number(value: Any, name: str, *, integer: bool = False, minimum: float = 0.0,
            strict: bool = True) -> float:
    """A real finite number above ``minimum`` (``>=`` when not ``strict``), else
    SimulationError naming the option; bool, complex and strings are refused."""
    what = "an integer" if integer else "a number"
    text = (f"{name} must be {what} {'>' if strict else '>='} {minimum:g} (finite), got "
            f"{value!r}")
    return real_number(value, name, error=SimulationError, accept=(numbers.Real,),
                       integer=integer, minimum=minimum, strict=strict,
                       messages=dict.fromkeys(("type", "finite", "integer", "minimum"),
                                              lambda v, x: text))


def _times(cl: ClosedLoop, t_final: float, t_eval: Any) -> np.ndarray:
    if t_eval is None:
        n = int(max(1, min(5000, round(t_final / 0.01))))
        return np.linspace(0.0, t_final, n + 1)
    te = np.atleast_1d(_real_array(t_eval, "t_eval", SimulationError))
    if te.ndim != 1 or te.size == 0:
        raise SimulationError("t_eval must be a non-empty 1-D array of times")
    if not np.all(np.isfinite(te)):
        raise SimulationError(f"t_eval contains NaN or infinite times (at index "
                              f"{int(np.argmax(~np.isfinite(te)))})")
    out = (te < 0) | (te > t_final * (1 + 1e-12))
    if out.any():
        k = int(np.argmax(out))
        raise SimulationError(f"t_eval[{k}] = {te[k]:g} is outside [0, t_final = "
                              f"{t_final:g}]")
    if np.any(np.diff(te) <= 0):
        k = int(np.argmax(np.diff(te) <= 0)) + 1
        raise SimulationError(f"t_eval must be strictly increasing: t_eval[{k}] = "
                              f"{te[k]:g} follows t_eval[{k - 1}] = {te[k - 1]:g}")
    return np.minimum(te, t_final)


def _options(method: Any, dt: Any, rtol: Any, atol: Any) -> RK4 | Adaptive:
    """The method object; options that do nothing with it are warned about (once)."""
    for name, v in (("dt", dt), ("rtol", rtol), ("atol", atol)):
        if v is not None:
            _number(v, name)
    unused = []
    if isinstance(method, str):
        if method == "rk4":
            opts: RK4 | Adaptive = RK4(dt=dt, **({"rtol": rtol} if rtol is not None else {}))
            if atol is not None:
                unused.append(("atol", "method='rk4' has no error control (atol is for "
                                       "method='adaptive'; rtol sets the RK4 step rule)"))
        elif method == "adaptive":
            kw = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
            opts = Adaptive(**kw)
            if dt is not None:
                unused.append(("dt", "method='adaptive' chooses its own steps (use "
                                     "Adaptive(first_step=..., max_step=...))"))
        else:
            raise SimulationError(f"method must be 'rk4' or 'adaptive', got {method!r}")
    elif isinstance(method, RK4 | Adaptive):
        opts = method
        for name, v in (("dt", dt), ("rtol", rtol), ("atol", atol)):
            if v is not None:
                unused.append((name, f"method={type(method).__name__}(...) carries its own "
                                     "options"))
    else:
        raise SimulationError(f"method must be 'rk4', 'adaptive', RK4(...) or Adaptive(...), "
                              f"got {type(method).__name__}")
    if unused:
        names = ", ".join(n for n, _ in unused)
        warnings.warn(f"simulate: {names} {'is' if len(unused) == 1 else 'are'} ignored: "
                      + "; ".join(w for _, w in unused), UnusedOptionWarning, stacklevel=3)
    return opts


# ----------------------------------------------------------------------------- estimate
@dataclass(frozen=True)
class WorkEstimate:
    """What a run will cost, estimated before integrating (see :func:`estimate_work`).

    Attributes
    ----------
    steps : float
        Integration steps (RK4: exact from the grid; adaptive: estimated).
    history_bytes, work_bytes, output_bytes : float
        Delay history ring, per-chunk work arrays, kept output samples.
    seconds : float
        Rough wall time on one core of an unloaded machine.
    method : str
    detail : str
        How ``steps`` came about, for messages.

    Examples
    --------
    :func:`estimate_work` makes one; the default RK4 run of Example 1 over 50 s:

    >>> import tvof_control as tv
    >>> from tvof_control.simulation import RK4, closed_loop
    >>> from tvof_control.simulation.run import estimate_work
    >>> est = estimate_work(closed_loop(tv.examples.example1().design()), 50.0, RK4(), 5001)
    >>> parts = est.history_bytes + est.work_bytes + est.output_bytes
    >>> est.method, int(est.steps), est.memory == parts
    ('RK4', 6050, True)
    >>> est.describe()[:32]
    'about 6.05e+03 RK4 steps (t_fina'
    """

    steps: float
    history_bytes: float
    work_bytes: float
    output_bytes: float
    seconds: float
    method: str
    detail: str

    @property
    def memory(self) -> float:
        """Total bytes: history + work arrays + output."""
        return self.history_bytes + self.work_bytes + self.output_bytes

    def describe(self) -> str:
        return (f"about {self.steps:.3g} {self.method} steps ({self.detail}), "
                f"{_size(self.memory)} of memory (delay history {_size(self.history_bytes)}, "
                f"work arrays {_size(self.work_bytes)}, output {_size(self.output_bytes)}), "
                f"roughly {_duration(self.seconds)}")


def _size(b: float) -> str:
    for unit, f in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b:.0f} B"


def _duration(s: float) -> str:
    if s >= 86400 * 365:
        return f"{s / (86400 * 365):.3g} years"
    for unit, f in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if s >= f:
            return f"{s / f:.3g} {unit}"
    return f"{s:.2g} s"


def _per_step_seconds(cl: ClosedLoop, backend: str, method: str) -> float:
    """Rough cost of one step (measured on this project's benchmarks, unloaded machine)."""
    nnz = sum(sum(L.nnz for L in Ls) + sum(E.nnz for E in Es) for _, Ls, Es in
              cl.delay_groups) / max(1, len(cl.problem.switching.topologies))
    work = cl.N * cl.q * (2 + len(cl.delay_groups)) + 2 * sum(cl.nb) + cl.q * nnz
    if method == "adaptive":      # a Python loop per step around the compiled attempt
        base, per = (6e-5, 4e-8) if backend == "numba" else (3e-4, 1e-7)
    else:
        base, per = (4e-6, 6e-9) if backend == "numba" else (1.5e-5, 2e-8)
    return base + per * work


def _output_bytes(cl: ClosedLoop, samples: int) -> float:
    """Bytes of ``samples`` kept output samples: raw states and the assembled Simulation."""
    N, M, q, p = cl.N, cl.M, cl.q, cl.p
    per = (2 * sum(cl.nb) + sum(cl.n) + sum(cl.m) + 3 * N * q + 2 * N * p + 2 * M * q
           + M * p + 1)
    return 8.0 * samples * per


def estimate_work(cl: ClosedLoop, t_final: float, opts: RK4 | Adaptive, samples: int,
                  backend: str = "numba", streaming: bool = False, *,
                  plan: bool = True) -> WorkEstimate:
    """Estimate the steps, the memory and the time of a run before integrating it.

    * RK4: the steps of the grid (:func:`~.integrators.rk4_plan`; with ``plan=False`` a
      lower bound ``t_final / dt_max`` from the step rule without the delay, which
      costs nothing even for absurd inputs); the delay history is a ring of
      ``3 (ceil(min(sigma, t_final) / h_min) + 4)`` observer vectors (numpy backend: plus
      a chunk).
    * Adaptive DP5(4): ``steps ~ 0.5 t_final rho tol^(-1/5)`` (rho the rate of the
      step rule, tol = min(rtol, atol)) plus the breakpoints: on the paper's examples and
      ``large_scenario(200)`` for tolerances 1e-4 .. 1e-9 it is 1.2-6 times the step
      attempts taken (an over-estimate); its history ring of 5 rows per step spans
      sigma at the estimated mean step.
    * Time: steps times a per-step cost linear in the state size and the couplings'
      non-zeros, calibrated on the same runs (rough: within a few times, more on a
      loaded machine).
    * Output: the kept samples (all of ``t_eval``; one chunk when streaming) in raw and
      assembled form.

    Parameters
    ----------
    cl : ClosedLoop
    t_final : float
    opts : RK4 or Adaptive
    samples : int
        Number of output times.
    backend : {"numba", "numpy"}
    streaming : bool
        Whether the samples are streamed out (``output=``).
    plan : bool
        RK4 only: build the grid for the exact count (else the cheap lower bound).

    Returns
    -------
    WorkEstimate

    Examples
    --------
    >>> import tvof_control as tv
    >>> from tvof_control.simulation import RK4, closed_loop
    >>> sc = tv.examples.example1()
    >>> est = estimate_work(closed_loop(sc.design()), 50.0, RK4(), 5001)
    >>> int(est.steps), bool(est.memory < 2 ** 30)
    (6050, True)
    >>> est = estimate_work(closed_loop(sc.design()), 50.0, RK4(dt=1e-9), 5001, plan=False)
    >>> f"{est.steps:.1e}", est.describe()[:20]
    ('5.0e+10', 'about 5e+10 RK4 step')
    """
    QN = cl.N * cl.q
    sigma = max(float(d.bound) for d, _, _ in cl.delay_groups)
    kept = min(samples, 256) if streaming else samples
    out = _output_bytes(cl, kept)
    per = _per_step_seconds(cl, backend, "rk4" if isinstance(opts, RK4) else "adaptive")
    if isinstance(opts, RK4):
        if plan:
            _, segs = rk4_plan(cl, t_final, opts)
            steps = float(sum(s[2] for s in segs))
            hmin = min(s[3] for s in segs)
            detail = (f"t_final = {t_final:g} on a grid of {len(segs)} piece(s), dt = "
                      f"{float(opts.dt) if opts.dt is not None else _default_dt(cl, segs):.3g}")
        else:
            hmax = float(opts.dt) if opts.dt is not None else min(accuracy_step(cl, opts.rtol),
                                                                  0.1)
            steps = t_final / hmax
            hmin = hmax
            detail = (f"t_final = {t_final:g} / dt <= {hmax:.3g}"
                      + ("" if opts.dt is not None else
                         f" from the step rule, rho = {step_rate(cl):.3g}"))
        chunk = rk4_chunk_steps(cl, backend, int(opts.block))
        R = (min(sigma, t_final) / hmin + 4
             + (chunk + int(opts.block) if backend == "numpy" else 0))
        hist = 8.0 * 3 * R * QN
        work = 8.0 * (2 * chunk + 1) * (2 * QN + 3 * sum(cl.nb) + 8 * len(cl.delay_groups))
        return WorkEstimate(steps, hist, work, out, steps * per, "RK4", detail)
    rho = step_rate(cl)
    tol = min(float(opts.rtol), float(opts.atol))
    steps = _DP5_STEPS * t_final * rho * tol ** -0.2
    if opts.max_step is not None:
        steps = max(steps, t_final / float(opts.max_step))
    steps += 10 * (len(cl.problem.switching.switch_times) + 1) * len(cl.delay_groups)
    h = t_final / steps
    hist = 8.0 * 5 * 2 * (min(sigma, t_final) / h + 64) * QN
    work = 8.0 * 30 * (QN + sum(cl.nb))
    detail = (f"t_final = {t_final:g}, rho = {rho:.3g}, tol = {tol:.3g}: ~ 0.5 t_final rho "
              "tol^(-1/5)")
    return WorkEstimate(steps, hist, work, out, steps * per, "adaptive", detail)


def _default_dt(cl: ClosedLoop, segs: list[tuple[float, float, int, float, int]]) -> float:
    return max(s[3] for s in segs)


def _refuse(est: WorkEstimate, max_steps: float, max_memory: float, lower: bool) -> None:
    """SimulationError when the estimate is above a limit, saying how to change it."""
    what = "at least " if lower else ""
    if est.steps > max_steps:
        raise SimulationError(
            f"simulate refuses a run of {what}{est.describe()}: above max_steps = "
            f"{max_steps:.3g}. Shorten t_final, use a larger dt or looser rtol/atol, check "
            "the gains, poles and topology weights (they set the fastest rate, hence the "
            "step), or pass simulate(..., max_steps=...) to allow it (see "
            "docs/theory/numerics.md, 'Limits')")
    if est.memory > max_memory:
        raise SimulationError(
            f"simulate refuses a run of {what}{est.describe()}: above max_memory = "
            f"{_size(max_memory)}. Use fewer output times (t_eval), stream them "
            "(output=callback or ZarrOutput), a larger step, or pass "
            "simulate(..., max_memory=bytes) to allow it (see docs/theory/numerics.md, "
            "'Limits')")


# ----------------------------------------------------------------------------- simulate
def simulate(design: Any, t_final: float, x0: Any, z0: Any, zeta0: Any = None, *,
             xhat0: Any = None, t_eval: Any = None, method: str | RK4 | Adaptive = "rk4",
             dt: float | None = None, rtol: float | None = None, atol: float | None = None,
             prehistory: Prehistory | None = None, progress: bool | None = None,
             blas_threads: int | None = 1, backend: str | None = None,
             output: Any = None, max_steps: float | None = None,
             max_memory: float | None = None,
             communication: Communication | None = None) -> Simulation:
    """Simulate the TVOF closed loop (20) + (5) with delay tau(t) and switching topologies.

    Followers ``x_i' = (A_i + B_i K2_i) x_i + B_i K3_i (zeta_i + h_i) + B_i r_i`` (the
    protocol (20) in (23)), observers ``zeta_i' = S zeta_i - K1 sum_j w_ij(sigma(t))
    (zeta_i - zeta_j)(t - tau) - K1 sum_k w_ik (zeta_i - z_k)(t - tau)`` (5) and leaders
    ``z_k' = S z_k`` (stacked form: :mod:`.closedloop`). The generalized problem
    (:doc:`/theory/generalized`: directed topologies, per-link delay groups read at
    ``t - tau_l(t)``, output feedback with local observers ``xhat_i``) runs through the
    same integrators.

    Parameters
    ----------
    design : Design
        From :func:`tvof_control.design`; or a prebuilt :class:`ClosedLoop`.
    t_final : float
        Horizon (> 0).
    x0 : list of array_like, shape (n_i,) each
        Follower initial states (an (N, n) array when all n_i are equal).
    z0 : array_like, shape (M, q)
        Leader initial states (or a list of M arrays of shape (q,)).
    zeta0 : array_like, shape (N, q), optional
        Observer initial states (default zeros; or a list of N arrays of shape (q,)).
    xhat0 : list of (array_like (n_i,) or None), optional
        Initial states of the local observers of the output-feedback followers
        (default zeros); None entries for state-feedback followers (a value there is
        ignored with an :class:`~tvof_control.errors.UnusedOptionWarning`).
    t_eval : array_like, shape (T,), optional
        Output times in [0, t_final], strictly increasing. Default: 0, 0.01, ...,
        t_final (at most 5001 samples).
    method : {"rk4", "adaptive"} or RK4 or DP5 (Adaptive)
        Integrator (see :mod:`tvof_control.simulation.integrators`): fixed-step RK4 on
        the breakpoint grid (default) or error-controlled Dormand-Prince 5(4). The
        objects carry every option; the strings with ``dt``, ``rtol``, ``atol`` map one
        to one onto them (``"rk4", dt=h`` is ``RK4(dt=h)``, ``"adaptive", rtol=r`` is
        ``DP5(rtol=r)``).
    dt : float, optional
        RK4 step (default from the step rule); ignored, with a warning, by the adaptive
        method.
    rtol, atol : float, optional
        RK4: ``rtol`` is the accuracy target of the step rule (default 1e-8); ``atol``
        does nothing (warned). Adaptive (Dormand-Prince 5(4)): *global* tolerances
        (defaults 1e-6, 1e-8): the achieved maximal error over the horizon is about
        ``rtol |X| + atol`` (see :func:`~.dp5.local_tolerance`). All positive.
    prehistory : callable, optional
        ``prehistory(t) -> (zeta (N, q), z (M, q))`` for t in [-sigma, 0]: the initial
        function of the delayed states (followers are never delayed). Default:
        constant, equal to the initial values.
    progress : bool, optional
        Show a tqdm progress bar (on stderr) in simulated seconds; default: only for a
        run estimated to take more than 30 s (:data:`LONG_RUN`). The result does not
        depend on it.
    blas_threads : int or None, default 1
        Limit BLAS threads during the run and the assembly of the outputs
        (threadpoolctl); the products are small or tall-skinny, so threading costs
        more than it gains. None: leave as is.
    backend : {"auto", "numba", "numpy"}, optional
        ``"numba"``: the compiled step kernels (:mod:`.kernels`); ``"numpy"``: the numpy
        reference; ``"auto"`` (default, or the method object's ``backend``): numba when
        its kernels are cached on this machine (:func:`~.kernels.kernels_cached`), numpy
        for a run estimated below :data:`AUTO_NUMPY_SECONDS`, else numba after a one-time
        compilation (a :class:`~.cache.KernelCacheWarning`). ``stats["backend"]`` says
        which ran; the two agree to 1e-12 relative.
    output : callable or ZarrOutput, optional
        Stream the samples instead of keeping them: ``output(t, chunk)`` is called
        with consecutive chunks of ``t_eval`` (``t`` shape (T',)) and ``chunk``, a
        :class:`Simulation` of just those samples (states, outputs, inputs,
        errors); a :class:`~.output.ZarrOutput` writes them to a zarr store. The
        returned Simulation then holds only the last sample (and the statistics),
        and the peak memory does not grow with the horizon.
    max_steps : float, optional
        Refuse a run of more integration steps than this (default :data:`MAX_STEPS`,
        1e7), estimated before integrating (:func:`estimate_work`); the adaptive
        method also stops when it takes more step attempts.
    max_memory : float, optional
        Refuse a run whose delay history, work arrays and kept outputs need more bytes
        than this (default :data:`MAX_MEMORY`, 2 GiB); also the packet logs of a
        networked run.
    communication : Communication, optional
        Networked links (:class:`~tvof_control.simulation.communication.Communication`: sampled or
        event-triggered sending, packet loss, quantization; the model is in
        :mod:`tvof_control.simulation.communication`). Default None: every link carries
        every value continuously with its delay (the paper's case). A networked run is
        integrated by the numpy steppers (:mod:`.steppers.networked`; asking for
        ``backend="numba"`` warns), needs no ``prehistory`` (every packet is stamped
        at t >= 0; a prehistory is ignored with a warning), and its result carries
        ``communication``, ``sends``, ``send_times`` and ``packets``.

    Returns
    -------
    Simulation
        ``stats`` has the solver statistics, ``backend``, ``compile_time`` (seconds
        this call spent compiling kernels: 0 once warm, see
        :func:`~.kernels.compile_kernels`) and ``estimate`` (the a-priori steps).

    Raises
    ------
    ShapeError
        Wrong initial-state shapes, complex or non-finite entries (the message names the
        agent).
    SimulationError
        Bad arguments (the message names the option and what is valid); a run above
        ``max_steps`` / ``max_memory`` (the message gives the estimate and how to allow
        it); t_eval outside [0, t_final] or not strictly increasing; divergence: a state
        above 1e12 or NaN/inf, or a NaN/inf forcing h(t), r(t) (the message names the
        time, the agent and, for a formation from a scenario file, the expression);
        a prehistory that raises or returns the wrong shape. Raised during the run, it
        carries ``.partial``: a :class:`Simulation` of the output samples up to the
        last good time (``stats["partial"]`` True), or None.
    SimulationInterrupted
        Ctrl-C during the run (a ``KeyboardInterrupt``), with ``.partial`` likewise.
    DelayError
        tau(t) leaves its declared bounds or changes faster than its rate bound at a
        value the simulator evaluates (the message names the time and the delay group),
        including beyond the Delay's construction window. Carries ``.partial`` too.

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> sim = tv.simulate(sc.design(), 10.0, sc.x0, sc.z0, sc.zeta0)
    >>> sim.y.shape, bool(sim.error_norms()["tracking"][-1] < 4)
    ((1001, 4, 3), True)
    """
    cl, t_final = _closed_loop_of(design), _horizon(t_final)
    blas_threads, lim_steps, lim_mem = _limits(blas_threads, progress, max_steps, max_memory)
    xs, z0a, zeta0a = _check_initial(cl, x0, z0, zeta0, xhat0)
    te = _times(cl, t_final, t_eval)
    opts = _options(method, dt, rtol, atol)
    pre = _wrap_prehistory(prehistory, cl.N, cl.M, cl.q)
    requested = backend if backend is not None else opts.backend
    bk = resolve_backend(requested)
    if communication is not None:
        pre, requested, bk = _networked(cl, communication, t_final, pre, requested, lim_mem,
                                        lim_steps)
    if output is not None and not (isinstance(output, ZarrOutput) or callable(output)):
        raise SimulationError(f"output must be a callable output(t, chunk) or a ZarrOutput, "
                              f"got {type(output).__name__}")
    streaming = output is not None
    est = _guard_work(cl, t_final, opts, te.size, bk, streaming, lim_steps, lim_mem)
    if requested == "auto" and bk == "numba":
        bk, est = _auto_backend(cl, t_final, opts, te.size, streaming, est, lim_steps, lim_mem)
    _check_delays(cl, t_final)
    compile_time = 0.0
    if bk == "numba":
        compile_time = _kernels.compile_time_once()
    sink = _sink(cl, te, output)
    show = bool(progress) if progress is not None else est.seconds > LONG_RUN
    return _execute(cl, t_final, (xs, z0a, zeta0a, te, pre), opts, bk, lim_steps, sink,
                    blas_threads, show, output,
                    {"backend": bk, "compile_time": compile_time,
                     "estimate": {"steps": est.steps, "memory": est.memory,
                                  "seconds": est.seconds}}, communication)


def _networked(cl: ClosedLoop, comm: Any, t_final: float, pre: Any, requested: str,
               lim_mem: float, lim_steps: float) -> tuple[Any, str, str]:
    """Checks of a networked run: the model's type, the packet-log memory, the steps
    its events force (a sending instant and an arrival per period at least); the
    prehistory (unused: packets are stamped at t >= 0) and a numba request warned.
    Returns ``(prehistory, requested backend, backend)``."""
    if not isinstance(comm, Communication):
        raise SimulationError(f"communication must be a tvof_control.Communication (or None "
                              f"for continuous links), got {type(comm).__name__}")
    network_memory(cl, comm, t_final, max_memory=lim_mem)
    forced = 2.0 * t_final / comm.interval
    if forced > lim_steps:
        raise SimulationError(f"this networked run takes at least {forced:.3g} integration "
                              f"steps (a sending instant and an arrival every "
                              f"{comm.interval:g} s over t_final = {t_final:g} s), more than "
                              f"max_steps = {lim_steps:.3g}; use a longer period or check "
                              "period, a shorter t_final, or raise max_steps")
    if pre != (None, None):
        warnings.warn("simulate: prehistory is not used with communication= (every packet "
                      "is stamped at t >= 0); ignored", UnusedOptionWarning, stacklevel=3)
    if requested == "numba":
        warnings.warn("simulate: networked runs (communication=) are integrated by the numpy "
                      "steppers; backend='numba' ignored", UnusedOptionWarning, stacklevel=3)
    return (None, None), "numpy", "numpy"


def _closed_loop_of(design: Any) -> ClosedLoop:
    """The closed loop of a Design (or a ClosedLoop as it is), else SimulationError."""
    if design is None or not (isinstance(design, ClosedLoop) or _is_design(design)):
        raise SimulationError(
            f"simulate needs a Design (from tvof_control.design(problem, ...)) or a "
            f"ClosedLoop as its first argument, got {type(design).__name__}"
            + ("; for a Scenario use scenario.design()" if hasattr(design, "problem") and
               hasattr(design, "x0") else ""))
    return design if isinstance(design, ClosedLoop) else closed_loop(design)


def _limits(blas_threads: Any, progress: Any, max_steps: Any, max_memory: Any
            ) -> tuple[int | None, float, float]:
    """Checked ``(blas_threads, max_steps, max_memory)`` with the defaults; ``progress``
    checked."""
    if blas_threads is not None:
        blas_threads = int(_number(blas_threads, "blas_threads", integer=True, minimum=1,
                                   strict=False))
    if progress is not None and not isinstance(progress, bool | np.bool_):
        raise SimulationError(f"progress must be True, False or None, got {progress!r}")
    lim_steps = MAX_STEPS if max_steps is None else _number(max_steps, "max_steps", minimum=1,
                                                            strict=False)
    lim_mem = MAX_MEMORY if max_memory is None else _number(max_memory, "max_memory")
    return blas_threads, lim_steps, lim_mem


def _guard_work(cl: ClosedLoop, t_final: float, opts: RK4 | Adaptive, samples: int, bk: str,
                streaming: bool, lim_steps: float, lim_mem: float) -> WorkEstimate:
    """The work guard (item 12 of the reliability issue): cheap bound first, then exact;
    the exact estimate."""
    if isinstance(opts, RK4):
        _refuse(estimate_work(cl, t_final, opts, samples, bk, streaming, plan=False),
                lim_steps, lim_mem, lower=True)
    est = estimate_work(cl, t_final, opts, samples, bk, streaming)
    _refuse(est, lim_steps, lim_mem, lower=False)
    return est


def _sink(cl: ClosedLoop, te: np.ndarray, output: Any) -> Any:
    """Where the run's samples go: kept in memory, or streamed to ``output``."""
    if output is None:
        return MemorySink(te, sum(cl.nb), cl.N, cl.M, cl.q)
    return StreamSink(output, lambda t, xb, zeta, z: _assemble(cl, t, xb, zeta, z, {}), te)


def _horizon(t_final: Any) -> float:
    """t_final as a positive finite float, else SimulationError."""
    if isinstance(t_final, bool | np.bool_ | complex | np.complexfloating | str | bytes):
        raise SimulationError(f"t_final must be a real number of seconds, got {t_final!r}")
    try:
        t_final = float(t_final)
    except (TypeError, ValueError) as exc:
        raise SimulationError(f"t_final must be a number, got {t_final!r}") from exc
    if not np.isfinite(t_final) or t_final <= 0:
        raise SimulationError(f"t_final must be positive and finite, got {t_final!r}")
    return t_final


def _execute(cl: ClosedLoop, t_final: float, initial: tuple[Any, ...], opts: RK4 | Adaptive,
             bk: str, lim_steps: float, sink: Any, blas_threads: int | None, show: bool,
             output: Any, extra: dict[str, Any], comm: Any = None) -> Simulation:
    """Run the stepper inside the BLAS limit and the progress bar; the Simulation (or the
    last streamed sample). A failure carries ``.partial``; Ctrl-C is SimulationInterrupted.
    ``initial = (x0 blocks, z0, zeta0, t_eval, prehistory)``; ``extra`` joins the stats."""
    xs, z0a, zeta0a, te, pre = initial
    with contextlib.ExitStack() as stack:
        if blas_threads is not None:
            stack.enter_context(_blas_controller().limit(limits=blas_threads, user_api="blas"))
        bar = None
        if show:
            from tqdm.auto import tqdm
            bar = stack.enter_context(tqdm(total=t_final, desc="simulate", unit="s",
                                           unit_scale=False, leave=False))
        run = _runner(opts, bk, lim_steps, comm)
        try:
            st = run(cl, t_final, xs, z0a, zeta0a, te, opts, pre, bar, sink)
        except KeyboardInterrupt as exc:
            part = _partial(cl, sink, bk, "interrupted (Ctrl-C)")
            got = ("no samples were computed" if part is None else
                   f"{part.t.size} sample(s) up to t = {float(part.t[-1]):.6g} are in .partial")
            raise SimulationInterrupted(f"simulate was interrupted (Ctrl-C); {got}",
                                        partial=part) from exc
        except Exception as exc:
            if getattr(exc, "partial", None) is None:
                with contextlib.suppress(Exception):
                    exc.partial = _network_results(_partial(cl, sink, bk, str(exc)), comm,
                                                   sink)
            raise
        stats = st.as_dict()
        stats.update(extra)
        sink.close(stats)
        if output is not None:
            last = sink.last
            last.stats = stats
            return _network_results(last, comm, sink)
        # inside the BLAS limit: the outputs are tall-skinny products (T N x n by n x p),
        # which a threaded BLAS on a busy machine runs ~100x slower (N = 10,000: 7 s)
        return _network_results(_assemble(cl, te, sink.xb, sink.zeta, sink.z, stats), comm,
                                sink)


def _network_results(sim: Any, comm: Any, sink: Any) -> Any:
    """``sim`` with the communication model and the packet logs of a networked run."""
    net = getattr(sink, "network", None)
    if sim is None or comm is None or net is None:
        return sim
    sim.communication = comm
    sim.sends = net.sends.copy()
    sim.send_times = net.send_times()
    sim.packets = net.packets()
    return sim


def _is_design(obj: Any) -> bool:
    return isinstance(obj, Design)


def _check_delays(cl: ClosedLoop, t_final: float) -> None:
    """Each group's delay checked on a grid over the horizon (once per closed loop and
    horizon; the run then checks every value it evaluates, see DelayGuard)."""
    if getattr(cl, "_checked_until", -1.0) >= t_final:
        return
    step = max(1e-3, t_final / 1e7)          # at most 1e7 grid points
    labels = group_labels(cl)
    for d, lab in zip(problem_delays(cl.problem), labels, strict=False):
        try:
            d.check(t_final, step=step)       # windowed: memory independent of the horizon
        except DelayError as exc:
            if len(labels) == 1:
                raise
            raise DelayError(f"{lab}: {exc}") from exc
    cl._checked_until = t_final          # the delays are immutable: checked once


def _partial(cl: ClosedLoop, sink: Any, backend: str, reason: str) -> Simulation | None:
    """The Simulation of the samples a failed run handed to its sink (None if none)."""
    st = getattr(sink, "stats", None)
    stats = dict(st.as_dict()) if st is not None else {}
    stats.update(partial=True, reason=reason, backend=backend)
    if isinstance(sink, MemorySink):
        k = sink.pos
        if k == 0:
            return None
        stats["t_last"] = float(sink.t[k - 1])
        return _assemble(cl, sink.t[:k], sink.xb[:k], sink.zeta[:k], sink.z[:k], stats)
    last = sink.last
    sink.abort(stats)
    if last is None:
        return None
    last.stats = stats
    stats["t_last"] = float(last.t[-1])
    return last


_CONTROLLER: Any = None


def _blas_controller() -> Any:
    """One threadpoolctl controller per process (it scans the loaded libraries once)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


def resolve_backend(backend: str) -> str:
    """``"auto"`` -> ``"numba"`` when numba imports, else ``"numpy"``; validates the name."""
    if backend not in ("auto", "numba", "numpy"):
        raise SimulationError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    if backend == "numpy":
        return "numpy"
    if _kernels.available():
        return "numba"
    if backend == "numba":
        _kernels.kernels()  # raises ImportError with the reason
    return "numpy"


def _auto_backend(cl: ClosedLoop, t_final: float, opts: RK4 | Adaptive, samples: int,
                  streaming: bool, est: WorkEstimate, lim_steps: float,
                  lim_mem: float) -> tuple[str, WorkEstimate]:
    """``backend="auto"`` once numba imports: numba when its kernels are cached (or
    already loaded); else numpy for a run estimated below :data:`AUTO_NUMPY_SECONDS`
    with numpy, and numba with a :class:`~.cache.KernelCacheWarning` (a one-time
    compilation) above it."""
    if _kernels.kernels_cached():
        return "numba", est
    est_np = estimate_work(cl, t_final, opts, samples, "numpy", streaming)
    if (est_np.seconds < AUTO_NUMPY_SECONDS and est_np.steps <= lim_steps
            and est_np.memory <= lim_mem):      # else numba, whose estimate passed
        return "numpy", est_np
    warnings.warn(f"compiling the simulator's numba kernels for this machine (about half a "
                  f"minute, once: they are cached in {cache_dir()}); the run is estimated at "
                  f"{_duration(est_np.seconds)} with numpy, {_duration(est.seconds)} compiled",
                  KernelCacheWarning, stacklevel=3)
    return "numba", est


def _runner(opts: RK4 | Adaptive, backend: str, max_steps: float, comm: Any = None
            ) -> Callable[..., Any]:
    if comm is not None:
        return partial(integrate_networked, comm=comm, max_steps=max_steps)
    return partial(integrate, backend=backend, max_steps=max_steps)


# ----------------------------------------------------------------------------- results
#: Numbers in one (times, N, max(q, p)) temporary of the output assembly (1 MiB): the
#: outputs are assembled in blocks of output times, so that the temporaries (h, h', the
#: drift, gathered states, products) stay cache-sized and are reused by the allocator
#: instead of being mapped afresh (32 MB each at N = 10,000, T = 101); only the results
#: are allocated whole.
ASSEMBLY_NUMBERS = 2 ** 17


def _assemble(cl: ClosedLoop, t: np.ndarray, xb: np.ndarray, zeta: np.ndarray, z: np.ndarray,
              stats: dict[str, Any]) -> Simulation:
    """Outputs, inputs and the errors of Theorem 2 (:doc:`/theory/algorithm`) at output times.

    ``xb`` (T, sum nb_i) holds the follower blocks side by side (``[x_i; xhat_i]`` for an
    output-feedback follower); per-follower quantities are computed per follower type
    (equal matrices) in one product, block of output times by block (at most
    :data:`ASSEMBLY_NUMBERS` numbers per temporary, blocks of at least two times; every
    entry is the same, bit for bit, as on all times at once). The inputs u_i and the
    formation errors V_i are column blocks of two (T, sum m_i) and (T, sum n_i) arrays.
    A non-finite h(t) or h'(t) at an output time is a SimulationError naming the
    follower, the entry, the time and (scenario files) the expression.
    """
    pb = cl.problem
    T, N, q, p = t.size, cl.N, cl.q, cl.p
    types, uoff, voff = _output_types(cl)
    zbar = np.einsum("k,tkq->tq", cl.beta, z)                    # sum_k beta_k z_k
    y = np.empty((T, N, p))
    e = np.empty((T, N, p))
    oerr = np.empty((T, N, q))
    U_all = np.empty((T, int(uoff[-1])))
    V_all = np.empty((T, int(voff[-1])))

    def mm(a: np.ndarray, M: np.ndarray) -> np.ndarray:     # (..., k) @ M.T as one GEMM
        return (a.reshape(-1, a.shape[-1]) @ M.T).reshape(a.shape[:-1] + (M.shape[0],))

    # blocks of at least 2 times (T >= 2): a product with a single row takes another BLAS
    # path (gemv), which would change the last bits of a follower type of one follower
    nblk = max(1, T // max(2, ASSEMBLY_NUMBERS // max(1, N * max(q, p))))
    bounds = (np.arange(nblk + 1) * T) // nblk
    for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        tb, nt = t[a:b], b - a
        h = np.asarray(pb.formation.h(tb), dtype=float).reshape(nt, N, q)
        hd = np.asarray(pb.formation.hdot(tb), dtype=float).reshape(nt, N, q)
        if not (np.isfinite(h).all() and np.isfinite(hd).all()):
            bad = ~(np.isfinite(h).all(axis=(1, 2)) & np.isfinite(hd).all(axis=(1, 2)))
            k = int(np.argmax(bad))
            raise nonfinite_formation(pb.formation, float(tb[k]), h[k], hd[k],
                                      "at an output time")
        drift = mm(h, cl.S) - hd                                  # r_i = G_i drift_i  (22)
        zb = zbar[a:b]
        for idx, C, K2, K3, E, Gr, of, cols, ecols, ucols, vcols in types:
            xg = xb[a:b, cols].reshape(nt, idx.size, -1)          # (nt, G, n)
            xe = xb[a:b, ecols].reshape(nt, idx.size, -1) if of else xg
            hg = h[:, idx]
            y[a:b, idx] = mm(xg, C)
            ug = mm(xe, K2) + mm(zeta[a:b, idx] + hg, K3) + mm(drift[:, idx], Gr)
            U_all[a:b, ucols] = ug.reshape(nt, -1)
            V_all[a:b, vcols] = (xg - mm(zb[:, None, :] + hg, E)).reshape(nt, -1)
        e[a:b] = y[a:b] - mm(h, cl.U) - (zb @ cl.U.T)[:, None, :]
        np.subtract(zeta[a:b], zb[:, None, :], out=oerr[a:b])
    off = np.concatenate([[0], np.cumsum(cl.nb)]).astype(int)
    x = [xb[:, off[i]:off[i] + cl.n[i]] for i in range(N)]
    xhat = [xb[:, off[i] + cl.n[i]:off[i + 1]] if cl.output_feedback[i] else x[i]
            for i in range(N)]
    u = [U_all[:, uoff[i]:uoff[i + 1]] for i in range(N)]
    V = [V_all[:, voff[i]:voff[i + 1]] for i in range(N)]
    yl = z @ cl.U.T
    info = cl.__dict__.get("_problem_info")       # names and read-only matrices: per loop
    if info is None:
        info = cl._problem_info = ProblemInfo.from_problem(pb)
    return Simulation(
        t=t, y=y, x=x, u=u, zeta=zeta, z=z,
        topology=np.asarray(pb.switching.index_at(t), dtype=np.intp).reshape(T),
        observer_error=oerr, formation_error=V, tracking_error=e,
        leader_outputs=yl, stats=stats, problem_info=info,
        xhat=xhat if any(cl.output_feedback) else None,
    )


def _output_types(cl: ClosedLoop) -> tuple[list[tuple[Any, ...]], np.ndarray, np.ndarray]:
    """Followers with equal (C, K2, K3, E, Gr) and feedback kind: a list of (indices, C,
    K2, K3, E, Gr, output_feedback, x columns of xb, xhat columns of xb, u_i columns of
    the stacked inputs, V_i columns of the stacked formation errors), and the offsets of
    u_i (sum m_i + 1) and V_i (sum n_i + 1) in those stacks."""
    cached = getattr(cl, "_output_types", None)
    if cached is not None:
        return cached
    Gr = compensation_gains(cl.design)
    groups: dict[bytes, list[int]] = {}
    mats = []
    for i in range(cl.N):
        ms = (cl.C[i], cl.K2[i], cl.K3[i], cl.E[i], Gr[i])
        mats.append(ms)
        key = b"|".join(np.ascontiguousarray(m).tobytes() + str(m.shape).encode() for m in ms)
        key += b"|of" if cl.output_feedback[i] else b"|sf"
        groups.setdefault(key, []).append(i)
    off = np.concatenate([[0], np.cumsum(cl.nb)]).astype(np.int64)
    uoff = np.concatenate([[0], np.cumsum([k.shape[0] for k in cl.K2])]).astype(np.int64)
    voff = np.concatenate([[0], np.cumsum(cl.n)]).astype(np.int64)
    out = []
    for v in groups.values():
        idx = np.array(v)
        n, m = cl.n[v[0]], cl.K2[v[0]].shape[0]
        cols = (off[idx][:, None] + np.arange(n)).reshape(-1)          # x_i columns of xb
        ecols = cols + n if cl.output_feedback[v[0]] else cols          # xhat_i columns
        ucols = (uoff[idx][:, None] + np.arange(m)).reshape(-1)
        vcols = (voff[idx][:, None] + np.arange(n)).reshape(-1)
        out.append((idx, *mats[v[0]], cl.output_feedback[v[0]], cols, ecols, ucols, vcols))
    cl._output_types = (out, uoff, voff)
    return cl._output_types

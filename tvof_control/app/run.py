"""The pipeline's steps: the run record, design, certificate, bracket, simulation and
figures (what ``reproduce`` and the command line compute)."""

from __future__ import annotations

import contextlib
import functools
import importlib
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples
from ..errors import ScenarioError, TVOFError
from ..io.scenario import LIMITS, data_path, load_scenario
from ..model.naming import ProblemInfo
from ..synthesis import check_problem

#: Exit status by outcome (see the module docstring).
EXIT_STATUS = {"ok": 0, "internal": 1, "error": 2, "missing": 3, "os": 4, "interrupted": 130}

_EXAMPLES: dict[str, Callable[[], examples.Scenario]] = {
    "example1": examples.example1, "example2": examples.example2,
    "directed_example": examples.directed_example}
_REPORT_TIMES = (10.0, 20.0, 30.0, 40.0, 50.0)
# The reference solution of docs/examples.md (accurate to about 1e-11): |e| (|zeta_tilde|).
_REFERENCE = {
    "example1": {10: (3.55, 3.47), 20: (1.60e-1, 1.43e-1), 30: (2.04e-3, 1.21e-3),
                 40: (1.27e-4, 1.04e-4), 50: (5.11e-6, 4.38e-6)},
    "example2": {10: (2.05, 2.63), 20: (1.03e-1, 1.26e-1), 30: (9.50e-3, 1.22e-2),
                 40: (4.62e-4, 5.83e-4), 50: (4.36e-5, 5.60e-5)},
}
#: Longest line of the text summary.
WIDTH = 100
_MAX_SNAPSHOTS = 12
# What a run writes to --out; --overwrite replaces a folder holding only these.
_OUTPUTS = ("simulation.npz", "network_certificate.npz", "summary.json", "summary.txt",
            "figures")
_NUMBERING = ("agents are listed in order: 'index' is the 0-based index of the Python API, "
              "'name' the name the text summary and the figures use (the system's name, or "
              "the paper's numbering: followers 1..N, leaders N+1..N+M)")


class _Missing(Exception):
    """A component of the toolbox is not available (exit status 3)."""


class _CommandError(TVOFError):
    """A command-line value or an output folder is refused (exit status ``code``)."""

    def __init__(self, message: str, code: int = 2) -> None:
        super().__init__(message)
        self.code = code


class _Stopped(Exception):
    """The run stopped early after saving what it had; ``code`` is the exit status."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


class _Out:
    """stdout for the report, stderr for notes and progress; ``--quiet`` silences both."""

    def __init__(self, quiet: bool, library: bool = False) -> None:
        self.quiet = quiet
        self.library = library

    def print(self, text: str = "") -> None:
        if not self.quiet:
            sys.stdout.write(text + "\n")
            sys.stdout.flush()

    def note(self, text: str) -> None:
        if not self.quiet:
            sys.stderr.write(f"tvof-control: {text}\n")
            sys.stderr.flush()


def _optional(module: str, what: str) -> Any:
    """Import ``module`` or raise :class:`_Missing` naming what needs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise _Missing(f"{module} is not available ({exc}); {what}") from exc


# --------------------------------------------------------------------------- progress bar


@contextlib.contextmanager
def _progress_bar(enabled: bool) -> Iterator[bool]:
    """While active, the simulator's tqdm bar ends at 100 % on its own line.

    ``simulate(progress=True)`` builds ``tqdm.auto.tqdm(total=t_final, leave=False)``
    and feeds it float steps, which shows raw sums (``16.923227611303478/50.0``) and
    erases the bar at the end. For the command line, the bar class is swapped for one
    that prints the simulated time with a fixed number of decimals, moves to 100 % when
    the integration completes (not on an error or Ctrl-C) and keeps the final bar, so
    the next message starts on a new line. Yields whether to pass ``progress=True``.
    """
    if not enabled:
        yield False
        return
    try:
        import tqdm.auto as tqdm_auto
        import tqdm.std as tqdm_std
    except ImportError:  # pragma: no cover - tqdm is a dependency
        yield False
        return

    class Bar(tqdm_std.tqdm):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            kwargs.update(leave=True, file=sys.stderr, bar_format=(
                "{desc}: {percentage:3.0f}%|{bar}| {n_s}/{total_s} s [{elapsed}<{remaining}]"))
            super().__init__(*args, **kwargs)

        @property
        def format_dict(self) -> dict[str, Any]:
            d = super().format_dict
            total = float(d.get("total") or 0.0)
            digits = max(1, 2 - math.floor(math.log10(total))) if total > 0 else 1
            d["n_s"] = f"{min(float(d['n']), total or float(d['n'])):.{digits}f}"
            d["total_s"] = f"{total:.{digits}f}"
            return d

        def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> Any:
            if exc_type is None and self.total:
                self.n = self.total          # the integration reached t_final
            return super().__exit__(exc_type, exc, tb)

    previous = tqdm_auto.tqdm
    tqdm_auto.tqdm = Bar
    try:
        yield True
    finally:
        tqdm_auto.tqdm = previous


# --------------------------------------------------------------------------- inputs


def _data_folder() -> Path:
    return data_path("example1").parent


def bundled_files() -> list[dict[str, Any]]:
    """The TOML files shipped in ``tvof_control/data`` (what ``tvof-control examples`` lists).

    Returns
    -------
    list of dict
        One per file, sorted by name: ``name`` (the stem, accepted wherever the CLI
        expects a FILE), ``path`` (pathlib.Path), ``kind`` (``"scenario"``, a file with a
        ``[leaders]`` table, or ``"study"``) and ``description`` (the file's own).

    Examples
    --------
    >>> [f["name"] for f in bundled_files() if f["kind"] == "scenario"][:3]
    ['directed_example', 'example1', 'example2']
    """
    import tomllib

    out = []
    for path in sorted(_data_folder().glob("*.toml")):
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):  # pragma: no cover
            continue
        kind = "scenario" if "leaders" in doc else "study"
        out.append({"name": path.stem, "path": path, "kind": kind,
                    "description": str(doc.get("description", ""))})
    return out


def _bundled(name: str, kind: str | None = "scenario") -> dict[str, Any] | None:
    stem = name[:-5] if name.endswith(".toml") else name
    for f in bundled_files():
        if f["name"] == stem and (kind is None or f["kind"] == kind):
            return f
    return None


def _bundled_names(kind: str | None = "scenario") -> str:
    return ", ".join(f["name"] for f in bundled_files() if kind is None or f["kind"] == kind)


def _scenario_path(spec: str) -> tuple[Path, str]:
    """(path, how to name it) of a FILE argument: a path, or a bundled example's name."""
    path = Path(spec).expanduser()
    if path.exists():
        return path, str(path)
    found = None if os.sep in spec or "/" in spec else _bundled(spec)
    if found is None:
        raise ScenarioError(f"{spec}: no such file, and not the name of a bundled example "
                            f"({_bundled_names()}; see tvof-control examples)")
    return found["path"], f"bundled example {found['name']}"


def _load(spec: str) -> tuple[examples.Scenario, str]:
    path, source = _scenario_path(spec)
    return load_scenario(path), source


def _horizon(value: float | None, scenario: examples.Scenario) -> float:
    """``--t-final`` (default the scenario's), within the scenario files' limits."""
    if value is None:
        return float(scenario.t_final)
    t = float(value)
    if not (math.isfinite(t) and t > 0):
        raise _CommandError(f"--t-final must be a positive number of seconds, got {value:g}")
    if t > LIMITS["t_final"]:
        raise _CommandError(
            f"--t-final {t:g} s is longer than the horizon limit of {LIMITS['t_final']:g} s "
            "(the limit of a scenario file's t_final, tvof_control.io.scenario.LIMITS)")
    if t < LIMITS["t_final_min"]:
        raise _CommandError(f"--t-final {t:g} s is shorter than the smallest horizon, "
                            f"{LIMITS['t_final_min']:g} s")
    return t


def _check_snapshots(times: Sequence[float] | None, t_final: float) -> None:
    if times and times[-1] > t_final * (1 + 1e-12):
        raise _CommandError(f"--snapshot-times: {times[-1]:g} s is beyond the horizon "
                            f"(t_final = {t_final:g} s)")


# --------------------------------------------------------------------------- output folder


def _os_message(exc: OSError) -> str:
    """One line for an OSError: what, where, why."""
    why = exc.strerror or str(exc)
    where = exc.filename if exc.filename is not None else ""
    return f"{why}: {where}" if where else why


def _dangling_link(path: Path) -> Path | None:
    """The first of ``path`` and its ancestors that is a symbolic link to nothing (the
    results could not be moved there at the end), or None."""
    for q in (path, *path.parents):
        if q.is_symlink() and not q.exists():
            return q
    return None


# --------------------------------------------------------------------------- the run


@dataclass
class _Run:
    """Everything one command computed, for the summary and JSON builders."""

    command: str
    scenario: Any
    source: str
    t_final: float
    report: Any = None
    design: Any = None
    certification: dict[str, Any] | None = None
    simulation: Any = None
    partial: dict[str, Any] | None = None
    figures: dict[str, Any] | None = None
    figure_results: Any = None
    files: list[str] = field(default_factory=list)
    out: Path | None = None
    reference: bool = False
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[dict[str, str]] = field(default_factory=list)

    @functools.cached_property
    def info(self) -> ProblemInfo:
        """Agent and topology names, as the figures show them."""
        return ProblemInfo.from_problem(self.scenario.problem)


@contextlib.contextmanager
def _warnings_to(run: _Run, out: _Out) -> Iterator[None]:
    """Warnings become notes (one line, no source path) and entries of the summary."""
    def show(message: Any, category: type, *args: Any, **kwargs: Any) -> None:
        text = _one_line(str(message))
        run.warnings.append({"category": category.__name__, "message": text})
        out.note(f"warning: {text}")
        if through is not None:
            through(message, category, *args, **kwargs)

    # the library (reproduce, Report.save) records the warnings and shows them as usual
    through = warnings.showwarning if getattr(out, "library", False) else None
    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _design(run: _Run) -> None:
    t0 = time.perf_counter()
    run.report = check_problem(run.scenario.problem, run.t_final)
    run.design = run.scenario.design()
    run.timings["design"] = time.perf_counter() - t0


def _certify(run: _Run, *, bisection: bool, margin_tol: float, out: _Out,
             bracket: bool = True) -> None:
    """The LMI certificate of K1; with ``bisection``, the largest certified delays; with
    ``bracket``, the certified-vs-falsified delay bracket (:func:`_bracket`)."""
    design, pr = run.design, run.design.problem
    if design.K1 is not None and getattr(design, "is_network", False):
        run.certification = _network_certification(design)
        return
    if design.lambda_range is None:
        run.certification = {"available": False, "reason": "the topologies are directed: "
                             "their Laplacian spectra are complex, so the eigenvalue-range LMI "
                             "does not apply (see the docs page theory/generalized)"}
        return
    if design.K1 is None:
        run.certification = {"available": False, "reason": "K1 is not set (the scenario has no "
                             "observer gain)"}
        return
    lmi = _optional("tvof_control.lmi", "the LMI certificate needs it")
    t0 = time.perf_counter()
    info: dict[str, Any] = {"available": True}
    cert = design.certificate
    if cert is None:
        out.note("certifying K1 (Wirtinger LMI at lambda_min and lambda_max) ...")
        cert = lmi.certify_observer_gain(pr.S, design.K1, design.lambda_range, pr.delay.sigma,
                                         pr.delay.delta, method="wirtinger")
    info["certificate"] = cert
    info["methods_available"] = tuple(getattr(lmi, "_METHODS", ("jensen", "wirtinger")))
    run.certification = info
    if design.observer_stability is not None:
        info["exact_delay_margin"], info["margin_lambda"] = design.delay_margin
    if bisection:
        margin = info.get("exact_delay_margin")
        out.note(f"bisecting the largest certified delay (tol {margin_tol:g} s) ...")
        main = cert.method if cert.method != "paper" else "wirtinger"
        info["margin_tol"] = margin_tol
        info["certified_delay"] = {m: design.certified_delay(m, tol=margin_tol)
                                   for m in dict.fromkeys((main, "jensen", "wirtinger"))}
        info["certified_exact_ratio"] = {
            m: (v / margin if margin is not None and np.isfinite(margin) and margin > 0
                else None) for m, v in info["certified_delay"].items()}
    run.timings["certification"] = time.perf_counter() - t0
    if not bracket:
        info["bracket"] = {"computed": False, "reason": "skipped (--no-bracket)"}
    elif not bisection:
        info["bracket"] = {"computed": False, "reason": _NEEDS_BISECTION}
    else:
        t0 = time.perf_counter()
        info["bracket"] = _bracket(run, info, out)
        run.timings["delay_bracket"] = time.perf_counter() - t0


_NEEDS_BISECTION = ("it needs the largest certified sigma, which the bisection "
                    "finds (reproduce --out runs both, unless --no-bisection; design and "
                    "simulate: --bracket)")


#: Relative resolution of the falsified end of the delay bracket.
_BRACKET_TOL = 1e-3


def _bracket(run: _Run, info: dict[str, Any], out: _Out) -> dict[str, Any]:
    """The delay bracket of K1 at the problem's delta (quick search), or why there is none.

    The certified end is the largest sigma the bisection found (the best method): the
    search only tries signals above it, so a low floor such as the declared sigma would
    cost ten times more, and pair a falsified bound with a certified one that is not the
    best. The falsified end is the smallest bound of a destabilizing admissible delay
    signal found by :func:`tvof_control.bracket.delay_bracket` with
    :data:`tvof_control.bracket.QUICK_SEARCH` (triangle and trapezoidal waves at the
    largest slope-limited height); the true largest stable bound lies in between.
    Returns ``{"computed": True, "bracket": DelayBracket, "certified_by": str}`` or
    ``{"computed": False, "reason": str}``.
    """
    margin = info.get("exact_delay_margin")
    if margin is None:
        return {"computed": False, "reason": "the exact delay margin of K1 is not known"}
    if not margin > 0:
        return {"computed": False, "reason": "K1 does not stabilize the observer even without "
                                             "delay (exact delay margin 0): nothing to bracket"}
    from ..bracket import QUICK_SEARCH, delay_bracket

    design, pr = run.design, run.design.problem
    delays = info["certified_delay"]
    by = max(delays, key=lambda m: delays[m])
    certified = float(delays[by])
    if not certified > 0:
        # without a certified floor the search would try every height (ten times the cost)
        return {"computed": False, "reason": f"no certified end: the certified delay bound "
                                             f"is 0 ({by})"}
    out.note("searching destabilizing delay signals (the delay bracket) ...")
    b = delay_bracket(pr.S, design.K1, design.lambda_range, pr.delay.delta,
                      certified=certified, tol=_BRACKET_TOL, **QUICK_SEARCH)
    return {"computed": True, "bracket": b, "certified_by": by}


def _witness_text(w: Any) -> str:
    """The destabilizing delay signal of a bracket in words, for people."""
    lam = "" if w.lam is None else f" at lambda = {w.lam:.4g}"
    if w.kind == "constant":
        return (f"constant delay at the exact margin, tau = {w.tau_high:.4g} s (a "
                f"characteristic root on the imaginary axis{lam})")
    shape = w.label.partition(" in [")[0]
    rho = f"{w.multiplier:.4g}"
    if float(rho) <= 1:          # just above 1 (a witness at the threshold): show the excess
        rho = f"1 + {w.multiplier - 1:.2g}"
    return (f"{shape} in [{w.tau_low:.4g}, {w.tau_high:.4g}] s, period {w.period:.4g} s, "
            f"|tau'| <= {w.max_rate:.3g}, Floquet multiplier {rho} > 1{lam}")


def _witness_json(w: Any) -> dict[str, Any] | None:
    if w is None:
        return None
    periodic = w.kind != "constant"
    return {"kind": w.kind, "description": _witness_text(w), "tau_low": w.tau_low,
            "tau_high": w.tau_high, "period": w.period if periodic else None,
            "max_rate": w.max_rate, "floquet_multiplier": w.multiplier if periodic else None,
            "lambda": w.lam}


def _bracket_json(c: dict[str, Any] | None) -> dict[str, Any] | None:
    if c is None or not c.get("computed"):
        return c
    b = c["bracket"]
    return {"computed": True, "delta": b.delta, "certified": b.certified,
            "certified_by": c["certified_by"],
            "falsified": b.falsified, "ratio": b.ratio, "witness": _witness_json(b.witness),
            "search": "quick: triangle and trapezoidal waves at the largest slope-limited "
                      "height (tvof_control.bracket.QUICK_SEARCH)",
            "tol": _BRACKET_TOL, "evaluations": b.searched, "seconds": b.seconds}


def _simulate(run: _Run, out: _Out) -> Any:
    sim_mod = _optional("tvof_control.simulation", "simulation needs it")
    design, sc = run.design, run.scenario
    if design.K1 is None:
        raise _CommandError("the design has no observer gain K1, so it cannot be simulated; "
                            'set design.K1 (a matrix or "lmi") in the scenario file')
    out.note(f"simulating {run.t_final:g} s ...")
    t0 = time.perf_counter()
    try:
        with _progress_bar(not out.quiet) as progress:
            kw: dict[str, Any] = {}
            if getattr(sc, "communication", None) is not None:   # sampled / triggered links
                kw["communication"] = sc.communication
            return sim_mod.simulate(design, run.t_final, sc.x0, sc.z0, sc.zeta0,
                                    progress=progress, **kw)
    finally:
        run.timings["simulation"] = time.perf_counter() - t0


def _partial_of(exc: BaseException) -> Any:
    """The ``partial`` Simulation an exception carries, when it holds at least one sample."""
    sim = getattr(exc, "partial", None)
    t = getattr(sim, "t", None)
    return sim if t is not None and len(t) > 0 else None


def _figure_results(run: _Run) -> Any:
    """What the design figures draw (:func:`tvof_control.analysis.figure_results`), once.

    The certified delays the summary reports are drawn against the exact margin; without
    them the delay study is timed and run within its budget ("auto")."""
    if run.figure_results is None:
        analysis = _optional("tvof_control.analysis", "the design figures need it")
        cert = run.certification or {}
        results = None
        if cert.get("certified_delay"):
            results = {"certified": {m: np.array([v])
                                     for m, v in cert["certified_delay"].items()},
                       "margin": cert["exact_delay_margin"],
                       "lambda_at_margin": cert["margin_lambda"],
                       "deltas": np.array([run.design.problem.delay.delta])}
        run.figure_results = analysis.figure_results(run.design, delay_study_results=results)
    return run.figure_results


def _snapshot_times(plotting: Any, run: _Run,
                    snapshot_times: Sequence[float] | None) -> tuple[float, ...]:
    return (tuple(float(t) for t in plotting.default_snapshot_times(run.simulation))
            if snapshot_times is None else tuple(snapshot_times))


def _figure_set(run: _Run, snapshot_times: Sequence[float] | None) -> Any:
    """The figures :func:`_figures` writes, as matplotlib Figures (a FigureSet)."""
    plotting = _optional("tvof_control.plotting", "figures need matplotlib")
    return plotting.paper_figures(run.scenario, run.design, run.simulation,
                                  results=_figure_results(run),
                                  snapshot_times=_snapshot_times(plotting, run, snapshot_times))


def _figures(run: _Run, folder: Path, snapshot_times: Sequence[float] | None,
             out: _Out) -> None:
    try:
        plotting = _optional("tvof_control.plotting", "figures are skipped")
    except _Missing as exc:
        out.note(str(exc))
        run.figures = {"skipped": str(exc)}
        return
    out.note("drawing figures ...")
    sim = run.simulation
    times = _snapshot_times(plotting, run, snapshot_times)
    formats = ("png", "pdf")
    run.figures = {"folder": "figures", "formats": list(formats), "snapshot_times": list(times),
                   "files": [], "notes": {}}
    t0 = time.perf_counter()
    try:
        files = plotting.save_all_figures(run.scenario, run.design, sim, folder / "figures",
                                          formats=formats, results=_figure_results(run),
                                          snapshot_times=times)
        run.figures["notes"] = dict(getattr(files, "notes", {}) or {})
        run.figures["files"] = [Path(f).relative_to(folder).as_posix() for f in files]
        if not any(Path(f).stem == "snapshots" for f in files):
            run.figures["snapshot_times"] = []      # none drawn (p = 1): the notes say why
    finally:
        if not run.figures["files"]:     # interrupted: what was written
            run.figures["files"] = sorted(p.relative_to(folder).as_posix() for p in
                                          (folder / "figures").rglob("*") if p.is_file())
        run.timings["figures"] = time.perf_counter() - t0


def _report_times(t_end: float) -> list[float]:
    times = [t for t in _REPORT_TIMES if t <= t_end * (1 + 1e-12)]
    if not times:
        times = [t_end * k / 5 for k in range(1, 6)]
    return times


def _errors_at(sim: Any, times: Sequence[float]) -> list[dict[str, float]]:
    nrm = sim.error_norms()
    return [{"t": float(t),
             "tracking": float(np.interp(t, sim.t, nrm["tracking"])),
             "observer": float(np.interp(t, sim.t, nrm["observer"])),
             "formation": float(np.interp(t, sim.t, nrm["formation"]))} for t in times]



def _network_certification(design: Any) -> dict[str, Any]:
    """Directed / per-link delay problems: the network-level certificate design() made
    (:mod:`tvof_control.network_lmi`) and the exact network check along the delay ray."""
    cert, st = design.certificate, design.network
    theta, where = st.margin
    info: dict[str, Any] = {
        "available": True, "network": True, "certified": bool(design.certified),
        "sigmas": [float(x) for x in st.sigmas],
        "exact": {"ray_margin": float(theta), "ray_margin_topology": where,
                  "abscissa_at_sigma": {k: float(v) for k, v in st.abscissa.items()},
                  "zero_delay_abscissa": {k: float(v)
                                          for k, v in st.zero_delay_abscissa.items()},
                  "theta_star": {k: float(v) for k, v in st.theta_star.items()}}}
    if cert is not None:
        info["network_certificate"] = {
            "feasible": bool(cert.feasible), "method": cert.method,
            "structure": cert.structure, "solver": cert.solver, "status": str(cert.status),
            "deltas": [None if d is None else float(d) for d in cert.deltas],
            "worst_relative_margin": float(cert.worst_margin),
            "blocks": {k: float(v) for k, v in cert.margin.items()},
            "exact_abscissa": {k: float(v) for k, v in cert.exact_abscissa.items()},
            "solve_time": float(cert.solve_time)}
    return info


def _one_line(text: str) -> str:
    return " ".join(str(text).split())

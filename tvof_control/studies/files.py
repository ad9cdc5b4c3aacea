"""Study files (TOML) and :class:`ScenarioFile`, a build function over a scenario file.

A study file names a scenario file and a parameter space over *dotted keys* of
it: ``"delay.tau"`` is ``[delay] tau``, ``"design.poles.0"`` the first entry of
``[design] poles``, ``"topologies.1.informed"`` the informed list of the second
``[[topologies]]`` table (0-based indices). For every point the scenario's TOML
document is copied, the keys are assigned, and the document is loaded and
validated by :func:`tvof_control.io.load_scenario` -- the same checks as for a
file, so a bad value fails that point with the field's name.

Schema (see :doc:`/studies` for a complete example)::

    name = "example1-delay-poles"       # optional (default: the file stem)
    description = "..."                 # optional
    scenario = "example1"               # a bundled example, or a path relative to this file
    seeds = [0, 1, 2]                   # or an integer n (= 0..n-1); default [0]
    metrics = ["tracking_error_final", "delay_margin"]   # default: DEFAULT_METRICS

    [set]                               # fixed overrides (dotted keys)
    "design.K2" = "place"
    "design.poles" = [-1.0, -2.0, -3.0]

    [grid]                              # full factorial, one dimension per key
    "delay.tau" = [0.1, 0.3, 0.5]       # a dotted scenario key ...
    gain = [0.5, 1.0]                   # ... or a free parameter used in [derived]

    [derived]                           # values computed from the parameters
    "delay.bound" = "{delay.tau} + 0.01"       # constant expression -> a number
    "formation.h.0.0" = "{gain}*15*sin(t)"     # expression in t -> kept as text

    [samples]                           # optional: random / Latin-hypercube samples
    n = 16
    method = "lhs"                      # "lhs" | "random"
    seed = 0
    log = ["delay.tau"]                 # optional: sampled in log scale
    bounds = { "delay.tau" = [0.01, 0.6] }

    [random]                            # optional: per-seed randomization
    x0 = 1.0                            # follower initial states ~ 1.0 * N(0, 1)
    zeta0 = 0.0                         # observer initial states
    [random.topologies]                 # random topologies (model.random) + switching
    count = 3
    edge_probability = 0.3
    dwell = [5.0, 15.0]
    loss_seed = true                    # the loss draws of [communication] use the seed
    [random.delay]                      # a random admissible delay within the file's
    kind = "sinusoid"                   #   (bound, rate_bound)

    [simulate]                          # options of tvof_control.simulate
    t_final = 20.0
    [certify]                           # options of the certification metrics
    method = "wirtinger"
    [metric_options.settling_time]
    rtol = 0.02

    [[charts]]                          # optional: the figures the CLI draws
    kind = "stability"                  # "stability" | "study" | "monte_carlo"
    metric = "tracking_error_final"
    x = "delay.tau"
    y = "design.poles.0"

A grid or sample key is a scenario path if it contains a dot or is a top-level
scenario key (``t_final``, ``name``...); any other key is a free parameter and
must be used by a ``[derived]`` template (``{name}`` placeholders, numbers only).
Templates are expressions of the scenario grammar
(:mod:`tvof_control.io.expressions`): after substitution a constant expression
becomes a number, an expression in t stays text.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TVOFError
from ..io.expressions import parse_expression
from ..io.files import describe_path, read_regular_file
from ..io.scenario import LIMITS, data_path, dump_scenario, load_scenario
from ..model.problem import TVOFProblem
from ..model.random import random_delay, random_initial_states, random_switching, random_topologies
from ._definition import jsonable
from .errors import StudyError
from .samplers import LatinHypercube, RandomUniform
from .study import DEFAULT_METRICS, Study

__all__ = ["SCENARIO_KEYS", "ScenarioFile", "StudyFile", "load_study", "read_study_file"]

#: Top-level keys of a scenario file (a dotted study key starts with one of them).
SCENARIO_KEYS = ("name", "description", "t_final", "leaders", "followers", "topologies",
                 "switching", "delay", "formation", "initial", "design", "extras",
                 "communication")
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_.]*)\}")
_RANDOM_KEYS = ("x0", "zeta0", "z0", "topologies", "delay", "loss_seed")
_TOPOLOGY_KEYS = ("count", "edge_probability", "n_informed", "weights", "informed_weights",
                  "leader_weights", "dwell")
_DELAY_KEYS = ("kind", "n_terms", "frequencies", "mean", "knot_spacing")


def is_scenario_key(key: str) -> bool:
    """Whether a study key addresses the scenario (else it is a free parameter)."""
    return "." in key or key in SCENARIO_KEYS


def _check_path(key: str, where: str) -> list[str | int]:
    parts: list[str | int] = []
    for p in key.split("."):
        if not p:
            raise StudyError(f"{where}: {key!r} has an empty component")
        parts.append(int(p) if p.isdigit() else p)
    head = parts[0]
    if not isinstance(head, str) or head not in SCENARIO_KEYS:
        close = difflib.get_close_matches(str(head), SCENARIO_KEYS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise StudyError(f"{where}: {key!r} does not start with a scenario key{hint}; scenario "
                         f"keys: {', '.join(SCENARIO_KEYS)}")
    return parts


def assign(doc: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted key ``key`` of a TOML document (tables are created, list indices
    must exist)."""
    parts = _check_path(key, "key")
    cur: Any = doc
    for j, p in enumerate(parts):
        last = j == len(parts) - 1
        here = ".".join(str(x) for x in parts[:j]) or "<scenario>"
        if isinstance(cur, dict):
            if isinstance(p, int):
                raise StudyError(f"{key!r}: {here} is a table; {p} is not one of its keys")
            if last:
                cur[p] = value
                return
            if p not in cur:
                if isinstance(parts[j + 1], int):
                    raise StudyError(f"{key!r}: {'.'.join(map(str, parts[:j + 1]))} does not "
                                     "exist, so it cannot be indexed")
                cur[p] = {}
            cur = cur[p]
        elif isinstance(cur, list):
            if not isinstance(p, int) or not 0 <= p < len(cur):
                raise StudyError(f"{key!r}: {here} is an array of {len(cur)} entries; index "
                                 f"{p!r} is not in 0..{len(cur) - 1}")
            if last:
                cur[p] = value
                return
            cur = cur[p]
        else:
            raise StudyError(f"{key!r}: {here} is a value, not a table or an array")


def _read_text(path: Path, what: str) -> str:
    """The UTF-8 text of the regular file ``path``, read up to the scenario files' size
    limit only (a device, a FIFO or a huge file is refused, nothing blocks)."""
    data = read_regular_file(path, limit=int(LIMITS["file_chars"]) * 4, error=StudyError,
                             what=what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(f"{describe_path(path)}: not UTF-8 text (byte {exc.start}): a {what} "
                         "is TOML text") from None


def _resolve_scenario(name: str, base_dir: Path | None) -> tuple[str, str]:
    """(TOML text, source) of a scenario given by path (relative to base_dir) or bundled name."""
    if "\n" in name:                     # TOML text rather than a name
        return name, "<text>"
    candidates = []
    p = Path(name)
    if base_dir is not None and not p.is_absolute():
        candidates.append(base_dir / p)
    candidates.append(p)
    for c in candidates:
        if c.exists() and not c.is_dir():  # a device or a huge file: refused by _read_text
            return _read_text(c, "scenario file"), str(c)
    bundled = data_path(name)
    if "/" not in name and "\\" not in name and bundled.is_file():
        return bundled.read_text(encoding="utf-8"), f"bundled:{bundled.stem}"
    avail = sorted(f.stem for f in bundled.parent.glob("*.toml") if "study" not in f.stem)
    raise StudyError(f"scenario {name!r}: no such file (relative to "
                     f"{base_dir or Path.cwd()}) and no bundled example of that name "
                     f"(bundled: {', '.join(avail)})")


def _substitute(template: str, params: Mapping[str, Any], where: str) -> Any:
    def repl(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in params:
            raise StudyError(f"{where}: {{{name}}} is not a parameter of the study "
                             f"(parameters: {', '.join(params) or 'none'})")
        v = params[name]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise StudyError(f"{where}: {{{name}}} = {v!r} is not a number")
        return f"({float(v)!r})"

    text = _PLACEHOLDER.sub(repl, template)
    expr = parse_expression(text, where)
    return float(expr(0.0)) if expr.is_constant else text


def _is_expression_path(parts: Sequence[str]) -> bool:
    """Whether a scenario path holds an expression in t: ``formation.h...`` or a ``tau``
    of the delay table (one delay, a link's or a leader link's)."""
    return (len(parts) >= 2 and parts[0] == "formation" and parts[1] == "h") or \
        (len(parts) >= 2 and parts[0] == "delay" and parts[-1] == "tau")


def _expression_leaves(parts: list[str], value: Any) -> Iterator[tuple[list[str], Any]]:
    """The (path, value) leaves of ``value`` set at ``parts`` that are expressions."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            yield from _expression_leaves([*parts, str(k)], v)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _expression_leaves([*parts, str(i)], v)
    elif _is_expression_path(parts) and isinstance(value, str):
        yield parts, value


def _number_leaves(parts: list[str], value: Any) -> Iterator[tuple[list[str], float]]:
    """The (path, value) float leaves of ``value`` set at ``parts``."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            yield from _number_leaves([*parts, str(k)], v)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _number_leaves([*parts, str(i)], v)
    elif isinstance(value, (float, np.floating)):
        yield parts, float(value)


def _probe_horizon(base: Mapping[str, Any], grid: Mapping[str, Sequence[Any]] | None) -> float:
    """The longest t_final of the study (0: unknown) for probing expressions."""
    cands = [base.get("t_final")] + list((grid or {}).get("t_final", []))
    ok = [float(c) for c in cands if isinstance(c, (int, float)) and not isinstance(c, bool)
          and math.isfinite(c) and c > 0]
    return max(ok, default=0.0)


class ScenarioFile:
    """A ``build(params, seed)`` function over a scenario file and dotted-key overrides.

    Parameters
    ----------
    scenario : str or pathlib.Path
        A scenario file, relative to ``base_dir`` (default: the working
        directory), the name of a bundled example (``"example1"``), or TOML
        text (a string containing a newline).
    set : mapping of str to value, optional
        Fixed overrides (dotted keys), applied first.
    derived : mapping of str to str, optional
        Dotted key -> template with ``{param}`` placeholders (see the module
        docstring), applied after the point's parameters.
    random : mapping, optional
        Per-seed randomization: ``x0``, ``zeta0``, ``z0`` (scales of normal
        draws), ``topologies`` (options of
        :func:`~tvof_control.model.random.random_topologies` plus ``count`` and
        ``dwell`` of :func:`~tvof_control.model.random.random_switching`) and
        ``delay`` (options of :func:`~tvof_control.model.random.random_delay`,
        within the file's bound and rate bound); ``loss_seed = True``: the loss
        draws of the scenario's communication model use the point's seed (Monte
        Carlo over loss realizations).
    base_dir : path, optional
        Where a relative ``scenario`` path is looked up (default: the working
        directory).

    Raises
    ------
    StudyError
        The scenario cannot be found or is not valid TOML, a dotted key is
        malformed, a ``derived`` value is not a template string, or a bad
        ``random`` option.

    Notes
    -----
    The file's text (not its path) is kept, so workers need no file system
    access, and it is part of the study hash (:meth:`study_identity`).

    Examples
    --------
    >>> build = ScenarioFile("example1", set={"t_final": 20.0, "delay.rate_bound": 0.0},
    ...                      derived={"delay.bound": "{delay.tau}"})
    >>> sc = build({"delay.tau": 0.2}, 0)
    >>> sc.t_final, sc.problem.delay.sigma, sc.problem.delay.is_constant
    (20.0, 0.2, True)
    """

    def __init__(self, scenario: str | Path, *, set: Mapping[str, Any] | None = None,  # noqa: A002
                 derived: Mapping[str, str] | None = None,
                 random: Mapping[str, Any] | None = None,
                 base_dir: str | Path | None = None) -> None:
        self.text, self.source = _resolve_scenario(str(scenario), None if base_dir is None
                                                   else Path(base_dir))
        try:
            self._doc = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as exc:
            raise StudyError(f"scenario {self.source}: invalid TOML: {exc}") from None
        self.set = dict(set or {})
        for k in self.set:
            _check_path(k, "set")
        self.derived = {}
        for k, v in dict(derived or {}).items():
            _check_path(k, "derived")
            if not isinstance(v, str):
                raise StudyError(f"derived[{k!r}] must be a template string, got {v!r}")
            self.derived[k] = v
        self.random = _check_random(dict(random or {}))
        self._base = copy.deepcopy(self._doc)
        for k, v in self.set.items():
            assign(self._base, k, v)
        self._template: Any = None
        self.check_space()

    def check_space(self, grid: Mapping[str, Sequence[Any]] | None = None,
                    samples: Sequence[Mapping[str, Any]] | None = None) -> None:
        """Parse every expression the study will set before its first point is built.

        The formation offsets ``formation.h`` and the delays ``delay...tau`` of the
        scenario grammar are expressions in t: each such value of ``set``, of every grid
        axis and of every sample is parsed (and probed on ``[0, t_final]``) here, so that
        a bad expression fails the study at once, naming the key and the value, instead
        of failing every point that uses it.

        Raises
        ------
        StudyError
            A value that is not an expression of the grammar (the message names the
            table and key, the value's position and what the grammar allows).
        """
        for key, v in self.set.items():
            for path, x in _number_leaves(key.split("."), v):
                if not math.isfinite(x):
                    raise StudyError(f"set[{key!r}]" + (f" ({'.'.join(path)})" if
                                     ".".join(path) != key else "") + f" = {x!r} is not "
                                     "finite; scenario numbers are finite")
        t_final = _probe_horizon(self._base, grid)
        tables: list[tuple[str, Mapping[str, Any]]] = [("set", {k: [v] for k, v in
                                                                self.set.items()})]
        tables.append(("grid", dict(grid or {})))
        for i, point in enumerate(samples or ()):
            tables.append((f"samples[{i}]", {k: [v] for k, v in point.items()}))
        for table, values in tables:
            for key, vals in values.items():
                if not is_scenario_key(key):
                    continue
                for i, v in enumerate(vals):
                    where = f"{table}[{key!r}]" + (f"[{i}]" if table == "grid" else "")
                    for path, text in _expression_leaves(key.split("."), v):
                        try:
                            parse_expression(text, f"{where} ({'.'.join(path)})",
                                             probe=(0.0, t_final) if t_final else None)
                        except TVOFError as exc:
                            raise StudyError(str(exc)) from None

    @property
    def free_parameters(self) -> set[str]:
        """Parameter names used by the ``derived`` templates."""
        return {m.group(1) for t in self.derived.values() for m in _PLACEHOLDER.finditer(t)}

    def study_identity(self) -> dict[str, Any]:
        """The scenario text's hash and the overrides (for the study hash)."""
        return {"scenario_file_sha256": hashlib.sha256(self.text.encode("utf-8")).hexdigest(),
                "set": jsonable(self.set, "set"), "derived": self.derived,
                "random": jsonable(self.random, "random")}

    def document(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The scenario's TOML document with ``set``, ``params`` and ``derived`` applied.

        Parameters
        ----------
        params : mapping of str to value
            One point's parameters: dotted scenario keys, or free parameters that a
            ``derived`` template uses.

        Returns
        -------
        dict
            A new document (the file's own is not changed).

        Raises
        ------
        StudyError
            A parameter that is neither a scenario key nor used by a template, or a
            template that cannot be filled.
        """
        doc = copy.deepcopy(self._base)
        used = self.free_parameters
        for k, v in params.items():
            if is_scenario_key(k):
                assign(doc, k, _plain(v))
            elif k not in used:
                raise StudyError(f"parameter {k!r} is not a scenario key and no [derived] "
                                 "template uses it")
        for k, t in self.derived.items():
            assign(doc, k, _substitute(t, params, f"derived[{k!r}]"))
        return doc

    def __call__(self, params: Mapping[str, Any], seed: int) -> Any:
        doc = self.document(params)
        if self._template is None:
            self._template = load_scenario(self.text)
        text = dump_scenario(dataclasses.replace(self._template, data=doc))
        sc = load_scenario(text)
        if self.random:
            sc = _randomize(sc, self.random, int(seed))
        return sc

    def __repr__(self) -> str:
        return f"<ScenarioFile {self.source}: set {self.set}, derived {self.derived}>"


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _check_random(r: dict[str, Any]) -> dict[str, Any]:
    for k, v in r.items():
        if k not in _RANDOM_KEYS:
            raise StudyError(f"random.{k}: unknown key (allowed: {', '.join(_RANDOM_KEYS)})")
        if k in ("x0", "zeta0", "z0"):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise StudyError(f"random.{k}: expected a scale >= 0, got {v!r}")
        elif k == "loss_seed":
            if not isinstance(v, bool):
                raise StudyError(f"random.loss_seed: expected true or false, got {v!r}")
        else:
            if not isinstance(v, Mapping):
                raise StudyError(f"random.{k}: expected a table, got {v!r}")
            allowed = _TOPOLOGY_KEYS if k == "topologies" else _DELAY_KEYS
            bad = [x for x in v if x not in allowed]
            if bad:
                raise StudyError(f"random.{k}: unknown key(s) {bad} (allowed: "
                                 f"{', '.join(allowed)})")
    return r


def _randomize(sc: Any, r: Mapping[str, Any], seed: int) -> Any:
    """Apply the ``random`` options to a loaded scenario, all drawn from one Generator."""
    if r.get("loss_seed"):
        comm = getattr(sc, "communication", None)
        if comm is None or comm.loss is None or callable(comm.loss):
            raise StudyError("random.loss_seed: the scenario has no loss probability "
                             "(set communication.loss)")
        sc = dataclasses.replace(sc, communication=dataclasses.replace(comm, seed=int(seed)))
    rng = np.random.default_rng(seed)
    pr = sc.problem
    switching, delay = pr.switching, pr.delay
    if "topologies" in r:
        opts = dict(r["topologies"])
        count = int(opts.pop("count", len(pr.topologies)))
        dwell = opts.pop("dwell", (5.0, 15.0))
        for k in ("weights", "informed_weights", "n_informed"):
            if isinstance(opts.get(k), list):
                opts[k] = tuple(opts[k])
        tops = random_topologies(count, pr.N, pr.M, seed=rng, **opts)
        switching = random_switching(tops, sc.t_final, dwell=tuple(dwell) if isinstance(
            dwell, list) else dwell, seed=rng)
    if "delay" in r:
        opts = dict(r["delay"])
        for k in ("frequencies", "knot_spacing"):
            if isinstance(opts.get(k), list):
                opts[k] = tuple(opts[k])
        delay = random_delay(pr.delay.sigma, pr.delay.delta, seed=rng,
                             t_final=max(sc.t_final, 1.0), **opts)
    if switching is not pr.switching or delay is not pr.delay:
        pr = TVOFProblem(pr.followers, pr.leaders, switching, delay, pr.formation)
        sc = dataclasses.replace(sc, problem=pr)
    if any(k in r for k in ("x0", "zeta0", "z0")):
        init = random_initial_states(pr, seed=rng, x0_scale=float(r.get("x0", 0.0)),
                                     zeta0_scale=float(r.get("zeta0", 0.0)),
                                     z0_scale=r.get("z0"))
        changes: dict[str, Any] = {}
        if "x0" in r:
            changes["x0"] = init.x0
        if "zeta0" in r:
            changes["zeta0"] = init.zeta0
        if init.z0 is not None:
            changes["z0"] = init.z0
        sc = dataclasses.replace(sc, **changes)
    return sc


# ----------------------------------------------------------------------------- study files

_TOP = ("name", "description", "scenario", "seeds", "metrics", "set", "grid", "derived",
        "samples", "random", "simulate", "certify", "metric_options", "charts")
_SIMULATE_KEYS = ("t_final", "method", "dt", "rtol", "atol")
_CHART_KEYS = ("kind", "metric", "x", "y", "hue", "log", "by")


@dataclass
class StudyFile:
    """A study read from a TOML file: the :class:`Study` plus what the CLI needs.

    Attributes
    ----------
    study : Study
    name, description : str
        The file's ``name`` (default: the file's stem) and ``description``.
    source : str
        The path read, or ``"<text>"``.
    charts : list of dict
        The ``[[charts]]`` tables (``kind``, ``metric``, ``x``, ``y`` ...), as the
        CLI draws them.

    Examples
    --------
    >>> from tvof_control.studies.files import read_study_file
    >>> f = read_study_file("study_example1")
    >>> f.name, f.study.shape, f.study.dims
    ('example1-delay-poles', (5, 3, 1), ('delay.tau', 'design.poles.0', 'seed'))
    >>> [c["kind"] for c in f.charts], f.source.endswith("study_example1.toml")
    (['stability', 'stability', 'study'], True)
    """

    study: Any
    name: str
    description: str
    source: str
    charts: list[dict[str, Any]] = field(default_factory=list)


def _fail(where: str, msg: str) -> StudyError:
    return StudyError(f"{where}: {msg}")


def read_study_file(path_or_text: str | Path) -> StudyFile:
    r"""Read and validate a study file (see the module docstring for the schema).

    ``path_or_text`` is a path, the name of a bundled study (``"study_example1"``)
    or TOML text (a string containing a newline).

    Parameters
    ----------
    path_or_text : str or pathlib.Path

    Returns
    -------
    StudyFile
        The :class:`Study` with the file's name, description, source and charts
        (:func:`load_study` returns just the study).

    Raises
    ------
    StudyError
        With the file and the key at fault.

    Examples
    --------
    >>> f = read_study_file('scenario = "example1"\n[grid]\n"delay.tau" = [0.01, 0.05]\n')
    >>> f.name, f.source, f.study.dims, f.study.grid
    ('study', '<text>', ('delay.tau', 'seed'), {'delay.tau': [0.01, 0.05]})
    >>> read_study_file("no_such_study")
    Traceback (most recent call last):
    ...
    tvof_control.errors.StudyError: study file 'no_such_study': no such file
    """
    text, source, base, stem = _study_text(path_or_text)
    where = f"study file {source}"
    doc = _study_document(text, source, where)
    name, desc, tables, seeds = _study_header(doc, where, stem)
    metrics = doc.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(where, "metrics must be a list of built-in metric names")
    grid = tables["grid"]
    _check_grid_and_simulate(grid, tables["simulate"], where)
    sample_kw, sampled = _study_samples(doc.get("samples"), where)
    derived = tables["derived"]
    _check_space_keys(grid, sampled, derived, where)
    charts = _study_charts(doc.get("charts", []), metrics, where,
                           [*grid, *sampled, "seed"])
    try:
        build = ScenarioFile(doc["scenario"], set=tables["set"], derived=derived,
                             random=tables["random"], base_dir=base)
        study = Study(build, grid, seeds=seeds, metrics=metrics, simulate=tables["simulate"],
                      certify=tables["certify"], metric_options=tables["metric_options"],
                      name=name, **sample_kw)
    except StudyError as exc:
        raise _fail(where, str(exc)) from None
    _check_first_point(study, build, where)
    return StudyFile(study, name, desc, source, charts)


# ------------------------------------------------------------ read_study_file, step by step


def _study_text(path_or_text: str | Path) -> tuple[str, str, Path | None, str]:
    """Step 1: (text, source, base directory, stem) of TOML text, a path or a bundled name."""
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        return path_or_text, "<text>", None, "study"
    p = Path(path_or_text)
    if (not p.exists() or p.is_dir()) and data_path(str(path_or_text)).is_file():
        p = data_path(str(path_or_text))
    if not p.exists():
        raise StudyError(f"study file {str(path_or_text)!r}: no such file")
    return _read_text(p, "study file"), str(p), p.parent, p.stem


def _study_document(text: str, source: str, where: str) -> dict[str, Any]:
    """Step 2: the TOML document, its top-level keys known and its scenario given."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"study file {source}: invalid TOML: {exc}") from None
    for k in doc:
        if k not in _TOP:
            close = difflib.get_close_matches(k, _TOP, n=1)
            raise _fail(where, f"unknown key {k!r}" + (f" (did you mean {close[0]!r}?)"
                                                        if close else ""))
    if "scenario" not in doc or not isinstance(doc["scenario"], str):
        raise _fail(where, "scenario: required, a bundled example name or a path relative to "
                    "the study file")
    return doc


def _study_header(doc: dict[str, Any], where: str,
                  stem: str) -> tuple[str, str, dict[str, Any], list[int]]:
    """Step 3: name, description, the tables ([set], [grid], ...) and the seeds."""
    name = doc.get("name", stem)
    desc = doc.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        raise _fail(where, "name and description must be strings")
    tables = {}
    for k in ("set", "grid", "derived", "random", "simulate", "certify", "metric_options"):
        v = doc.get(k, {})
        if not isinstance(v, dict):
            raise _fail(where, f"[{k}] must be a table")
        tables[k] = v
    seeds = doc.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds < 1:
            raise _fail(where, f"seeds = {seeds}: expected an integer >= 1 or a list")
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool)
                                              for s in seeds):
        raise _fail(where, f"seeds must be an integer n or a list of integers, got {seeds!r}")
    return name, desc, tables, seeds


def _check_grid_and_simulate(grid: dict[str, Any], simulate: dict[str, Any],
                             where: str) -> None:
    """Step 4: every grid key has a non-empty array of values; [simulate] keys are known."""
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise _fail(where, f"grid.{k!r} must be a non-empty array of values")
    for k in simulate:
        if k not in _SIMULATE_KEYS:
            raise _fail(where, f"simulate.{k}: unknown key (allowed: {', '.join(_SIMULATE_KEYS)})")


def _study_samples(samples: Any, where: str) -> tuple[dict[str, Any], list[str]]:
    """Step 5: [samples] as the Study's keyword arguments, and the sampled keys."""
    if samples is None:
        return {}, []
    if not isinstance(samples, dict):
        raise _fail(where, "[samples] must be a table")
    bad = [k for k in samples if k not in ("n", "method", "seed", "bounds", "log")]
    if bad:
        raise _fail(where, f"samples: unknown key(s) {bad} (allowed: n, method, seed, "
                    "bounds, log)")
    method = samples.get("method", "lhs")
    cls = {"lhs": LatinHypercube, "random": RandomUniform}.get(method)
    if cls is None:
        raise _fail(where, f"samples.method must be 'lhs' or 'random', got {method!r}")
    n = samples.get("n")
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise _fail(where, f"samples.n must be an integer >= 1, got {n!r}")
    bounds = samples.get("bounds")
    if not isinstance(bounds, dict) or not bounds:
        raise _fail(where, "samples.bounds: required, a table key = [lo, hi]")
    return ({"n_samples": n, "sampler": cls(bounds, log=samples.get("log", [])),
             "sample_seed": int(samples.get("seed", 0))}, list(bounds))


def _check_space_keys(grid: dict[str, Any], sampled: list[str], derived: dict[str, Any],
                      where: str) -> None:
    """Step 6: every grid / sample key is a scenario key or a [derived] placeholder, and
    every placeholder is a grid or sample key."""
    free = {m.group(1) for t in derived.values() if isinstance(t, str)
            for m in _PLACEHOLDER.finditer(t)}
    for k in [*grid, *sampled]:
        if not is_scenario_key(k) and k not in free:
            raise _fail(where, f"{k!r} is neither a scenario key (dotted, e.g. 'delay.tau') "
                        "nor used by a [derived] template")
        if is_scenario_key(k):
            try:
                _check_path(k, "grid" if k in grid else "samples")
            except StudyError as exc:
                raise _fail(where, str(exc)) from None
    unknown = sorted(free - set(grid) - set(sampled))
    if unknown:
        raise _fail(where, f"[derived] uses {sorted(unknown)}, which are not grid or sample keys")


def _study_charts(charts: Any, metrics: list[str], where: str,
                  axes: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Step 7: the [[charts]] tables, each of a known kind and one of the study's metrics."""
    if not isinstance(charts, list) or not all(isinstance(c, dict) for c in charts):
        raise _fail(where, "[[charts]] must be an array of tables")
    for j, c in enumerate(charts):
        bad = [k for k in c if k not in _CHART_KEYS]
        if bad:
            raise _fail(where, f"charts[{j}]: unknown key(s) {bad} (allowed: "
                        f"{', '.join(_CHART_KEYS)})")
        if c.get("kind") not in ("stability", "study", "monte_carlo"):
            raise _fail(where, f"charts[{j}].kind must be stability, study or monte_carlo")
        if c.get("metric") not in metrics:
            raise _fail(where, f"charts[{j}].metric must be one of the study's metrics")
        for axis in ("x", "y"):
            if axis in c and c[axis] not in axes:
                raise _fail(where, f"charts[{j}].{axis} = {c[axis]!r} is not a dimension of the "
                            f"study (grid or sampled keys: {', '.join(axes) or 'none'})")
    return charts


#: Values of each grid axis loaded as scenarios when a study file is read (all of them on
#: an axis of at most this many, else the first ones).
CHECKED_AXIS_VALUES = 32


def _check_first_point(study: Any, build: Any, where: str) -> None:
    """Step 8: fail early on a value that does not fit the scenario: the first point is
    loaded as a scenario (the [set] overrides included), then every value of each grid
    axis (up to CHECKED_AXIS_VALUES) with the first point's other values, so that a bad
    value fails the file naming the key and value the user wrote."""
    if not study.n_points:
        return
    params, seed = study.point(0)
    try:
        build(params, seed)
    except (StudyError, TVOFError) as exc:
        raise _fail(where, f"the first point {params}: {exc}") from None
    for key, values in study.grid.items():
        for i, v in enumerate(values[:CHECKED_AXIS_VALUES]):
            if i == 0:
                continue                      # the first point's value: checked above
            try:
                build({**params, key: v}, seed)
            except (StudyError, TVOFError) as exc:
                raise _fail(where, f"grid[{key!r}][{i}] = {v!r}: {exc}") from None


def load_study(path_or_text: str | Path) -> Any:
    """The :class:`~tvof_control.Study` of a study file (see :func:`read_study_file`).

    Parameters
    ----------
    path_or_text : str or pathlib.Path
        A path, the name of a bundled study (``"study_example1"``) or TOML text.

    Returns
    -------
    Study

    Raises
    ------
    StudyError
        With the file and the key at fault.

    Examples
    --------
    >>> study = load_study("study_example1")
    >>> study.dims
    ('delay.tau', 'design.poles.0', 'seed')
    """
    return read_study_file(path_or_text).study

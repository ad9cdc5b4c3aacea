"""Study metrics: the built-in ones (definition and units) and user callables.

A metric maps one evaluated point to a number (or a fixed-shape array). The
built-in metrics read a :class:`PointContext`, which computes the simulation
and the LMI certification lazily, once, and only when a requested metric needs
them. Every built-in is listed in :data:`METRICS` and documented in
:doc:`/studies`; :func:`describe_metrics` prints the table.

Norms are Euclidean norms of the stacked vectors over all followers; times are
the simulation's output times; the horizon T is the simulation's ``t_final``.
The built-in metrics (:data:`METRICS` has each definition in full)::

    =========================  =====================================================  =========
    name                       definition                                             units
    =========================  =====================================================  =========
    tracking_error_final       ||e(T)||, e_i = y_i - U h_i - sum_k beta_k U z_k       output
    tracking_error_peak        max_t ||e(t)||                                         output
    tracking_error_integral    int_0^T ||e(t)|| dt (trapezoidal rule)                 output * s
    observer_error_final       ||zeta_tilde(T)||, zeta_tilde_i = zeta_i - sum beta z  state
    formation_error_final      ||V(T)||, V_i = x_i - E_i (zeta + h_i)                 state
    settling_time              first t_s with ||e(t)|| <= rtol max||e|| + atol for    s
                               all t >= t_s (inf if not settled by T)
    control_effort             int_0^T sum_i ||u_i(t)||^2 dt (trapezoidal rule)       input^2 * s
    control_peak               max_t ||u(t)|| (all followers' inputs stacked)         input
    delay_margin               exact delay margin of the observer error: tau* over    s
                               [lambda_min, lambda_max] (paper's class), theta*
                               max_l sigma_l (directed / per-link: network margin)
    delay_bound                the problem's declared delay bound sigma               s
    rate_bound                 the problem's declared rate bound delta                1
    certified_sigma            largest sigma the LMI certifies K1 for at delta        s
    certified                  1 if the LMI certifies K1 at (sigma, delta), else 0    1
    spectral_abscissa          max over lambda of the rightmost root of               1/s
                               eta' = S eta - lambda K1 eta(t - sigma)
    follower_abscissa          max_i max Re eig(A_i + B_i K2_i)                       1/s
    lambda_min, lambda_max     extreme eigenvalues of L^F over all topologies         1
    dwell_time                 shortest time between two switches (inf: none)         s
    sends_per_second           sum of the send counts / ((N + M) T) (networked links)  1/s
    loss_fraction              lost / sent packets, all links (networked links)       1
    tracking_error_history     ||e(t)|| on the study's time grid (array over time)    output
    observer_error_history     ||zeta_tilde(t)|| on the study's time grid             state
    output_history             y(t) = [y_1; ...; y_N] on that grid (time x output)    output
    =========================  =====================================================  =========
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import GainError
from ..simulation import simulate
from ..spectral import observer_spectral_abscissa
from ..synthesis import deferred
from .errors import StudyError

__all__ = ["METRICS", "Metric", "PointContext", "describe_metrics", "study_metric"]

#: Stages a metric can need, in the order they are computed.
STAGES = ("design", "certification", "simulation")
#: Default options of the metrics that take some (``metric_options=`` of a study).
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "settling_time": {"rtol": 0.02, "atol": 0.0, "signal": "tracking"},
    "history": {"n": 201},
}
# Worker-level cache of the certification results (keyed by exact array bytes).
_MEMO: dict[Any, Any] = {}
_MEMO_SIZE = 512


def _memo(key: Any, fn: Callable[[], Any]) -> Any:
    if key not in _MEMO:
        if len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = fn()
    return _MEMO[key]


def _fp(a: Any) -> tuple[Any, ...]:
    arr = np.ascontiguousarray(np.asarray(a, dtype=float))
    return (arr.shape, arr.tobytes())


@dataclass(frozen=True)
class Metric:
    """One metric of a study.

    The built-ins are in :data:`METRICS`; :func:`study_metric` makes user ones.

    Examples
    --------
    >>> from tvof_control.studies import METRICS
    >>> m = METRICS["delay_margin"]
    >>> m.name, m.needs, m.units, m.builtin
    ('delay_margin', 'design', 's', True)
    >>> METRICS["tracking_error_history"].dims
    ('time',)

    Attributes
    ----------
    name : str
        Variable name in the result dataset.
    fn : callable
        Built-in: ``fn(ctx: PointContext)``; user: ``fn(scenario, design,
        simulation)``. Returns a float or an array of fixed shape.
    needs : str
        The last stage it needs: ``"design"``, ``"certification"`` or
        ``"simulation"``.
    units : str
    definition : str
    builtin : bool
    dims : tuple of str
        Names of the extra dimensions of an array-valued built-in (e.g. ``("time",)``,
        ``("time", "output")``); a first dimension ``"time"`` is the study's time grid.
    """

    name: str
    fn: Callable[..., Any] = field(repr=False)
    needs: str = "simulation"
    units: str = ""
    definition: str = ""
    builtin: bool = False
    dims: tuple[str, ...] = ()

    def __call__(self, ctx: PointContext) -> Any:
        if self.builtin:
            return self.fn(ctx)
        return self.fn(ctx.scenario, ctx.design,
                       ctx.simulation if self.needs == "simulation" else None)


def study_metric(fn: Callable[..., Any] | None = None, *, name: str | None = None,
                 needs: str = "simulation", units: str = "", definition: str = "") -> Any:
    """Declare a user metric ``fn(scenario, design, simulation) -> float | array``.

    Use as a decorator (``@study_metric(needs="design", units="s")``) or call it
    on a function. ``needs="design"`` (or ``"certification"``) tells the runner
    the metric does not need a simulation, so none is run for it (``simulation``
    is then None). A plain callable in ``metrics=`` is treated as
    ``needs="simulation"``.

    Parameters
    ----------
    fn : callable, optional
        ``fn(scenario, design, simulation) -> float | array``; omit it to get a
        decorator.
    name : str, optional
        The variable name in the result (default ``fn.__name__``; a Python
        identifier, not a reserved name such as ``status``).
    needs : {"simulation", "design", "certification"}
        The last stage the metric needs.
    units, definition : str
        Shown by the dataset's attributes and the CLI summary.

    Returns
    -------
    callable
        ``fn`` itself with a :class:`Metric` attached as ``fn.metric`` (or, without
        ``fn``, the decorator that does that).

    Raises
    ------
    StudyError
        An unknown ``needs``, a non-callable ``fn``, or an invalid or reserved name.

    Examples
    --------
    >>> @study_metric(needs="design", units="1")
    ... def n_informed(scenario, design, simulation):
    ...     return len(scenario.problem.topologies[0].informed)
    >>> n_informed.metric.needs
    'design'
    """
    if needs not in STAGES:
        raise StudyError(f"needs must be one of {STAGES}, got {needs!r}")

    def wrap(f: Callable[..., Any]) -> Callable[..., Any]:
        if not callable(f):
            raise StudyError(f"study_metric needs a callable, got {type(f).__name__}")
        nm = name or getattr(f, "__name__", None)
        f.metric = Metric(_check_name(nm), f, needs, units, definition)  # type: ignore[attr-defined]
        return f

    return wrap if fn is None else wrap(fn)


_RESERVED = ("status", "error", "warning", "wall_time", "seed", "sample", "time", "point")


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or not name.isidentifier():
        raise StudyError(f"metric name {name!r} must be a Python identifier (give a lambda a "
                         "name: metrics={'my_metric': fn})")
    if name in _RESERVED:
        raise StudyError(f"metric name {name!r} is reserved (reserved: {', '.join(_RESERVED)})")
    return name


# ----------------------------------------------------------------------------- context


class PointContext:
    """One point being evaluated: its scenario, design, and lazily its simulation and
    certification (each computed at most once; a failure is remembered and re-raised).

    The built-in metrics are functions of a context; the study runner makes one per
    point.

    Parameters
    ----------
    scenario : Scenario
    design : Design
        ``scenario.design(...)`` with the study's overrides.
    simulate : mapping
        Options of :func:`tvof_control.simulate` (``t_final`` defaults to the
        scenario's).
    certify : mapping
        ``method`` (default ``"wirtinger"``) and ``tol`` (default 1e-3) of the
        certification metrics.
    options : mapping of str to mapping
        Per-metric options (``metric_options`` of the study).

    Examples
    --------
    >>> import tvof_control as tv
    >>> from tvof_control.studies import METRICS
    >>> from tvof_control.studies.metrics import PointContext
    >>> sc = tv.examples.example2()
    >>> ctx = PointContext(sc, sc.design(), simulate={"t_final": 2.0}, certify={}, options={})
    >>> ctx.t_final, ctx.simulation, ctx.simulation is ctx.simulation     # simulated once
    (2.0, <Simulation N=4 M=2 T=201 t=[0, 2] method=rk4 |e(end)|=12.6>, True)
    >>> round(METRICS["tracking_error_final"](ctx), 4), round(METRICS["delay_margin"](ctx), 4)
    (12.556, 0.5329)
    """

    def __init__(self, scenario: Any, design: Any, *, simulate: Mapping[str, Any],
                 certify: Mapping[str, Any], options: Mapping[str, Mapping[str, Any]]) -> None:
        self.scenario, self.design = scenario, design
        self.simulate_options = dict(simulate)
        self.certify_options = {"method": "wirtinger", "tol": 1e-3, **dict(certify)}
        self.options = options
        self._cache: dict[str, Any] = {}

    def _once(self, key: str, fn: Callable[[], Any]) -> Any:
        if key not in self._cache:
            try:
                self._cache[key] = (True, fn())
            except Exception as exc:  # noqa: BLE001 - remembered, re-raised for every metric
                self._cache[key] = (False, exc)
        ok, value = self._cache[key]
        if not ok:
            raise value
        return value

    @property
    def t_final(self) -> float:
        return float(self.simulate_options.get("t_final", self.scenario.t_final))

    @property
    def simulation(self) -> Any:
        """The simulation of the point (``tvof_control.simulate`` with the study's options)."""
        def run() -> Any:
            kw = {k: v for k, v in self.simulate_options.items() if k != "t_final"}
            sc = self.scenario
            comm = getattr(sc, "communication", None)
            if comm is not None:     # sampled / event-triggered links of the scenario
                kw["communication"] = comm
            return simulate(self.design, self.t_final, sc.x0, sc.z0, sc.zeta0, **kw)
        return self._once("simulation", run)

    @property
    def norms(self) -> dict[str, np.ndarray]:
        return self._once("norms", lambda: self.simulation.error_norms())

    def _observer(self) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        d = self.design
        if d.K1 is None:
            raise GainError("the design has no observer gain K1 (set K1 in the scenario)")
        if d.is_network:
            raise StudyError(
                "certified_sigma, certified and spectral_abscissa decouple the observer error "
                "over the real Laplacian eigenvalues [lambda_min, lambda_max] of one delay, "
                "which a directed or per-link delay problem does not have; use delay_margin "
                "there (the exact network margin, Design.network_margin), or a user metric "
                "reading design.certificate (the network LMI certificate)")
        return d.problem.S, d.K1, tuple(float(v) for v in d.lambda_range)

    def certified_sigma(self) -> float:
        S, K1, lam = self._observer()
        method, tol = str(self.certify_options["method"]), float(self.certify_options["tol"])
        delta = float(self.design.problem.delay.delta)
        key = ("certified_sigma", _fp(S), _fp(K1), lam, delta, method, tol)
        return self._once("certified_sigma", lambda: _memo(
            key, lambda: float(self.design.certified_delay(method, tol=tol))))

    def certified(self) -> float:
        S, K1, lam = self._observer()
        method = str(self.certify_options["method"])
        d = self.design.problem.delay

        def solve() -> float:
            lmi = deferred.load_lmi()  # cvxpy loads only when a study certifies
            cert = lmi.certify_observer_gain(S, K1, lam, d.sigma, d.delta, method)
            return 1.0 if cert.feasible else 0.0
        key = ("certified", _fp(S), _fp(K1), lam, float(d.sigma), float(d.delta), method)
        return self._once("certified", lambda: _memo(key, solve))

    def history_times(self) -> np.ndarray:
        return history_times(self.simulate_options, self.options)


def history_times(simulate: Mapping[str, Any], options: Mapping[str, Any]) -> np.ndarray:
    """The common time grid of the history metrics: ``linspace(0, t_final, n)``."""
    if "t_final" not in simulate:
        raise StudyError("history metrics need simulate={'t_final': T} so that every point "
                         "shares one time grid")
    n = int(dict(DEFAULT_OPTIONS["history"], **dict(options.get("history", {})))["n"])
    if n < 2:
        raise StudyError(f"metric_options['history']['n'] must be >= 2, got {n}")
    return np.linspace(0.0, float(simulate["t_final"]), n)


# ----------------------------------------------------------------------------- built-ins


def settling_time(t: np.ndarray, e: np.ndarray, rtol: float = 0.02, atol: float = 0.0) -> float:
    """First time after which ``e`` stays at or below ``rtol * max(e) + atol``.

    The crossing is located by linear interpolation between the last sample
    above the threshold and the next one. Returns ``t[0]`` if ``e`` never
    exceeds the threshold and ``inf`` if its last sample does.
    """
    t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
    thr = float(rtol) * float(np.max(e)) + float(atol)
    above = np.flatnonzero(e > thr)
    if above.size == 0:
        return float(t[0])
    k = int(above[-1])
    if k == t.size - 1:
        return math.inf
    frac = (e[k] - thr) / (e[k] - e[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _settling(ctx: PointContext) -> float:
    opts = dict(DEFAULT_OPTIONS["settling_time"], **dict(ctx.options.get("settling_time", {})))
    signal = opts["signal"]
    if signal not in ("tracking", "observer", "formation"):
        raise StudyError(f"settling_time signal must be tracking, observer or formation, got "
                         f"{signal!r}")
    return settling_time(ctx.simulation.t, ctx.norms[signal], opts["rtol"], opts["atol"])


def _input_power(ctx: PointContext) -> np.ndarray:
    return sum(np.sum(np.asarray(u) ** 2, axis=1) for u in ctx.simulation.u)


def _history(signal: str) -> Callable[[PointContext], np.ndarray]:
    def fn(ctx: PointContext) -> np.ndarray:
        sim = ctx.simulation
        return np.interp(ctx.history_times(), sim.t, ctx.norms[signal])
    return fn


def _output_history(ctx: PointContext) -> np.ndarray:
    """[y_1; ...; y_N](t) on the history grid, shape (time, N p)."""
    sim = ctx.simulation
    y = np.asarray(sim.y, dtype=float).reshape(sim.t.size, -1)
    t = ctx.history_times()
    return np.stack([np.interp(t, sim.t, y[:, j]) for j in range(y.shape[1])], axis=1)


def _spectral_abscissa(ctx: PointContext) -> float:
    S, K1, lam = ctx._observer()
    sigma = float(ctx.design.problem.delay.sigma)

    def run() -> float:
        return float(observer_spectral_abscissa(S, K1, lam, [sigma]))
    return _memo(("spectral_abscissa", _fp(S), _fp(K1), lam, sigma), run)


def _delay_margin(ctx: PointContext) -> float:
    """The exact delay margin in seconds, for either kind of design.

    The paper's class: ``Design.delay_margin[0]`` (tau*). A directed / per-link delay
    design: ``theta* max_l sigma_l`` with ``theta*`` from ``Design.network_margin``
    (constant delays ``theta sigma_l`` are stable for ``theta < theta*``), i.e. the
    largest link delay on the ray when the margin is reached. With a single delay group
    that is the constant-delay margin tau* of the network; with all ``sigma_l = 0`` the
    ray has no delay in it: 0 if unstable without delay, else inf.
    """
    d = ctx.design
    if not d.is_network:
        return float(d.delay_margin[0])
    if d.network is None:
        raise GainError("delay_margin: the design has no observer gain K1 (set K1 in the "
                        "scenario); the network margin needs one")
    theta = float(d.network_margin[0])
    top = float(np.max(d.network.sigmas)) if np.size(d.network.sigmas) else 0.0
    if theta == 0.0 or math.isinf(theta):
        return theta
    return theta * top if top > 0 else math.inf


def _lambda(ctx: PointContext, k: int) -> float:
    lam = ctx.design.lambda_range
    if lam is None:
        raise StudyError("lambda_min and lambda_max are the real eigenvalues of L^F of "
                         "undirected topologies; this problem has directed ones (their "
                         "Laplacian spectrum is complex)")
    return float(lam[k])


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _network(ctx: PointContext, metric: str) -> Any:
    """The simulation of a point whose scenario has a communication model."""
    sim = ctx.simulation
    if getattr(sim, "communication", None) is None:
        raise StudyError(f"{metric} needs a communication model (a [communication] table in "
                         "the scenario, or Scenario.communication): the links of this point are "
                         "continuous and send no packets")
    return sim


def _sends_per_second(ctx: PointContext) -> float:
    sim = _network(ctx, "sends_per_second")
    sends = np.asarray(sim.sends)
    return float(sends.sum()) / (sends.size * float(sim.t[-1]))


def _loss_fraction(ctx: PointContext) -> float:
    return float(_network(ctx, "loss_fraction").packets.loss_fraction)


def _b(name: str, fn: Callable[[PointContext], Any], needs: str, units: str, definition: str,
       dims: tuple[str, ...] = ()) -> Metric:
    return Metric(name, fn, needs, units, definition, True, dims)


#: The built-in metrics by name.
METRICS: dict[str, Metric] = {m.name: m for m in (
    _b("tracking_error_final", lambda c: float(c.norms["tracking"][-1]), "simulation",
       "output units",
       "||e(T)||: Euclidean norm of the stacked tracking errors e_i = y_i - U h_i - "
       "sum_k beta_k U z_k at the last output time T (Theorem 2: e -> 0)"),
    _b("tracking_error_peak", lambda c: float(np.max(c.norms["tracking"])), "simulation",
       "output units", "max over the output times of ||e(t)||"),
    _b("tracking_error_integral", lambda c: _trapezoid(c.norms["tracking"], c.simulation.t),
       "simulation", "output units x s",
       "integral over [0, T] of ||e(t)|| (trapezoidal rule on the output times)"),
    _b("observer_error_final", lambda c: float(c.norms["observer"][-1]), "simulation",
       "leader-state units",
       "||zeta_tilde(T)||: norm of the stacked observer errors zeta_i - sum_k beta_k z_k at T"),
    _b("formation_error_final", lambda c: float(c.norms["formation"][-1]), "simulation",
       "state units",
       "||V(T)||: norm of the stacked V_i = x_i - E_i (zeta + h_i) at T"),
    _b("settling_time", _settling, "simulation", "s",
       "first time t_s with ||e(t)|| <= rtol * max_t ||e(t)|| + atol for every output time "
       "t >= t_s, the crossing interpolated linearly between samples; inf if the last sample "
       "is above the threshold (not settled within the horizon). Options: rtol (0.02), atol "
       "(0), signal (tracking | observer | formation)"),
    _b("control_effort", lambda c: _trapezoid(_input_power(c), c.simulation.t), "simulation",
       "input units^2 x s",
       "integral over [0, T] of sum_i ||u_i(t)||^2 (trapezoidal rule on the output times)"),
    _b("control_peak", lambda c: float(np.sqrt(np.max(_input_power(c)))), "simulation",
       "input units", "max over the output times of the norm of all inputs stacked"),
    _b("delay_margin", _delay_margin, "design", "s",
       "exact constant-delay margin of the observer error (characteristic roots; inf: no "
       "constant delay destabilizes it; 0: unstable without delay). Paper's problem class "
       "(undirected, one delay): tau* of eta' = S eta - lambda K1 eta(t - tau), minimized "
       "over lambda in [lambda_min, lambda_max] (Design.delay_margin). Directed or per-link "
       "delay problems: theta* max_l sigma_l, the largest link delay at the exact network "
       "margin theta* along the ray of constant delays theta sigma_l, smallest over the "
       "topologies (Design.network_margin; equal to tau* for a single delay group)"),
    _b("delay_bound", lambda c: float(c.design.problem.delay.sigma), "design", "s",
       "sigma, the problem's declared bound of tau(t)"),
    _b("rate_bound", lambda c: float(c.design.problem.delay.delta), "design", "1",
       "delta, the problem's declared bound of |tau'(t)|"),
    _b("certified_sigma", lambda c: c.certified_sigma(), "certification", "s",
       "largest sigma (bisection to certify['tol'], capped at delay_margin) for which the "
       "delay-dependent LMI certify['method'] certifies K1 at the problem's delta; see "
       "Design.certified_delay"),
    _b("certified", lambda c: c.certified(), "certification", "1",
       "1.0 if the LMI certify['method'] certifies K1 at the problem's declared (sigma, delta), "
       "else 0.0 (one LMI solve)"),
    _b("spectral_abscissa", _spectral_abscissa, "design", "1/s",
       "max over lambda in [lambda_min, lambda_max] of the rightmost characteristic root of "
       "eta' = S eta - lambda K1 eta(t - sigma) at the constant delay sigma (negative: the "
       "observer error decays like exp(abscissa * t) for that delay)"),
    _b("follower_abscissa",
       lambda c: float(max(np.max(p.real) for p in c.design.closed_loop_poles)), "design",
       "1/s", "max over followers of the largest real part of eig(A_i + B_i K2_i)"),
    _b("lambda_min", lambda c: _lambda(c, 0), "design", "1",
       "smallest eigenvalue of L^F over all topologies (undirected topologies only)"),
    _b("lambda_max", lambda c: _lambda(c, 1), "design", "1",
       "largest eigenvalue of L^F over all topologies (undirected topologies only)"),
    _b("dwell_time", lambda c: float(c.design.problem.switching.dwell_time), "design", "s",
       "shortest time between two consecutive switch instants (inf without switching)"),
    _b("sends_per_second", _sends_per_second, "simulation", "1/s",
       "packets sent per agent and second, sum(Simulation.sends) / ((N + M) T), the initial "
       "send at t = 0 included (sampled links: about 1/period; event-triggered: the saving "
       "against 1/check_period). Needs a communication model (else the point fails)"),
    _b("loss_fraction", _loss_fraction, "simulation", "1",
       "lost packets over sent packets, all links together (Simulation.packets."
       "loss_fraction; 0 without loss). Needs a communication model (else the point fails)"),
    _b("tracking_error_history", _history("tracking"), "simulation", "output units",
       "||e(t)|| interpolated linearly on linspace(0, simulate['t_final'], n) (n = "
       "metric_options['history']['n'], default 201): an array over the dimension 'time'",
       dims=("time",)),
    _b("observer_error_history", _history("observer"), "simulation", "leader-state units",
       "||zeta_tilde(t)|| on the same time grid as tracking_error_history", dims=("time",)),
    _b("output_history", _output_history, "simulation", "output units",
       "the outputs y(t) = [y_1; ...; y_N] of every follower (stacked, N p channels) "
       "interpolated linearly on the time grid of tracking_error_history: an array over the "
       "dimensions 'time' and 'output' (to_timeresponse names the channels)",
       dims=("time", "output")),
)}


def resolve_metrics(metrics: Any) -> tuple[Metric, ...]:
    """Metric objects from names, callables, or a mapping name -> name | callable."""
    if isinstance(metrics, (str, Metric)) or callable(metrics):
        metrics = [metrics]
    items: list[tuple[str | None, Any]]
    if isinstance(metrics, Mapping):
        items = [(k, v) for k, v in metrics.items()]
    elif isinstance(metrics, Sequence):
        items = [(None, v) for v in metrics]
    else:
        raise StudyError(f"metrics must be names, callables or a mapping, got "
                         f"{type(metrics).__name__}")
    out: list[Metric] = []
    for name, m in items:
        if isinstance(m, str):
            if m not in METRICS:
                import difflib

                close = difflib.get_close_matches(m, list(METRICS), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise StudyError(f"unknown metric {m!r}{hint}; built-in metrics: "
                                 f"{', '.join(METRICS)}")
            spec = METRICS[m]
        elif isinstance(m, Metric):
            spec = m
        elif callable(m):
            spec = getattr(m, "metric", None) or Metric(
                _check_name(name or getattr(m, "__name__", None)), m)
        else:
            raise StudyError(f"metric {m!r} is neither a name nor a callable")
        if name is not None and name != spec.name:
            spec = Metric(_check_name(name), spec.fn, spec.needs, spec.units, spec.definition,
                          spec.builtin, spec.dims)
        out.append(spec)
    names = [m.name for m in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise StudyError(f"metric name(s) {dup} given twice")
    if not out:
        raise StudyError("a study needs at least one metric")
    return tuple(out)


def describe_metrics() -> str:
    """The built-in metrics as text: name, units and definition, one paragraph each.

    Returns
    -------
    str
        One line per metric of :data:`METRICS`: ``name [units] (needs stage):
        definition``.

    Examples
    --------
    >>> from tvof_control.studies import describe_metrics
    >>> print(describe_metrics().splitlines()[8][:60])
    delay_margin [s] (needs design): exact constant-delay margin
    """
    lines = []
    for m in METRICS.values():
        lines.append(f"{m.name} [{m.units}] (needs {m.needs}): {m.definition}")
    return "\n".join(lines)

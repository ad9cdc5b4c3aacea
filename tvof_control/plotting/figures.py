"""The paper's figures, drawn with matplotlib.

Every function draws into the axes it is given (``ax=`` or ``axes=``) or creates
its own figure, and returns a :class:`TVOFPlot` holding the figure, the axes and
the artists it drew, grouped by role (``plot.artists["followers"]`` ...). No
function calls ``plt.show()``.

=================================  ===============================================
function                           paper figure
=================================  ===============================================
:func:`plot_topologies`            Fig. 2 / Fig. 7 (communication graphs)
:func:`plot_switching_signal`      Fig. 3 (sigma(t))
:func:`plot_snapshots`             Fig. 4 (3-D outputs) / Fig. 8 (plane, UAVs above)
:func:`plot_observer_errors`       Fig. 5 / Fig. 10 (||zeta_i - zeta||)
:func:`plot_tracking_errors`       Fig. 6 / Fig. 9 (||e_i||, ||V_i||)
:func:`plot_trajectories`          outputs over time
:func:`plot_characteristic_roots`  rightmost roots of eta' = S eta - lambda K1 eta(t - tau)
:func:`plot_network_roots`         rightmost network roots (directed / per-link delays)
:func:`plot_delay_study`           certified sigma per LMI method, delay bracket
:func:`save_all_figures`           all of the above for one scenario, to files
                                   (:mod:`.figure_set`)
=================================  ===============================================

Indices in the API are 0-based; labels on the figures use the paper's 1-based
agent numbers (followers 1..N, leaders N+1..N+M).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import PlotError
from ._common import (
    COMBINATION_COLOR,
    INFORMED_COLOR,
    LEADER_COLOR,
    TVOFPlot,
    _Context,
    _follower_color,
    _is_3d,
    _mark_switches,
    _new_axes,
    _new_grid,
    _problem_of,
    _pts,
    _snapshot_mode,
    _stride,
    _switch_instants,
    _time_indices,
)
from .checks import (
    check_axes,
    check_axes_list,
    check_components,
    check_flag,
    check_problem,
    check_real,
    check_times,
)
from .delays import plot_delay_study
from .roots import plot_characteristic_roots, plot_network_roots
from .topology import plot_topologies

__all__ = [
    "TVOFPlot",
    "plot_topologies",
    "plot_switching_signal",
    "plot_snapshots",
    "plot_trajectories",
    "plot_observer_errors",
    "plot_tracking_errors",
    "plot_characteristic_roots",
    "plot_network_roots",
    "plot_delay_study",
    "default_snapshot_times",
]

#: Most instants one snapshot figure draws.
MAX_SNAPSHOTS = 100


def _switching_of(obj: Any) -> Any:
    """The SwitchingSignal of a problem, design or scenario (or the signal itself)."""
    if hasattr(obj, "intervals") and hasattr(obj, "topologies"):
        return obj
    return _problem_of(obj).switching


# ----------------------------------------------------------------------------- switching
def plot_switching_signal(switching: Any, t_final: float, ax: Any = None) -> TVOFPlot:
    """Step plot of the switching signal sigma(t) on [0, t_final] (paper Fig. 3).

    sigma(t) is piecewise constant and right-continuous (:doc:`/theory/model`); the
    y axis shows the topologies' names (topology j at height j + 1).

    Parameters
    ----------
    switching : SwitchingSignal, TVOFProblem, Design or Scenario
    t_final : float
        End of the horizon, > 0.
    ax : matplotlib Axes, optional

    Returns
    -------
    TVOFPlot
        ``artists["signal"]``: the step Line2D; ``data["intervals"]``: the
        ``(t_start, t_end, index)`` triples of
        :meth:`~tvof_control.model.SwitchingSignal.intervals`.

    Raises
    ------
    SwitchingError
        ``t_final`` is not positive.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> out = plot_switching_signal(tv.examples.example1(), 50.0)
    >>> out.data["intervals"]
    [(0.0, 10.0, 0), (10.0, 20.0, 1), (20.0, 30.0, 2), (30.0, 40.0, 0), (40.0, 50.0, 1)]
    >>> [t.get_text() for t in out.ax.get_yticklabels()], out
    (['G1', 'G2', 'G3'], <TVOFPlot axes 1x1; signal: 1>)
    """
    sw = _switching_of(switching)
    ax = ax if ax is not None else _new_axes(figsize=(6.4, 2.6))
    iv = sw.intervals(t_final)
    t = [s for s, _, _ in iv] + [iv[-1][1]]
    idx = [j + 1 for *_, j in iv]
    (ln,) = ax.step(t, idx + [idx[-1]], where="post", color="C0", lw=2)
    names = [G.name or f"topology {j + 1}" for j, G in enumerate(sw.topologies)]
    ax.set_yticks(np.arange(1, len(names) + 1), names)
    ax.set_ylim(0.5, len(names) + 0.5)
    ax.set_xlim(0, t_final)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\sigma(t)$")
    ax.grid(True, axis="x", alpha=0.3)
    return TVOFPlot(ax.figure, ax, {"signal": [ln]}, {"intervals": iv})


# ----------------------------------------------------------------------------- snapshots
#: Samples per trajectory in a snapshot panel (smooth curves; many panels draw slowly).
PANEL_POINTS = 1200


def _nice(times: np.ndarray, span: float) -> np.ndarray:
    """Times rounded to a grid of 10^k with about 20 to 200 steps over the span, when
    that keeps them strictly increasing."""
    if not span > 0:
        return times
    step = 10.0 ** np.floor(np.log10(span / 20.0))
    r = np.round(times / step) * step
    return r if np.all(np.diff(r) > 0) else times


def default_snapshot_times(sim_or_t: Any, n: int = 4, *, errors: Any = None) -> np.ndarray:
    """Snapshot times spread over the motion: start, transient, settled, end.

    With ``e(t)`` the norm of the stacked tracking error and ``e_max`` its peak:

    * ``t_0`` and ``t_end``, the first and last samples;
    * ``t_form``, the first time ``e(t) <= 0.1 e_max`` -- the formation has taken
      shape but is not yet exact;
    * ``t_conv = (t_settle + t_end) / 2`` with ``t_settle`` the last time
      ``e(t) > 0.01 e_max`` -- well after convergence, and well before the end.

    ``n = 4`` gives ``[t_0, t_form, t_conv, t_end]``, ``n = 3`` drops ``t_conv``,
    ``n = 2`` is ``[t_0, t_end]``; for ``n > 4`` the interior times are spread evenly
    over ``[t_form, t_conv]``. The times are rounded to a decimal grid of at least 20
    steps over the horizon (whole seconds for a 50 s run). Without an error history,
    or when the error never drops to 10 % of its peak, the times are evenly spaced.
    For Example 1 this gives 0, 7, 33, 50 s (the paper's Figure 4 shows 0, 6, 36, 50 s).

    Parameters
    ----------
    sim_or_t : Simulation or array_like, shape (T,)
        A simulation (its ``t`` and ``tracking_error`` are used) or the times.
    n : int, default 4
        Number of snapshots (>= 1).
    errors : array_like, shape (T,) or (T, ...), optional
        The error history (norms, or errors whose norm per sample is taken); default
        the simulation's tracking error.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> t = np.linspace(0.0, 50.0, 501)
    >>> default_snapshot_times(t, errors=np.exp(-t / 3)).tolist()
    [0.0, 7.0, 32.0, 50.0]
    >>> default_snapshot_times(t, 3).tolist()           # no error history: evenly spaced
    [0.0, 25.0, 50.0]
    """
    n = int(n)
    if n < 1:
        raise PlotError(f"n must be >= 1, got {n}")
    t = np.asarray(getattr(sim_or_t, "t", sim_or_t), dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    if errors is None:
        errors = getattr(sim_or_t, "tracking_error", None)
    even = _nice(np.linspace(t0, t1, n), t1 - t0)
    if n < 3 or errors is None:
        return even
    e = np.asarray(errors, dtype=float)
    e = np.linalg.norm(e.reshape(e.shape[0], -1), axis=1) if e.ndim > 1 else np.abs(e)
    if e.shape[0] != t.size or not np.all(np.isfinite(e)) or not e.max() > 0:
        return even
    peak = float(e.max())
    below = np.flatnonzero(e <= 0.1 * peak)
    above = np.flatnonzero(e > 0.01 * peak)
    if below.size == 0 or above.size == 0 or above[-1] == t.size - 1:
        return even
    t_form = float(t[below[0]])
    t_conv = 0.5 * (float(t[above[-1]]) + t1)
    if not t0 < t_form < t_conv < t1:
        return even
    inner = [t_form] if n == 3 else list(np.linspace(t_form, t_conv, n - 2))
    return _nice(np.array([t0, *inner, t1]), t1 - t0)


def _panel_legend(fig: Any, handles: list[Any], labels: list[str]) -> Any:
    """The one legend of a figure of snapshot panels, right of the panels."""
    return fig.legend(handles, labels, loc="outside right center", fontsize=8, frameon=False)


def _grid_shape(n: int) -> tuple[int, int]:
    if n <= 3:
        return 1, n
    if n == 4:
        return 2, 2
    return int(np.ceil(n / 3)), 3


def _limits(arrays: list[np.ndarray]) -> list[tuple[float, float]]:
    out = []
    for a in arrays:
        lo, hi = float(np.min(a)), float(np.max(a))
        pad = 0.06 * (hi - lo) + 1e-9
        out.append((lo - pad, hi + pad))
    return out


def _label_offset(P: np.ndarray, center: np.ndarray, scale: float) -> np.ndarray:
    """Points pushed outward from ``center`` by ``scale`` (labels beside their vertex)."""
    d = P - center
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.where(norm > 1e-12, d / np.maximum(norm, 1e-300), np.array([1.0] + [0.0] * (
        P.shape[-1] - 1)))
    return P + scale * u


def _coincident(P: np.ndarray, tol: float) -> list[list[int]]:
    """Indices of the points grouped by place: a point within ``tol`` of a group's first
    point joins that group (in index order)."""
    groups: list[list[int]] = []
    for i, q in enumerate(P):
        for g in groups:
            if np.linalg.norm(P[g[0]] - q) <= tol:
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def plot_snapshots(sim: Any, design_or_problem: Any, times: Any = None, ax: Any = None, *,
                   axes: Any = None, leader_height: float | None = None,
                   components: Sequence[int] | None = None, trajectories: bool = True,
                   annotate: bool = True, legend: bool = True) -> TVOFPlot:
    """Output snapshots at chosen instants (paper Fig. 4 for p = 3, Fig. 8 for p = 2).

    By default one panel per instant (small multiples, like the paper's Figure 4),
    all with the same axes limits: in panel k the outputs' trajectories up to
    ``t_k`` (followers coloured, leaders red dotted, the leaders' convex
    combination ``sum_k beta_k y_k`` black dashed), and at ``t_k`` the followers
    joined in index order into the formation polygon, the leaders (red triangles)
    and the combination (black cross). Each panel's title is its time; each vertex
    and leader carries its agent number (followers 1..N, leaders N+1..N+M, as in
    the topology figure), and the legend names the agents (:func:`agent_names
    <tvof_control.model.naming.agent_names>`).

    With ``ax=`` (one axes) every snapshot is drawn into it instead, over the whole
    trajectories, each polygon in its own shade with its time written at its
    first vertex.

    With p = 3 the axes are 3-D. With p = 2 they are planar, unless ``leader_height``
    is given: then they are 3-D, followers and the combination on the ground
    (height 0) and the leaders at ``leader_height`` (the UAVs of Example 2 fly at 5 m).

    Parameters
    ----------
    sim : Simulation
        Needs ``t`` (T,), ``y`` (T, N, p) and ``z`` (T, M, q) (or ``leader_outputs``).
    design_or_problem : Design, TVOFProblem or Scenario
        For U, beta and the agents' names.
    times : array_like, optional
        Snapshot times (default :func:`default_snapshot_times`); each is drawn at the
        nearest stored sample (``data["snapshot_times"]``).
    ax : matplotlib Axes, optional
        Draw every snapshot into this one axes (3-D when the picture is 3-D).
    axes : sequence of Axes, optional
        One axes per snapshot (3-D when the picture is 3-D). Default (neither ``ax``
        nor ``axes``): a new figure with a grid of panels.
    leader_height : float, optional
        See above (planar outputs only).
    components : sequence of int, optional
        Output components to draw (default the first three, or two).
    trajectories : bool, default True
        Draw the trajectories as well as the snapshots.
    annotate : bool, default True
        Write the agent numbers (panels) or the times (one axes) at the polygons.
    legend : bool, default True
        One legend (right of the panels for a new figure).

    Returns
    -------
    TVOFPlot
        ``artists`` keys: ``"followers"``, ``"leaders"`` (trajectory Line2D: N and M
        per panel), ``"combination"`` (one per panel), ``"polygons"`` (one closed
        Line2D per snapshot), ``"follower_markers"`` (one PathCollection per
        snapshot), ``"leader_markers"``, ``"combination_markers"`` (one Line2D per
        snapshot), ``"labels"``. ``data["snapshot_times"]``: the instants drawn.

    Raises
    ------
    ValueError
        Axes that are not 3-D for a 3-D picture, too few axes, or components that
        are not two or three valid indices.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> from tvof_control.plotting import plot_snapshots
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 20.0, sc.x0, sc.z0, sc.zeta0)
    >>> out = plot_snapshots(sim, sc, [0, 10, 20])
    >>> out.axes.shape, [a.get_title() for a in out.axes.flat]
    ((1, 3), ['(a) t = 0 s', '(b) t = 10 s', '(c) t = 20 s'])
    """
    check_problem(design_or_problem)
    check_real(leader_height, "leader_height")
    for name, flag in (("trajectories", trajectories), ("annotate", annotate),
                       ("legend", legend)):
        check_flag(flag, name)
    check_axes(ax)
    axes_list = check_axes_list(axes, "axes")
    ctx = _Context(sim, design_or_problem)
    t = np.asarray(sim.t, dtype=float)
    Y = np.asarray(sim.y, dtype=float)
    T, N, p = Y.shape
    YL = ctx.leader_outputs(sim)
    Yc = ctx.combination(sim)
    comps, three_d = _snapshot_mode(p, leader_height, check_components(components, p))
    times = (default_snapshot_times(sim) if times is None
             else check_times(times, t, distinct=True, at_most=MAX_SNAPSHOTS))
    idx = _time_indices(t, times)
    K = idx.size
    overlay = ax is not None
    fig, panels, out_axes = _snapshot_panels(ax, axes_list, K, three_d)
    ground = 0.0 if leader_height is not None else None
    lh = leader_height
    art: dict[str, list[Any]] = {k: [] for k in (
        "followers", "leaders", "combination", "polygons", "follower_markers",
        "leader_markers", "combination_markers", "labels")}
    fcolors = [_follower_color(i) for i in range(N)]
    # one box for every panel: all the outputs over the whole horizon
    everything = np.concatenate([Y.reshape(-1, p), YL.reshape(-1, p)])
    lims = _limits([everything[:, c] for c in comps])
    if leader_height is not None:
        lims.append((min(0.0, float(lh)) - 0.3, max(0.0, float(lh)) + 0.3))
    span = max(hi - lo for lo, hi in lims[:2])
    shades = (np.linspace(0.65, 0.1, K) if K > 1 else np.array([0.25]))
    drawn_axes: list[Any] = []
    for n_snap, (j, a) in enumerate(zip(idx, panels, strict=True)):
        first_in_axes = not any(a is b for b in drawn_axes)
        if first_in_axes:
            drawn_axes.append(a)
        if trajectories and (first_in_axes or not overlay):
            stop = T if overlay else j + 1
            _snapshot_paths(a, _stride(stop, PANEL_POINTS), Y, YL, Yc, comps, (ground, lh),
                            fcolors, ctx.followers if n_snap == 0 else None, art)
        pg_color = str(shades[n_snap]) if overlay else "0.2"
        ring = np.concatenate([Y[j], Y[j, :1]], axis=0)
        (pg,) = a.plot(*_pts(ring, comps, ground), color=pg_color, lw=1.5,
                       label="formation" if n_snap == 0 else None)
        art["polygons"].append(pg)
        kw = {"depthshade": False} if _is_3d(a) else {}
        fm = a.scatter(*_pts(Y[j], comps, ground), s=30, c=fcolors, edgecolors="0.1",
                       linewidths=0.6, zorder=4, **kw)
        art["follower_markers"].append(fm)
        (lm,) = a.plot(*_pts(YL[j], comps, lh), ls="none", marker="^", ms=7,
                       color=LEADER_COLOR, mec="#7b241c", zorder=4)
        art["leader_markers"].append(lm)
        (cm,) = a.plot(*_pts(Yc[j:j + 1], comps, ground), ls="none", marker="x", ms=5,
                       mew=1.3, color=COMBINATION_COLOR, zorder=4)
        art["combination_markers"].append(cm)
        if annotate:
            _snapshot_labels(a, j, t, (Y, YL, Yc), comps, (ground, lh), overlay, pg_color,
                             span, fcolors, art["labels"])
        if not overlay:
            a.set_title(f"({chr(97 + n_snap) if n_snap < 26 else n_snap + 1}) "
                        f"t = {t[j]:.3g} s", fontsize=10)
    _snapshot_axes_style(drawn_axes, comps, lims, three_d)
    if legend:
        handles, labels = drawn_axes[0].get_legend_handles_labels()
        if overlay or axes is not None:
            drawn_axes[0].legend(handles, labels, loc="upper left", fontsize=7)
        else:
            _panel_legend(fig, handles, labels)
    return TVOFPlot(fig, out_axes, art, {"snapshot_times": t[idx]})


def _snapshot_panels(ax: Any, axes: list[Any] | None, K: int,
                     three_d: bool) -> tuple[Any, list[Any], Any]:
    """(figure, one axes per snapshot, the axes the TVOFPlot holds) of plot_snapshots."""
    if ax is not None:
        if three_d and not _is_3d(ax):
            raise PlotError("this snapshot picture is 3-D: pass axes made with "
                            "projection='3d'")
        return ax.figure, [ax] * K, ax
    if axes is not None:
        if len(axes) < K:
            raise PlotError(f"plot_snapshots needs {K} axes (one per snapshot), "
                            f"got {len(axes)}")
        panels = axes[:K]
        if three_d and not all(_is_3d(a) for a in panels):
            raise PlotError("this snapshot picture is 3-D: pass axes made with "
                            "projection='3d'")
        return panels[0].figure, panels, panels
    rows, cols = _grid_shape(K)
    fig, grid = _new_grid(rows, cols, (3.6 * cols + 1.5, 3.4 * rows + 0.3),
                          "3d" if three_d else None)
    for a in grid.flat[K:]:
        a.remove()
    return fig, list(grid.flat[:K]), grid


def _snapshot_paths(a: Any, s: np.ndarray, Y: np.ndarray, YL: np.ndarray, Yc: np.ndarray,
                    comps: tuple[int, ...], heights: tuple[Any, Any], fcolors: list[str],
                    names: Sequence[str] | None, art: dict[str, list[Any]]) -> None:
    """The trajectories up to a snapshot (samples ``s``); ``names`` label the first one."""
    ground, lh = heights
    first = names is not None
    for i in range(Y.shape[1]):
        (ln,) = a.plot(*_pts(Y[s, i], comps, ground), color=fcolors[i], lw=0.9,
                       alpha=0.75, label=names[i] if first else None)
        art["followers"].append(ln)
    for k in range(YL.shape[1]):
        (ln,) = a.plot(*_pts(YL[s, k], comps, lh), color=LEADER_COLOR, lw=0.8, ls=":",
                       alpha=0.9, label="leaders" if (first and k == 0) else None)
        art["leaders"].append(ln)
    (ln,) = a.plot(*_pts(Yc[s], comps, ground), color=COMBINATION_COLOR, lw=1.1,
                   ls="--", label=r"$\sum_k \beta_k y_k$" if first else None)
    art["combination"].append(ln)


def _snapshot_labels(a: Any, j: int, t: np.ndarray, outputs: tuple[np.ndarray, ...],
                     comps: tuple[int, ...], heights: tuple[Any, Any], overlay: bool,
                     pg_color: str, span: float, fcolors: list[str],
                     labels: list[Any]) -> None:
    """The agent numbers at a snapshot (panels) or its time (one axes)."""
    Y, YL, Yc = outputs
    ground, lh = heights
    N = Y.shape[1]
    center = np.asarray(_pts(Yc[j:j + 1], comps, ground)).T[0]
    fp = np.asarray(_pts(Y[j], comps, ground)).T
    lp = np.asarray(_pts(YL[j], comps, lh)).T
    if overlay:
        q = _label_offset(fp[:1], center, 0.05 * span)[0]
        labels.append(a.text(*q, f"t = {t[j]:.3g} s", fontsize=7, color=pg_color,
                             ha="center", va="center"))
        return
    # agents at one place at the figure's scale (e.g. all near the origin at t = 0)
    # share one label "1,2,3"
    qs = _label_offset(fp, center, 0.07 * span)
    for grp in _coincident(fp, 0.06 * span):
        col = fcolors[grp[0]] if len(grp) == 1 else COMBINATION_COLOR
        labels.append(a.text(*qs[grp[0]], ",".join(str(i + 1) for i in grp), fontsize=7,
                             color=col, ha="center", va="center", fontweight="bold"))
    qs = _label_offset(lp, lp.mean(axis=0), 0.06 * span)
    for grp in _coincident(lp, 0.06 * span):
        labels.append(a.text(*qs[grp[0]], ",".join(str(N + k + 1) for k in grp), fontsize=7,
                             color=LEADER_COLOR, ha="center", va="center"))


def _snapshot_axes_style(drawn_axes: list[Any], comps: tuple[int, ...],
                         lims: list[tuple[float, float]], three_d: bool) -> None:
    """Ticks, limits, labels and aspect of the snapshot axes."""
    from matplotlib.ticker import MaxNLocator

    names = [f"$y_{{{c + 1}}}$" for c in comps]
    for a in drawn_axes:
        for axis in (a.xaxis, a.yaxis, getattr(a, "zaxis", None)):
            if axis is not None:
                axis.set_major_locator(MaxNLocator(4 if three_d else 6))
        a.tick_params(labelsize=7 if three_d else 8, pad=0)
        a.set_xlim(*lims[0])
        a.set_ylim(*lims[1])
        a.set_xlabel(names[0])
        a.set_ylabel(names[1])
        if three_d:
            a.set_zlim(*lims[2])
            a.set_zlabel(names[2] if len(names) > 2 else "height", labelpad=0)
            ext = [hi - lo for lo, hi in lims[:3]]
            if len(names) == 2:           # the plane to scale, the height axis flatter
                ext[2] = 0.6 * max(ext[:2])
            a.set_box_aspect(ext, zoom=0.9)
        else:
            a.set_aspect("equal", adjustable="box")


# ----------------------------------------------------------------------------- time plots
def plot_trajectories(sim: Any, ax: Any = None, components: Sequence[int] | None = None, *,
                      design_or_problem: Any = None) -> TVOFPlot:
    """Outputs y_i(t) of the followers over time, one panel per output component.

    Parameters
    ----------
    sim : Simulation
        Needs ``t`` (T,), ``y`` (T, N, p) and ``topology`` (T,).
    ax : Axes or sequence of Axes, optional
        One Axes per component (default: a new figure with stacked panels);
        a single Axes draws every component into it (different line styles).
    components : sequence of int, optional
        Output components (default all p).
    design_or_problem : Design, TVOFProblem or Scenario, optional
        When given, the leaders' convex combination ``sum_k beta_k y_k`` is
        drawn dashed in every panel, and the legend uses the agents' names.

    Returns
    -------
    TVOFPlot
        ``artists["followers"][i]``: list of the Line2D of follower i (one per
        component); ``"combination"``, ``"switches"``.

    Raises
    ------
    ValueError
        A number of axes that is not one or one per component.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> out = plot_trajectories(sim, design_or_problem=sc)
    >>> out, [a.get_ylabel() for a in out.axes.flat]
    (<TVOFPlot axes 2x1; followers: 4, combination: 2>, ['$y_{i,1}$', '$y_{i,2}$'])
    >>> print(*[t.get_text() for t in out.legend.get_texts()])
    ugv1 ugv2 ugv3 ugv4 $\\sum_k \\beta_k y_k$
    """
    t = np.asarray(sim.t, dtype=float)
    Y = np.asarray(sim.y, dtype=float)
    T, N, p = Y.shape
    check_problem(design_or_problem)
    comps = check_components(components, p) or tuple(range(p))
    check_axes_list(ax, "ax")
    if ax is None:
        fig, axs = _new_grid(len(comps), 1, (6.4, 1.6 + 1.4 * len(comps)), sharex=True)
        axes = list(axs[:, 0])
    elif hasattr(ax, "plot"):
        axes = [ax] * len(comps)
    else:
        axes = list(np.ravel(ax))
        if len(axes) != len(comps):
            raise PlotError(f"need {len(comps)} axes (one per component), got {len(axes)}")
    s = _stride(T)
    styles = ["-", "--", ":", "-."]
    single = len(set(map(id, axes))) == 1 and len(comps) > 1
    art: dict[str, list[Any]] = {"followers": [[] for _ in range(N)], "combination": [],
                                 "switches": []}
    ctx = _Context(sim, design_or_problem)
    Yc = ctx.combination(sim) if design_or_problem is not None else None
    sw = _switch_instants(sim)
    for n, (c, a) in enumerate(zip(comps, axes, strict=True)):
        ls = styles[n % len(styles)] if single else "-"
        for i in range(N):
            lab = ctx.followers[i] if n == 0 else None
            (ln,) = a.plot(t[s], Y[s, i, c], color=_follower_color(i), ls=ls, lw=1.1, label=lab)
            art["followers"][i].append(ln)
        if Yc is not None:
            (ln,) = a.plot(t[s], Yc[s, c], color=COMBINATION_COLOR, ls="--", lw=1.0,
                           label=r"$\sum_k \beta_k y_k$" if n == 0 else None)
            art["combination"].append(ln)
        if not single or n == 0:
            art["switches"] += _mark_switches(a, sw)
            a.set_ylabel(f"$y_{{i,{c + 1}}}$" if not single else "$y_i$")
            a.set_xlim(t[0], t[-1])
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=min(N + 1, 5), loc="lower left", bbox_to_anchor=(0.0, 1.01),
                   frameon=False)
    out_axes = axes[0] if single else np.array(axes, dtype=object).reshape(-1, 1)
    return TVOFPlot(axes[0].figure, out_axes, art)


def _error_plot(t: np.ndarray, norms: np.ndarray, sim: Any, ax: Any, log: bool,
                ylabel: str, total: bool, names: Sequence[str], note: str | None = None
                ) -> TVOFPlot:
    ax = ax if ax is not None else _new_axes(figsize=(6.4, 3.4))
    s = _stride(t.size)
    art: dict[str, list[Any]] = {"errors": [], "total": [], "switches": [], "note": []}
    for i in range(norms.shape[1]):
        (ln,) = ax.plot(t[s], norms[s, i], color=_follower_color(i), lw=1.2, label=names[i])
        art["errors"].append(ln)
    if total:
        (ln,) = ax.plot(t[s], np.sqrt((norms[s] ** 2).sum(axis=1)), color="k", lw=0.9,
                        ls="--", label="stacked")
        art["total"].append(ln)
    art["switches"] = _mark_switches(ax, _switch_instants(sim))
    if log:
        ax.set_yscale("log")
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper right")
    if note:
        art["note"].append(ax.text(0.02, 0.03, note, transform=ax.transAxes, fontsize=7.5,
                                   ha="left", va="bottom", color="0.15",
                                   bbox={"fc": "#fdf2e9", "ec": INFORMED_COLOR, "pad": 3}))
    return TVOFPlot(ax.figure, ax, art, {"norms": norms})


def _check_error_plot(ax: Any, log: Any, total: Any, design_or_problem: Any) -> None:
    check_axes(ax)
    check_flag(log, "log")
    check_flag(total, "total")
    check_problem(design_or_problem)


def plot_observer_errors(sim: Any, ax: Any = None, log: bool = False, *,
                         total: bool = False, design_or_problem: Any = None) -> TVOFPlot:
    """Observer errors ``||zeta_i(t) - zeta(t)||`` per follower (paper Fig. 5 / Fig. 10).

    Parameters
    ----------
    sim : Simulation
        Needs ``t`` (T,), ``observer_error`` (T, N, q) and ``topology`` (T,).
    ax : matplotlib Axes, optional
    log : bool, default False
        Logarithmic y axis.
    total : bool, default False
        Also draw the norm of the stacked error (dashed black).
    design_or_problem : Design, TVOFProblem or Scenario, optional
        For the agents' names in the legend (default: the simulation's
        ``problem_info``, else "follower 1" ...).

    Returns
    -------
    TVOFPlot
        ``artists["errors"]``: one Line2D per follower; ``"switches"``: the
        vertical lines at the switching instants; ``"total"``; ``data["norms"]``
        (T, N).

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> out = plot_observer_errors(sim, log=True, total=True, design_or_problem=sc)
    >>> out, out.ax.get_yscale(), out.data["norms"].shape
    (<TVOFPlot axes 1x1; errors: 4, total: 1>, 'log', (501, 4))
    >>> out.data["norms"][[0, -1]].round(2)          # ||zeta_i - zeta|| at t = 0 and 5 s
    array([[13.46, 13.16, 13.6 , 13.26],
           [ 2.19,  5.27,  5.27,  2.19]])
    """
    _check_error_plot(ax, log, total, design_or_problem)
    t = np.asarray(sim.t, dtype=float)
    norms = np.linalg.norm(np.asarray(sim.observer_error, dtype=float), axis=-1)
    names = _Context(sim, design_or_problem).followers
    return _error_plot(t, norms, sim, ax, log, r"$\|\zeta_i - \zeta\|$", total, names)


def _formation_equals_tracking(sim: Any, ctx: _Context) -> str | None:
    """Why the formation errors equal the tracking errors, or None when they differ.

    Compared on the data (the norms agree to 1e-12 relative at every sample); the
    reason given is structural when the problem says every C_i = I.
    """
    e = np.linalg.norm(np.asarray(sim.tracking_error, dtype=float), axis=-1)     # (T, N)
    v = np.column_stack([np.linalg.norm(np.asarray(x, dtype=float), axis=-1)
                         for x in sim.formation_error])
    scale = max(1.0, float(np.abs(e).max(initial=0.0)))
    if v.shape != e.shape or not np.allclose(v, e, rtol=1e-12, atol=1e-12 * scale):
        return None
    if ctx.info is not None and ctx.info.identity_outputs:
        return ("the formation errors equal the tracking errors: every C_i = I, so "
                "V_i = x_i - E_i (zeta + h_i) = e_i")
    return "the formation errors ||V_i|| equal the tracking errors ||e_i|| at every sample"


def _note_math(reason: str) -> str:
    """The figure's version of a reason from :func:`_formation_equals_tracking`."""
    if "C_i = I" in reason:
        return (r"same as the tracking errors: every $C_i = I$, so "
                r"$V_i = x_i - E_i(\zeta + h_i) = e_i$")
    return r"same as the tracking errors: $\|V_i\| = \|e_i\|$ at every sample"


def plot_tracking_errors(sim: Any, ax: Any = None, log: bool = False,
                         kind: str = "tracking", *, total: bool = False,
                         design_or_problem: Any = None) -> TVOFPlot:
    """TVOF tracking errors ``||e_i||`` or formation errors ``||V_i||`` (Fig. 6 / Fig. 9).

    ``e_i = y_i - U h_i - sum_k beta_k U z_k`` and ``V_i = x_i - E_i (zeta + h_i)``
    (see :doc:`/theory/algorithm`). When every ``C_i = I`` the two are equal
    (``E_i = U``); the formation-error figure then says so in a note, so that it is
    not mistaken for a duplicate by accident (``data["same_as_tracking"]`` holds the
    reason, None otherwise).

    Parameters
    ----------
    sim : Simulation
        Needs ``t``, ``topology`` and ``tracking_error`` (T, N, p) and, for
        ``kind="formation"``, ``formation_error`` (list of (T, n_i)).
    ax : matplotlib Axes, optional
    log : bool, default False
        Logarithmic y axis.
    kind : {"tracking", "formation"}
    total : bool, default False
        Also draw the norm of the stacked error.
    design_or_problem : Design, TVOFProblem or Scenario, optional
        For the agents' names in the legend and the reason of the note.

    Returns
    -------
    TVOFPlot
        ``artists["errors"]``: one Line2D per follower; ``"switches"``; ``"total"``;
        ``"note"``; ``data["norms"]`` (T, N), ``data["same_as_tracking"]``.

    Raises
    ------
    ValueError
        An unknown ``kind``.

    Examples
    --------
    Example 2 has ``C_i = I``, so the formation-error figure says it repeats the
    tracking errors:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> out = plot_tracking_errors(sim, design_or_problem=sc)
    >>> out.data["norms"][-1].round(3), out.data["same_as_tracking"]
    (array([1.718, 4.115, 4.118, 1.721]), None)
    >>> out = plot_tracking_errors(sim, kind="formation", design_or_problem=sc)
    >>> print(out.data["same_as_tracking"])
    the formation errors equal the tracking errors: every C_i = I, so
    V_i = x_i - E_i (zeta + h_i) = e_i
    >>> print(out["note"][0].get_text())
    same as the tracking errors: every $C_i = I$, so $V_i = x_i - E_i(\\zeta + h_i) = e_i$
    """
    _check_error_plot(ax, log, total, design_or_problem)
    t = np.asarray(sim.t, dtype=float)
    ctx = _Context(sim, design_or_problem)
    note = None
    if kind == "tracking":
        norms = np.linalg.norm(np.asarray(sim.tracking_error, dtype=float), axis=-1)
        ylabel = r"$\|e_i\|$"
    elif kind == "formation":
        norms = np.column_stack([np.linalg.norm(np.asarray(V, dtype=float), axis=-1)
                                 for V in sim.formation_error])
        ylabel = r"$\|V_i\|$"
        note = _formation_equals_tracking(sim, ctx)
    else:
        raise PlotError(f"kind must be 'tracking' or 'formation', got {kind!r}")
    out = _error_plot(t, norms, sim, ax, log, ylabel, total, ctx.followers,
                      None if note is None else _note_math(note))
    out.data["same_as_tracking"] = note
    return out

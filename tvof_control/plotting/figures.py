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
=================================  ===============================================

Indices in the API are 0-based; labels on the figures use the paper's 1-based
agent numbers (followers 1..N, leaders N+1..N+M).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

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
from .communication import plot_send_instants
from .delays import (
    DELAY_STUDY_SIZE,
    _estimate_study_cost,
    delay_study,
    plot_delay_study,
)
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
    "delay_study",
    "default_snapshot_times",
    "save_all_figures",
    "FigureFiles",
]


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
        raise ValueError(f"n must be >= 1, got {n}")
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
    ctx = _Context(sim, design_or_problem)
    t = np.asarray(sim.t, dtype=float)
    Y = np.asarray(sim.y, dtype=float)
    T, N, p = Y.shape
    YL = ctx.leader_outputs(sim)
    M = YL.shape[1]
    Yc = ctx.combination(sim)
    comps, three_d = _snapshot_mode(p, leader_height, components)
    if times is None:
        times = default_snapshot_times(sim)
    idx = _time_indices(t, times)
    K = idx.size
    overlay = ax is not None
    if overlay:
        if three_d and not _is_3d(ax):
            raise ValueError("this snapshot picture is 3-D: pass axes made with "
                             "projection='3d'")
        panels = [ax] * K
        fig = ax.figure
    elif axes is not None:
        panels = [axes] if hasattr(axes, "plot") else list(np.ravel(np.asarray(axes,
                                                                              dtype=object)))
        if len(panels) < K:
            raise ValueError(f"plot_snapshots needs {K} axes (one per snapshot), "
                             f"got {len(panels)}")
        panels = panels[:K]
        if three_d and not all(_is_3d(a) for a in panels):
            raise ValueError("this snapshot picture is 3-D: pass axes made with "
                             "projection='3d'")
        fig = panels[0].figure
    else:
        rows, cols = _grid_shape(K)
        fig, grid = _new_grid(rows, cols, (3.6 * cols + 1.5, 3.4 * rows + 0.3),
                              "3d" if three_d else None)
        for a in grid.flat[K:]:
            a.remove()
        panels = list(grid.flat[:K])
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
        stop = T if overlay else j + 1
        if trajectories and (first_in_axes or not overlay):
            s = _stride(stop, PANEL_POINTS)
            for i in range(N):
                (ln,) = a.plot(*_pts(Y[s, i], comps, ground), color=fcolors[i], lw=0.9,
                               alpha=0.75, label=ctx.followers[i] if n_snap == 0 else None)
                art["followers"].append(ln)
            for k in range(M):
                (ln,) = a.plot(*_pts(YL[s, k], comps, lh), color=LEADER_COLOR, lw=0.8, ls=":",
                               alpha=0.9, label="leaders" if (n_snap == 0 and k == 0) else None)
                art["leaders"].append(ln)
            (ln,) = a.plot(*_pts(Yc[s], comps, ground), color=COMBINATION_COLOR, lw=1.1,
                           ls="--", label=r"$\sum_k \beta_k y_k$" if n_snap == 0 else None)
            art["combination"].append(ln)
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
            center = np.asarray(_pts(Yc[j:j + 1], comps, ground)).T[0]
            fp = np.asarray(_pts(Y[j], comps, ground)).T
            lp = np.asarray(_pts(YL[j], comps, lh)).T
            if overlay:
                q = _label_offset(fp[:1], center, 0.05 * span)[0]
                art["labels"].append(a.text(*q, f"t = {t[j]:.3g} s", fontsize=7,
                                            color=pg_color, ha="center", va="center"))
            else:
                # agents at one place at the figure's scale (e.g. all near the origin at t = 0)
                # share one label "1,2,3"
                qs = _label_offset(fp, center, 0.07 * span)
                for grp in _coincident(fp, 0.06 * span):
                    col = fcolors[grp[0]] if len(grp) == 1 else COMBINATION_COLOR
                    art["labels"].append(a.text(*qs[grp[0]], ",".join(str(i + 1) for i in grp),
                                                fontsize=7, color=col, ha="center",
                                                va="center", fontweight="bold"))
                lcen = lp.mean(axis=0)
                qs = _label_offset(lp, lcen, 0.06 * span)
                for grp in _coincident(lp, 0.06 * span):
                    art["labels"].append(a.text(*qs[grp[0]], ",".join(str(N + k + 1)
                                                                      for k in grp),
                                                fontsize=7, color=LEADER_COLOR, ha="center",
                                                va="center"))
        if not overlay:
            a.set_title(f"({chr(97 + n_snap) if n_snap < 26 else n_snap + 1}) "
                        f"t = {t[j]:.3g} s", fontsize=10)
    names = [f"$y_{{{c + 1}}}$" for c in comps]
    from matplotlib.ticker import MaxNLocator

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
    if legend:
        handles, labels = drawn_axes[0].get_legend_handles_labels()
        if overlay or axes is not None:
            drawn_axes[0].legend(handles, labels, loc="upper left", fontsize=7)
        else:
            _panel_legend(fig, handles, labels)
    out_axes = panels[0] if overlay else (axes if axes is not None else grid)
    if not overlay and axes is not None:
        out_axes = panels
    return TVOFPlot(fig, out_axes, art, {"snapshot_times": t[idx]})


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
    comps = tuple(range(p)) if components is None else tuple(int(c) for c in components)
    if ax is None:
        fig, axs = _new_grid(len(comps), 1, (6.4, 1.6 + 1.4 * len(comps)), sharex=True)
        axes = list(axs[:, 0])
    elif hasattr(ax, "plot"):
        axes = [ax] * len(comps)
    else:
        axes = list(np.ravel(ax))
        if len(axes) != len(comps):
            raise ValueError(f"need {len(comps)} axes (one per component), got {len(axes)}")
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
        raise ValueError(f"kind must be 'tracking' or 'formation', got {kind!r}")
    out = _error_plot(t, norms, sim, ax, log, ylabel, total, ctx.followers,
                      None if note is None else _note_math(note))
    out.data["same_as_tracking"] = note
    return out


# ----------------------------------------------------------------------------- to files
class FigureFiles(list):
    """The files :func:`save_all_figures` wrote (a list of Path) and its ``notes``.

    ``notes`` maps a figure's stem to a sentence for the reader of a report, e.g.
    ``{"formation_errors": "every C_i = I, so V_i ... equals e_i ..."}``.

    Parameters
    ----------
    *args
        As for ``list``: an optional iterable of paths.

    Examples
    --------
    >>> from pathlib import Path
    >>> files = FigureFiles([Path("out/switching.png")])
    >>> files.notes["formation_errors"] = "skipped: it equals the tracking errors"
    >>> [f.name for f in files], files.notes
    (['switching.png'], {'formation_errors': 'skipped: it equals the tracking errors'})
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.notes: dict[str, str] = {}


def _agg_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Any:
    """A Figure on its own Agg canvas: no pyplot, no global backend change."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_all_figures(scenario: Any, design: Any, simulation: Any, out_dir: str | Path,
                     formats: Sequence[str] = ("png", "pdf"), *, animation: bool = False,
                     delay_study_mode: bool | str = "auto", snapshot_times: Any = None,
                     dpi: int = 150, budget: float = 5.0,
                     animation_frames: int = 30,
                     delay_study_results: dict[str, Any] | None = None,
                     duplicate_errors: str = "note",
                     bracket_search: str | None = "quick") -> FigureFiles:
    """Write every paper figure of a scenario to ``out_dir``.

    Files (each in every format of ``formats``): ``topologies``, ``switching``,
    ``snapshots`` (p >= 2; for p = 1 ``notes["snapshots"]`` says why not), ``outputs``,
    ``observer_errors``, ``tracking_errors``,
    ``formation_errors``, ``send_instants`` (a networked simulation only:
    :func:`~tvof_control.plotting.communication.plot_send_instants`),
    ``characteristic_roots`` (needs ``design.K1``),
    ``delay_study`` (see ``delay_study_mode``); for a directed or per-link delay design
    (``design.is_network``) with a K1, ``network_roots`` (:func:`plot_network_roots` at the
    delay bounds, with the roots at the ray margin) instead of the last two;
    ``formation.gif`` when
    ``animation=True`` (p >= 2). Figures are drawn on private Agg canvases (the global
    backend is left alone) and released after saving.

    Parameters
    ----------
    scenario : Scenario or None
        Supplies the problem and presentation extras (``extras["leader_height"]``
        draws planar outputs in 3-D with the leaders at that height). None uses
        ``design.problem``.
    design : Design
    simulation : Simulation
    out_dir : str or Path
        Created if needed.
    formats : sequence of str, default ("png", "pdf")
    animation : bool, default False
        Also write ``formation.gif`` (Pillow).
    delay_study_mode : bool or "auto", default "auto"
        True: always draw the LMI delay study (jensen and wirtinger, deltas
        0 and the problem's delta); False: never; "auto": at the problem's delta,
        only the methods whose estimated cost (one certification timed, times
        20 for the bisection) fits in ``budget`` seconds.
    snapshot_times : array_like, optional
        The instants of the snapshot panels (default :func:`default_snapshot_times`);
        the hook for a ``--snapshot-times`` command-line option.
    dpi : int, default 150
        Raster resolution (PNG, GIF).
    budget : float, default 5.0
        Seconds allowed for the delay study in "auto" mode.
    animation_frames : int, default 30
        Frames of ``formation.gif``.
    delay_study_results : dict, optional
        Certified delays already computed (the format of :func:`delay_study`);
        drawn as they are instead of running ``delay_study_mode`` (the bracket is
        searched from them when they have none).
    duplicate_errors : {"note", "skip"}, default "note"
        When the formation errors equal the tracking errors (every ``C_i = I``):
        "note" draws ``formation_errors`` with a note saying so, "skip" does not write
        it. Either way the reason is in ``notes["formation_errors"]`` of the result,
        for a report to print.
    bracket_search : {"quick", "full"} or None, default "quick"
        The falsification search of the delay study's certified-vs-falsified
        bracket (:func:`plot_delay_study`); "quick" (two delay families, the
        figure's legend says so) keeps the figure's cost to seconds; None: no
        bracket.

    Returns
    -------
    FigureFiles
        A list of every file written (Path, in order), with ``notes``: figure stem ->
        why it was drawn differently or skipped.

    Raises
    ------
    ValueError
        An unknown ``duplicate_errors``, or snapshot times / components the snapshot
        figure rejects.

    Examples
    --------
    Example 2 without its scenario's extras (planar snapshots, at 0 and 5 s), no delay
    study:

    >>> import tempfile
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> d = sc.design()
    >>> sim = tv.simulate(d, 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     files = save_all_figures(None, d, sim, tmp, formats=("png",), dpi=30,
    ...                              snapshot_times=[0.0, 5.0], delay_study_mode=False,
    ...                              duplicate_errors="skip")
    >>> [f.stem for f in files]
    ['topologies', 'switching', 'snapshots', 'outputs', 'observer_errors',
     'tracking_errors', 'characteristic_roots']
    >>> print(files.notes["formation_errors"])
    the formation errors equal the tracking errors: every C_i = I, so
    V_i = x_i - E_i (zeta + h_i) = e_i
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    problem = _problem_of(scenario) if scenario is not None else _problem_of(design)
    extras = dict(getattr(scenario, "extras", {}) or {})
    height = extras.get("leader_height")
    t_final = float(np.asarray(simulation.t)[-1])
    fmts = [f.lstrip(".").lower() for f in formats]
    if duplicate_errors not in ("note", "skip"):
        raise ValueError(f'duplicate_errors must be "note" or "skip", got {duplicate_errors!r}')
    written = FigureFiles()

    def save(fig: Any, stem: str) -> None:
        for f in fmts:
            path = out / f"{stem}.{f}"
            fig.savefig(path, format=f, dpi=dpi)
            written.append(path)
        fig.clear()

    n_top = len(problem.topologies)
    fig = _agg_figure((3.2 * n_top, 3.9))
    plot_topologies(problem, axes=[fig.add_subplot(1, n_top, j + 1) for j in range(n_top)])
    save(fig, "topologies")

    fig = _agg_figure((6.4, 2.6))
    plot_switching_signal(problem.switching, t_final, ax=fig.add_subplot())
    save(fig, "switching")

    p = np.asarray(simulation.y).shape[-1]
    three_d = p >= 3 or height is not None
    if p >= 2:                       # snapshots need a plane (p = 1: see "outputs")
        times = (default_snapshot_times(simulation) if snapshot_times is None
                 else np.atleast_1d(np.asarray(snapshot_times, dtype=float)))
        rows, cols = _grid_shape(times.size)
        fig = _agg_figure((3.6 * cols + 1.5, 3.4 * rows + 0.3))
        axs = [fig.add_subplot(rows, cols, k + 1, projection="3d" if three_d else None)
               for k in range(times.size)]
        plot_snapshots(simulation, problem, times, axes=axs, legend=False,
                       leader_height=height if p == 2 else None)
        _panel_legend(fig, *axs[0].get_legend_handles_labels())
        save(fig, "snapshots")
    else:
        written.notes["snapshots"] = (
            "not drawn: the outputs are one-dimensional (p = 1), so a formation has no "
            "shape to show at an instant; outputs draws every agent's y(t) over time")

    fig = _agg_figure((6.4, 1.6 + 1.4 * p))
    plot_trajectories(simulation, ax=[fig.add_subplot(p, 1, c + 1) for c in range(p)],
                      design_or_problem=problem)
    save(fig, "outputs")

    for stem, kw in (("observer_errors", None), ("tracking_errors", {"kind": "tracking"}),
                     ("formation_errors", {"kind": "formation"})):
        if stem == "formation_errors":
            same = _formation_equals_tracking(simulation, _Context(simulation, problem))
            if same is not None:
                written.notes[stem] = same
                if duplicate_errors == "skip":
                    continue
        fig = _agg_figure((6.4, 3.4))
        if kw is None:
            plot_observer_errors(simulation, fig.add_subplot(), log=True,
                                 design_or_problem=problem)
        else:
            plot_tracking_errors(simulation, fig.add_subplot(), log=True,
                                 design_or_problem=problem, **kw)
        save(fig, stem)

    if getattr(simulation, "communication", None) is not None:     # sampled / triggered links
        n_agents = len(simulation.send_times)
        fig = _agg_figure((6.4, 3.2 + 0.28 * n_agents))
        ax_e = fig.add_subplot(2, 1, 1)
        plot_send_instants(simulation, axes=[ax_e, fig.add_subplot(2, 1, 2, sharex=ax_e)],
                           design_or_problem=problem)
        save(fig, "send_instants")

    K1 = getattr(design, "K1", None)
    if K1 is not None and (problem.directed or not problem.uniform_delay):
        # no real lambda range: the exact analysis is the network one (design.network)
        why = ("the problem is directed or has per-link delays, so the roots do not split "
               "over real Laplacian eigenvalues")
        written.notes["characteristic_roots"] = (
            f"not drawn: {why}; network_roots shows the exact network roots instead")
        written.notes["delay_study"] = (
            f"not drawn: {why}; the exact network analysis is design.network and the "
            "network certificate design.certificate")
        net = getattr(design, "network", None)
        theta = net.margin[0] if net is not None else np.nan
        fig = _agg_figure((6.0, 4.4))
        plot_network_roots(design if hasattr(type(design), "network_margin") else problem,
                           ax=fig.add_subplot(), K1=K1,
                           margin=bool(np.isfinite(theta) and theta > 0))
        save(fig, "network_roots")
    elif K1 is not None:
        S, lr, sigma = problem.S, problem.lambda_range, problem.delay.sigma
        lams = np.unique(np.round(np.concatenate([G.eigenvalues for G in problem.topologies]),
                                  10))
        fig = _agg_figure((6.0, 4.4))
        plot_characteristic_roots(S, K1, lams, sigma, ax=fig.add_subplot())
        save(fig, "characteristic_roots")

        methods: list[str] = []
        if delay_study_results is not None:
            fig = _agg_figure(DELAY_STUDY_SIZE)
            plot_delay_study(S, K1, lr, ax=fig.add_subplot(), results=delay_study_results,
                             sigma=sigma, bracket=bracket_search)
            save(fig, "delay_study")
            delay_study_mode = False
        if delay_study_mode is True:
            deltas: tuple[float, ...] = tuple(sorted({0.0, float(problem.delay.delta)}))
            methods = ["jensen", "wirtinger"]
        elif delay_study_mode == "auto":
            # One delta; a bisection to 2 % of the margin takes about 7 solves, and the
            # solves near the feasibility boundary are about 3 times slower than at sigma.
            deltas = (float(problem.delay.delta),)
            est = 20 * _estimate_study_cost(S, K1, lr, sigma, problem.delay.delta, "jensen")
            if est <= budget:
                methods.append("jensen")
                # The Wirtinger LMI is larger (about 5 to 10 times slower): time it only
                # when it may fit.
                if est + 5 * est <= budget:
                    est_w = 20 * _estimate_study_cost(S, K1, lr, sigma, problem.delay.delta,
                                                      "wirtinger")
                    if est + est_w <= budget:
                        methods.append("wirtinger")
        if methods:
            fig = _agg_figure(DELAY_STUDY_SIZE)
            plot_delay_study(S, K1, lr, deltas, methods, ax=fig.add_subplot(), tol=2e-2,
                             sigma=sigma, bracket=bracket_search)
            save(fig, "delay_study")

    if animation and p >= 2:
        from .animation import animate_formation, save_animation

        fig = _agg_figure((5.6, 4.8), layout=None)    # a layout engine per frame is slow
        ax = fig.add_subplot(projection="3d" if three_d else None)
        anim = animate_formation(simulation, problem, ax=ax, frames=animation_frames,
                                 interval=120,
                                 leader_height=height if p == 2 else None)
        path = out / "formation.gif"
        save_animation(anim, path, dpi=min(dpi, 80))
        written.append(path)
        fig.clear()
    return written

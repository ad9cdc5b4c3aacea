"""Helpers shared by the figures and the animation: the result object, colours, data access.

:mod:`.figures`, :mod:`.topology` and :mod:`.animation` import from here and never from
each other at import time, so there is no import circle between them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import control as ct
import numpy as np

from ..errors import PlotError
from ..model.naming import ProblemInfo, agent_names, default_agent_names
from ..model.naming import problem_of as _problem

__all__ = ["TVOFPlot"]

#: Colours of the roles (followers cycle through the default property cycle).
LEADER_COLOR = "#c0392b"
INFORMED_COLOR = "#e67e22"
FOLLOWER_FACE = "#2e86c1"
FOLLOWER_EDGE = "#1b4f72"
COMBINATION_COLOR = "0.15"
#: Topology switches: a dashed purple line above the grid (grid lines are solid grey), so a
#: switch on a whole tick stays visible.
SWITCH_COLOR = "#7d3c98"
SWITCH_STYLE = (0, (4.0, 2.5))
#: Lines longer than this are drawn decimated (uniform stride, end point kept).
MAX_POINTS = 4000


# ----------------------------------------------------------------------------- result
def _axes_of(artist: Any) -> Any:
    ax = getattr(artist, "axes", None)
    if ax is None and hasattr(artist, "patches"):           # BarContainer
        ax = artist.patches[0].axes if len(artist.patches) else None
    return ax


def _flatten(items: Iterable[Any]) -> Iterable[Any]:
    for a in items:
        if isinstance(a, (list, tuple)):
            yield from _flatten(a)
        else:
            yield a


def _axes_grid(axes: Any) -> np.ndarray:
    """A 2-D object array of Axes: explicit 2-D arrays kept, a flat sequence arranged by
    the subplot positions when they form a full grid, else one row."""
    if axes is None:
        return np.empty((0, 0), dtype=object)
    if hasattr(axes, "plot") or hasattr(axes, "get_figure"):
        arr = np.empty((1, 1), dtype=object)
        arr[0, 0] = axes
        return arr
    if isinstance(axes, np.ndarray) and axes.ndim == 2:
        return axes.astype(object)
    flat: list[Any] = []
    for a in _flatten(list(np.ravel(np.asarray(axes, dtype=object)))):
        if not any(a is b for b in flat):
            flat.append(a)
    pos = []
    for a in flat:
        spec = a.get_subplotspec() if hasattr(a, "get_subplotspec") else None
        if spec is None:
            pos = []
            break
        pos.append((spec.rowspan.start, spec.colspan.start, id(spec.get_gridspec())))
    if pos and len({p[2] for p in pos}) == 1 and len(set(pos)) == len(pos):
        rows = sorted({p[0] for p in pos})
        cols = sorted({p[1] for p in pos})
        if len(rows) * len(cols) == len(flat):
            arr = np.empty((len(rows), len(cols)), dtype=object)
            for a, (r, c, _) in zip(flat, pos, strict=True):
                arr[rows.index(r), cols.index(c)] = a
            return arr
    arr = np.empty((1, len(flat)), dtype=object)
    for k, a in enumerate(flat):
        arr[0, k] = a
    return arr


class TVOFPlot(ct.ControlPlot):
    """What a plotting function drew, in the shape of python-control's ``ControlPlot``.

    Every plotting function of :mod:`tvof_control.plotting` returns one. As with a
    ``ControlPlot``, ``figure``, the 2-D array ``axes``, the per-axes ``lines`` and the
    ``legend`` let a user restyle what was drawn; ``artists`` groups the same artists
    by role and ``data`` holds numbers computed on the way.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
    axes : Axes, sequence of Axes or 2-D array of Axes
        A flat sequence is arranged by its subplot grid (one row if it is not a grid).
    artists : dict of str to list, optional
    data : dict, optional
    lines : ndarray of list, optional
        Default: per axes, the artists of ``artists`` drawn in it (text excluded).
    legend : Legend or ndarray, optional
        Default: found on the axes and the figure.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (rows, cols)
        The axes drawn into (python-control convention: always 2-D).
    lines : ndarray of list, shape of ``axes``
        ``lines[r, c]``: the data artists (Line2D, collections, patches, bar
        containers) drawn in ``axes[r, c]``, in drawing order of their roles.
    legend : matplotlib.legend.Legend, ndarray or None
        The legend when there is one (on an axes or the figure), an array shaped like
        ``axes`` (None where an axes has none) when there are several, else None.
    artists : dict of str to list
        The artists by role, e.g. ``"followers"`` (one entry per follower),
        ``"leaders"``, ``"combination"``, ``"switches"``; ``plot["followers"]`` is
        ``plot.artists["followers"]``.
    data : dict
        Numbers computed on the way (roots, certified delays, snapshot times ...).

    Notes
    -----
    ``isinstance(plot, control.ControlPlot)`` holds, and ``plot.set_plot_title(...)``
    sets the figure title as in python-control (without its ``tight_layout``).
    Indexing with a string gives the artists of a role; other indices index ``lines``.
    ``plot.ax`` is the first axes (``axes[0, 0]``).

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> import control as ct
    >>> fig, axs = plt.subplots(2, 1)
    >>> (a,) = axs[0].plot([0, 1], [0, 1], label="follower 1")
    >>> (b,) = axs[1].plot([0, 1], [1, 0], label="follower 2")
    >>> legend = axs[0].legend()
    >>> plot = TVOFPlot(fig, list(axs), {"followers": [a, b]}, {"norms": [1.0, 0.5]})
    >>> plot, isinstance(plot, ct.ControlPlot), plot.axes.shape
    (<TVOFPlot axes 2x1; followers: 2>, True, (2, 1))
    >>> plot["followers"][1] is b, plot.lines[1, 0] == [b], plot.legend is legend
    (True, True, True)
    >>> plot.set_plot_title("two panels").get_text()
    'two panels'
    """

    def __init__(self, figure: Any, axes: Any, artists: dict[str, list[Any]] | None = None,
                 data: dict[str, Any] | None = None, *, lines: Any = None,
                 legend: Any = None) -> None:
        self.figure = figure
        self.axes = _axes_grid(axes)
        self.artists = dict(artists or {})
        self.data = dict(data or {})
        self.lines = lines if lines is not None else self._collect_lines()
        self.legend = legend if legend is not None else self._find_legend()

    def _collect_lines(self) -> np.ndarray:
        from matplotlib.text import Text

        out = np.empty(self.axes.shape, dtype=object)
        index = {id(a): rc for rc, a in np.ndenumerate(self.axes)}
        for rc in np.ndindex(self.axes.shape):
            out[rc] = []
        for art in _flatten(self.artists.values()):
            if isinstance(art, Text):
                continue
            rc = index.get(id(_axes_of(art)))
            if rc is not None and not any(art is b for b in out[rc]):
                out[rc].append(art)
        return out

    def _find_legend(self) -> Any:
        per_axes = np.empty(self.axes.shape, dtype=object)
        for rc, a in np.ndenumerate(self.axes):
            per_axes[rc] = a.get_legend() if a is not None else None
        found = [lg for lg in per_axes.flat if lg is not None]
        fig_legends = list(getattr(self.figure, "legends", []) or [])
        if not found and len(fig_legends) == 1:
            return fig_legends[0]
        if len(found) == 1 and not fig_legends:
            return found[0]
        return per_axes if found else None

    def set_plot_title(self, title: str, frame: str = "axes") -> Any:
        """Set the figure's title (``suptitle``).

        Unlike python-control's version this does not call ``tight_layout``: the
        figures of this package use matplotlib's constrained layout, which places the
        title itself.

        Parameters
        ----------
        title : str
        frame : str, default "axes"
            Accepted for compatibility with python-control and ignored.

        Returns
        -------
        matplotlib.text.Text
            The figure's title.
        """
        del frame
        return self.figure.suptitle(title)

    @property
    def ax(self) -> Any:
        """The first axes, ``axes[0, 0]`` (the only one of a single-panel plot)."""
        return self.axes.flat[0] if self.axes.size else None

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, str):
            return self.artists[key]
        return self.lines[key]

    def __iter__(self) -> Any:
        return iter(self.lines.flat)

    def __len__(self) -> int:
        return int(self.lines.size)

    def __repr__(self) -> str:
        roles = ", ".join(f"{k}: {len(v)}" for k, v in self.artists.items() if v)
        return f"<TVOFPlot axes {self.axes.shape[0]}x{self.axes.shape[1]}; {roles}>"


# ----------------------------------------------------------------------------- inputs
def _problem_of(obj: Any) -> Any:
    """The TVOFProblem behind a Scenario, a Design or a problem (None stays None)."""
    return None if obj is None else _problem(obj)


class _Context:
    """Names and matrices for drawing a simulation: from the problem (or a ProblemInfo)
    when given, else from the simulation's ``problem_info``, else the paper's numbering
    only (and then no beta or U)."""

    def __init__(self, sim: Any, design_or_problem: Any = None) -> None:
        info = getattr(sim, "problem_info", None) if sim is not None else None
        if isinstance(design_or_problem, ProblemInfo):
            problem, info = None, design_or_problem
        else:
            problem = _problem_of(design_or_problem)
        if problem is not None:
            info = ProblemInfo.from_problem(problem)
        self.problem = problem
        self.info: ProblemInfo | None = info
        if info is not None:
            self.followers, self.leaders = agent_names(info)
        else:
            N = int(np.shape(sim.y)[1])
            M = int(np.shape(sim.z)[1]) if getattr(sim, "z", None) is not None else 0
            self.followers, self.leaders = default_agent_names(N, M)

    def beta(self) -> np.ndarray:
        if self.info is None:
            raise PlotError("the leaders' convex combination needs beta: pass the problem "
                             "(design_or_problem=...) or a simulation with problem_info")
        return np.asarray(self.info.beta, dtype=float)

    def leader_outputs(self, sim: Any) -> np.ndarray:
        """y_k(t) = U z_k(t), shape (T, M, p)."""
        lo = getattr(sim, "leader_outputs", None)
        if lo is not None:
            return np.asarray(lo, dtype=float)
        if self.info is None:
            raise PlotError("the leaders' outputs need U: pass the problem "
                             "(design_or_problem=...)")
        return np.asarray(sim.z, dtype=float) @ np.asarray(self.info.U, dtype=float).T

    def combination(self, sim: Any) -> np.ndarray:
        """sum_k beta_k y_k(t), shape (T, p)."""
        return np.einsum("k,tkp->tp", self.beta(), self.leader_outputs(sim))


# ----------------------------------------------------------------------------- axes
def _new_axes(projection: str | None = None, figsize: tuple[float, float] = (6.4, 4.2)) -> Any:
    # pyplot only when the caller gave no axes (interactive use); it is loaded by
    # python-control anyway. save_all_figures never comes here.
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize, layout="constrained")
    return fig.add_subplot(1, 1, 1, projection=projection)


def _new_grid(nrows: int, ncols: int, figsize: tuple[float, float],
              projection: str | None = None, **kw: Any) -> tuple[Any, np.ndarray]:
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize, layout="constrained")
    axs = fig.subplots(nrows, ncols, squeeze=False,
                       subplot_kw={"projection": projection} if projection else None, **kw)
    return fig, axs


def _is_3d(ax: Any) -> bool:
    return getattr(ax, "name", "") == "3d"


def _stride(T: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of at most ``max_points`` samples out of T, first and last kept."""
    if T <= max_points:
        return np.arange(T)
    return np.unique(np.linspace(0, T - 1, max_points).round().astype(int))


def _switch_instants(sim: Any) -> np.ndarray:
    """Times at which the active topology changes, from ``sim.topology``."""
    top = np.asarray(getattr(sim, "topology", np.zeros(0)))
    t = np.asarray(sim.t, dtype=float)
    if top.size < 2:
        return np.zeros(0)
    change = np.flatnonzero(np.diff(top) != 0) + 1
    return t[change]


def _mark_switches(ax: Any, times: np.ndarray) -> list[Any]:
    """Dashed vertical lines at the switching instants (the first one labelled), drawn above
    the grid lines and below the data (zorder 1.8; the grid has 1.5 with the default
    ``axes.axisbelow = "line"``, lines 2)."""
    return [ax.axvline(s, color=SWITCH_COLOR, lw=1.0, ls=SWITCH_STYLE, alpha=0.8, zorder=1.8,
                       label="topology switch" if k == 0 else None)
            for k, s in enumerate(times)]


def _time_indices(t: np.ndarray, times: Any) -> np.ndarray:
    """Indices of the samples nearest to ``times``."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    j = np.clip(np.searchsorted(t, times), 1, max(t.size - 1, 1))
    left = np.abs(t[j - 1] - times) <= np.abs(t[np.minimum(j, t.size - 1)] - times)
    return np.where(left, j - 1, np.minimum(j, t.size - 1)).astype(int)


def _follower_color(i: int) -> str:
    return f"C{i % 10}"


def _snapshot_mode(p: int, leader_height: float | None,
                   components: Sequence[int] | None) -> tuple[tuple[int, ...], bool]:
    """(components drawn, whether the axes are 3-D)."""
    if components is None:
        components = (0, 1, 2) if p >= 3 else tuple(range(min(p, 2)))
    comps = tuple(int(c) for c in components)
    if any(c < 0 or c >= p for c in comps):
        raise PlotError(f"components {comps} out of range for p = {p}")
    if len(comps) not in (2, 3):
        raise PlotError("plot_snapshots draws two or three output components")
    if len(comps) == 3 and leader_height is not None:
        raise PlotError("leader_height is for planar outputs (two components)")
    return comps, len(comps) == 3 or leader_height is not None


def _pts(Y: np.ndarray, comps: tuple[int, ...], height: float | None) -> list[np.ndarray]:
    """Coordinates to draw from (..., p) outputs: 2 or 3 arrays."""
    cs = [Y[..., c] for c in comps]
    if height is not None:
        cs.append(np.full(Y.shape[:-1], float(height)))
    return cs

"""Pictures of design studies: stability charts, sweeps with bands, Monte Carlo distributions.

Each function takes a study result (:class:`xarray.Dataset` from
:meth:`tvof_control.Study.run` or :func:`tvof_control.studies.open_study`),
draws into ``ax=`` (or a new figure), never calls ``plt.show()``, and returns a
:class:`StudyPlot` -- ``figure``, a 2-D array of ``axes``, ``lines`` and
``legend`` as python-control's ``ControlPlot`` has them, plus the artists by
role and the numbers drawn.

Only points whose status is ``"ok"`` enter a picture; the others are counted
(``data["n_excluded"]``) and, in a stability chart, drawn grey.

=============================  ===============================================
function                       picture
=============================  ===============================================
:func:`plot_stability_chart`   heat map of a metric over two parameters, with
                               the exact (delay margin = sigma) and certified
                               (certified sigma = sigma) boundaries as contours
:func:`plot_study`             a metric against one parameter: median over
                               seeds with a quantile band
:func:`plot_monte_carlo`       histogram or empirical CDF of a metric over
                               seeds (and every other dimension)
=============================  ===============================================
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import StudyError
from ._labels import parameter_label

__all__ = ["StudyPlot", "plot_chart", "plot_monte_carlo", "plot_stability_chart",
           "plot_study"]

EXACT_COLOR = "white"
CERTIFIED_COLOR = "#e67e22"
FAILED_COLOR = "0.78"
OVER_COLOR = "black"
#: The exact boundary is a wide white line with a dark rim, the certified one a narrower
#: dashed orange line drawn over it: where they coincide both stay visible.
LINE_WIDTH = {"exact": 3.0, "certified": 1.6}
LINE_ZORDER = {"exact": 2.5, "certified": 2.6}
#: Gap between the axes and a legend below them (in font sizes): clears the x label.
LEGEND_PAD = 4.2


@dataclass
class StudyPlot:
    """What a study plotting function drew (shaped like python-control's ``ControlPlot``).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (1, 1)
    lines : ndarray of list, shape (1, 1)
        The lines drawn in each axes (contour lines of the boundaries, the
        median lines, the CDF steps).
    legend : ndarray of Legend or None, shape (1, 1)
    artists : dict of str to list
        By role: ``"mesh"``, ``"colorbar"``, ``"exact"``, ``"certified"``,
        ``"bands"``, ``"bars"`` ...
    data : dict
        The numbers drawn (reduced values, coordinates, quantiles, counts).

    Examples
    --------
    Returned by :func:`plot_stability_chart`, :func:`plot_study` and
    :func:`plot_monte_carlo`; the artists are also reachable by role:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import xarray as xr
    >>> ds = xr.Dataset({"err": (("pole", "seed"), [[1.0, 1.2], [0.5, 0.7]])},
    ...                 coords={"pole": [-1.0, -2.0], "seed": [0, 1]})
    >>> out = plot_study(ds, "err", "pole")
    >>> out.axes.shape, out.axes[0, 0].get_xlabel(), out["lines"] == out.artists["lines"]
    ((1, 1), 'pole', True)
    >>> out.data["center"]                          # the median over seeds
    array([[1.1, 0.6]])
    """

    figure: Any
    axes: np.ndarray
    lines: np.ndarray
    legend: np.ndarray
    artists: dict[str, list[Any]] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> list[Any]:
        return self.artists[key]


def _study_error(msg: str) -> Exception:
    return StudyError(msg)


def _new_axes(ax: Any, figsize: tuple[float, float] = (6.4, 4.6)) -> Any:
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig.add_subplot(1, 1, 1)


def _wrap(ax: Any, lines: list[Any], legend: Any, artists: dict[str, list[Any]],
          data: dict[str, Any]) -> StudyPlot:
    axes = np.empty((1, 1), dtype=object)
    axes[0, 0] = ax
    ln = np.empty((1, 1), dtype=object)
    ln[0, 0] = lines
    lg = np.empty((1, 1), dtype=object)
    lg[0, 0] = legend
    return StudyPlot(ax.figure, axes, ln, lg, artists, data)


def _masked(ds: Any, metric: str) -> Any:
    """``ds[metric]`` with every point whose status is not ok set to NaN."""
    if metric not in ds.data_vars:
        raise _study_error(f"{metric!r} is not a variable of the dataset (variables: "
                           f"{', '.join(v for v in ds.data_vars)})")
    da = ds[metric]
    if "status" in ds:
        da = da.where(ds["status"] == "ok")
    return da.astype(float)


def _keep_dims(da: Any, keep: Sequence[str], metric: str) -> Any:
    extra = [d for d in da.dims if d not in keep]
    big = [d for d in extra if da.sizes[d] > 1]
    if big:
        raise _study_error(f"{metric}: dimension(s) {big} have more than one value; select one "
                           f"first, e.g. ds.sel({{{big[0]!r}: ...}}) or ds.isel({big[0]}=0)")
    return da.squeeze([d for d in extra], drop=True) if extra else da


def _reduce(da: Any, how: str, dim: str = "seed") -> Any:
    if dim not in da.dims:
        return da
    funcs = {"median": np.nanmedian, "mean": np.nanmean, "max": np.nanmax, "min": np.nanmin}
    if how not in funcs:
        raise _study_error(f"reduce must be one of {sorted(funcs)}, got {how!r}")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # all-NaN slices stay NaN
        return da.reduce(funcs[how], dim=dim)


def _axis_values(ds: Any, dim: str) -> tuple[np.ndarray, list[str] | None]:
    """Numeric positions of a dimension and tick labels if it is categorical."""
    vals = np.asarray(ds[dim].values)
    if vals.dtype.kind in "iufb":
        return vals.astype(float), None
    return np.arange(vals.size, dtype=float), [str(v) for v in vals]


def _edges(c: np.ndarray) -> np.ndarray:
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _to_edges(xv: np.ndarray, yv: np.ndarray, B: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell-centre values (len(y), len(x)) extended to the cell edges of the chart.

    A row and a column are added on each side, at the outer cell edges (:func:`_edges`),
    by linear extrapolation from the two outermost centres (a constant with one centre):
    the contour then runs across the outer half cells to the border instead of stopping
    at the outer centres.
    """
    def pad(c: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e = _edges(c)
        if c.size >= 2:
            lo = V[:, :1] + (V[:, :1] - V[:, 1:2]) * (c[0] - e[0]) / (c[1] - c[0])
            hi = V[:, -1:] + (V[:, -1:] - V[:, -2:-1]) * (e[-1] - c[-1]) / (c[-1] - c[-2])
        else:
            lo, hi = V[:, :1], V[:, -1:]
        return np.concatenate([[e[0]], c, [e[-1]]]), np.hstack([lo, V, hi])

    xe, Bx = pad(np.asarray(xv, dtype=float), B)
    ye, Bxy = pad(np.asarray(yv, dtype=float), Bx.T)
    return xe, ye, Bxy.T


def _label(ds: Any, metric: str) -> str:
    units = ds[metric].attrs.get("units", "")
    return f"{metric} [{units}]" if units else metric


def _auto_log(vals: np.ndarray) -> bool:
    fin = vals[np.isfinite(vals)]
    return bool(fin.size and np.all(fin > 0) and fin.max() / fin.min() > 1e3)


def _stability_norm(Z: np.ndarray, use_log: bool) -> tuple[Any, float]:
    """(colour norm, its vmax) of the stability chart's finite values."""
    import matplotlib.colors as mcolors

    fin = Z[np.isfinite(Z)]
    if not fin.size:
        return mcolors.Normalize(0.0, 1.0), 1.0
    lo, hi = (float(fin.min()), float(fin.max()))
    if use_log:
        pos = fin[fin > 0]
        lo = float(pos.min()) if pos.size else 1e-300
        norm: Any = mcolors.LogNorm(vmin=lo, vmax=max(hi, lo * (1 + 1e-12)))
    else:
        norm = mcolors.Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)
    return norm, norm.vmax


def _stability_boundary(ds: Any, ax: Any, grid: tuple[str, str, np.ndarray, np.ndarray],
                        reduce: str, var: str, level: float,
                        style: tuple[str, str, str, str],
                        out: tuple[dict[str, list[Any]], list[Any], list[Any]]) -> bool:
    """Draw the ``level`` contour of ``var`` (minus sigma for the margins) when it crosses
    the chart; (colour, line style, label, role); appends to (artists, lines, handles)."""
    import matplotlib.patheffects as patheffects
    from matplotlib.lines import Line2D

    x, y, xv, yv = grid
    color, ls, label, role = style
    art, lines, handles = out
    sub = _keep_dims(_masked(ds, var), (x, y, "seed"), var)
    B = np.asarray(_reduce(sub, reduce).transpose(y, x).values, dtype=float)
    if level == 0.0 and var != "certified":
        bound = _keep_dims(_masked(ds, "delay_bound"), (x, y, "seed"), "delay_bound")
        B = B - np.asarray(_reduce(bound, reduce).transpose(y, x).values, dtype=float)
    Bf = np.where(np.isposinf(B), np.nanmax(np.abs(B[np.isfinite(B)]), initial=1.0), B)
    ok = np.isfinite(Bf)
    crossed = bool(ok.any() and np.nanmin(Bf - level) < 0 < np.nanmax(Bf - level))
    if crossed:
        # the contour of the values extended linearly from the outer cell centres to
        # the cell edges, so that the line reaches the chart's border
        xe, ye, Be = _to_edges(xv, yv, Bf)
        cs = ax.contour(xe, ye, np.ma.masked_invalid(Be), levels=[level], colors=color,
                        linestyles=ls, linewidths=LINE_WIDTH[role], zorder=LINE_ZORDER[role])
        if role == "exact":          # a dark rim: visible under the dashed certified line
            cs.set(path_effects=[patheffects.Stroke(linewidth=LINE_WIDTH[role] + 1.6,
                                                    foreground="0.1"),
                                 patheffects.Normal()])
        art[role].append(cs)
        lines.append(cs)
        handles.append(Line2D([], [], color=color, ls=ls, lw=LINE_WIDTH[role], label=label,
                              path_effects=cs.get_path_effects()))
    return crossed


def plot_stability_chart(ds: Any, metric: str, x: str, y: str, *, ax: Any = None,
                         reduce: str = "median", log: bool | None = None,
                         cmap: str = "viridis", exact: bool | None = None,
                         certified: bool | None = None, colorbar: bool = True) -> StudyPlot:
    """Heat map of a metric over two study parameters with the stability boundaries.

    The metric is reduced over ``seed`` (``reduce``) at every (x, y). The exact
    boundary is the zero contour of ``delay_margin - delay_bound`` (solid,
    white): on its small-sigma side the observer error family is stable for
    every constant delay up to the declared bound. The certified boundary is
    the zero contour of ``certified_sigma - delay_bound`` (or the 0.5 contour
    of ``certified``), dashed: where the LMI certificate holds. Both are contours
    of the values interpolated linearly between the cell centres and extended
    linearly over the outer half cells, so they reach the chart's border; where
    they coincide, the certified line (narrow, dashed, on top) stays visible over
    the exact one (wide, with a dark rim). Cells without an ok point are grey;
    infinite values (e.g. a settling time beyond the horizon) are black. The
    legend sits below the axes, off the cells; the axis labels are the
    parameters in words with units (``"delay.tau"`` -> ``"delay tau [s]"``; a
    coordinate's ``long_name`` / ``units`` attributes override them).

    Parameters
    ----------
    ds : xarray.Dataset
        A study result; other dimensions than x, y and seed must have one value.
    metric : str
        The variable to colour by.
    x, y : str
        Dimensions on the horizontal and vertical axes.
    ax : matplotlib Axes, optional
    reduce : {"median", "mean", "max", "min"}
    log : bool, optional
        Logarithmic colour scale (default: when positive values span > 3 decades).
    cmap : str
    exact, certified : bool, optional
        Draw the boundary (default: when the dataset has its variables; True
        requires them).
    colorbar : bool

    Returns
    -------
    StudyPlot
        ``artists``: ``mesh``, ``colorbar``, ``exact``, ``certified``;
        ``data``: ``values`` (len(y), len(x)), ``x``, ``y``, ``exact_crossed``,
        ``certified_crossed``, ``n_excluded``.

    Raises
    ------
    StudyError
        Unknown variables or dimensions, or extra dimensions with several values.

    Examples
    --------
    A study result over a constant delay tau and a gain k for ``x' = -k x(t - tau)``,
    whose exact delay margin is ``pi / (2 k)``; colour: tau / margin. The exact
    boundary (margin = sigma) crosses the chart:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import xarray as xr
    >>> tau, k = np.array([0.2, 0.6, 1.0, 1.4]), np.array([1.0, 2.0])
    >>> grid = (("tau", "k", "seed"), np.ones((4, 2, 1)))
    >>> ds = xr.Dataset({"ones": grid}, coords={"tau": tau, "k": k, "seed": [0]})
    >>> ds["delay_margin"] = ds["ones"] * np.pi / (2 * ds["k"])
    >>> ds["delay_bound"] = ds["ones"] * ds["tau"]
    >>> ds["ratio"] = ds["delay_bound"] / ds["delay_margin"]
    >>> out = plot_stability_chart(ds, "ratio", x="tau", y="k")
    >>> out.data["values"].round(3)                 # (len(k), len(tau))
    array([[0.127, 0.382, 0.637, 0.891],
           [0.255, 0.764, 1.273, 1.783]])
    >>> out.data["exact_crossed"], sorted(out.artists), out.axes[0, 0].get_title()
    (True, ['certified', 'colorbar', 'exact', 'mesh'], 'ratio over tau x k')
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    for d in (x, y):
        if d not in ds.dims:
            raise _study_error(f"{d!r} is not a dimension of the dataset (dims: "
                               f"{', '.join(map(str, ds.dims))})")
    if x == y:
        raise _study_error("x and y must be different dimensions")
    da = _keep_dims(_masked(ds, metric), (x, y, "seed"), metric)
    Z = np.asarray(_reduce(da, reduce).transpose(y, x).values, dtype=float)
    xv, xlab = _axis_values(ds, x)
    yv, ylab = _axis_values(ds, y)
    ax = _new_axes(ax)
    use_log = _auto_log(Z) if log is None else bool(log)
    cm = plt.get_cmap(cmap).with_extremes(bad=FAILED_COLOR, over=OVER_COLOR)
    norm, vmax = _stability_norm(Z, use_log)
    C = np.where(np.isposinf(Z), vmax * 10 if vmax > 0 else vmax + 1, Z)
    C = np.ma.masked_invalid(C)
    mesh = ax.pcolormesh(_edges(xv), _edges(yv), C, cmap=cm, norm=norm, shading="flat")
    art: dict[str, list[Any]] = {"mesh": [mesh], "colorbar": [], "exact": [], "certified": []}
    if colorbar:
        cb = ax.figure.colorbar(mesh, ax=ax, label=_label(ds, metric) + (
            f", {reduce} over seeds" if "seed" in ds.dims and ds.sizes["seed"] > 1 else ""),
            extend="max" if np.isposinf(Z).any() else "neither")
        art["colorbar"].append(cb)
    handles: list[Any] = []
    lines: list[Any] = []
    data: dict[str, Any] = {"values": Z, "x": xv, "y": yv, "exact_crossed": False,
                            "certified_crossed": False}

    def boundary(var: str, level: float, color: str, style: str, label: str,
                 role: str) -> bool:
        return _stability_boundary(ds, ax, (x, y, xv, yv), reduce, var, level,
                                   (color, style, label, role), (art, lines, handles))

    def want(flag: bool | None, needed: Sequence[str], what: str) -> bool:
        have = all(v in ds.data_vars for v in needed)
        if flag and not have:
            raise _study_error(f"the {what} boundary needs the variables {list(needed)} in the "
                               "dataset (request those metrics)")
        return bool(have if flag is None else flag)

    if want(exact, ("delay_margin", "delay_bound"), "exact"):
        data["exact_crossed"] = boundary("delay_margin", 0.0, EXACT_COLOR, "-",
                                         "exact: delay margin = sigma", "exact")
    if certified is None or certified:
        if "certified_sigma" in ds.data_vars and "delay_bound" in ds.data_vars:
            data["certified_crossed"] = boundary("certified_sigma", 0.0, CERTIFIED_COLOR, "--",
                                                 "certified: LMI sigma = sigma", "certified")
        elif "certified" in ds.data_vars:
            data["certified_crossed"] = boundary("certified", 0.5, CERTIFIED_COLOR, "--",
                                                 "certified at (sigma, delta)", "certified")
        elif certified:
            raise _study_error("the certified boundary needs 'certified_sigma' and "
                               "'delay_bound', or 'certified', in the dataset")
    n_bad = int(np.isnan(Z).sum())
    if n_bad:
        handles.append(Patch(facecolor=FAILED_COLOR, label="no ok point"))
    if np.isposinf(Z).any():
        handles.append(Patch(facecolor=OVER_COLOR, label="inf"))
    ok_all = ds["status"] == "ok" if "status" in ds else None
    data["n_excluded"] = int((~ok_all).sum()) if ok_all is not None else 0
    # the legend below the axes (under the x label): never over the cells
    leg = ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                    borderaxespad=LEGEND_PAD, ncols=min(len(handles), 2), fontsize="small",
                    frameon=False) if handles else None
    ax.set_xlabel(parameter_label(x, ds[x].attrs))
    ax.set_ylabel(parameter_label(y, ds[y].attrs))
    for setter, vals, labs in ((ax.set_xticks, xv, xlab), (ax.set_yticks, yv, ylab)):
        if labs is not None:
            setter(vals, labs)
        elif vals.size <= 12:            # ticks at the grid values: where the points are
            setter(vals, [f"{v:g}" for v in vals])
    ax.set_title(f"{metric} over {x} x {y}")
    return _wrap(ax, lines, leg, art, data)


def plot_study(ds: Any, metric: str, x: str, *, ax: Any = None, hue: str | None = None,
               quantiles: tuple[float, float] = (0.1, 0.9), reduce: str = "median",
               log: bool | None = None, marker: str = "o") -> StudyPlot:
    """A metric against one study parameter: a line over seeds with a quantile band.

    Parameters
    ----------
    ds : xarray.Dataset
    metric : str
    x : str
        The dimension on the horizontal axis.
    ax : matplotlib Axes, optional
    hue : str, optional
        A second dimension: one line per value.
    quantiles : (float, float), default (0.1, 0.9)
        The band over seeds (drawn when there are several seeds).
    reduce : {"median", "mean", "max", "min"}
        The line.
    log : bool, optional
        Logarithmic y axis (default: when positive values span > 3 decades).
    marker : str

    Returns
    -------
    StudyPlot
        ``artists``: ``lines``, ``bands``; ``data``: ``x``, ``center``
        (n_hue, len(x)), ``lower``, ``upper``, ``n_excluded``.

    Raises
    ------
    StudyError
        Unknown variables or dimensions, bad quantiles, extra dimensions with
        several values.

    Examples
    --------
    Three poles, twenty seeds; the failed point is left out and counted:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import xarray as xr
    >>> err = np.exp(-np.array([0.5, 1.0, 2.0]))[:, None] * np.linspace(0.9, 1.1, 20)
    >>> status = np.full((3, 20), "ok", dtype=object); status[2, 0] = "failed"
    >>> ds = xr.Dataset({"err": (("pole", "seed"), err), "status": (("pole", "seed"), status)},
    ...                 coords={"pole": [-0.5, -1.0, -2.0], "seed": np.arange(20)})
    >>> out = plot_study(ds, "err", "pole", quantiles=(0.1, 0.9))
    >>> out.data["center"].round(3), out.data["lower"].round(3), out.data["n_excluded"]
    (array([[0.607, 0.368, 0.136]]), array([[0.558, 0.338, 0.126]]), 1)
    """
    if x not in ds.dims or (hue is not None and hue not in ds.dims):
        raise _study_error(f"{x!r}{'' if hue is None else ' or ' + repr(hue)} is not a dimension "
                           f"of the dataset (dims: {', '.join(map(str, ds.dims))})")
    q0, q1 = (float(v) for v in quantiles)
    if not 0 <= q0 < q1 <= 1:
        raise _study_error(f"quantiles must satisfy 0 <= lo < hi <= 1, got {quantiles}")
    keep = (x, "seed") if hue is None else (x, hue, "seed")
    da = _keep_dims(_masked(ds, metric), keep, metric)
    if hue is None:
        da = da.expand_dims("__hue")
        hue_dim, hue_vals = "__hue", [None]
    else:
        hue_dim, hue_vals = hue, list(ds[hue].values)
    xv, xlab = _axis_values(ds, x)
    ax = _new_axes(ax)
    center = np.asarray(_reduce(da, reduce).transpose(hue_dim, x).values, dtype=float)
    several = "seed" in da.dims and da.sizes["seed"] > 1
    lower = upper = None
    if several:
        import warnings

        arr = np.asarray(da.transpose(hue_dim, x, "seed").values, dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lower = np.nanquantile(arr, q0, axis=-1)
            upper = np.nanquantile(arr, q1, axis=-1)
    art: dict[str, list[Any]] = {"lines": [], "bands": []}
    for k, hv in enumerate(hue_vals):
        color = f"C{k % 10}"
        label = None if hv is None else f"{hue} = {hv:g}" if isinstance(
            hv, (float, np.floating)) else f"{hue} = {hv}"
        (ln,) = ax.plot(xv, center[k], marker=marker, color=color, label=label)
        art["lines"].append(ln)
        if several:
            band = ax.fill_between(xv, lower[k], upper[k], color=color, alpha=0.22, lw=0)
            art["bands"].append(band)
    use_log = _auto_log(center) if log is None else bool(log)
    if use_log:
        ax.set_yscale("log")
    ax.set_xlabel(parameter_label(x, ds[x].attrs))
    ax.set_ylabel(_label(ds, metric))
    if xlab is not None:
        ax.set_xticks(xv, xlab)
    title = f"{metric} vs {x}"
    if several:
        title += f" ({reduce}, {int(100 * q0)}-{int(100 * q1)}% band over "
        title += f"{da.sizes['seed']} seeds)"
    ax.set_title(title, fontsize="medium")
    leg = ax.legend(fontsize="small") if hue is not None else None
    data = {"x": xv, "center": center, "lower": lower, "upper": upper,
            "n_excluded": int((ds["status"] != "ok").sum()) if "status" in ds else 0}
    return _wrap(ax, art["lines"], leg, art, data)


def plot_monte_carlo(ds: Any, metric: str, *, kind: str = "hist", ax: Any = None,
                     by: str | None = None, bins: Any = "auto",
                     log: bool | None = None) -> StudyPlot:
    """Distribution of a metric over the points of a study (e.g. over seeds).

    Every ok point counts once (all dimensions flattened, or grouped by the
    dimension ``by``). Infinite values (a settling time beyond the horizon) are
    not drawn; they are counted in the legend and the ECDF stops below 1 by
    their share.

    Parameters
    ----------
    ds : xarray.Dataset
    metric : str
    kind : {"hist", "ecdf"}
        Histogram or empirical cumulative distribution function.
    ax : matplotlib Axes, optional
    by : str, optional
        A dimension: one distribution per value.
    bins : int, sequence or str, default "auto"
        Histogram bins (numpy's rules), shared by all groups.
    log : bool, optional
        Logarithmic x axis (default: when positive values span > 3 decades);
        the histogram bins are then spaced logarithmically.

    Returns
    -------
    StudyPlot
        ``artists``: ``bars`` (hist) or ``steps`` (ecdf); ``data["groups"]``: per
        group ``n`` (ok points), ``n_inf``, ``quantiles`` (5, 25, 50, 75, 95 %)
        and, for a histogram, ``counts`` and ``edges``.

    Raises
    ------
    StudyError
        Unknown kind, variable or dimension, or a metric that is an array.

    Examples
    --------
    A settling time over 100 seeds, five of which never settled (inf):

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import xarray as xr
    >>> ts = np.linspace(1.0, 3.0, 100); ts[:5] = np.inf
    >>> ds = xr.Dataset({"settling_time": (("seed",), ts)}, coords={"seed": np.arange(100)})
    >>> out = plot_monte_carlo(ds, "settling_time", bins=4)
    >>> g = out.data["groups"]["settling_time"]
    >>> g["n"], g["n_inf"], g["counts"].tolist(), round(g["quantiles"][50], 3)
    (100, 5, [24.0, 23.0, 24.0, 24.0], 2.051)
    >>> ecdf = plot_monte_carlo(ds, "settling_time", kind="ecdf")
    >>> sorted(ecdf.artists)
    ['bars', 'steps']
    """
    if kind not in ("hist", "ecdf"):
        raise _study_error(f'kind must be "hist" or "ecdf", got {kind!r}')
    if by is not None and by not in ds.dims:
        raise _study_error(f"{by!r} is not a dimension of the dataset")
    da = _masked(ds, metric)
    extra = [d for d in da.dims if d not in ds["status"].dims] if "status" in ds else []
    if extra:
        raise _study_error(f"{metric} is an array over {extra}; plot_monte_carlo needs a scalar "
                           "metric")
    groups: list[tuple[str | None, np.ndarray]] = []
    if by is None:
        groups.append((None, np.asarray(da.values, dtype=float).ravel()))
    else:
        for v in ds[by].values:
            lab = f"{by} = {v:g}" if isinstance(v, (float, np.floating)) else f"{by} = {v}"
            groups.append((lab, np.asarray(da.sel({by: v}).values, dtype=float).ravel()))
    allv = np.concatenate([g[1] for g in groups])
    fin_all = allv[np.isfinite(allv)]
    if fin_all.size == 0:
        raise _study_error(f"{metric}: no finite value among the ok points")
    use_log = _auto_log(fin_all) if log is None else bool(log)
    ax = _new_axes(ax)
    if kind == "hist":
        if use_log:
            edges = np.geomspace(fin_all[fin_all > 0].min(), fin_all.max(),
                                 (bins if isinstance(bins, int) else 20) + 1)
        else:
            edges = np.histogram_bin_edges(fin_all, bins=bins)
    art: dict[str, list[Any]] = {"bars": [], "steps": []}
    lines: list[Any] = []
    stats: dict[str, Any] = {}
    for k, (lab, v) in enumerate(groups):
        vals = v[~np.isnan(v)]
        fin = vals[np.isfinite(vals)]
        n_inf = int(vals.size - fin.size)
        name = lab or metric
        label = name + (f" ({n_inf} of {vals.size} inf)" if n_inf else f" (n = {vals.size})")
        color = f"C{k % 10}"
        if kind == "hist":
            counts, _, patches = ax.hist(fin, bins=edges, color=color, label=label,
                                         histtype="stepfilled" if by is None else "step",
                                         alpha=0.75 if by is None else 1.0, lw=1.5)
            art["bars"].append(patches)
        else:
            xs = np.sort(fin)
            ys = np.arange(1, xs.size + 1) / max(vals.size, 1)
            (ln,) = ax.step(np.concatenate([[xs[0]], xs]) if xs.size else xs,
                            np.concatenate([[0.0], ys]) if xs.size else ys, where="post",
                            color=color, label=label)
            art["steps"].append(ln)
            lines.append(ln)
        stats[name] = {"n": int(vals.size), "n_inf": n_inf,
                       **({"counts": np.asarray(counts), "edges": edges} if kind == "hist"
                          else {}),
                       "quantiles": dict(zip((5, 25, 50, 75, 95), np.quantile(
                           fin, [0.05, 0.25, 0.5, 0.75, 0.95]).tolist(), strict=True))
                       if fin.size else {}}
    if use_log:
        ax.set_xscale("log")
    ax.set_xlabel(_label(ds, metric))
    ax.set_ylabel("count" if kind == "hist" else "empirical CDF")
    if kind == "ecdf":
        ax.set_ylim(0.0, 1.02)
    ax.set_title(f"distribution of {metric}", fontsize="medium")
    leg = ax.legend(fontsize="small")
    n_ex = int((ds["status"] != "ok").sum()) if "status" in ds else 0
    return _wrap(ax, lines, leg, art, {"groups": stats, "n_excluded": n_ex})


def plot_chart(ds: Any, chart: dict[str, Any]) -> StudyPlot:
    """Draw one chart of a study file's ``[[charts]]`` table (or of the default charts).

    ``chart["kind"]`` picks the figure: ``"stability"`` (:func:`plot_stability_chart`,
    needs ``"x"`` and ``"y"``), ``"study"`` (:func:`plot_study`, needs ``"x"``, optional
    ``"hue"``) or ``"monte_carlo"`` (:func:`plot_monte_carlo`, optional ``"by"``); every
    kind needs ``"metric"`` and takes an optional ``"log"``. ``tvof-control study``
    draws its charts with it.

    Raises
    ------
    StudyError
        An unknown kind, a missing key, or what the figure function refuses.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import xarray as xr
    >>> ds = xr.Dataset({"m": ("x", [1.0, 2.0, 3.0])}, coords={"x": [0.1, 0.2, 0.3]})
    >>> plot_chart(ds, {"kind": "study", "metric": "m", "x": "x"}).data["x"].tolist()
    [0.1, 0.2, 0.3]
    """
    if not isinstance(chart, dict):
        raise StudyError(f"a chart must be a table (dict), got {type(chart).__name__}")
    kind = chart.get("kind")
    need = {"stability": ("metric", "x", "y"), "study": ("metric", "x"),
            "monte_carlo": ("metric",)}
    if kind not in need:
        raise StudyError(f'chart kind must be "stability", "study" or "monte_carlo", got '
                         f"{kind!r}")
    missing = [k for k in need[kind] if k not in chart]
    if missing:
        raise StudyError(f"a {kind} chart needs {', '.join(missing)}")
    metric = chart["metric"]
    if kind == "stability":
        return plot_stability_chart(ds, metric, chart["x"], chart["y"], log=chart.get("log"))
    if kind == "study":
        return plot_study(ds, metric, chart["x"], hue=chart.get("hue"), log=chart.get("log"))
    return plot_monte_carlo(ds, metric, by=chart.get("by"), log=chart.get("log"))

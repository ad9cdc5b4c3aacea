"""The figures can be read: checked on the geometry of what was drawn (issue 18, item 5).

As in the topology figure tests, every property is read back from the artists after a
draw: window extents from the renderer (3-D text projected with the axes' own
projection), line vertices, styles and z-orders.

* stability chart: the legend lies outside the axes (and off the x label); the exact and
  certified boundaries reach the chart's border, pass through the exact crossing at every
  cell centre row, and stay distinguishable where they coincide; the axis labels are
  words with units, not the raw dotted keys;
* tracking errors: topology switches falling on whole ticks do not look like grid lines;
* snapshots: no two agent labels overlap, also at t = 0 where Example 1's followers start
  within one unit of each other;
* the README's caption counts the panels the main job draws;
* delay study: the bar values do not collide with the bracket.
"""

from __future__ import annotations

import inspect
import itertools
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

import tvof_control as tv  # noqa: E402
from tvof_control import plotting as tp  # noqa: E402
from tvof_control.analysis.delays import with_bracket  # noqa: E402
from tvof_control.plotting._labels import parameter_label  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _renderer(fig):
    if fig.canvas is None or not hasattr(fig.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _chart_dataset(certified_equal: bool = True):
    """tau x first pole; the exact margin m(p) = 0.5 + 0.05 p (p < 0) is crossed on every
    row, so the exact boundary runs from the bottom to the top of the chart."""
    xr = pytest.importorskip("xarray")
    tau = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    pole = np.array([-4.0, -1.5, -0.5])
    ones = np.ones((tau.size, pole.size, 1))
    ds = xr.Dataset({"ones": (("delay.tau", "design.poles.0", "seed"), ones)},
                    coords={"delay.tau": tau, "design.poles.0": pole, "seed": [0]})
    ds["delay_margin"] = ds["ones"] * (0.5 + 0.05 * ds["design.poles.0"])
    ds["delay_bound"] = ds["ones"] * ds["delay.tau"]
    ds["certified_sigma"] = ds["delay_margin"] * (1.0 if certified_equal else 0.8)
    ds["ratio"] = ds["delay_bound"] / ds["delay_margin"]
    return ds


def _vertices(contour_set):
    return np.vstack([p.vertices for p in contour_set.get_paths() if len(p.vertices)])


def test_stability_chart_legend_is_outside_the_data_and_off_the_x_label():
    from tvof_control.plotting.studies import plot_stability_chart

    out = plot_stability_chart(_chart_dataset(), "ratio", x="delay.tau", y="design.poles.0")
    ax, leg = out.axes[0, 0], out.legend[0, 0]
    r = _renderer(out.figure)
    lb = leg.get_window_extent(r)
    assert not lb.overlaps(ax.bbox), (lb, ax.bbox)            # not over any cell
    assert lb.y1 <= ax.bbox.y0
    assert not lb.overlaps(ax.xaxis.label.get_window_extent(r))
    for tick in ax.get_xticklabels():
        assert not lb.overlaps(tick.get_window_extent(r))
    assert out.figure.bbox.contains(lb.x0, lb.y0) and out.figure.bbox.contains(lb.x1, lb.y1)
    assert [t.get_text() for t in leg.get_texts()] == ["exact: delay margin = sigma",
                                                       "certified: LMI sigma = sigma"]


def test_stability_chart_boundaries_reach_the_border_and_stay_exact():
    from tvof_control.plotting.studies import LINE_WIDTH, plot_stability_chart

    ds = _chart_dataset()
    out = plot_stability_chart(ds, "ratio", x="delay.tau", y="design.poles.0")
    ax = out.axes[0, 0]
    (exact,), (cert,) = out["exact"], out["certified"]
    v = _vertices(exact)
    # from the bottom edge to the top edge of the chart (the cell edges, not the centres)
    assert ax.get_ylim() == pytest.approx((-4.0 - 1.25, -0.5 + 0.5))
    assert (v[:, 1].min(), v[:, 1].max()) == pytest.approx(ax.get_ylim(), abs=1e-12)
    # through the exact crossing tau = m(p) at every cell-centre row ...
    for p in ds["design.poles.0"].values:
        row = v[np.isclose(v[:, 1], p)]
        assert row.size and np.allclose(row[:, 0], 0.5 + 0.05 * p, atol=1e-12)
    # ... and, beyond the outer rows, on the line through the two outer crossings
    for y_edge, (pa, pb) in ((ax.get_ylim()[0], (-4.0, -1.5)), (ax.get_ylim()[1], (-1.5, -0.5))):
        xa, xb = 0.5 + 0.05 * pa, 0.5 + 0.05 * pb
        expect = xa + (xb - xa) * (y_edge - pa) / (pb - pa)
        end = v[np.isclose(v[:, 1], y_edge)]
        assert end.size and np.allclose(end[:, 0], expect, atol=1e-12)
    # the certified boundary coincides here, and both stay visible: a wide white line with
    # a dark rim under a narrower dashed one drawn on top
    np.testing.assert_allclose(_vertices(cert), v, atol=1e-12)
    assert cert.get_zorder() > exact.get_zorder()
    assert LINE_WIDTH["certified"] < LINE_WIDTH["exact"]
    assert np.allclose(exact.get_linewidths(), LINE_WIDTH["exact"])
    assert np.allclose(cert.get_linewidths(), LINE_WIDTH["certified"])
    assert cert.get_linestyles()[0][1] is not None            # dashed
    assert exact.get_linestyles()[0][1] is None               # solid
    rim = exact.get_path_effects()[0]
    assert rim._gc["linewidth"] > LINE_WIDTH["exact"]
    assert to_rgba(rim._gc["foreground"])[:3] != to_rgba(exact.get_edgecolor()[0])[:3]


def test_stability_chart_boundary_spans_the_x_axis_when_it_crosses_sideways():
    """Transposed: the same boundary, now from the left edge to the right edge."""
    from tvof_control.plotting.studies import plot_stability_chart

    ds = _chart_dataset(certified_equal=False)
    out = plot_stability_chart(ds, "ratio", x="design.poles.0", y="delay.tau")
    ax = out.axes[0, 0]
    for role in ("exact", "certified"):
        v = _vertices(out[role][0])
        assert (v[:, 0].min(), v[:, 0].max()) == pytest.approx(ax.get_xlim(), abs=1e-12)


def test_axis_labels_are_words_with_units():
    from tvof_control.plotting.studies import plot_stability_chart, plot_study

    out = plot_stability_chart(_chart_dataset(), "ratio", x="delay.tau", y="design.poles.0")
    ax = out.axes[0, 0]
    assert ax.get_xlabel() == "delay tau [s]"
    assert ax.get_ylabel() == "design pole 1 [1/s]"
    ds = _chart_dataset()
    sweep = plot_study(ds.isel({"design.poles.0": 0}), "ratio", x="delay.tau")
    assert sweep.axes[0, 0].get_xlabel() == "delay tau [s]"
    # the rule is the scenario file's fields, whatever the study
    assert parameter_label("topologies.1.dwell") == "topology 2 dwell time [s]"
    assert parameter_label("switching.dwell") == "switching dwell time [s]"
    assert parameter_label("delay.link.0.bound") == "delay link 1 bound sigma [s]"
    assert parameter_label("delay.rate_bound") == "delay rate bound delta [s/s]"
    assert parameter_label("design.observer_poles.2") == "design observer pole 3 [1/s]"
    assert parameter_label("t_final") == "horizon t_final [s]"
    # no unit is guessed for a free parameter; the coordinate's attributes win
    assert parameter_label("gain") == "gain"
    assert parameter_label("gain", {"long_name": "gain k", "units": "1/s"}) == "gain k [1/s]"
    ds = ds.assign_coords({"delay.tau": ds["delay.tau"].assign_attrs(units="ms")})
    out = plot_stability_chart(ds, "ratio", x="delay.tau", y="design.poles.0")
    assert out.axes[0, 0].get_xlabel() == "delay tau [ms]"


@pytest.fixture(scope="module")
def ex1_start():
    sc = tv.examples.example1()
    return sc, tv.simulate(sc.design(), 1.0, sc.x0, sc.z0, sc.zeta0)


def test_switch_lines_differ_from_grid_lines():
    sc = tv.examples.example1()
    t = np.linspace(0.0, 50.0, 501)
    sim = type("Sim", (), {})()
    sim.t, sim.topology = t, np.asarray(sc.problem.switching.index_at(t))
    sim.tracking_error = np.exp(-t)[:, None, None] * np.ones((1, 4, 3))
    sim.y = sim.tracking_error
    out = tp.plot_tracking_errors(sim, log=True)
    ax = out.ax
    _renderer(out.figure)
    switches = out["switches"]
    assert [s.get_xdata()[0] for s in switches] == pytest.approx([10, 20, 30, 40], abs=0.2)
    grid = [g for g in ax.xaxis.get_gridlines() if g.get_visible()]
    assert grid, "the x grid is drawn"
    # the switches fall on whole ticks (10, 20, ...): they must not look like the grid
    ticks = ax.get_xticks()
    assert all(np.isclose(ticks, s.get_xdata()[0], atol=0.2).any() for s in switches)
    for s in switches:
        g = grid[0]
        assert to_rgba(s.get_color())[:3] != to_rgba(g.get_color())[:3]
        assert s.get_linestyle() != g.get_linestyle()
        # grid lines are drawn with their axis, at the axis' z-order
        assert s.get_zorder() > ax.xaxis.get_zorder()          # over the grid line
        assert s.get_zorder() < out["errors"][0].get_zorder()  # under the data
    labels = [t.get_text() for t in out.legend.get_texts()]
    assert labels.count("topology switch") == 1


def _projected_box(text, renderer):
    """The text's window extent at its projected 3-D position (ha = va = center)."""
    from mpl_toolkits.mplot3d import proj3d

    ax = text.axes
    bb = text.get_window_extent(renderer)
    x, y, z = text.get_position_3d()
    px, py, _ = proj3d.proj_transform(x, y, z, ax.get_proj())
    cx, cy = ax.transData.transform((px, py))
    return Bbox.from_bounds(cx - bb.width / 2, cy - bb.height / 2, bb.width, bb.height)


def test_snapshot_labels_do_not_overlap(ex1_start):
    sc, sim = ex1_start
    y0 = np.asarray(sim.y)[0]
    assert np.ptp(y0, axis=0).max() < 1.0            # the four followers start together
    out = tp.plot_snapshots(sim, sc, [0.0, 0.5, 1.0])
    r = _renderer(out.figure)
    first = out.axes.flat[0]
    for ax in out.axes.flat:
        labels = [t for t in out["labels"] if t.axes is ax]
        boxes = [_projected_box(t, r) for t in labels]
        for (a, ba), (b, bb) in itertools.combinations(zip(labels, boxes, strict=True), 2):
            assert not ba.overlaps(bb), (ax.get_title(), a.get_text(), b.get_text())
    texts = [t.get_text() for t in out["labels"] if t.axes is first]
    assert texts == ["1,2,3,4", "5", "6", "7"]       # one label for the agents together
    # apart, every follower has its own label again
    far = tp.plot_snapshots(tv.simulate(sc.design(), 8.0, sc.x0, sc.z0, sc.zeta0), sc, [7.0])
    assert [t.get_text() for t in far["labels"]] == ["1", "2", "3", "4", "5", "6", "7"]


def test_readme_caption_counts_the_panels_the_main_job_draws():
    words = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6}
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    m = re.search(r"the formation polygon at (\w+) instants", text)
    assert m, "the caption of the snapshot figure"
    n_default = inspect.signature(tp.default_snapshot_times).parameters["n"].default
    assert words[m.group(1)] == n_default == 4
    from PIL import Image

    # the picture in the README: a 2 x 2 grid (the layout of four panels)
    assert tp.figures._grid_shape(n_default) == (2, 2)
    with Image.open(ROOT / "docs" / "images" / "example1_snapshots.png") as im:
        assert im.width > im.height * 1.05               # two columns and the legend


def test_delay_study_values_do_not_collide_with_the_bracket():
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    K1 = 0.5 * np.eye(2)
    res = {"certified": {"jensen": np.array([0.55]), "wirtinger": np.array([0.7])},
           "margin": math.pi / 4, "lambda_at_margin": 2.0, "deltas": np.array([0.0])}
    out = tp.plot_delay_study(with_bracket(res, S, K1, (0.5, 2.0)), sigma=0.06)
    r = _renderer(out.figure)
    (bracket,) = out["bracket"][0].patches
    bb = bracket.get_window_extent(r)
    values = out["bar_labels"]
    assert [t.get_text() for t in values] == ["0.550", "0.700"]
    for t in values:
        box = t.get_window_extent(r)
        assert not box.overlaps(bb), (t.get_text(), box, bb)
        assert box.y1 < bb.y0
    # each value inside its own bar
    for t, bar in zip(values, [b.patches[0] for b in out["bars"]], strict=True):
        assert bar.get_window_extent(r).contains(*t.get_window_extent(r).get_points().mean(0))


def test_one_dimensional_outputs_say_why_there_is_no_snapshot_figure():
    from types import SimpleNamespace

    from tvof_control.app import summary as app_summary

    note = ("not drawn: the outputs are one-dimensional (p = 1), so a formation has no "
            "shape to show at an instant; outputs draws every agent's y(t) over time")
    run = SimpleNamespace(figures={"folder": "figures", "formats": ["png"],
                                   "snapshot_times": [], "notes": {"snapshots": note},
                                   "files": ["figures/topologies.png", "figures/outputs.png"]})
    text = " ".join(" ".join(app_summary._figure_lines(run)).split())
    assert "snapshots at t" not in text
    assert "snapshots: not drawn: the outputs are one-dimensional (p = 1)" in text
    run.figures["files"].append("figures/snapshots.png")
    run.figures["snapshot_times"] = [0.0, 5.0]
    assert "snapshots at t = 0, 5 s" in " ".join(app_summary._figure_lines(run))


def test_send_raster_rows_counts_and_labels_can_be_read():
    """The event raster of a networked run (issue 26): one row per agent, the first
    follower on top, every row's ticks exactly that agent's send times, the counts at the
    row ends apart from each other and outside the plotting area, the row names apart."""
    sc = tv.examples.example1()
    comm = tv.Communication(check_period=0.02, trigger=tv.EventTrigger(c0=0.5, c1=2.0,
                                                                        alpha=0.1),
                            loss=0.2, seed=3)
    sim = tv.simulate(sc.design(), 6.0, sc.x0, sc.z0, sc.zeta0, communication=comm)
    out = tp.plot_send_instants(sim, design_or_problem=sc)
    r = _renderer(out.figure)
    ax_e, ax_s = out.axes[0, 0], out.axes[1, 0]
    assert len(out["sends"]) == 7 and len(out["errors"]) == 4
    for j, coll in enumerate(out["sends"]):
        np.testing.assert_array_equal(np.sort(coll.get_positions()), sim.send_times[j])
        assert coll.get_lineoffset() == 6 - j                    # follower 1 on top
    names = [t.get_text() for t in ax_s.get_yticklabels()]
    assert names[::-1] == ["follower1", "follower2", "follower3", "follower4", "leader5",
                           "leader6", "leader7"]
    counts = out["counts"]
    assert [int(t.get_text()) for t in counts] == sim.sends.tolist()
    area = ax_s.get_window_extent(r)
    boxes = [t.get_window_extent(r) for t in counts]
    for b in boxes:
        assert b.x0 >= area.x1 - 0.5                             # right of the raster
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b)
    for a, b in itertools.combinations([t.get_window_extent(r) for t in
                                        ax_s.get_yticklabels()], 2):
        assert not a.overlaps(b)
    assert "event-triggered" in ax_e.get_title() and "loss p = 0.2" in ax_e.get_title()
    with pytest.raises(tv.TVOFError, match="continuous links"):
        tp.plot_send_instants(tv.simulate(sc.design(), 1.0, sc.x0, sc.z0, sc.zeta0))

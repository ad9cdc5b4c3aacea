"""Simulation.plot() and the figure functions it reaches refuse bad arguments with a
PlotError (a TVOFError) naming the argument and what is accepted, before drawing (issue 25).
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import tvof_control as tv  # noqa: E402
from tvof_control import plotting as tp  # noqa: E402
from tvof_control.errors import PlotError, TVOFError  # noqa: E402


@pytest.fixture(scope="module")
def ex2():
    sc = tv.examples.example2()
    sim = tv.simulate(sc.design(), 2.0, sc.x0, sc.z0, sc.zeta0)
    return sc, sim


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


BAD = [
    # (kind, keywords, the message must say)
    ("bogus", {}, r'kind must be one of "tracking", .*"response"; got \'bogus\''),
    (3, {}, r"kind must be a string, one of .*got int 3"),
    (["tracking"], {}, r"kind must be a string"),
    ("tracking", {"problem": "example2"},
     r"problem must be a TVOFProblem, a Design, a Scenario, a ProblemInfo or None, got str"),
    ("tracking", {"ax": "left"}, r"ax must be a matplotlib Axes or None, got str"),
    ("observer", {"ax": "FIGURE"}, r"ax must be a matplotlib Axes or None, got Figure"),
    ("tracking", {"log": "yes"}, r"log must be True or False, got 'yes'"),
    ("observer", {"total": np.nan}, r"total must be True or False, got nan"),
    ("tracking", {"colour": "r"}, r'plot\("tracking"\) takes the keywords ax, log, total; '
                                  r"got colour"),
    ("formation", {"times": [0.0]}, r'plot\("formation"\) takes .*got times'),
    ("snapshots", {"times": [0.0, np.nan]}, r"times must be finite instants"),
    ("snapshots", {"times": [np.inf]}, r"times must be finite instants"),
    ("snapshots", {"times": [0.0, 50.0]},
     r"times: 50 s lies outside the simulated horizon \[0, 2\] s"),
    ("snapshots", {"times": [1j]}, r"times must be real instants in s"),
    ("snapshots", {"times": "0,1"}, r"times must be real instants .*got the string '0,1'"),
    ("snapshots", {"times": []}, r"times must hold at least one instant"),
    ("snapshots", {"times": [True]}, r"times must be real instants"),
    ("trajectories", {"components": [7]},
     r"components: output index 7 is out of range: the outputs have p = 2 components"),
    ("trajectories", {"components": [0.5]}, r"components must hold integer output indices"),
    ("snapshots", {"components": [-1, 0]}, r"components: output index -1 is out of range"),
    ("snapshots", {"components": "01"}, r"components must be a sequence of output indices"),
    ("snapshots", {"leader_height": np.nan},
     r"leader_height must be a finite real number or None, got nan"),
    ("snapshots", {"leader_height": "1"}, r"leader_height must be a finite real number"),
    ("snapshots", {"leader_height": 1 + 2j}, r"leader_height must be a finite real number"),
    ("snapshots", {"axes": [1, 2, 3, 4]},
     r"axes must be a matplotlib Axes or a sequence of Axes; item 0 is a int"),
    ("snapshots", {"axes": []}, r"axes must be .*; it is empty"),
    ("trajectories", {"ax": ["AXES", "x"]}, r"ax must be .*sequence of Axes; item 1 is a str"),
    ("snapshots", {"annotate": 2}, r"annotate must be True or False, got 2"),
    ("snapshots", {"legend": None}, r"legend must be True or False, got None"),
    ("response", {"problem": 5}, r"problem must be a TVOFProblem.*got int"),
]


@pytest.mark.parametrize("kind, kw, says", BAD, ids=[f"{k}-{'-'.join(map(str, v))}"
                                                     for k, v, _ in BAD])
def test_bad_plot_arguments_are_named(ex2, kind, kw, says):
    sc, sim = ex2
    kw = dict(kw)
    if kw.get("ax") == "FIGURE":
        kw["ax"] = plt.figure()
    if isinstance(kw.get("ax"), list):
        kw["ax"] = [plt.figure().add_subplot() if a == "AXES" else a for a in kw["ax"]]
    if kind == "snapshots" and "problem" not in kw:
        kw["problem"] = sc
    before = plt.get_fignums()
    with pytest.raises(PlotError, match=says) as err:
        sim.plot(kind, **kw)
    assert isinstance(err.value, TVOFError) and isinstance(err.value, ValueError)
    assert len(plt.get_fignums()) <= len(before) + 1     # no figure drawn for nothing


def test_the_same_checks_guard_the_figure_functions_called_directly(ex2):
    sc, sim = ex2
    with pytest.raises(PlotError, match="log must be True or False"):
        tp.plot_tracking_errors(sim, log="no")
    with pytest.raises(PlotError, match="kind must be 'tracking' or 'formation'"):
        tp.plot_tracking_errors(sim, kind="nope")
    with pytest.raises(PlotError, match="design_or_problem must be a TVOFProblem"):
        tp.plot_observer_errors(sim, design_or_problem=3.0)
    with pytest.raises(PlotError, match="times: -1 s lies outside"):
        tp.plot_snapshots(sim, sc, [-1.0])
    with pytest.raises(PlotError, match=r'plot\("snapshots"\) needs the problem'):
        tp.plot_simulation(sim.__class__(**{**_fields(sim), "problem_info": None}),
                           "snapshots")


def test_good_arguments_still_draw_the_same_numbers(ex2):
    sc, sim = ex2
    out = sim.plot("tracking", problem=sc, log=np.True_, total=True)
    np.testing.assert_allclose(out.data["norms"],
                               np.linalg.norm(sim.tracking_error, axis=-1), rtol=0, atol=0)
    snap = sim.plot("snapshots", problem=sc, times=np.array([0, 1, 2]), components=(1, 0))
    assert snap.data["snapshot_times"].tolist() == [0.0, 1.0, 2.0]
    assert snap.axes.flat[0].get_xlabel() == "$y_{2}$"
    traj = sim.plot("outputs", components=[np.int64(1)])
    assert len(traj["followers"][0]) == 1


def _fields(sim):
    import dataclasses

    return {f.name: getattr(sim, f.name) for f in dataclasses.fields(sim) if f.init}


def test_save_all_figures_refuses_to_compute_and_warns_about_inert_keywords(ex2, tmp_path):
    sc, sim = ex2
    d = sc.design()
    with pytest.raises(PlotError, match=r"no longer computes the delay study.*"
                                        r"figure_results\(design"):
        tp.save_all_figures(sc, d, sim, tmp_path / "a", delay_study_mode="auto")
    with pytest.raises(PlotError, match="no longer computes"):
        tp.save_all_figures(sc, d, sim, tmp_path / "a", delay_study_results={"certified": {}})
    assert not (tmp_path / "a").exists()                    # refused before any file
    with pytest.raises(PlotError, match="results must be the FigureResults"):
        tp.save_all_figures(sc, d, sim, tmp_path / "b", results={"roots": None})
    with pytest.raises(PlotError, match='duplicate_errors must be "note" or "skip"'):
        tp.save_all_figures(sc, d, sim, tmp_path / "b", duplicate_errors="drop")
    assert not (tmp_path / "b").exists()
    with pytest.warns(tv.errors.PlotDeprecationWarning, match="budget no longer has an effect"):
        files = tp.save_all_figures(None, d, sim, tmp_path / "c", formats=("png",), dpi=20,
                                    budget=3.0, snapshot_times=[0.0, 2.0])
    # without results the design figures are not drawn, and the notes say how to get them
    assert "characteristic_roots" not in {f.stem for f in files}
    assert "figure_results(design)" in files.notes["characteristic_roots"]


def test_figure_results_checks_its_options_first():
    d = tv.examples.example2().design()
    with pytest.raises(TVOFError, match='delay_study_mode must be True, False or "auto"'):
        tv.analysis.figure_results(d, delay_study_mode="yes")
    with pytest.raises(TVOFError, match="budget must be a finite number of seconds >= 0"):
        tv.analysis.figure_results(d, budget=-1)
    with pytest.raises(TVOFError, match='bracket_search must be "quick", "full" or None'):
        tv.analysis.figure_results(d, bracket_search="fast")
    with pytest.raises(TVOFError, match="delay_study_results must be a DelayStudy"):
        tv.analysis.figure_results(d, delay_study_results=[0.1])


def test_paper_figures_are_the_files_save_all_figures_writes(ex2, tmp_path):
    sc, sim = ex2
    d = sc.design()
    res = tv.analysis.figure_results(d, delay_study_mode=False)
    figs = tp.paper_figures(sc, d, sim, results=res)
    files = tp.save_all_figures(sc, d, sim, tmp_path, formats=("png",), dpi=20, results=res)
    assert list(figs) == [f.stem for f in files] and figs.notes == files.notes
    # the roots drawn are the result's, lambda by lambda
    ax = figs["characteristic_roots"].axes[0]
    for coll, r in zip(ax.collections, res.roots.roots, strict=True):
        xy = np.asarray(coll.get_offsets(), dtype=float)
        np.testing.assert_array_equal(xy[:, 0] + 1j * xy[:, 1], r)


def test_study_charts_are_drawn_by_plotting_and_refuse_bad_tables():
    xr = pytest.importorskip("xarray")
    from tvof_control.plotting.studies import plot_chart, plot_study

    ds = xr.Dataset({"m": ("x", [1.0, 2.0, 3.0])}, coords={"x": [0.1, 0.2, 0.3]})
    a = plot_chart(ds, {"kind": "study", "metric": "m", "x": "x"})
    b = plot_study(ds, "m", "x")
    np.testing.assert_array_equal(a.data["x"], b.data["x"])
    with pytest.raises(tv.errors.StudyError, match='chart kind must be "stability", "study"'):
        plot_chart(ds, {"kind": "pie", "metric": "m"})
    with pytest.raises(tv.errors.StudyError, match="a stability chart needs y"):
        plot_chart(ds, {"kind": "stability", "metric": "m", "x": "x"})
    with pytest.raises(tv.errors.StudyError, match="a chart must be a table"):
        plot_chart(ds, ["study"])
    # studies and plotting do not import each other
    import ast
    from pathlib import Path

    root = Path(tv.__file__).parent
    for pkg, other in (("studies", "plotting"), ("plotting", "studies")):
        for path in (root / pkg).glob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    assert other not in (node.module or "").split("."), (path.name, node.module)


def test_a_snapshot_figure_of_too_many_instants_is_refused_before_drawing(ex2):
    sim = ex2[-1] if isinstance(ex2, tuple) else ex2
    t_end = float(np.asarray(sim.t)[-1])
    with pytest.raises(PlotError, match="times has 101 instants; a snapshot figure draws at "
                                        "most 100"):
        sim.plot("snapshots", times=list(np.linspace(0, t_end, 101)))


def test_a_snapshot_instant_given_twice_is_refused(ex2):
    _, sim = ex2
    with pytest.raises(PlotError, match="times lists an instant twice"):
        sim.plot("snapshots", times=[1.0, 1.0])

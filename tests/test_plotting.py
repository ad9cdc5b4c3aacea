"""Plotting: every function returns the right artists, files are valid, images are not blank.

Most tests use a synthetic simulation object with the attributes of
``tvof_control.simulation.Simulation`` (built here from the examples' data), so
they do not depend on the integrator; one test draws a real simulation.
"""

import base64
import io
import re
import subprocess
import sys
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.linalg  # noqa: E402
from matplotlib.animation import FuncAnimation  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

import tvof_control as tv  # noqa: E402
from tvof_control import plotting as tp  # noqa: E402

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def fake_simulation(scenario, T: int = 201):
    """An object with the attributes of a Simulation: exact leaders, followers that
    converge to the formation around the leaders' convex combination."""
    pr = scenario.problem
    t = np.linspace(0.0, scenario.t_final, T)
    expS = np.stack([scipy.linalg.expm(pr.S * s) for s in t])             # (T, q, q)
    z = np.einsum("tab,kb->tka", expS, scenario.z0)                        # (T, M, q)
    zeta = np.einsum("k,tkq->tq", pr.beta, z)                              # (T, q)
    h = pr.formation.h(t)                                                  # (T, N, q)
    decay = np.exp(-t / 8.0)[:, None, None]
    rng = np.random.default_rng(0)
    obs_err = decay * rng.normal(size=(1, pr.N, pr.q))
    zeta_i = zeta[:, None, :] + obs_err
    ho = h @ pr.U.T
    yc = zeta @ pr.U.T
    trk = decay * rng.normal(size=(1, pr.N, pr.p))
    y = ho + yc[:, None, :] + trk
    x = [y[:, i, :] if d.n == pr.p else np.zeros((T, d.n)) for i, d in
         enumerate(pr.follower_data)]
    return SimpleNamespace(
        t=t, y=y, x=x, u=[np.zeros((T, m)) for m in pr.m], zeta=zeta_i, z=z,
        topology=np.asarray(pr.switching.index_at(t)),
        observer_error=obs_err * np.ones((T, 1, 1)),
        formation_error=[trk[:, i, :] * np.ones((T, 1)) if d.n == pr.p else np.zeros((T, d.n))
                         for i, d in enumerate(pr.follower_data)],
        tracking_error=trk * np.ones((T, 1, 1)),
        stats={},
    )


@pytest.fixture(scope="module")
def ex1():
    sc = tv.examples.example1()
    return sc, sc.design(), fake_simulation(sc)


@pytest.fixture(scope="module")
def ex2():
    sc = tv.examples.example2()
    return sc, sc.design(), fake_simulation(sc)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _lines(ax):
    return [a for a in ax.get_lines() if isinstance(a, Line2D)]


def test_only_plotting_modules_import_matplotlib_at_top_level():
    """``import tvof_control`` adds no matplotlib import of its own (python-control
    itself imports matplotlib.pyplot): outside ``plotting`` it is imported in functions."""
    import ast
    from pathlib import Path

    root = Path(tv.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if "plotting" in path.parts:
            continue
        for node in ast.parse(path.read_text()).body:
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{path.name}: {n}" for n in names if n.startswith("matplotlib")]
    assert offenders == []


def test_import_tvof_control_does_not_load_plotting():
    code = ("import sys, tvof_control; "
            "assert 'tvof_control.plotting' not in sys.modules; "
            "assert 'matplotlib.animation' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_topologies_one_panel_each_with_informed_links(ex1):
    sc, _, _ = ex1
    res = tp.plot_topologies(sc.problem)
    tops = sc.problem.topologies
    assert isinstance(res, tp.TVOFPlot) and res.axes.shape == (1, len(tops)) == (1, 3)
    assert [a.get_title() for a in res.axes[0]] == ["G1", "G2", "G3"]
    # lines: per axes the links drawn in it; one figure legend names the symbols
    assert [sum(isinstance(a, Line2D) for a in ls) for ls in res.lines[0]] == [
        len(G.edges) + len(G.informed) * G.n_leaders for G in tops]
    labels = [t.get_text() for t in res.legend.get_texts()]
    assert labels == ["follower", "informed follower (hears the leaders)", "leader",
                      "follower link", "leader \u2192 informed follower"]
    assert res.legend in res.figure.legends
    assert len(res["edges"]) == sum(len(G.edges) for G in tops)
    assert len(res["informed_links"]) == sum(len(G.informed) * G.n_leaders for G in tops)
    assert all(ln.get_linestyle() == "--" for ln in res["informed_links"])
    assert {ln.get_color() for ln in res["informed_links"]}.isdisjoint(
        {ln.get_color() for ln in res["edges"]})
    assert len(res["followers"]) == len(res["leaders"]) == 3
    assert res["weights"] == []                      # all weights are 1: no labels


def test_topologies_show_weights_when_not_one():
    G = tv.Topology.from_edges(3, 1, [(0, 1), (1, 2)], informed=[0], name="W")
    G2 = tv.Topology(G.W_F * 2.5, G.W_FE, name="W2")
    fig, ax = plt.subplots()
    res = tp.plot_topologies([G2], axes=ax)
    assert res.figure is fig and len(res["weights"]) == 3
    assert "2.5" in [t.get_text() for t in res["weights"]]


def test_switching_signal_names_on_y_axis(ex1):
    sc, _, _ = ex1
    res = tp.plot_switching_signal(sc.problem.switching, 50.0)
    ax = res.ax
    assert res.axes.shape == (1, 1) and res.axes[0, 0] is ax
    assert [t.get_text() for t in ax.get_yticklabels()] == ["G1", "G2", "G3"]
    (ln,) = res["signal"]
    assert list(ln.get_xdata()) == [0, 10, 20, 30, 40, 50]
    assert list(ln.get_ydata()) == [1, 2, 3, 1, 2, 2]


def test_snapshots_small_multiples_3d_for_p3(ex1):
    sc, d, sim = ex1
    times = [0.0, 10.0, 25.0, 50.0]
    res = tp.plot_snapshots(sim, d, times)
    assert res.axes.shape == (2, 2) and all(a.name == "3d" for a in res.axes.flat)
    titles = [a.get_title() for a in res.axes.flat]
    assert titles == ["(a) t = 0 s", "(b) t = 10 s", "(c) t = 25 s", "(d) t = 50 s"]
    # one shared box: every panel has the same limits, covering all the outputs
    lims = {(a.get_xlim(), a.get_ylim(), a.get_zlim()) for a in res.axes.flat}
    assert len(lims) == 1
    (xl, yl, zl), = lims
    Y = sim.y
    assert xl[0] < Y[..., 0].min() and xl[1] > Y[..., 0].max()
    assert zl[0] < Y[..., 2].min() and zl[1] > Y[..., 2].max()
    # per panel: N + M trajectories up to its time, one polygon, markers, labels
    N, M = sc.problem.N, sc.problem.M
    assert len(res["followers"]) == 4 * N and len(res["leaders"]) == 4 * M
    assert len(res["polygons"]) == len(times) == len(res["follower_markers"])
    xs, ys, zs = res["polygons"][1].get_data_3d()
    assert len(xs) == N + 1 and xs[0] == xs[-1]
    j = np.argmin(np.abs(sim.t - 10.0))
    np.testing.assert_allclose(xs[:N], sim.y[j, :, 0])
    # trajectories stop at the panel's time
    assert res["followers"][N].get_data_3d()[0].size == j + 1
    np.testing.assert_allclose(res.data["snapshot_times"], times, atol=0.13)
    # the combination is sum_k beta_k y_k
    yc = np.einsum("k,tkq->tq", sc.problem.beta, sim.z) @ sc.problem.U.T
    np.testing.assert_allclose(res["combination"][-1].get_data_3d()[0], yc[:, 0])
    # each vertex labelled with its agent number next to it, leaders N+1..N+M
    texts = [t.get_text() for t in res["labels"][:N + M]]
    assert texts == [str(k) for k in range(1, N + M + 1)]
    assert res.legend in res.figure.legends
    assert [t.get_text() for t in res.legend.get_texts()][:N] == [
        "follower1", "follower2", "follower3", "follower4"]


def test_snapshots_plane_and_leaders_at_height(ex2):
    sc, d, sim = ex2
    flat = tp.plot_snapshots(sim, sc, [0, 25, 50])
    assert flat.axes.shape == (1, 3) and all(a.name != "3d" for a in flat.axes.flat)
    assert len(flat["polygons"]) == 3
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    res = tp.plot_snapshots(sim, sc, [0, 25, 50], ax=ax, leader_height=5.0)
    assert res.ax is ax and res.axes.shape == (1, 1)
    for ln in res["leaders"] + res["leader_markers"]:
        np.testing.assert_allclose(ln.get_data_3d()[2], 5.0)
    for ln in res["followers"] + res["polygons"]:
        np.testing.assert_allclose(ln.get_data_3d()[2], 0.0)
    # one axes: each polygon in its own shade, its time written at its first vertex
    assert len({pg.get_color() for pg in res["polygons"]}) == 3
    for pg, lab, tk in zip(res["polygons"], res["labels"], [0, 25, 50], strict=True):
        assert lab.get_text() == f"t = {tk:.3g} s" and lab.get_color() == pg.get_color()
        x0, y0 = pg.get_data_3d()[0][0], pg.get_data_3d()[1][0]
        lx, ly, _ = lab._position3d if hasattr(lab, "_position3d") else (*lab.get_position(), 0)
        assert np.hypot(lx - x0, ly - y0) < 0.1 * np.ptp(sim.y[..., 0])
    with pytest.raises(ValueError, match="3-D"):
        tp.plot_snapshots(sim, sc, [0], ax=plt.figure().add_subplot(), leader_height=5.0)
    with pytest.raises(ValueError, match="needs 3 axes"):
        tp.plot_snapshots(sim, sc, [0, 1, 2], axes=plt.figure().subplots(1, 2))


def test_default_snapshot_times_rule():
    """Start, the first time e <= 10 % of its peak, midway between the last time
    e > 1 % of its peak and the end, the end -- on whole seconds for a 50 s run."""
    t = np.linspace(0.0, 50.0, 5001)
    e = 60.0 * np.exp(-t / 3.1)             # 10 % at 7.14 s, 1 % at 14.28 s
    times = tp.default_snapshot_times(t, errors=e)
    assert times.tolist() == [0.0, 7.0, 32.0, 50.0]
    assert tp.default_snapshot_times(t, 3, errors=e).tolist() == [0.0, 7.0, 50.0]
    five = tp.default_snapshot_times(t, 5, errors=e)
    assert five[0] == 0 and five[-1] == 50 and five[1] == 7.0 and five[3] == 32.0
    # no error history, or no convergence: evenly spaced
    assert tp.default_snapshot_times(t).tolist() == [0.0, 17.0, 33.0, 50.0]
    assert tp.default_snapshot_times(t, errors=1.0 + 0 * t).tolist() == [0, 17, 33, 50]
    # a simulation's own tracking error, shape (T, N, p)
    sim = SimpleNamespace(t=t, tracking_error=e[:, None, None] * np.ones((1, 2, 3)))
    assert tp.default_snapshot_times(sim).tolist() == [0.0, 7.0, 32.0, 50.0]
    with pytest.raises(ValueError, match="n must be"):
        tp.default_snapshot_times(t, 0)


def test_trajectories_one_line_per_follower_and_component(ex1):
    sc, d, sim = ex1
    res = tp.plot_trajectories(sim, design_or_problem=d)
    assert res.axes.shape == (3, 1)
    assert [t.get_text() for t in res.legend.get_texts()][:4] == [
        "follower1", "follower2", "follower3", "follower4"]
    assert len(res["followers"]) == 4 and all(len(ls) == 3 for ls in res["followers"])
    assert len(res["combination"]) == 3
    fig, ax = plt.subplots()
    res1 = tp.plot_trajectories(sim, ax=ax, components=[0, 2])
    assert res1.ax is ax and len(_lines(ax)) >= 8


def test_error_plots_log_scale_and_switch_marks(ex1):
    sc, _, sim = ex1
    res = tp.plot_observer_errors(sim, log=True)
    assert res.ax.get_yscale() == "log"
    assert [t.get_text() for t in res.legend.get_texts()] == [
        "follower 1", "follower 2", "follower 3", "follower 4", "topology switch"]
    named = tp.plot_observer_errors(sim, design_or_problem=sc)
    assert [t.get_text() for t in named.legend.get_texts()][0] == "follower1"
    assert len(res["errors"]) == sc.problem.N
    assert len(res["switches"]) == 4                 # switches at 10, 20, 30, 40
    assert [ln.get_xdata()[0] for ln in res["switches"]] == pytest.approx([10, 20, 30, 40],
                                                                          abs=0.3)
    lin = tp.plot_observer_errors(sim)
    assert lin.ax.get_yscale() == "linear"
    for kind in ("tracking", "formation"):
        r = tp.plot_tracking_errors(sim, log=True, kind=kind, total=True)
        assert r.ax.get_yscale() == "log" and len(r["errors"]) == 4 and len(r["total"]) == 1
        np.testing.assert_allclose(
            r["errors"][2].get_ydata(),
            np.linalg.norm(sim.tracking_error[:, 2] if kind == "tracking"
                           else sim.formation_error[2], axis=-1))
    with pytest.raises(ValueError, match="kind"):
        tp.plot_tracking_errors(sim, kind="nope")


def test_characteristic_roots_marks_imaginary_axis(ex1):
    sc, _, _ = ex1
    lams = [0.697224, 2.0, 6.0]
    roots = tv.analysis.observer_roots(sc.problem.S, sc.K1, lams, 0.06)
    res = tp.plot_characteristic_roots(roots)
    # the drawn points are the spectral module's roots, lambda by lambda
    for lam, coll in zip(lams, res["roots"], strict=True):
        xy = np.asarray(coll.get_offsets(), dtype=float)
        ref = tv.spectral.observer_error_roots(sc.problem.S, sc.K1, lam, 0.06)[:12]
        np.testing.assert_allclose(xy[:, 0] + 1j * xy[:, 1], ref, rtol=0, atol=1e-12)
    assert len(res["roots"]) == 3 and len(res["imaginary_axis"]) == 1
    assert list(res["imaginary_axis"][0].get_xdata()) == [0, 0]
    # SPEC section 7: for tau <= 0.06 the rightmost root has real part about -0.189
    assert res.data["abscissa"].max() == pytest.approx(-0.189, abs=0.01)
    assert res.ax.get_xlim()[1] > 0
    # the figure computes nothing: the old computing call form names the function that does
    with pytest.raises(tv.errors.PlotError, match=r"draws a CharacteristicRoots result.*"
                                                  r"observer_roots\(S, K1, lambda_values"):
        tp.plot_characteristic_roots(sc.problem.S, sc.K1, lams, 0.06)
    with pytest.raises(tv.errors.PlotError, match="zoom must be True or False"):
        tp.plot_characteristic_roots(roots, zoom=None)
    with pytest.raises(tv.errors.ShapeError, match="real Laplacian eigenvalues"):
        tv.analysis.observer_roots(sc.problem.S, sc.K1, [1j], 0.06)
    with pytest.raises(tv.errors.DelayError, match="finite real delay >= 0, got -1"):
        tv.analysis.observer_roots(sc.problem.S, sc.K1, lams, -1)
    with pytest.raises(tv.errors.GainError, match="n_roots must be a positive integer"):
        tv.analysis.observer_roots(sc.problem.S, sc.K1, lams, 0.06, n_roots=2.5)


def test_delay_study_bars_and_margin(ex1):
    sc, _, _ = ex1
    pr = sc.problem
    fake = {"certified": {"jensen": np.array([0.5, 0.45]), "wirtinger": np.array([0.58, 0.5])},
            "margin": 0.605, "lambda_at_margin": 6.0, "deltas": np.array([0.0, 0.1])}
    res = tp.plot_delay_study(fake, sigma=0.06)
    assert len(res["bars"]) == 2 and all(len(b) == 2 for b in res["bars"])
    assert res["margin"][0].get_ydata()[0] == pytest.approx(0.605)
    # one real (cheap) study: a sound certificate stays below the exact margin, and the
    # bracket runs from it to a falsified bound no larger than the margin
    real = tv.analysis.delay_study(pr.S, sc.K1, pr.lambda_range, deltas=[0.01],
                                   methods=["jensen"], tol=5e-2).plot()
    c = real.data["certified"]["jensen"][0]
    assert 0.06 < c < real.data["margin"] == pytest.approx(0.605, abs=2e-3)
    b = real.data["bracket"]
    assert b["certified"][0] == c and c < b["falsified"][0] <= real.data["margin"] * (1 + 1e-9)
    (bar,) = real["bracket"][0].patches
    assert (bar.get_y(), bar.get_y() + bar.get_height()) == pytest.approx(
        (c, b["falsified"][0]))


def test_animation_frames_jshtml_and_gif(ex2, tmp_path):
    sc, _, sim = ex2
    anim = tp.animate_formation(sim, sc, frames=3, interval=50)
    assert isinstance(anim, FuncAnimation)
    html = anim.to_jshtml()
    # three frames embedded as base64 PNGs of the figure's size, and they differ
    frames = re.findall(r'frames\[(\d+)\] = "data:image/png;base64,([^"]*)"', html)
    assert [int(k) for k, _ in frames] == [0, 1, 2]
    from PIL import Image

    fig = anim._fig
    size = tuple(int(round(v)) for v in fig.get_size_inches() * fig.dpi)
    pix = []
    for _, b64 in frames:
        png = base64.b64decode(b64.replace("\\\n", ""))
        assert png[:8] == PNG_SIGNATURE
        with Image.open(io.BytesIO(png)) as im:
            assert im.size == size
            pix.append(np.asarray(im.convert("L"), dtype=float))
    assert np.abs(pix[0] - pix[2]).mean() > 0.1        # the picture moves
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    anim3 = tp.animate_formation(sim, sc, ax=ax, frames=[0, 20, 40], leader_height=5.0)
    path = tp.save_animation(anim3, tmp_path / "sub" / "f.gif", dpi=40)
    data = path.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a") and len(data) > 1000
    from PIL import Image

    with Image.open(path) as im:
        assert im.n_frames == 3


def test_save_all_figures_files_valid_and_not_blank(ex1, tmp_path, monkeypatch):
    sc, d, sim = ex1
    before = plt.get_fignums()
    backend = matplotlib.get_backend()
    # the certified delays as the CLI hands them over: the figure adds the bracket
    cli = {"certified": {"wirtinger": np.array([0.59]), "jensen": np.array([0.51])},
           "margin": 0.6049883, "lambda_at_margin": 6.0, "deltas": np.array([0.01])}
    from tvof_control.plotting import figure_set

    drawn = []
    real_study = figure_set.plot_delay_study
    monkeypatch.setattr(figure_set, "plot_delay_study",
                        lambda *a, **k: drawn.append(real_study(*a, **k)) or drawn[-1])
    results = tv.analysis.figure_results(d, delay_study_results=cli)
    files = tp.save_all_figures(sc, d, sim, tmp_path, animation=True, animation_frames=3,
                                dpi=60, results=results)
    assert plt.get_fignums() == before and matplotlib.get_backend() == backend
    stems = {f.stem for f in files}
    assert {"topologies", "switching", "snapshots", "outputs", "observer_errors",
            "tracking_errors", "formation_errors", "characteristic_roots",
            "formation", "delay_study"} <= stems
    # quick search (the legend says so; its cost is bounded): no slope-0.01 signal beats
    # the exact margin of Example 1
    (study,) = drawn
    b = study.data["bracket"]
    assert b["search"] == "quick" and b["searched"][0] <= 40
    assert b["certified"][0] == 0.59 and b["methods"] == ["wirtinger"]
    assert b["falsified"][0] == pytest.approx(0.6049883, abs=1e-6)
    assert "quick search" in study.legend.get_title().get_text()
    for f in files:
        data = f.read_bytes()
        assert f.exists() and len(data) > 1000, f
        if f.suffix == ".png":
            assert data[:8] == PNG_SIGNATURE
        elif f.suffix == ".pdf":
            assert data[:5] == b"%PDF-" and b"%%EOF" in data[-64:]
    assert sum(f.suffix == ".png" for f in files) == sum(f.suffix == ".pdf" for f in files)
    # C_i = I: the formation-error figure says it equals the tracking-error one
    assert "every C_i = I" in files.notes["formation_errors"]
    from PIL import Image

    with Image.open(tmp_path / "snapshots.png") as im:
        px = np.asarray(im.convert("L"), dtype=float)
    assert px.var() > 50.0 and (px < 128).mean() > 0.005       # real ink, not a blank page


def test_save_all_figures_plane_example_with_real_simulation(tmp_path, monkeypatch):
    sc = tv.examples.example2()
    d = sc.design()
    sim = tv.simulate(d, 20.0, sc.x0, sc.z0, sc.zeta0, t_eval=np.linspace(0, 20, 401))
    res = tp.plot_observer_errors(sim, log=True)
    n = res.data["norms"]
    assert n[-1].max() < n[0].max()
    # "auto" delay study: a cheap jensen LMI is drawn, a wirtinger one too slow is skipped
    from tvof_control.analysis import figure_inputs

    timed = []

    def fake_cost(S, K1, lr, sigma, delta, method):
        timed.append(method)
        return 0.01 if method == "jensen" else 1.0

    monkeypatch.setattr(figure_inputs, "estimate_certification_cost", fake_cost)
    results = tv.analysis.figure_results(d)
    files = tp.save_all_figures(sc, d, sim, tmp_path, formats=("png",), dpi=50, results=results,
                                duplicate_errors="skip", snapshot_times=[0.0, 10.0, 20.0])
    assert timed == ["jensen", "wirtinger"] and list(results.delay_study.certified) == ["jensen"]
    stems = {f.stem for f in files}
    assert "delay_study" in stems and "tracking_errors" in stems
    assert "formation_errors" not in stems and "C_i = I" in files.notes["formation_errors"]
    from PIL import Image

    with Image.open(tmp_path / "snapshots.png") as im:       # three panels side by side
        assert im.size[0] > 2.5 * im.size[1]
    assert all(f.suffix == ".png" and f.read_bytes()[:8] == PNG_SIGNATURE for f in files)


def test_save_all_figures_single_output_skips_snapshots(tmp_path):
    import control as ct

    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    U = np.array([[1.0, 0.0]])
    followers = [ct.ss([[0, 1], [0, -a]], [[0], [1]], [[1, 0]], [[0]]) for a in (0.0, 1.0)]
    # one zero input column: python-control cannot build a zero-input single-output system
    leaders = [ct.ss(S, np.zeros((2, 1)), U, 0)]
    G = tv.Topology.from_edges(2, 1, [(0, 1)], informed=[0], name="G")
    pr = tv.TVOFProblem(followers, leaders, G, 0.05,
                        lambda t: np.array([[np.cos(t), -np.sin(t)], [-np.cos(t), np.sin(t)]]))
    d = tv.design(pr, K2="place", poles=[-1.0, -2.0], K1=np.eye(2))
    sim = tv.simulate(d, 5.0, [np.zeros(2), np.zeros(2)], np.array([[1.0, 0.0]]),
                      t_eval=np.linspace(0, 5, 101))
    files = tp.save_all_figures(None, d, sim, tmp_path, formats=("png",), animation=True,
                                dpi=40)
    stems = {f.stem for f in files}
    assert "outputs" in stems and "snapshots" not in stems and "formation" not in stems
    assert files.notes["snapshots"].startswith("not drawn: the outputs are one-dimensional")
    with pytest.raises(ValueError, match="two or three"):
        tp.plot_snapshots(sim, d, [0.0])


def test_figures_and_animation_share_helpers_without_an_import_circle():
    """animation, topology, delays and communication import only _common (roots also
    topology's warning class); figure_set, the figure set, imports the figure modules at
    its top."""
    import ast
    from pathlib import Path

    root = Path(tp.__file__).parent

    def imports(name, top_level_only):
        tree = ast.parse((root / f"{name}.py").read_text())
        nodes = tree.body if top_level_only else list(ast.walk(tree))
        return {n.module for n in nodes if isinstance(n, ast.ImportFrom) and n.level == 1}

    assert imports("animation", False) <= {"_common"}
    assert imports("topology", False) <= {"_common"}
    assert imports("roots", False) <= {"_common", "topology"}   # topology's PlotWarning
    assert imports("delays", False) <= {"_common"}
    assert imports("communication", False) <= {"_common"}
    assert imports("_common", False) == set()
    assert imports("checks", False) == set()
    assert imports("figures", False) == {"_common", "checks", "topology", "roots", "delays"}
    assert imports("simulation_plot", False) == {"checks", "figures"}
    assert imports("figure_set", False) == {"_common", "animation", "communication", "delays",
                                            "figures", "roots", "topology"}


def test_tvofplot_is_a_controlplot_with_2d_axes_and_lines(ex1):
    import control as ct

    _, _, sim = ex1
    res = tp.plot_tracking_errors(sim, total=True)
    assert isinstance(res, ct.ControlPlot) and res.axes.shape == (1, 1) == res.lines.shape
    lines = res.lines[0, 0]
    assert lines == res["errors"] + res["total"] + res["switches"]      # roles in order
    assert res[0, 0] is lines and len(res) == 1 and list(res) == [lines]
    assert res.legend is res.ax.get_legend()
    res.set_plot_title("errors")                             # python-control's method
    assert res.figure._suptitle.get_text() == "errors"
    assert "TVOFPlot axes 1x1" in repr(res)

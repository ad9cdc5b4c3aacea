"""plot_network_roots: the exact network roots of directed / per-link delay designs.

The plotted points are read back from the artists and compared with the spectral module and
with an independent check of the characteristic equation built here (Kronecker products of
the problem's group Laplacians, no code of the package): sigma_min(Delta(s)) ~ 0.
"""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import tvof_control as tv
from tvof_control.analysis import figure_results, network_roots
from tvof_control.errors import GainError, PlotError, ShapeError
from tvof_control.model import Topology, TVOFProblem
from tvof_control.network_lmi import network_data
from tvof_control.plotting import PlotWarning, plot_network_roots, save_all_figures
from tvof_control.spectral import group_characteristic_roots


@pytest.fixture(scope="module")
def directed():
    sc = tv.examples.directed_example()
    return sc, sc.design()


def _points(collection) -> np.ndarray:
    xy = np.asarray(collection.get_offsets(), dtype=float)
    return xy[:, 0] + 1j * xy[:, 1]


def _relative_smin(problem, K1, p, taus, s):
    """sigma_min(sI - I (x) S + sum_l (L_l (x) K1) e^{-s tau_l}) / scale, built directly."""
    S = problem.S
    N, q = problem.N, problem.q
    Ls = [g.L[p].toarray() for g in problem.delay_groups]
    D = s * np.eye(N * q) - np.kron(np.eye(N), S)
    scale = abs(s) + np.linalg.norm(np.kron(np.eye(N), S))
    for L, tau in zip(Ls, taus, strict=True):
        A = np.kron(L, K1)
        D = D + A * np.exp(-s * tau)
        scale += np.linalg.norm(A) * abs(np.exp(-s * tau))
    return np.linalg.svd(D, compute_uv=False)[-1] / scale


def test_plotted_points_are_the_spectral_roots(directed):
    sc, d = directed
    out = plot_network_roots(network_roots(d, n_roots=14))
    nd = network_data(d.problem)
    assert len(out["roots"]) == len(d.problem.topologies) == 2
    for p, coll in enumerate(out["roots"]):
        ref = group_characteristic_roots(d.problem.S, d.K1, nd.topologies_groups[p],
                                         [0.05, 0.1], n_roots=14)
        pts = _points(coll)
        assert pts.size == 14
        np.testing.assert_allclose(pts, ref.roots, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.data["roots"][p], ref.roots, rtol=0, atol=0)
        assert out.data["abscissa"][p] == pytest.approx(ref.abscissa, abs=1e-14)
        assert out.data["residuals"][p].max() < 1e-12
        # independent: each plotted point makes the characteristic matrix singular
        smin = [_relative_smin(d.problem, d.K1, p, [0.05, 0.1], s) for s in pts]
        assert max(smin) < 1e-11
    # the abscissa line is at the largest real part over the topologies
    line = out["abscissa"][0]
    assert line.get_xdata()[0] == pytest.approx(max(out.data["abscissa"]))
    assert out["imaginary_axis"][0].get_xdata()[0] == 0.0
    assert out.data["sigmas"].tolist() == [0.05, 0.1]


def test_roots_at_the_network_margin_sit_on_the_axis(directed):
    sc, d = directed
    out = plot_network_roots(network_roots(d, margin=True))
    theta, where = d.network_margin
    assert out.data["theta_star"] == theta and theta > 1
    assert out.data["margin_topology"] == [t.name for t in d.problem.topologies].index(where)
    pts = _points(out["margin_roots"][0])
    top = pts[np.argsort(-pts.real)[:2]]
    assert np.abs(top.real).max() < 1e-6
    assert top[0] == pytest.approx(np.conj(top[1]), abs=1e-9)        # a conjugate pair
    assert abs(top[0].imag) > 1.0
    taus = theta * np.array([0.05, 0.1])
    assert _relative_smin(d.problem, d.K1, out.data["margin_topology"], taus,
                          1j * abs(top[0].imag)) < 1e-9
    # just below theta* every topology is stable: no root on or right of the axis
    nd = network_data(d.problem)
    below = [group_characteristic_roots(d.problem.S, d.K1, g, 0.999 * taus).abscissa
             for g in nd.topologies_groups]
    assert max(below) < 0


def test_legend_names_the_topologies_and_the_margin(directed):
    sc, d = directed
    out = plot_network_roots(network_roots(d, margin=True))
    texts = [t.get_text() for t in out.legend.get_texts()]
    assert texts[0].startswith("ring: ") and texts[1].startswith("reverse ring: ")
    assert texts[2].startswith("ring at ") and f"{d.network_margin[0]:.4g}" in texts[2]
    assert out.data["labels"] == ("ring", "reverse ring")


def test_unnamed_topologies_are_numbered_from_one_and_k1_is_required(directed):
    sc, d = directed
    pr = sc.problem
    ring = Topology.from_edges(5, 2, [(i, (i + 1) % 5) for i in range(5)], informed=[0, 2, 3],
                               directed=True)
    problem = TVOFProblem(pr.followers, pr.leaders, ring, pr.delay, pr.formation)
    with pytest.raises(GainError, match="needs an observer gain: K1 is not set"):
        network_roots(problem)
    out = plot_network_roots(network_roots(problem, K1=sc.K1, sigmas=0.2))
    assert out.data["labels"] == ("topology 1",)
    assert out.legend.get_texts()[0].get_text().startswith("topology 1: ")
    # a float is the delay of every group; the roots are those of the ring at (0.2, 0.2)
    nd = network_data(problem)
    ref = group_characteristic_roots(pr.S, sc.K1, nd.topologies_groups[0], [0.2, 0.2])
    np.testing.assert_allclose(_points(out["roots"][0]), ref.roots, atol=1e-12)
    assert "(0.2, 0.2) s" in out.ax.get_title()
    with pytest.raises(ShapeError, match=r"one constant delay per delay group \(2\), got 3"):
        network_roots(problem, K1=sc.K1, sigmas=[0.1, 0.2, 0.3])


def test_an_unstable_gain_warns_instead_of_drawing_margin_roots(directed):
    sc, d = directed
    with pytest.warns(PlotWarning, match=r"theta\* = 0 \(ring\): unstable without delay"):
        out = plot_network_roots(network_roots(sc.problem, K1=-sc.K1, margin=True))
    assert out["margin_roots"] == [] and out.data["abscissa"].max() > 0


def test_a_paper_class_design_points_to_observer_roots():
    d = tv.examples.example1().design()
    with pytest.raises(GainError, match=r"paper's class.*use observer_roots\("):
        network_roots(d)


def test_the_figure_computes_nothing_and_names_the_function_that_does(directed):
    sc, d = directed
    with pytest.raises(PlotError, match=r"draws a TopologyRoots result.*got Design.*"
                                        r"tvof_control\.analysis\.network_roots\(design"):
        plot_network_roots(d, margin=True)
    r = network_roots(d)
    with pytest.raises(PlotError, match=r"takes the roots, ax and zoom only, got margin.*"
                                        r"computed .* by tvof_control\.analysis\.network_roots"):
        plot_network_roots(r, margin=True)
    with pytest.raises(PlotError, match="zoom must be True or False, got 'yes'"):
        plot_network_roots(r, zoom="yes")
    with pytest.raises(PlotError, match="ax must be a matplotlib Axes or None, got int"):
        plot_network_roots(r, 3)
    with pytest.raises(GainError, match="margin must be True or False"):
        network_roots(d, margin="no")
    with pytest.raises(tv.DelayError, match="real delays"):
        network_roots(d, sigmas=[0.1j, 0.2])
    with pytest.raises(tv.DelayError, match="finite delays >= 0"):
        network_roots(d, sigmas=[np.nan, 0.2])


def test_save_all_figures_draws_network_roots_for_network_designs(directed, tmp_path):
    sc, d = directed
    sim = tv.simulate(d, 0.3, sc.x0, sc.z0, sc.zeta0, backend="numpy")
    files = save_all_figures(sc, d, sim, tmp_path, formats=("png",), dpi=30,
                             results=figure_results(d))
    stems = [f.stem for f in files]
    assert "network_roots" in stems and "characteristic_roots" not in stems
    assert (tmp_path / "network_roots.png").stat().st_size > 1000
    assert "network_roots shows the exact network roots" in files.notes["characteristic_roots"]

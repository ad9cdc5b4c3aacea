"""The delay-study figure draws the certified-vs-falsified bracket of tvof_control.bracket.

Per delta: the certified bars per LMI method, a hatched bar from the best certified sigma to
the falsified one, the exact constant-delay margin as a line, and the witness named in the
legend. The reference numbers are closed forms: for S = [[0, 1], [-1, 0]], K1 = 0.5 I and
lambda in [0.5, 2] the observer error eta' = S eta - lambda K1 eta(t - tau) has the exact
constant-delay margin pi/4 (at lambda = 2: s = +-i - e^{-s tau} has the root 2i at
tau = pi/4, and smaller lambdas are stable for longer).
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tvof_control.analysis.delays import with_bracket  # noqa: E402
from tvof_control.bracket import DelayWitness, bracket_study  # noqa: E402
from tvof_control.certificate import LMIOptionError  # noqa: E402
from tvof_control.errors import PlotDeprecationWarning, PlotError  # noqa: E402
from tvof_control.plotting import plot_delay_study  # noqa: E402

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
K1 = 0.5 * np.eye(2)
LR = (0.5, 2.0)


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _legend_texts(plot):
    return [t.get_text() for t in plot.legend.get_texts()]


def test_bracket_bar_from_best_certified_to_the_exact_margin():
    res = {"certified": {"jensen": np.array([0.55]), "wirtinger": np.array([0.7])},
           "margin": math.pi / 4, "lambda_at_margin": 2.0, "deltas": np.array([0.0])}
    out = plot_delay_study(with_bracket(res, S, K1, LR), sigma=0.06)
    b = out.data["bracket"]
    # the best certified value is the bottom, the exact margin (closed form) the top
    assert b["methods"] == ["wirtinger"] and b["searched"].tolist() == [0]
    assert b["falsified"][0] == pytest.approx(math.pi / 4, rel=1e-9)
    (bar,) = out["bracket"][0].patches
    assert bar.get_y() == pytest.approx(0.7)
    assert bar.get_y() + bar.get_height() == pytest.approx(math.pi / 4, rel=1e-9)
    assert bar.get_hatch() == "////" and not bar.get_fill()
    assert out["margin"][0].get_ydata()[0] == pytest.approx(math.pi / 4)
    texts = _legend_texts(out)
    assert ("δ = 0: [0.7, 0.785], ratio 0.891; constant delay at the exact margin, "
            r"$\lambda$ = 2") in texts
    assert "wirtinger LMI" in texts and "jensen LMI" in texts
    assert "quick search" in out.legend.get_title().get_text()
    # the certified bars are untouched by the bracket
    assert [p.get_height() for p in out["bars"][1].patches] == [0.7]


def test_given_bracket_names_periodic_witnesses_and_missing_ones():
    trap = DelayWitness("trapezoid", 3.807, 4.457, 5.2, rise=1.3, fall=1.3, hold_high=1.3,
                        hold_low=1.3, multiplier=1.0003)
    brk = {"deltas": np.array([0.0, 0.5, 0.8]), "certified": np.array([6.15, 2.57, 2.28]),
           "falsified": np.array([6.1726, 4.457, np.inf]), "ratio": np.array([0.9963, 0.5766,
                                                                              np.nan]),
           "witnesses": [DelayWitness("constant", 6.1726, 6.1726), trap, None],
           "exact_margin": 6.1726, "search": "full"}
    res = {"certified": {"bessel-legendre N=2": brk["certified"]}, "margin": 6.1726,
           "lambda_at_margin": 1.0, "deltas": brk["deltas"], "bracket": brk}
    out = plot_delay_study(res)                              # nothing is computed
    tops = [p.get_y() + p.get_height() for p in out["bracket"][0].patches]
    assert tops == pytest.approx([6.1726, 4.457, 2.28])       # an inf end: no bar
    texts = _legend_texts(out)
    assert "δ = 0.5: [2.57, 4.46], ratio 0.577; trapezoidal wave in [3.81, 4.46], " \
           "period 5.2" in texts
    assert any(t.startswith("δ = 0.8:") and "no destabilizing signal found" in t
               for t in texts)
    assert "full search" in out.legend.get_title().get_text()
    assert out.ax.get_ylim()[1] == pytest.approx(1.15 * 6.1726)


def test_no_bracket_draws_bars_and_margin_only():
    res = {"certified": {"jensen": np.array([0.55, 0.5])}, "margin": math.pi / 4,
           "lambda_at_margin": 2.0, "deltas": np.array([0.0, 0.5])}
    out = plot_delay_study(res)
    assert out["bracket"] == [] and out.data.get("bracket") is None
    assert out.legend.get_title().get_text() == ""
    assert len(out["bars"][0].patches) == 2


def test_the_old_call_forms_warn_or_name_the_function_that_computes():
    res = {"certified": {"jensen": np.array([0.55])}, "margin": math.pi / 4,
           "lambda_at_margin": 2.0, "deltas": np.array([0.0])}
    with pytest.warns(PlotDeprecationWarning, match=r"pass the study.*no longer searches "
                                                    r"the delay bracket.*with_bracket"):
        out = plot_delay_study(S, K1, LR, results=res, sigma=0.06)
    assert out["bracket"] == [] and out["sigma"][0].get_ydata()[0] == 0.06
    with pytest.raises(PlotError, match=r"draws a delay study.*got ndarray.*"
                                        r"tvof_control\.analysis\.delay_study\(S, K1"):
        plot_delay_study(S, K1, LR, deltas=[0.0], methods=["jensen"])
    with pytest.raises(PlotError, match="must hold the keys certified, margin, "
                                        "lambda_at_margin, deltas, got \\['certified'\\]"):
        plot_delay_study({"certified": {}})
    with pytest.raises(PlotError, match="sigma must be a finite delay bound or None, got nan"):
        plot_delay_study(res, sigma=float("nan"))
    with pytest.raises(PlotError, match="ax must be a matplotlib Axes or None, got str"):
        plot_delay_study(res, "left")
    fig, ax = plt.subplots()
    assert plot_delay_study(res, ax).ax is ax                # (study, ax) positionally


def test_bracket_study_per_delta_certified_values_are_checked():
    with pytest.raises(LMIOptionError, match="one value per delta"):
        bracket_study(S, K1, LR, deltas=(0.0, 0.1), certified=[0.5])
    with pytest.raises(LMIOptionError, match="search must be one of"):
        bracket_study(S, K1, LR, deltas=(0.0,), certified=0.5, search="fast")
    d = bracket_study(S, K1, LR, deltas=(0.0, 0.0), certified=[0.5, 0.6],
                      certified_by=["jensen", "wirtinger"])
    assert d["certified"].tolist() == [0.5, 0.6] and d["methods"] == ["jensen", "wirtinger"]
    assert d["ratio"] == pytest.approx([0.5 / (math.pi / 4), 0.6 / (math.pi / 4)])

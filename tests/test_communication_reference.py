"""Self-checks of the independent communication reference (tests/communication_reference.py):
it must itself reduce to the continuous method-of-steps reference as the period shrinks, at
first order, before it can judge the simulator."""

from __future__ import annotations

import numpy as np
import pytest
from communication_reference import bernoulli_lost, reference_run
from simulation_reference import reference_solution

from tvof_control.examples import example1

TF = 3.0
TE = np.linspace(0.0, TF, 7)


@pytest.fixture(scope="module")
def ex1():
    sc = example1()
    d = sc.design()
    cont = reference_solution(d, sc.x0, sc.z0, sc.zeta0, TF, TE)
    return sc, d, cont


def _err(r, cont):
    return max(np.abs(r["y"] - cont["y"]).max(), np.abs(r["zeta"] - cont["zeta"]).max())


def test_period_to_zero_converges_at_first_order(ex1):
    sc, d, cont = ex1
    e = [_err(reference_run(d, {"period": T}, sc.x0, sc.z0, sc.zeta0, TF, TE), cont)
         for T in (0.04, 0.02, 0.01)]
    # measured: 0.1385, 0.0688, 0.0343 (ratios 2.01, 2.005)
    assert e[2] < 0.05
    assert 1.9 < e[0] / e[1] < 2.1 and 1.9 < e[1] / e[2] < 2.1


def test_send_counts_and_leaders_exact(ex1):
    sc, d, cont = ex1
    r = reference_run(d, {"period": 0.04}, sc.x0, sc.z0, sc.zeta0, TF, TE)
    assert r["sends"].tolist() == [75] * 7            # t = 0, 0.04, ..., 2.96 (not 3.0)
    np.testing.assert_allclose(r["send_times"][5], 0.04 * np.arange(75), atol=1e-13)
    np.testing.assert_allclose(r["z"], cont["z"], rtol=0, atol=1e-12)
    assert all(v == 75 for v in r["delivered"].values())
    assert all(v == 0 for v in r["lost"].values())


def test_zero_threshold_is_sampling_at_the_check_period(ex1):
    sc, d, _ = ex1
    a = reference_run(d, {"period": 0.05}, sc.x0, sc.z0, sc.zeta0, TF, TE)
    b = reference_run(d, {"check_period": 0.05, "trigger": {"c0": 0.0}}, sc.x0, sc.z0,
                      sc.zeta0, TF, TE)
    assert np.array_equal(a["y"], b["y"]) and np.array_equal(a["zeta"], b["zeta"])
    assert a["sends"].tolist() == b["sends"].tolist()


def test_trigger_saves_sends_and_loss_stream(ex1):
    sc, d, cont = ex1
    r = reference_run(d, {"check_period": 0.01, "trigger": {"c0": 0.5, "c1": 2.0, "alpha": 0.1},
                          "loss": 0.2, "seed": 3, "quantization": 0.01},
                      sc.x0, sc.z0, sc.zeta0, TF, TE)
    assert (r["sends"] < 300).all() and (r["sends"] >= 1).all()
    # the loss log follows the documented stream exactly
    for (i, j), nl in r["lost"].items():
        m = r["sends"][j]
        assert nl == sum(bernoulli_lost(3, 0.2, i, j, k) for k in range(m))
        assert nl + r["delivered"][(i, j)] == m
    assert np.isfinite(r["y"]).all()


def test_bernoulli_stream_fraction():
    draws = [bernoulli_lost(11, 0.2, 1, 5, m) for m in range(1, 4001)]
    f = np.mean(draws)
    assert abs(f - 0.2) < 4 * np.sqrt(0.2 * 0.8 / 4000)
    assert not bernoulli_lost(11, 1.0, 1, 5, 0)           # packet 0 is never lost
    assert draws == [bernoulli_lost(11, 0.2, 1, 5, m) for m in range(1, 4001)]

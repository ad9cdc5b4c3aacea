"""Delay brackets (tvof_control.bracket): certified <= truth <= falsified.

References computed a different way: exact delay margins and spectral abscissae
(tvof_control.spectral) for constant delays, the 3/2 theorem of Myshkis/Yorke for
x' = -x(t - tau(t)), and an independent method-of-steps integration with scipy's
DOP853 for the growth a destabilizing witness causes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tvof_control.analysis.bangbang import bang_bang_shape, refine_bang_bang
from tvof_control.bracket import (
    DelayWitness,
    bracket_study,
    delay_bracket,
    delay_bracket_system,
    floquet_multiplier,
)
from tvof_control.certificate import LMIOptionError
from tvof_control.spectral import delay_margin, observer_delay_margin, spectral_abscissa

A_B = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_B = np.array([[-1.0, 0.0], [-1.0, -1.0]])
S1 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
K1_1 = np.array([[0.2712, -0.0051, 0.0], [0.0051, 0.2712, 0.0], [0.0, 0.0, -0.0396]])
L1 = (0.697, 6.000)
FAST = {"families": ("triangle",), "periods": (0.2, 0.27, 0.37), "amplitudes": (1.0,)}


def _method_of_steps(A, Ad, tau, t_end, x0):
    """x' = A x + Ad x(t - tau(t)), constant history x0, DOP853 on chunks of length min tau."""
    step = 0.9 * float(tau(np.linspace(0, t_end, 20001)).min())
    pieces = []  # (t0, t1, dense solution)

    def hist(s):
        if s <= 0:
            return x0
        for t0, t1, sol in reversed(pieces):
            if t0 <= s <= t1:
                return sol(s)
        raise AssertionError(s)

    def rhs(t, x):
        return A @ x + Ad @ hist(t - float(tau(t)))

    t, x = 0.0, x0
    while t < t_end:
        t1 = min(t + step, t_end)
        sol = solve_ivp(rhs, (t, t1), x, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True)
        pieces.append((t, t1, sol.sol))
        t, x = t1, sol.y[:, -1]
    return pieces


def _growth_per_period(A, Ad, w, periods):
    T = w.period
    pieces = _method_of_steps(A, Ad, w, periods * T, np.ones(A.shape[0]))
    ts = np.linspace(0, periods * T, periods * 200 + 1)
    xs = np.array([next(s(t) for t0, t1, s in pieces if t0 <= t <= t1) for t in ts])
    env = [np.abs(xs[(ts >= k * T) & (ts <= (k + 1) * T)]).max() for k in range(periods)]
    half = periods // 2
    return math.exp((math.log(env[-1]) - math.log(env[half])) / (periods - 1 - half))


# ------------------------------------------------------------------ Floquet multipliers


def test_floquet_of_a_constant_signal_is_exp_abscissa():
    for tau in (1.0, 1.6):
        w = DelayWitness("triangle", tau, tau, 3.0, rise=1.5, fall=1.5)
        rho = floquet_multiplier([[0.0]], [[-1.0]], w)
        assert np.isclose(math.log(rho) / 3.0, spectral_abscissa([[0.0]], [[-1.0]], tau),
                          rtol=1e-4)


def test_floquet_matches_independent_simulation():
    # a triangle wave of slope 0.8 below the constant margin 6.1726 that destabilizes
    w = DelayWitness("triangle", 3.2, 5.5, 5.75, rise=2.875, fall=2.875)
    assert w.max_rate == pytest.approx(0.8) and w.sigma < 0.9 * delay_margin(A_B, AD_B)
    rho = floquet_multiplier(A_B, AD_B, w)
    assert rho > 1.04
    sim = _growth_per_period(A_B, AD_B, w, 14)
    assert sim == pytest.approx(rho, rel=0.01)
    stable = DelayWitness("triangle", 0.5, 2.0, 3.75, rise=1.875, fall=1.875)
    r2 = floquet_multiplier(A_B, AD_B, stable)
    assert r2 < 1 and _growth_per_period(A_B, AD_B, stable, 8) < 1


# ------------------------------------------------------------------ brackets


def test_constant_delay_falsified_is_the_exact_margin():
    b = delay_bracket_system(A_B, AD_B, 0.0, order=1, tol=1e-3)
    c, f, w = b  # a 3-tuple
    assert f == delay_margin(A_B, AD_B) and w.kind == "constant" and w(3.0) == f
    assert 6.05 < c <= f and b.ratio == pytest.approx(c / f) and "N=1" in b.method
    ob = delay_bracket(S1, K1_1, L1, 0.0, order=1, tol=1e-3)
    m, lam = observer_delay_margin(S1, K1_1, L1)
    assert ob.falsified == m and ob.witness.lam == pytest.approx(lam)
    assert 0.98 * m < ob.certified < m
    assert "constant delay" in repr(ob) and "bracket" in ob.summary()


def test_scalar_case_three_halves_theorem():
    """x' = -x(t - tau(t)): every delay below 3/2 is stable (Myshkis, Yorke), the constant
    margin is pi/2, so the truth -- and hence every sound falsified value -- is in [1.5, pi/2]."""
    b0 = delay_bracket_system([[0.0]], [[-1.0]], 0.0, order=2, tol=1e-3)
    assert b0.falsified == pytest.approx(math.pi / 2, rel=1e-12)
    assert b0.ratio > 0.998
    b = delay_bracket_system([[0.0]], [[-1.0]], 0.9, order=2, tol=1e-3, **FAST)
    assert 1.5 <= b.falsified <= math.pi / 2 + 1e-12 and b.certified <= b.falsified
    assert b.certified > 1.3


def test_time_varying_witness_below_the_margin_is_admissible():
    b = delay_bracket_system(A_B, AD_B, 0.8, method="bessel-legendre", order=2, tol=1e-3,
                             **FAST)
    margin = delay_margin(A_B, AD_B)
    w = b.witness
    assert w.kind in ("triangle", "bang-bang") and b.falsified == w.sigma < 0.7 * margin
    assert 2.27 < b.certified < b.falsified and 0.5 < b.ratio < 0.65
    t = np.linspace(0, 3 * w.period, 30001)
    tau = w(t)
    assert tau.min() >= 0 and tau.max() <= b.falsified + 1e-12
    assert np.abs(np.diff(tau) / np.diff(t)).max() <= 0.8 + 1e-9
    assert np.abs(w.derivative(t)).max() <= 0.8 + 1e-12
    assert w.multiplier > 1 and w.details["log_multiplier_error"] < math.log(w.multiplier)
    # slightly lower signals of the same shape do not destabilize: a real threshold
    lower = DelayWitness(w.kind, w.tau_low - 0.01 * w.sigma, 0.99 * w.sigma, w.period,
                         w.rise, w.fall, w.hold_high, w.hold_low)
    assert floquet_multiplier(A_B, AD_B, lower) < 1
    assert " wave" in repr(w) and "Floquet multiplier" in w.description


# the rate-limited bang-bang witness of the benchmark at delta = 0.8 (delay_bracket_system
# above the certified 2.8598: ramps 1.953 at the full rate, rest 0.396 at the top, none at
# the bottom; benchmarks/README.md); the best triangle wave needs 3.9301
BANG_08 = (3.8507, 0.8, 1.953, 0.396, 0.0)


def test_bang_bang_witness_is_admissible_and_destabilizing():
    """The refined witness: |tau'| <= delta and 0 <= tau <= sigma exactly, a Floquet
    multiplier > 1 at three resolutions, which agree to better than the growth; 1 % lower
    with the same durations it is stable."""
    h, d, a, b, e = BANG_08
    w = DelayWitness("bang-bang", **bang_bang_shape(h, d, a, b, e))
    assert w.max_rate <= d and w.sigma == h and w.tau_low > 0
    t = np.linspace(0, 3 * w.period, 30001)
    assert np.abs(np.diff(w(t)) / np.diff(t)).max() <= d + 1e-9
    rhos = [floquet_multiplier(A_B, AD_B, w, resolution=r) for r in (24, 48, 96)]
    # all > 1, and the resolutions agree to better than the growth itself (the kinks make
    # the convergence non-monotone: 1.000060 / 1.000160 / 1.000107)
    assert min(rhos) > 1
    assert max(abs(math.log(r / rhos[2])) for r in rhos) < 0.75 * math.log(rhos[2])
    assert "bang-bang" in w.description and "rests 0.396 at the top" in w.description
    # the same durations, 1 % lower: stable (a threshold, not a lucky point)
    low = DelayWitness("bang-bang", **bang_bang_shape(0.99 * h, d, a, b, e))
    assert floquet_multiplier(A_B, AD_B, low, resolution=48) < 1


def test_refine_bang_bang_lowers_a_triangle_threshold():
    """From the full-slope triangle of period 4.24 (destabilizing from 3.93), the
    refinement finds a destabilizing signal below 3.87 with rests of positive length."""
    def growth(x, s):
        w = DelayWitness("bang-bang", **bang_bang_shape(x, 0.8, *s))
        return math.log(floquet_multiplier(A_B, AD_B, w)) / w.period

    assert growth(3.9301, (2.1195, 0.0, 0.0)) > 0
    h, s = refine_bang_bang(growth, (2.1195, 0.0, 0.0), 2.86, 3.9301, 1e-3)
    assert h < 3.87 and growth(h, s) > 0 and s[1] + s[2] > 0.1


@pytest.mark.slow
def test_bang_bang_witness_grows_in_an_independent_simulation():
    """DOP853 method of steps (not the monodromy): the growth per period over 20 periods
    is > 1 and equals the fine Floquet multiplier to 5e-5, at the witness and 1 % above."""
    h, d, a, b, e = BANG_08
    for x in (h, 1.01 * h):
        w = DelayWitness("bang-bang", **bang_bang_shape(x, d, a, b, e))
        rho = floquet_multiplier(A_B, AD_B, w, resolution=96)
        sim = _growth_per_period(A_B, AD_B, w, 20)
        assert sim > 1 and abs(math.log(sim / rho)) < 5e-5, (x, sim, rho)


def test_study_data_for_cli_and_figure():
    d = bracket_study(S1, K1_1, L1, deltas=(0.0,), order=1, tol=1e-2)
    assert set(d) >= {"deltas", "certified", "falsified", "ratio", "method", "witness",
                      "exact_margin"}
    assert d["falsified"][0] == d["exact_margin"] and d["ratio"][0] < 1


def test_bracket_options_are_validated():
    with pytest.raises(LMIOptionError, match="families"):
        delay_bracket_system(A_B, AD_B, 0.5, families=("square",), certified=1.0)
    with pytest.raises(LMIOptionError, match="periods"):
        delay_bracket_system(A_B, AD_B, 0.5, periods=(0.0,), certified=1.0)
    with pytest.raises(LMIOptionError, match="resolution"):
        delay_bracket_system(A_B, AD_B, 0.5, resolution=2, certified=1.0)
    with pytest.raises(LMIOptionError, match="tol"):
        delay_bracket(S1, K1_1, L1, 0.5, tol=float("nan"))


def test_design_delay_report_has_the_bracket(monkeypatch):
    import tvof_control as tv
    from tvof_control.synthesis.algorithm import Design

    d = tv.examples.example1().design()
    fixed = {"jensen": 0.51, "wirtinger": 0.59}
    monkeypatch.setattr(Design, "certified_delay", lambda self, m, tol=1e-3, order=None: fixed[m])
    rep = d.delay_report(tol=1e-2)
    b = rep.bracket
    assert b["certified"] == 0.59 and b["method"] == "wirtinger"
    assert b["falsified"] <= rep.margin + 1e-12
    assert b["ratio"] == pytest.approx(0.59 / b["falsified"])
    assert "bracket at delta" in rep.summary() and "witness" in rep.summary()
    assert d.delay_report(tol=1e-2, bracket=False).bracket is None


# ------------------------------------------------------------------ property (slow)


@pytest.mark.slow
def test_certified_never_exceeds_falsified_random():
    hyp = pytest.importorskip("hypothesis")
    st = hyp.strategies

    @hyp.settings(max_examples=25, deadline=None, derandomize=True)
    @hyp.given(st.integers(0, 10_000), st.sampled_from([0.0, 0.3, 0.7]))
    def check(seed, delta):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(1, 3))
        A = rng.standard_normal((n, n)) - 1.0 * np.eye(n)
        Ad = rng.standard_normal((n, n))
        hyp.assume(np.linalg.eigvals(A + Ad).real.max() < -0.05)
        m = delay_margin(A, Ad)
        hyp.assume(np.isfinite(m) and m < 30)
        b = delay_bracket_system(A, Ad, delta, order=2, tol=2e-3, **FAST)
        assert b.certified <= b.falsified <= m, (seed, delta, b)

    check()

"""The certified sampling period (issue 26, item 6: the input-delay approach) against exact
sampled-data maps, which are checked against a direct integration of the sampled error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import tvof_control as tv
from tvof_control.analysis import SampledMargin, max_sampling_period, sampled_spectral_radius
from tvof_control.errors import DelayError, ProblemClassError, ShapeError
from tvof_control.lmi import verify_certificate

S_OSC = np.array([[0.0, 1.0], [-1.0, 0.0]])
K_OSC = 0.5 * np.eye(2)


def _integrated_radius(S, K1, lam, T, tau):
    """The same recursion, by integrating e' = S e - lam K1 e(stamp) over one period for
    every basis vector of the lifted state (solve_ivp, no matrix exponential)."""
    q = S.shape[0]
    d = int(np.floor(tau / T + 1e-12))
    r = tau - d * T
    blocks = d + 2
    C = np.zeros((blocks * q, blocks * q))
    for j in range(blocks * q):
        hist = np.zeros(blocks * q)
        hist[j] = 1.0
        e = [hist[b * q:(b + 1) * q] for b in range(blocks)]   # e_k, e_{k-1}, ...
        old, new = e[d + 1], e[d]                               # stamps (k-d-1)T, (k-d)T

        def rhs(t, x, held):
            return S @ x - lam * K1 @ held

        x = e[0]
        if r > 0:
            x = solve_ivp(rhs, (0, r), x, args=(old,), rtol=1e-12, atol=1e-14).y[:, -1]
        x = solve_ivp(rhs, (r, T), x, args=(new,), rtol=1e-12, atol=1e-14).y[:, -1]
        C[:q, j] = x
        C[q:, j] = hist[:-q]
    return float(np.max(np.abs(np.linalg.eigvals(C))))


@pytest.mark.parametrize(("lam", "T", "tau"), [(0.5, 0.3, 0.0), (2.0, 0.4, 0.1),
                                               (1.2, 0.25, 0.5), (2.0, 0.7, 0.7)])
def test_the_exact_sampled_map_equals_a_direct_integration(lam, T, tau):
    ref = _integrated_radius(S_OSC, K_OSC, lam, T, tau)
    assert abs(sampled_spectral_radius(S_OSC, K_OSC, lam, T, delay=tau) - ref) < 1e-9


def test_scalar_maps_have_their_closed_forms():
    # e' = -k e(stamp), zero delay: e_{k+1} = (1 - kT) e_k
    for k, T in [(1.0, 0.5), (2.0, 0.9), (1.0, 2.5)]:
        assert abs(sampled_spectral_radius([[0.0]], [[k]], 1.0, T) - abs(1 - k * T)) < 1e-12


@pytest.fixture(scope="module")
def osc():
    return max_sampling_period(S_OSC, K_OSC, (0.5, 2.0), sigma=0.1, tol=1e-3)


def test_the_certified_period_is_never_contradicted_by_the_exact_maps(osc):
    assert isinstance(osc, SampledMargin) and osc.period > 0
    assert abs(osc.delay_bound - osc.sigma - osc.period) < 1e-12
    lams = np.linspace(0.5, 2.0, 13)
    for T in np.linspace(osc.period / 20, osc.period, 12):
        delays = sorted({0.0, osc.sigma / 2, osc.sigma, *(T * np.arange(0, 3)[
            T * np.arange(0, 3) <= osc.sigma])})
        worst = max(sampled_spectral_radius(S_OSC, K_OSC, lam, T, delay=tau)
                    for lam in lams for tau in delays)
        assert worst < 1.0, (T, worst)


def test_the_exact_upper_bound_is_the_first_instability(osc):
    assert osc.period < osc.exact_upper < np.inf
    lams = np.unique(np.concatenate([[0.5, 2.0], np.linspace(0.5, 2.0, 65)]))

    def worst(T):
        return max(sampled_spectral_radius(S_OSC, K_OSC, lam, T, delay=tau)
                   for lam in lams for tau in (0.0, osc.sigma))

    assert worst(osc.exact_upper * (1 + 1e-6)) >= 1.0 > worst(osc.exact_upper * (1 - 1e-6))
    assert 0 < osc.ratio < 1


def test_the_certificate_is_a_rate_free_certificate_that_verifies(osc):
    c = osc.certificate
    assert c.feasible and c.delta is None and abs(c.sigma - osc.delay_bound) < 1e-12
    assert verify_certificate(c, S_OSC, K_OSC).ok
    assert "T <= " in osc.summary() and "not: per-link delays, loss" in osc.summary()


def test_example_1_from_its_design():
    sc = tv.examples.example1()
    d = tv.design(sc.problem, K2=sc.K2, K1=sc.K1)
    m = max_sampling_period(d, tol=1e-3)
    # the rate-free Wirtinger bound of the paper's K1 (0.5111 s) less sigma = 0.06 s
    assert abs(m.period - 0.4511) < 2e-3 and m.sigma == 0.06
    assert m.period < m.exact_upper < 0.605 * 2      # below twice the exact delay margin
    assert repr(m).startswith("SampledMargin(period=0.45")


def test_refusals_name_what_is_wrong():
    with pytest.raises(ShapeError, match="give S, K1, lambda_range and sigma"):
        max_sampling_period(S_OSC, K_OSC, (0.5, 2.0))
    with pytest.raises(DelayError):
        max_sampling_period(S_OSC, K_OSC, (0.5, 2.0), sigma=-1.0)
    with pytest.raises(ShapeError, match="K1 must be 2 x 2"):
        max_sampling_period(S_OSC, np.eye(3), (0.5, 2.0), sigma=0.1)
    with pytest.raises(ShapeError, match="period"):
        sampled_spectral_radius(S_OSC, K_OSC, 1.0, 0.0)
    with pytest.raises(ShapeError, match="more than 1000 periods"):
        sampled_spectral_radius(S_OSC, K_OSC, 1.0, 1e-3, delay=2.0)
    sc = tv.examples.directed_example()
    d = tv.design(sc.problem, K2=sc.K2, K1=sc.K1)
    with pytest.raises(ProblemClassError, match="stamps differ"):
        max_sampling_period(d)


def test_simulated_sampled_links_agree_with_the_bracket():
    """Example 1 on sampled links (its own time-varying delay): at the certified period the
    observer error converges; well above the exact bound it grows."""
    sc = tv.examples.example1()
    d = tv.design(sc.problem, K2=sc.K2, K1=sc.K1)
    m = max_sampling_period(d, tol=1e-3)

    def error_norms(T):
        sim = tv.simulate(d, t_final=40.0, x0=sc.x0, z0=sc.z0, zeta0=sc.zeta0,
                          communication=tv.Communication(period=T))
        e = np.asarray(sim.observer_error)
        return np.linalg.norm(e.reshape(e.shape[0], -1), axis=1)

    ok = error_norms(m.period)
    assert ok[-1] < 1e-5 * ok[0]                      # measured 2.2e-6 relative
    bad = error_norms(1.8 * m.exact_upper)
    assert bad[-1] > 1e3 * bad[0]                     # measured 1.3e5 relative at T = 2.0

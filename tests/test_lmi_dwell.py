"""Dwell-time certificates for switching topologies (tvof_control.lmi.dwell).

The fast tests use two 2-follower topologies with different spectra and eigenvectors
(S a rotation, K1 = 0.5 I): the exact constant-delay margin of the frozen topologies is
0.58025, the common functional of order 2 stops at 0.5742, the dwell-time functional
(dwell 5 s) reaches 0.5797. The slow tests check the paper's K1 at 0.995 of the exact
margin and simulate adversarial switching at exactly the dwell time.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tvof_control import lmi
from tvof_control.errors import CertificateError, LMIOptionError, TopologyError
from tvof_control.lmi import Certificate, verify_certificate
from tvof_control.lmi.dwell import certify_observer_dwell, dwell_delay_margin
from tvof_control.lmi.dwell_blocks import dwell_modes
from tvof_control.spectral import observer_delay_margin

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
K1 = 0.5 * np.eye(2)
L1 = np.array([[2.0, -1.0], [-1.0, 1.0]])   # path 1-2, follower 1 informed
L3 = np.array([[3.0, -1.0], [-1.0, 1.0]])   # path 1-2, follower 1 informed twice
LAM = (float(np.linalg.eigvalsh(L1)[0]), float(np.linalg.eigvalsh(L3)[-1]))
MARGIN = 0.580249119728629       # exact, lambda = 2 + sqrt(2) (observer_delay_margin)
SIGMA = 0.577                    # above the common functional's 0.5742, below the margin


def test_frozen_margin_is_the_exact_one():
    modes = dwell_modes([L1, L3])
    assert [len(m.eigenvalues) for m in modes] == [2, 2]
    for m, L in zip(modes, (L1, L3), strict=True):
        assert np.allclose(sum(m.projectors), np.eye(2), atol=1e-14)
        rebuilt = sum(w * P for w, P in zip(m.eigenvalues, m.projectors, strict=True))
        assert np.allclose(rebuilt, L, atol=1e-13)
    assert dwell_delay_margin(S, K1, modes) == pytest.approx(MARGIN, rel=1e-9)
    assert observer_delay_margin(S, K1, LAM)[0] == pytest.approx(MARGIN, rel=1e-9)


def test_dwell_certificate_beyond_the_common_functional_and_verified(tmp_path):
    cert = lmi.certify_observer_gain(S, K1, LAM, SIGMA, 0.0, "bessel-legendre", order=2,
                                     switching="dwell", laplacians=[L1, L3], dwell=5.0,
                                     pieces=1)
    assert cert.feasible and cert.lyapunov == "mode-dependent"
    assert cert.switching_class == "dwell >= 5"
    sw = cert.switching
    assert (sw["class"], sw["dwell"], sw["alpha"], sw["mu"], sw["pieces"]) == \
        ("dwell", 5.0, 0.0, 1.0, 1)
    assert np.allclose(sw["eigenvalues"][1], [2 - np.sqrt(2), 2 + np.sqrt(2)], rtol=1e-12)
    assert {"P@0.0.0", "P@0.1.1", "P@1.1.0", "S", "R"} <= set(cert.matrices)
    assert any(k.startswith("jump[G1->G2]") for k in cert.margin)
    assert "switching: dwell time >= 5.0" in cert.summary()
    # the common functional (arbitrary switching) does not certify this sigma
    assert not lmi.certify_observer_gain(S, K1, LAM, SIGMA, 0.0, "bessel-legendre",
                                         order=2).feasible
    v = verify_certificate(cert, S, K1)
    assert v.ok and v.worst_margin == pytest.approx(cert.worst_margin, rel=1e-9)
    # a perturbed certificate fails, and so does another K1 or an edited claim
    P = cert.matrices["P@1.0.0"]
    assert not verify_certificate(cert.with_matrices(**{"P@1.0.0": P + 0.2 * np.eye(6)}),
                                  S, K1).ok
    assert not verify_certificate(cert, S, 1.3 * K1).ok
    assert not verify_certificate(replace(cert, sigma=0.62), S, K1).ok
    bad = replace(cert, switching=dict(sw, eigenvalues=[[1.0, 2.0], [1.0, 3.0]]))
    with pytest.raises(CertificateError, match="eigenvalue groups"):
        verify_certificate(bad, S, K1)
    with pytest.raises(CertificateError, match="pieces"):
        verify_certificate(replace(cert, switching=dict(sw, pieces=0)), S, K1)
    with pytest.raises(CertificateError, match="lambda_range does not apply"):
        verify_certificate(cert, S, K1, lambda_range=LAM)
    # a file keeps the switching class and the Laplacians
    back = Certificate.load(cert.save(tmp_path / "dwell"))
    assert back.switching == sw and np.array_equal(back.system["L"], np.stack([L1, L3]))
    assert verify_certificate(back, S, K1).ok


def test_dwell_certificate_never_beyond_the_frozen_margin():
    assert not certify_observer_dwell(S, K1, [L1, L3], 5.0, 1.005 * MARGIN, 0.0,
                                      "wirtinger", pieces=1).feasible


def test_dwell_time_varying_delay_plain_functional():
    cert = certify_observer_dwell(S, K1, [L1, L3], 5.0, 0.3, 0.2, "wirtinger", pieces=1)
    assert cert.feasible and cert.delay_model == "time-varying" and "Q" in cert.matrices
    assert cert.matrices["P@0.0.0"].shape == (2, 2) and "R12@1.1" in cert.matrices
    assert verify_certificate(cert, S, K1).ok
    assert not verify_certificate(cert.with_matrices(Q=-cert.matrices["Q"]), S, K1).ok


def test_dwell_refusals_name_what_is_wrong():
    args = dict(switching="dwell", laplacians=[L1, L3], dwell=5.0)
    with pytest.raises(TopologyError, match=r"topology 2 \(G2\).*not symmetric"):
        certify_observer_dwell(S, K1, [L1, np.array([[2.0, -1.0], [0.0, 1.0]])], 5.0, 0.1, 0.0)
    with pytest.raises(TopologyError, match="at least two topologies"):
        certify_observer_dwell(S, K1, [L1], 5.0, 0.1, 0.0)
    with pytest.raises(TopologyError, match="not positive definite"):
        certify_observer_dwell(S, K1, [L1, np.array([[1.0, -1.0], [-1.0, 1.0]])], 5.0, 0.1, 0.0)
    with pytest.raises(LMIOptionError, match="written for"):
        certify_observer_dwell(S, K1, [L1, L3], 5.0, 0.1, 0.1, "delay-product")
    with pytest.raises(LMIOptionError, match="dwell must be finite"):
        certify_observer_dwell(S, K1, [L1, L3], np.inf, 0.1, 0.0)
    with pytest.raises(LMIOptionError, match="pieces"):
        certify_observer_dwell(S, K1, [L1, L3], 5.0, 0.1, 0.0, pieces=0)
    with pytest.raises(LMIOptionError, match="needs laplacians"):
        lmi.certify_observer_gain(S, K1, LAM, 0.1, 0.0, switching="dwell")
    with pytest.raises(LMIOptionError, match="used with switching='dwell' only"):
        lmi.max_certified_delay(S, K1, LAM, 0.0, laplacians=[L1, L3])
    with pytest.raises(LMIOptionError, match="used with switching='dwell' only"):
        lmi.certify_observer_gain(S, K1, LAM, 0.1, 0.0, pieces=2)
    with pytest.raises(LMIOptionError, match="unknown switching"):
        lmi.max_certified_delay(S, K1, LAM, 0.0, switching="average")
    with pytest.raises(LMIOptionError, match="alpha = 0"):
        lmi.certify_observer_gain(S, K1, LAM, 0.1, 0.0, alpha=0.1, **args)
    with pytest.raises(LMIOptionError, match="outside lambda_range"):
        lmi.certify_observer_gain(S, K1, (0.5, 3.0), 0.1, 0.0, **args)
    with pytest.raises(LMIOptionError, match="decay_rate"):
        lmi.observer_gain(S, LAM, 0.1, 0.0, objective="decay_rate", **args)
    # a network too large for the stacked jump LMI is refused before anything is built
    big = [np.eye(201) * 2 - np.eye(201, k=1) - np.eye(201, k=-1) + np.diag([1.0] + [0] * 200)]
    big.append(big[0] + np.diag([0.0] * 200 + [1.0]))
    with pytest.raises(LMIOptionError, match="jump LMI has 1206 rows"):
        certify_observer_dwell(S, K1, big, 5.0, 0.1, 0.0)
    with pytest.raises(LMIOptionError, match="switching"):
        lmi.LMIOptions(switching="average")


def test_observer_gain_with_dwell_certificate():
    K, cert = lmi.observer_gain(S, LAM, 0.3, 0.0, "wirtinger", switching="dwell",
                                laplacians=[L1, L3], dwell=5.0, pieces=1)
    assert cert.feasible and cert.switching["class"] == "dwell" and cert.method == "wirtinger"
    assert verify_certificate(cert, S, K).ok
    assert observer_delay_margin(S, K, LAM)[0] > 0.3


# ------------------------------------------------------------------ slow: the paper's K1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["example1", "example2"])
def test_paper_gain_dwell_certified_within_half_percent(name):
    from tvof_control.examples import paper

    sc = getattr(paper, name)()
    pr = sc.problem
    margin, _ = observer_delay_margin(pr.S, sc.K1, pr.lambda_range)
    Ls = [G.L_F for G in pr.topologies]
    assert dwell_delay_margin(pr.S, sc.K1, dwell_modes(Ls)) == pytest.approx(margin, rel=1e-8)
    cert = certify_observer_dwell(pr.S, sc.K1, Ls, pr.switching.dwell_time, 0.995 * margin,
                                  0.0, order=2, pieces=1)
    assert cert.feasible and cert.switching["dwell"] == 10.0
    assert verify_certificate(cert, pr.S, sc.K1).ok


# ------------------------------------------------------------------ slow: simulation


def _simulate(Ls, h, T_d, intervals, e0, rng_first=0):
    """Stacked error e' = (I x S) e - (L_sigma x K1) e(t - h), constant delay h, constant
    initial function e0; the switching is chosen greedily: at every switch (exactly every
    T_d) the topology whose next T_d seconds end with the largest |e| (method of steps,
    DOP853, pieces no longer than h so that the delayed value is in finished pieces)."""
    N = Ls[0].shape[0]
    A = np.kron(np.eye(N), S)
    Bs = [np.kron(L, K1) for L in Ls]
    steps = int(np.ceil(T_d / h))
    dt = T_d / steps

    def run(hist, t0, B):
        # hist: list of (t_start, t_end, dense) pieces
        pieces = list(hist)
        for k in range(steps):
            a, b = t0 + k * dt, t0 + (k + 1) * dt

            def past(t, pieces=pieces):
                s = t - h
                if s <= 0:
                    return e0
                for (ta, tb, sol) in reversed(pieces):
                    if ta - 1e-12 <= s <= tb + 1e-12:
                        return sol(s)
                raise AssertionError("delayed value not in the history")

            y0 = pieces[-1][2](pieces[-1][1]) if pieces else e0
            sol = solve_ivp(lambda t, y: A @ y - B @ past(t), (a, b), y0, method="DOP853",
                            rtol=1e-10, atol=1e-12, dense_output=True).sol
            pieces.append((a, b, sol))
        return pieces

    hist: list = []
    peaks = []
    mode = rng_first
    for k in range(intervals):
        t0 = k * T_d
        if k > 0:  # the adversary: the topology that grows most over the next dwell
            ends = [np.linalg.norm(run(hist[-(steps + 2):], t0, B)[-1][2](t0 + T_d))
                    for B in Bs]
            mode = int(np.argmax(ends))
        hist = run(hist, t0, Bs[mode])[-(2 * steps + 2):]
        ts = np.linspace(t0, t0 + T_d, 200)
        peaks.append(max(np.linalg.norm(_at(hist, t)) for t in ts))
    return np.array(peaks)


def _at(hist, t):
    for (ta, tb, sol) in reversed(hist):
        if ta - 1e-12 <= t <= tb + 1e-12:
            return sol(t)
    raise AssertionError("t not in the history")


@pytest.mark.slow
def test_adversarial_switching_at_the_dwell_time_does_not_grow():
    T_d = 5.0
    cert = certify_observer_dwell(S, K1, [L1, L3], T_d, SIGMA, 0.0, order=2, pieces=1)
    assert cert.feasible
    e0 = np.array([1.0, 0.0, 0.0, 1.0])
    peaks = _simulate([L1, L3], SIGMA, T_d, 12, e0)
    # every dwell interval's peak of |e| below the first one's, and the last one lower
    assert np.all(peaks[1:] <= peaks[0] * (1 + 1e-9))
    assert peaks[-1] < 0.9 * peaks[0]
    # the adversary is effective: beyond the frozen margin the same switching grows
    grow = _simulate([L1, L3], 1.1 * MARGIN, T_d, 12, e0)
    assert grow[-1] > 2.0 * grow[0]


def test_design_with_the_dwell_certificate():
    import tvof_control as tv
    from tvof_control.examples.paper import example2

    sc = example2()
    d = tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"switching": "dwell", "method": "jensen", "pieces": 1})
    cert = d.certificate
    assert cert.feasible and cert.switching_class == "dwell >= 10"
    assert cert.sigma == sc.problem.delay.sigma and cert.delta == sc.problem.delay.delta
    assert np.array_equal(cert.system["L"], np.stack([G.L_F for G in sc.problem.topologies]))
    assert verify_certificate(cert, sc.problem.S, d.K1).ok
    with pytest.raises(LMIOptionError, match="pieces"):
        tv.design(sc.problem, K2=sc.K2, K1="lmi", lmi_options={"switching": "dwell",
                                                                "pieces": 40})


def test_lmi_options_dwell_fields():
    o = lmi.LMIOptions(switching="dwell", laplacians=[L1, L3], dwell=5, pieces=1)
    assert o.laplacians == (((2.0, -1.0), (-1.0, 1.0)), ((3.0, -1.0), (-1.0, 1.0)))
    assert o.dwell == 5.0 and o == lmi.LMIOptions.from_mapping(o.as_dict())
    with pytest.raises(LMIOptionError, match="dwell"):
        lmi.LMIOptions(dwell=-1.0)
    with pytest.raises(LMIOptionError, match="laplacians must be"):
        lmi.LMIOptions(laplacians=[[1.0, "a"]])


def test_design_refuses_other_topologies_for_the_dwell_certificate():
    import tvof_control as tv
    from tvof_control.examples.paper import example2

    sc = example2()
    with pytest.raises(LMIOptionError, match="problem's own topologies"):
        tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"switching": "dwell", "laplacians": [L1, L3], "dwell": 5.0})


@pytest.mark.slow
def test_design_certified_delay_with_the_dwell_functional():
    import tvof_control as tv
    from tvof_control.examples.paper import example2

    sc = example2()
    d = tv.design(sc.problem, K2=sc.K2, K1=sc.K1)
    common = d.certified_delay("jensen", tol=1e-2)
    dwell = d.certified_delay("jensen", tol=1e-2, switching="dwell")
    assert common - 1e-2 <= dwell < d.delay_margin[0]

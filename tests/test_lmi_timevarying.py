"""Stronger time-varying-delay LMIs: methods "generalized-rcc", "delay-product", "extended-product".

Independent references:
- the generalized reciprocally convex inequality and the quadratic
  negative-determination lemma are checked on random data (no LMI involved);
- with Park's slack values the new implementation rebuilds the blocks of
  ``"bessel-legendre"`` (written separately in tvof_control.lmi.blocks.phi_lk);
- certified delays stay below the exact constant-delay margin of
  ``tvof_control.spectral`` and below the destabilizing delay signals found by
  ``tvof_control.analysis.bracket`` (Floquet multipliers), and above the published
  Wirtinger values (Seuret & Gouaisbaut, Automatica 49 (2013), Table 2:
  4.703 / 2.420 / 2.137 for mu = 0.1 / 0.5 / 0.8), which they extend;
- a certificate is re-checked between its corners (tau and tau' on a grid),
  not only at the corners the LMI imposes.
"""

from __future__ import annotations

import numpy as np
import pytest

from tvof_control import lmi
from tvof_control.errors import LMIOptionError
from tvof_control.lmi import timevarying as tv
from tvof_control.lmi.certificate import Certificate, verify_certificate
from tvof_control.spectral import delay_margin

A_B = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_B = np.array([[-1.0, 0.0], [-1.0, -1.0]])
EXACT_B = 6.172581371221287  # exact constant-delay margin (spectral, tests/test_lmi_bessel.py)
# the falsified ends of delay_bracket_system (destabilizing periodic delays confirmed by
# Floquet multipliers; docs/theory/lmi.md sections 3b and 8): delta = 0.5 -> 4.2162, 0.8 ->
# 3.8501 (rate-limited bang-bang waves, searched above the certified value,
# benchmarks/README.md; tests/test_bracket.py re-checks one of the same family)
FALSIFIED_B = {0.1: EXACT_B, 0.5: 4.2162, 0.8: 3.8501}


# ------------------------------------------------------------------ the two lemmas


def test_generalized_reciprocally_convex_inequality_on_random_data():
    """(1/a) u'Ru + (1/(1-a)) v'Rv >= [u;v]'[[R + (1-a)X1, aY1 + (1-a)Y2], [*, R + aX2]][u;v]
    whenever [[R - X1, Y1], [*, R]] >= 0 and [[R, Y2], [*, R - X2]] >= 0; with
    Y1 = Y2 = Y and X1, X2 > 0 it exceeds Park's bound [[R, Y], [*, R]] (why it is stronger)."""
    rng = np.random.default_rng(7)
    m = 3
    worst = np.inf
    for _ in range(300):
        B = rng.standard_normal((m, m))
        R = B @ B.T + 0.1 * np.eye(m)
        L = np.linalg.cholesky(R)
        # Y1 = L C L' with ||C|| < 1 and X1 <= R - Y1 R^-1 Y1' keep the first matrix PSD
        C1 = rng.standard_normal((m, m))
        C2 = C1 if _ % 2 else rng.standard_normal((m, m))
        C1 *= 0.9 / np.linalg.norm(C1, 2)
        C2 *= 0.9 / np.linalg.norm(C2, 2)
        Y1, Y2 = L @ C1 @ L.T, L @ C2 @ L.T
        X1 = R - Y1 @ np.linalg.solve(R, Y1.T) - 0.01 * np.eye(m)
        X2 = R - Y2.T @ np.linalg.solve(R, Y2) - 0.01 * np.eye(m)
        for M in (np.block([[R - X1, Y1], [Y1.T, R]]), np.block([[R, Y2], [Y2.T, R - X2]])):
            assert np.linalg.eigvalsh(M).min() > -1e-9
        mats = {"X1": X1, "X2": X2, "Y1": Y1, "Y2": Y2}
        for a in (1e-3, 0.2, 0.5, 0.9, 1 - 1e-3):
            u, v = rng.standard_normal(m), rng.standard_normal(m)
            lhs = u @ R @ u / a + v @ R @ v / (1 - a)
            bound = tv.grcc_bound(R, mats, 0, a, 1 - a, np.block)
            w = np.concatenate([u, v])
            worst = min(worst, (lhs - w @ bound @ w) / lhs)
            if _ % 2:  # Y1 = Y2: Park's lemma applies with the same Y
                park = np.block([[R, Y1], [Y1.T, R]])
                assert w @ bound @ w > w @ park @ w
    assert worst > -1e-12


def test_quadratic_negative_determination_lemma_and_why_the_tangent_block():
    """f(0) < 0, f(h) < 0, f(0) - h^2 f2 < 0 => f < 0 on [0, h] (random matrix quadratics);
    a concave f negative at both ends but positive inside violates the tangent condition."""
    rng = np.random.default_rng(3)
    h = 1.0
    checked = 0
    for _ in range(2000):
        F0, F1, F2 = (rng.standard_normal((3, 3)) for _ in range(3))
        F0, F1, F2 = -F0 @ F0.T - 2.0 * np.eye(3), F1 + F1.T, F2 + F2.T

        def f(s, F0=F0, F1=F1, F2=F2):
            return F0 + s * F1 + s * s * F2

        conds = (f(0.0), f(h), F0 - h * h * F2)
        if all(np.linalg.eigvalsh(M).max() < 0 for M in conds):
            checked += 1
            for s in np.linspace(0, h, 41):
                assert np.linalg.eigvalsh(f(s)).max() < 0
    assert checked > 20
    # scalar counterexample: f(s) = -1 + 4 s (h - s) / h^2 * 2: f(0) = f(h) = -1, f(h/2) = 1
    f0, f1, f2 = -1.0, 8.0 / h, -8.0 / h**2
    assert f0 < 0 and f0 + f1 * h + f2 * h * h < 0 and f0 + f1 * h / 2 + f2 * h * h / 4 > 0
    assert f0 - h * h * f2 > 0  # the tangent block refuses it


def test_monomials_evaluate_the_tangent_block():
    """The tangent block is Phi(0) - h^2 Phi_2, with Phi_2 fitted from three delays."""
    cert = lmi.certify_delay_system(A_B, AD_B, 3.0, 0.5, "delay-product", order=1)
    assert cert.feasible
    h, d = 3.0, 0.5

    def phi(kind, td=d):
        return tv.phi_tv("delay-product", 1, 2, cert.matrices, h, h * h, kind, td, d,
                         bmat=np.block, A=A_B, Ad=AD_B)

    p0, pm, ph = phi(0.0), phi(h / 2), phi(h)
    F2 = 2 * (p0 - 2 * pm + ph) / h**2  # second difference
    np.testing.assert_allclose(phi("tangent"), p0 - h * h * F2, atol=1e-9 * np.abs(p0).max())
    np.testing.assert_allclose(phi("0"), p0, atol=1e-12)
    np.testing.assert_allclose(phi("h"), ph, atol=1e-12)


# ------------------------------------------------------------------ the LMIs


@pytest.mark.parametrize("N", [1, 2])
def test_park_slacks_rebuild_the_bessel_legendre_blocks(N):
    """X1 = X2 = 0, Y1 = Y2 = R12 turns a bessel-legendre certificate into a
    generalized-rcc one with the same blocks (two separate implementations agree)."""
    cert = lmi.certify_delay_system(A_B, AD_B, 2.0, 0.5, "bessel-legendre", order=N)
    assert cert.feasible
    old = dict((name, M) for name, _, M in
               lmi.build_analysis_lmi(A_B, AD_B, 2.0, 0.5, "bessel-legendre",
                                      order=N).numeric_blocks(cert.matrices))
    new = lmi.build_analysis_lmi(A_B, AD_B, 2.0, 0.5, "generalized-rcc", order=N)
    blocks = new.numeric_blocks(tv.park_embedding(cert.matrices, N))
    names = [b for b, _, _ in blocks]
    assert names[:4] == list(k for k in old if k.startswith("LMI"))
    for name, _kind, M in blocks:
        ref = old.get({"GRCC1": "RCC", "GRCC2": "RCC"}.get(name, name))
        np.testing.assert_allclose(M, ref, atol=1e-13, rtol=0)
    moved = Certificate(True, "generalized-rcc", "hand", tv.park_embedding(cert.matrices, N), {},
                        cert.vertices, 2.0, 0.5, order=N, system=cert.system)
    assert verify_certificate(moved, A_B, AD_B).ok


# fixed delays on the benchmark (delta = 0.5, order 1): bessel-legendre N = 1 certifies up to
# 2.4209 (docs/theory/lmi.md), generalized-rcc 2.438, delay-product 3.113 (bisection, 1e-2),
# extended-product 3.2029 (tol 1e-3): 3.15 separates the last two
@pytest.mark.parametrize("method,h,ok", [
    ("bessel-legendre", 2.43, False),
    ("generalized-rcc", 2.43, True),
    ("generalized-rcc", 2.50, False),
    ("delay-product", 3.05, True),
    ("delay-product", 3.15, False),
    ("delay-product", 3.20, False),
    ("extended-product", 3.15, True),
    ("extended-product", 3.25, False),
])
def test_benchmark_fixed_delays(method, h, ok):
    cert = lmi.certify_delay_system(A_B, AD_B, h, 0.5, method, order=1)
    assert cert.feasible is ok, (method, h, cert.worst_margin)
    # every certified delay is below the exact constant margin and the falsified bound
    assert not ok or h < FALSIFIED_B[0.5] < EXACT_B


def test_delay_product_certificate_verified_perturbed_refused_and_between_corners():
    """verify_certificate (numpy) rebuilds every block, refuses a perturbed P1, T1 or slack,
    and the LMI holds between its corners (tau, tau' on a grid), not only at them."""
    h, d = 3.0, 0.5
    cert = lmi.certify_delay_system(A_B, AD_B, h, d, "delay-product", order=1)
    assert cert.feasible
    v = verify_certificate(cert, A_B, AD_B)
    assert v.ok and abs(v.worst_margin - cert.worst_margin) < 1e-12
    assert {"LMI[Ad, tangent, tau'=0.5]", "P+S/h, tau=h", "T1", "T2", "GRCC1", "GRCC2"} <= set(
        v.margins)
    m = cert.matrices
    bad = {
        "P1": m["P1"] + 0.5 * np.eye(m["P1"].shape[0]) * np.linalg.norm(m["P1"], 2),
        "T1": -m["T1"],
        "X1": m["X1"] + 10 * np.linalg.norm(m["R"], 2) * np.eye(m["X1"].shape[0]),
        "Y2": m["Y2"] + 10 * np.linalg.norm(m["R"], 2) * np.eye(m["Y2"].shape[0]),
    }
    for k, M in bad.items():
        assert not verify_certificate(cert.with_matrices(**{k: M}), A_B, AD_B).ok, k
    edited = Certificate(**{**cert.__dict__, "sigma": 3.6})
    assert not verify_certificate(edited, A_B, AD_B).ok
    for tau in np.linspace(0, h, 13):
        for td in np.linspace(-d, d, 5):
            M = tv.phi_tv("delay-product", 1, 2, m, h, h * h, float(tau), td, d,
                          bmat=np.block, A=A_B, Ad=AD_B)
            assert np.linalg.eigvalsh(M).max() < 0, (tau, td)


def test_extended_product_rate_slacks_verified_perturbed_refused_and_between_corners():
    """"extended-product": one set of slack matrices per sign of tau'; between the rate
    corners the LMI holds with the affine interpolation of the two sets (the claim of
    docs/theory/lmi.md 3b, re-checked on a (tau, tau') grid), Q may be indefinite (only
    S + Q >= 0 is imposed), and it certifies where delay-product of the same order cannot."""
    h, d = 2.72, 0.8
    assert not lmi.certify_delay_system(A_B, AD_B, h, d, "delay-product", order=1).feasible
    cert = lmi.certify_delay_system(A_B, AD_B, h, d, "extended-product", order=1)
    assert cert.feasible
    v = verify_certificate(cert, A_B, AD_B)
    assert v.ok and abs(v.worst_margin - cert.worst_margin) < 1e-12
    assert {"GRCC1", "GRCC1, tau'=+d", "GRCC2, tau'=+d", "S+Q"} <= set(v.margins)
    assert "Q" not in v.margins
    m = cert.matrices
    # the two sets differ: one set would not do (delay-product's infeasibility above)
    assert np.linalg.norm(m["Y1"] - m["Y1+"]) > 1e-3 * np.linalg.norm(m["Y1"])
    big = 10 * np.linalg.norm(m["R"], 2)
    for k in ("X1+", "X2+"):
        M = m[k] + big * np.eye(m[k].shape[0])
        assert not verify_certificate(cert.with_matrices(**{k: M}), A_B, AD_B).ok, k
    swapped = cert.with_matrices(**{k + "+": m[k] for k in tv.SLACKS},
                                 **{k: m[k + "+"] for k in tv.SLACKS})
    assert not verify_certificate(swapped, A_B, AD_B).ok
    for tau in np.linspace(0, h, 13):
        for td in np.linspace(-d, d, 7):
            w = (td + d) / (2 * d)
            mm = {**m, **{k: (1 - w) * m[k] + w * m[k + "+"] for k in tv.SLACKS}}
            M = tv.phi_tv("delay-product", 1, 2, mm, h, h * h, float(tau), td, d,
                          bmat=np.block, A=A_B, Ad=AD_B)
            assert np.linalg.eigvalsh(M).max() < 0, (tau, td)
            RN = np.kron(np.diag([1.0, 3.0]), m["R"])
            for M in (np.block([[RN - mm["X1"], mm["Y1"]], [mm["Y1"].T, RN]]),
                      np.block([[RN, mm["Y2"]], [mm["Y2"].T, RN - mm["X2"]]])):
                assert np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0


def test_certificate_file_round_trip(tmp_path):
    cert = lmi.certify_delay_system(A_B, AD_B, 2.1, 0.8, "generalized-rcc", order=1)
    assert cert.feasible and cert.label == "generalized-rcc N=1"
    back = Certificate.load(cert.save(tmp_path / "c.npz"))
    assert back.method == "generalized-rcc" and verify_certificate(back, A_B, AD_B).ok
    ext = lmi.certify_delay_system(A_B, AD_B, 2.7, 0.8, "extended-product", order=1)
    back = Certificate.load(ext.save(tmp_path / "e.npz"))
    assert back.method == "extended-product" and "Y2+" in back.matrices
    assert verify_certificate(back, A_B, AD_B).ok


def test_constant_and_unknown_rate():
    """delta = 0: the bessel-legendre constant-delay LMI of the same order; delta = None:
    the plain functional with the generalized bound at tau/h in {0, 1}."""
    for m in tv.TV_METHODS:
        c = lmi.certify_delay_system(A_B, AD_B, 6.1, 0.0, m, order=2)
        ref = lmi.certify_delay_system(A_B, AD_B, 6.1, 0.0, "bessel-legendre", order=2)
        assert c.feasible and abs(c.worst_margin - ref.worst_margin) < 1e-6
    lp = lmi.build_analysis_lmi(A_B, AD_B, 1.8, None, "generalized-rcc", order=1)
    assert [b.name for b in lp.blocks if b.kind == "negative"] == ["LMI[Ad, tau=0]",
                                                                   "LMI[Ad, tau=1.8]"]
    c = lp.solve()
    assert c.feasible and verify_certificate(c, A_B, AD_B).ok
    # an unknown rate: never beyond the constant-delay margin, nor beyond known-rate values
    assert lmi.max_certified_delay_system(A_B, AD_B, None, "delay-product", order=1,
                                          tol=1e-2) < 2.0


def test_options():
    with pytest.raises(LMIOptionError, match="order must be in 0..8 for 'delay-product'"):
        lmi.certify_delay_system(A_B, AD_B, 1.0, 0.5, "delay-product", order=9)
    with pytest.raises(LMIOptionError, match="common functional only"):
        lmi.certify_delay_system(A_B, AD_B, 1.0, 0.5, "generalized-rcc",
                                 lyapunov="parameter-dependent")
    assert "delay-product" in lmi.build_analysis_lmi(A_B, AD_B, 1.0, 0.5, "delay-product",
                                                     order=1).__repr__()


def test_small_search_and_observer_certificate():
    """A short bisection (tol 0.05) on the benchmark; certify_observer_gain accepts the
    methods."""
    s = lmi.max_certified_delay_system(A_B, AD_B, 0.8, "delay-product", order=1, tol=5e-2)
    # above the published Wirtinger value 2.137 (S&G 2013, Table 2), below the falsified 3.93
    assert 2.137 < 2.62 < s < FALSIFIED_B[0.8]
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    K1 = 0.5 * np.eye(2)
    c = lmi.certify_observer_gain(S, K1, (0.5, 2.0), 0.5, 0.3, "delay-product", order=1)
    assert c.feasible and verify_certificate(c, S, K1).ok


@pytest.mark.slow
def test_observer_search_and_synthesis():
    """max_certified_delay and observer_gain accept the methods (K1 from the
    bessel-legendre synthesis, certificate of the new method)."""
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    K1 = 0.5 * np.eye(2)
    so = lmi.max_certified_delay(S, K1, (0.5, 2.0), 0.3, "generalized-rcc", order=1, tol=5e-2)
    sb = lmi.max_certified_delay(S, K1, (0.5, 2.0), 0.3, "bessel-legendre", order=1, tol=5e-2)
    assert so > sb - 5e-2
    K, cert = lmi.observer_gain(S, (0.5, 2.0), 0.2, 0.3, method="delay-product", order=1)
    assert cert.method == "delay-product" and verify_certificate(cert, S, K).ok


# ------------------------------------------------------------------ soundness (slow)


@pytest.mark.slow
def test_bracket_default_is_extended_product():
    """delay_bracket_system certifies with extended-product N = 2 by default: on the benchmark
    at delta = 0.8 it certifies 2.86 (delay-product N = 2: 2.828, bessel-legendre N = 2:
    2.326) below the falsified signal."""
    from tvof_control.analysis.bracket import delay_bracket_system

    b = delay_bracket_system(A_B, AD_B, 0.8, tol=1e-2, families=("triangle",),
                             periods=(0.2, 0.27, 0.37), amplitudes=(1.0,))
    assert b.method == "extended-product N=2" and 2.84 < b.certified < b.falsified
    assert b.certificate.feasible and verify_certificate(b.certificate, A_B, AD_B).ok


def _random_system(rng, n):
    for _ in range(200):
        A = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
        Ad = 1.5 * rng.standard_normal((n, n))
        top = np.linalg.eigvals(A + Ad).real.max()
        if top >= -0.05:
            A = A - (top + 0.3) * np.eye(n)
        margin = delay_margin(A, Ad)
        if np.isfinite(margin):
            return A, Ad, margin
    raise AssertionError("no delay-sensitive system drawn")


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_new_methods_sound_and_monotone_random(seed):
    """Random 2x2 / 3x3 systems, delta = 0.4: bessel-legendre <= generalized-rcc <=
    delay-product <= extended-product (same order 1, up to the solver-floor rule of
    test_lmi_bessel), and the
    strongest certificate is below the exact constant-delay margin and below every
    destabilizing delay signal the bracket's falsifier confirms."""
    from tvof_control.analysis.bracket import delay_bracket_system

    rng = np.random.default_rng(1700 + seed)
    n = 2 + seed % 2
    A, Ad, margin = _random_system(rng, n)
    delta, tol = 0.4, 1e-3 * margin
    prev, prev_m = 0.0, None
    for m in ("bessel-legendre", "generalized-rcc", "delay-product", "extended-product"):
        s = lmi.max_certified_delay_system(A, Ad, delta, m, order=1, tol=tol)
        if s < prev - tol:
            low = lmi.certify_delay_system(A, Ad, prev, delta, prev_m, order=1)
            assert low.worst_margin < 1e-7, (seed, m, s, prev, low.worst_margin)
        assert s < margin, (seed, m, s, margin)
        prev, prev_m = max(prev, s), (m if s >= prev else prev_m)
    b = delay_bracket_system(A, Ad, delta, certified=prev, tol=2e-2)
    assert prev <= b.falsified + 1e-9, (seed, prev, b.falsified)

"""Issue 25 items 3 and 5: work is estimated before it is done; integers are integers,
complex values are refused everywhere (network spectra, brackets, LMI searches, gains)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tvof_control.analysis.bracket import delay_bracket_system
from tvof_control.errors import (
    CertificateError,
    DelayError,
    GainError,
    LMIOptionError,
    ShapeError,
    TopologyError,
    TVOFError,
)
from tvof_control.lmi import NetworkCertificate, max_certified_delay, max_certified_delay_system
from tvof_control.lmi.estimates import search_estimate
from tvof_control.lmi.network import certify_network, exact_box_check, network_stability
from tvof_control.lmi.network_synthesis import network_observer_gain
from tvof_control.model.topology import Topology
from tvof_control.spectral import (
    group_delay_margin,
    group_spectral_abscissa,
    multi_delay_roots,
    network_characteristic_roots,
    network_delay_margin,
    network_spectral_abscissa,
    observer_delay_margin,
)
from tvof_control.spectral.engine import SpectralError
from tvof_control.synthesis.gains import check_observer_gain

W_F = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
W_FE = [[1.0], [0], [0]]
TAU_F = np.array([[0, 0, 0.2], [0.1, 0, 0], [0, 0.3, 0]])
TAU_E = [0.1, 0, 0]
L1 = np.array([[2.0, 0], [-1, 1.0]])
L2 = np.array([[0.0, 0], [0, 0.5]])


def test_reference_values_unchanged():
    a = network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E)
    assert a < 0
    m = group_delay_margin([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3])
    assert abs(m - np.pi / 2) < 1e-10


def test_huge_n_nodes_refused_with_the_memory_estimate():
    t0 = time.perf_counter()
    with pytest.raises(SpectralError) as err:
        network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E, n_nodes=10**5)
    msg = str(err.value)
    assert "network" in msg or "group_spectral_abscissa" in msg
    assert "n_nodes=100000" in msg and "GiB" in msg and "at most 4.0 GiB" in msg
    # the ring is one block of 3 states: 3 copies of a 300003 x 300003 float matrix
    assert "block of 3 states" in msg and f"{3 * 300003**2 * 8 / 2**30:.1f} GiB" in msg
    assert time.perf_counter() - t0 < 5
    with pytest.raises(SpectralError, match="multi_delay_roots: n_nodes=100000"):
        multi_delay_roots([[0.0]], [[[-0.5]], [[-0.5]]], [1.0, 0.5], n_nodes=10**5)


@pytest.mark.parametrize("bad", [10.5, 10.0, True, "10", 10 + 0j, 1])
def test_n_nodes_must_be_an_integer_at_least_2(bad):
    with pytest.raises(SpectralError, match="n_nodes must be an integer >= 2"):
        network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E, n_nodes=bad)
    with pytest.raises(SpectralError, match="n_nodes must be an integer >= 2"):
        group_spectral_abscissa([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], n_nodes=bad)


@pytest.mark.parametrize("bad", [2.5, "3", 3 + 0j, False])
def test_n_roots_must_be_an_integer(bad):
    with pytest.raises(SpectralError, match="n_roots must be an integer"):
        network_characteristic_roots([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E, n_roots=bad)
    with pytest.raises(SpectralError, match="n_roots must be an integer"):
        multi_delay_roots([[0.0]], [[[-0.5]], [[-0.5]]], [1.0, 0.5], n_roots=bad)


@pytest.mark.parametrize("taus", [["0.5", "0.3"], [0.5 + 1j, 0.3]])
def test_group_delays_are_real_numbers(taus):
    with pytest.raises(ShapeError, match="taus must be real numbers"):
        group_spectral_abscissa([[0.0]], [[1.0]], [L1, L2], taus)
    with pytest.raises(ShapeError, match="taus must be real numbers"):
        multi_delay_roots([[0.0]], [[[-0.5]], [[-0.5]]], taus)


def test_theta_max_bounded_by_the_phase_rule():
    t0 = time.perf_counter()
    with pytest.raises(SpectralError) as err:
        group_delay_margin([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], theta_max=1e300)
    msg = str(err.value)
    assert "theta_max=1e+300 is too large" in msg and "theta_max <= " in msg
    assert time.perf_counter() - t0 < 5
    # the largest accepted value is accepted and gives the same margin
    limit = float(msg.split("theta_max <= ")[1].split()[0])
    m = group_delay_margin([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], theta_max=limit * 0.99)
    assert abs(m - np.pi / 2) < 1e-10
    with pytest.raises(SpectralError, match="too large"):
        network_delay_margin([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E, theta_max=1e300)


def test_bracket_signal_count_capped_before_any_lmi():
    t0 = time.perf_counter()
    with pytest.raises(LMIOptionError) as err:
        # certified=None: the LMI search would run first if the check came after it
        delay_bracket_system([[0.0]], [[-1.0]], 0.5, periods=np.linspace(0.1, 5, 10**4))
    msg = str(err.value)
    assert "10000 periods" in msg and "at most 1000" in msg and "defaults search 90" in msg
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize(("kw", "words"), [
    ({"periods": ["1.0"]}, ["periods", "real numbers"]),
    ({"periods": [1 + 1j]}, ["periods", "complex"]),
    ({"amplitudes": [[0.5]]}, ["amplitudes", "1-D"]),
    ({"families": "sine"}, ["families", "string 'sine'"]),
])
def test_bracket_option_types(kw, words):
    with pytest.raises(LMIOptionError) as err:
        delay_bracket_system([[0.0]], [[-1.0]], 0.5, certified=1.5, **kw)
    for w in words:
        assert w in str(err.value)


def test_search_estimate_grows_with_order_and_refuses_above_budget():
    s = [search_estimate(2, N, 0.3)[2] for N in (1, 2, 4, 6, 8)]
    assert all(a < b for a, b in zip(s, s[1:], strict=False))
    v, blocks, sec = search_estimate(2, 8, 0.3)
    # P (17 n)^2 symmetric, R12 (9 n)^2, S, R, Q: the SDP's unknowns
    assert v == 34 * 35 // 2 + 18 * 18 + 3 * 3
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    K1 = np.array([[0.0, 0.0], [0.5, 1.0]])
    t0 = time.perf_counter()
    with pytest.raises(LMIOptionError) as err:
        max_certified_delay(S, K1, (0.5, 2.0), 0.3, "bessel-legendre", order=8)
    msg = str(err.value)
    assert "max_certified_delay: order 8 on 2 states" in msg and f"{v} unknowns" in msg
    assert "max_seconds=600" in msg and "max_seconds=None" in msg
    assert time.perf_counter() - t0 < 5
    with pytest.raises(LMIOptionError, match="max_certified_delay_system: order 8"):
        max_certified_delay_system(np.diag([-2.0, -0.9]), np.eye(2), 0.3, "bessel-legendre",
                                   order=8)
    for bad in (0, -1.0, float("nan"), "600", True):
        with pytest.raises(LMIOptionError, match="max_seconds must be a finite number > 0"):
            max_certified_delay(S, K1, (0.5, 2.0), 0.3, "bessel-legendre", order=8,
                                max_seconds=bad)


def test_small_search_is_within_budget():
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    s = max_certified_delay(S, 0.5 * np.eye(2), (0.5, 2.0), 0.0, "bessel-legendre", order=2,
                            tol=1e-2, max_seconds=600)
    assert 0.5 < s < 1.0


def test_complex_weights_refused_directed_or_not():
    for directed, W in ((True, [[0, 1 + 1j], [0, 0]]), (False, [[0, 1 + 1j], [1 - 1j, 0]])):
        with pytest.raises(TopologyError, match="W_F: weights must be real numbers"):
            Topology(np.array(W), [[1.0], [0]], directed=directed)
    with pytest.raises(TopologyError, match="W_FE: weights must be real numbers"):
        Topology(np.array([[0, 1.0], [1.0, 0]]), [[1.0 + 0j], [0]])


def test_output_injection_gain_types_and_shape():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    C = np.array([[1.0, 0.0]])
    assert np.allclose(check_observer_gain(A, C, [5.0, 6.0]).ravel(), [5, 6])
    with pytest.raises(GainError, match="observer gain G has complex entries"):
        check_observer_gain(A, C, [5.0 + 1j, 6.0], who="follower 1")
    with pytest.raises(GainError, match="real numeric n x p matrix"):
        check_observer_gain(A, C, ["5", "6"])
    with pytest.raises(ShapeError, match=r"must be n x p = 2 x 1, got \(1, 3\)"):
        check_observer_gain(A, C, [[5.0, 6.0, 7.0]])


def test_errors_are_tvof_errors():
    for cls in (SpectralError, LMIOptionError, GainError, TopologyError):
        assert issubclass(cls, TVOFError)


def test_box_check_samples_above_the_cap_and_reports_the_count():
    import warnings

    from tvof_control.lmi import exact_box_check
    from tvof_control.lmi.box import MAX_BOX_POINTS, BoxSamplingWarning, box_points

    pts, full, n = box_points(np.array([0.2, 0.0, 0.4]))
    assert full and n == 4 and pts.shape == (5, 3)  # 4 corners + the centre
    sig = np.linspace(0.1, 1.0, 26)
    pts, full, n = box_points(sig)
    assert not full and n == 2**26 and pts.shape == (MAX_BOX_POINTS, 26)
    assert np.allclose(pts[0], sig / 2)  # the centre first
    corners = pts[1:] / sig
    assert np.all((corners == 0) | (corners == 1))  # every other point is a corner
    assert len({tuple(r) for r in corners}) == MAX_BOX_POINTS - 1  # without repetition
    assert {tuple(r) for r in corners} >= {(0.0,) * 26, (1.0,) * 26}
    assert np.array_equal(pts, box_points(sig)[0])  # seeded: the same points each time
    G = 12
    Ls = [[np.array([[1.0 / G]]) for _ in range(G)]]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        worst, pts = exact_box_check([[0.0]], [[1.0]], Ls, [0.1] * G)
    msgs = [str(w.message) for w in rec if issubclass(w.category, BoxSamplingWarning)]
    assert len(msgs) == 1 and "12 delay groups give 4096 corners" in msgs[0]
    assert f"sample of {MAX_BOX_POINTS} delay vectors" in msgs[0]
    assert pts.shape == (MAX_BOX_POINTS, G) and worst["topology 0"] < 0


def test_link_delays_are_real_numbers():
    strings = np.array([["0", "0", "0.2"], ["0.1", "0", "0"], ["0", "0.3", "0"]])
    with pytest.raises(ShapeError, match="tau_F must be real numbers"):
        network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, strings, TAU_E)
    with pytest.raises(ShapeError, match="tau_E must be real numbers.*complex"):
        network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, TAU_F, [0.1j, 0, 0])


# --------------------------------------------------------------------------- solver names
_S = np.array([[0.0, 1.0], [-1.0, 0.0]])
_LA = np.array([[1.0, 0.0], [-1.0, 1.0]])
_LB = np.array([[1.0, -1.0], [0.0, 1.0]])


@pytest.mark.parametrize("solver", ["NOPE", 3, "", "ipm-not"])
def test_network_entry_points_refuse_an_unknown_solver_before_solving(solver):
    """An unknown solver name is an option error naming the solver, not an "infeasible
    topology" (before the check, every structure's solve failed and the failures were
    reported as infeasibility)."""
    with pytest.raises(LMIOptionError, match="solver"):
        certify_network(_S, 0.5 * np.eye(2), [[_LA], [_LB]], [0.2], [0.1], solver=solver)
    with pytest.raises(LMIOptionError, match="solver"):
        network_observer_gain(_S, [[_LA], [_LB]], [0.2], [0.1], solver=solver)


def test_network_solver_names_are_case_blind_and_still_certify():
    c = certify_network(_S, 0.5 * np.eye(2), [[_LA], [_LB]], [0.2], [0.1], solver="clarabel")
    assert c.feasible and c.worst_exact_abscissa < 0


# --------------------------------------------------------------------------- network inputs
_NET = {"S": _S, "K1": 0.5 * np.eye(2), "topologies_groups": [[_LA], [_LB]], "sigmas": [0.2],
        "deltas": [0.1]}


@pytest.mark.parametrize(("key", "value", "error", "match"), [
    ("topologies_groups", "L", ShapeError, "topology 0, group 0: L must be a real square"),
    ("topologies_groups", [["a"]], ShapeError, "topology 0, group 0: L must be a real square"),
    ("topologies_groups", [[_LA * 1j]], ShapeError, "L has complex entries"),
    ("sigmas", "0.2", DelayError, "delay group 0: delay bounds must be real numbers"),
    ("sigmas", [1j], DelayError, "delay group 0: delay bounds must be real numbers"),
    ("sigmas", [True], DelayError, "delay group 0"),
    ("sigmas", [[0.2]], ShapeError, "sigmas must be a flat sequence"),
    ("topology_labels", 3, ShapeError, "topology labels must be a sequence of 2 strings"),
    ("topology_labels", "ab", ShapeError, "topology labels must be a sequence of 2 strings"),
    ("topology_labels", ["a", 2], ShapeError, "topology labels must be a sequence of 2 strings"),
    ("exact_check", "yes", LMIOptionError, "exact_check must be True or False"),
])
def test_network_certification_refuses_wrong_types_by_name(key, value, error, match):
    kw = {**_NET, key: value}
    with pytest.raises(error, match=match):
        certify_network(**kw)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("gain_bound", "10", "gain_bound"),
    ("gain_bound", float("nan"), "gain_bound"),
    ("eps_grid", "1", "eps_grid must hold positive finite numbers"),
    ("eps_grid", [1j], "eps_grid must hold positive finite numbers"),
    ("certify_structure", "x", "unknown structure 'x'"),
    ("exact_check", 1, "exact_check must be True or False"),
])
def test_network_synthesis_refuses_wrong_options_before_solving(key, value, match):
    with pytest.raises(TVOFError, match=match):
        network_observer_gain(_S, [[_LA], [_LB]], [0.2], [0.1], **{key: value})


def test_network_inputs_that_are_numbers_still_work():
    assert certify_network(_S, 0.5 * np.eye(2), [[_LA], [_LB]], 0.2, 0.1).feasible
    assert certify_network(**{**_NET, "sigmas": np.array([0.2])}).feasible
    assert network_stability(_S, 0.5 * np.eye(2), [[_LA], [_LB]], np.array([0.2])).stable
    with pytest.raises(DelayError, match="delay group 0"):
        network_stability(_S, 0.5 * np.eye(2), [[_LA], [_LB]], "0.2")


@pytest.mark.parametrize(("call", "error", "match"), [
    (lambda: group_delay_margin([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], theta_max="1"),
     DelayError, "theta_max must be a real scalar, got '1'"),
    (lambda: group_delay_margin([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], structure="yes"),
     ShapeError, "structure must be True or False"),
    (lambda: group_spectral_abscissa([[0.0]], [[1.0]], [L1, L2], [0.5, 0.3], structure=1),
     ShapeError, "structure must be True or False"),
    (lambda: group_delay_margin([[1j]], [[1.0]], [L1, L2], [0.5, 0.3]),
     ShapeError, "S has complex entries"),
    (lambda: group_spectral_abscissa([[0.0]], [[1j]], [L1, L2], [0.5, 0.3]),
     ShapeError, "K1 has complex entries"),
    (lambda: group_delay_margin([[0.0]], [[1.0]], None, [0.5, 0.3]),
     ShapeError, "L_groups must be a sequence"),
    (lambda: network_delay_margin([[1j]], [[1.0]], W_F, W_FE, TAU_F, TAU_E),
     ShapeError, "S has complex entries"),
    (lambda: network_spectral_abscissa([[0.0]], [[1.0]], W_F, W_FE, TAU_F, TAU_E, structure=0),
     ShapeError, "structure must be True or False"),
    (lambda: observer_delay_margin(np.eye(2), np.eye(2), "a"), SpectralError, "lambda_range"),
    (lambda: observer_delay_margin(np.eye(2), np.eye(2), (1j, 2)), SpectralError,
     "lambda_range"),
])
def test_exact_spectra_refuse_strings_complex_values_and_non_flags(call, error, match):
    """Strings were read by float(), complex S was analysed as given (a real model's S and
    K1 are real), and structure= took any truthy value."""
    with pytest.raises(error, match=match):
        call()


# --------------------------------------------------------------------------- box checks
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"labels": ["a", "a"]}, "topology labels must be distinct, got 'a'"),
    ({"labels": ["a"]}, "must hold 2 names, got 1"),
    ({"points": [[5.0]]}, r"points\[0\]\[0\] = 5 is outside the box.*\[0, 0.2\]"),
    ({"points": [[-0.1]]}, "outside the box"),
    ({"points": [["0.1"]]}, "points must hold real delays"),
    ({"points": [[True]]}, "points must hold real delays"),
    ({"points": [[1j]]}, "points must hold real delays"),
    ({"points": [0.1]}, r"points must have shape \(k, 1\)"),
    ({"points": np.zeros((0, 1))}, r"points must have shape \(k, 1\) with k >= 1"),
    ({"points": np.zeros((10**5, 1))}, "at most 4096 are checked"),
])
def test_the_exact_box_check_refuses_what_would_mislabel_or_leave_the_box(kwargs, match):
    """Duplicate labels merged two topologies' results; points outside the box were
    reported as the box's; strings, booleans and 1-D points were read as delays."""
    with pytest.raises(ShapeError, match=match):
        exact_box_check(_S, 0.5 * np.eye(2), [[_LA], [_LB]], [0.2], **kwargs)


@pytest.mark.parametrize("L", [np.ones((2, 2)), -_LA])
def test_a_matrix_that_is_no_laplacian_part_is_refused_by_name(L):
    with pytest.raises(ShapeError, match=r"topology 0, group 0: L is not a Laplacian part"):
        exact_box_check(_S, 0.5 * np.eye(2), [[L]], [0.2])
    with pytest.raises(ShapeError, match="is not a Laplacian part"):
        certify_network(_S, 0.5 * np.eye(2), [[L]], [0.2], [0.1])


def test_certifying_no_delay_at_all_is_refused_by_name():
    with pytest.raises(DelayError, match="every delay bound is 0"):
        certify_network(_S, 0.5 * np.eye(2), [[_LA]], [0.0], [0.0])
    with pytest.raises(DelayError, match="every delay bound is 0"):
        network_observer_gain(_S, [[_LA]], [0.0], [0.0])


@pytest.mark.parametrize(("key", "change", "match"), [
    ("matrix/P", lambda a: a + 1j, "member .matrix/P. is complex"),
    ("matrix/R0", lambda a: np.full_like(a, np.nan), "matrix/R0 has non-finite entries"),
    ("matrix/S0", lambda a: a.ravel(), "matrix/S0 must be a square matrix"),
    ("system/K1", lambda a: a + 1j, "member .system/K1. is complex"),
    ("system/groups", lambda a: a[0], "system/groups must be 4 dimensions"),
    ("exact_points", lambda a: np.full_like(a, np.inf), "exact_points has non-finite entries"),
])
def test_a_tampered_network_certificate_file_is_refused_not_cast(tmp_path, key, change, match):
    """A complex P was cast to its real part and verified OK; NaN matrices raised raw
    LinAlgErrors."""
    c = certify_network(_S, 0.5 * np.eye(2), [[_LA], [_LB]], [0.2], [0.1])
    path = c.save(tmp_path / "c")
    assert NetworkCertificate.load(path).verify().ok
    z = dict(np.load(path))
    z[key] = change(z[key])
    bad = tmp_path / "bad.npz"
    np.savez(bad, **z)
    with pytest.raises(CertificateError, match=match):
        NetworkCertificate.load(bad)


def test_brackets_refuse_periods_their_monodromy_cannot_hold():
    from tvof_control.analysis.bracket import MAX_MONODROMY_STEPS

    A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    with pytest.raises(LMIOptionError, match=f"steps per monodromy, above {MAX_MONODROMY_STEPS}"):
        delay_bracket_system(A, Ad, 0.5, certified=1.0, periods=(1e300,), amplitudes=(1.0,),
                             families=("sine",))


def test_the_exact_sampling_bound_refuses_periods_that_overflow():
    from tvof_control.analysis import max_sampling_period, sampled_spectral_radius

    S = np.array([[0.5, 0.0], [0.0, -1.0]])          # exp(S T) overflows for T ~ 1500 s
    with pytest.raises(ShapeError, match="overflows at the period"):
        sampled_spectral_radius(S, np.eye(2), 1.0, 2000.0)
    with pytest.raises(ShapeError, match=r"period_max must be a number of seconds in \(0, 1e"):
        max_sampling_period(_S, 0.5 * np.eye(2), (0.5, 2.0), 0.1, period_max=1e300)

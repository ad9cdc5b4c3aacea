"""Hostile options of design() (issue 13, items 8 and 17, the design part), by group.

Silent wrong results: options that do nothing warn once (UnusedOptionWarning); an
indefinite Q or a non-positive-definite R is refused with its smallest eigenvalue. Raw
tracebacks: every wrong type (K2 = 5.0 / None / complex / ragged, K1 complex, pole
strings, Q a string, lmi_options unknown keys or a list, feasibility_window of 3 values,
and their relatives) is a TVOFError naming the argument, the follower where the option
is per follower, and what would be valid -- raised before any step of Algorithm 1 runs.
"""

from __future__ import annotations

import re
import time
import warnings

import control as ct
import numpy as np
import pytest

import tvof_control as tv
from tvof_control.errors import (
    GainError,
    LMIError,
    LMIOptionError,
    ShapeError,
    TVOFError,
    TVOFWarning,
    UnusedOptionWarning,
)
from tvof_control.synthesis import algorithm

CASE_LIMIT = 5.0

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
U = np.array([[1.0, 0.0]])
DOUBLE = (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
# a triple integrator: the second follower has another state size than the first
TRIPLE = (np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]),
          np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]))
K2_DOUBLE = np.array([[-2.0, -3.0]])                 # eig(A + B K2) = -1, -2
K2_TRIPLE = np.array([[-6.0, -11.0, -6.0]])          # eig(A + B K2) = -1, -2, -3


def problem():
    """Two followers (n = 2 named 'cart'; n = 3; m = p = 1) and one harmonic leader."""
    fs = [ct.ss(*DOUBLE, np.zeros((1, 1)), name="cart"), ct.ss(*TRIPLE, np.zeros((1, 1)))]
    ld = ct.ss(S, np.zeros((2, 1)), U, 0)    # single output: python-control #1176
    G = tv.Topology.from_edges(2, 1, [(0, 1)], informed=[0], name="pair")
    return tv.TVOFProblem(fs, [ld], G, 0.05, lambda t: np.zeros((2, 2)))


PR = problem()
POLES = [[-1.0, -2.0], [-1.0, -2.0, -3.0]]
GIVEN = [K2_DOUBLE, K2_TRIPLE]


def quick(fn, exc=TVOFError, match=None):
    """``fn`` raises ``exc`` matching ``match`` within CASE_LIMIT seconds, with no warning."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(exc, match=match) as info:
            fn()
    assert time.perf_counter() - t0 < CASE_LIMIT
    return info.value


@pytest.fixture
def no_work(monkeypatch):
    """Fail loudly if a step of Algorithm 1 runs: options must be checked before it."""
    def boom(*args, **kwargs):
        raise AssertionError("the regulator equations were solved before the options were "
                             "checked")
    monkeypatch.setattr(algorithm, "solve_regulator", boom)


def one_warning(fn, match):
    """``fn()`` issues exactly one UnusedOptionWarning, matching ``match``; its result."""
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = fn()
    got = [w for w in rec if issubclass(w.category, TVOFWarning)]
    assert len(got) == 1, [str(w.message) for w in got]
    assert issubclass(got[0].category, UnusedOptionWarning)
    assert re.search(match, str(got[0].message)), str(got[0].message)
    assert got[0].filename == __file__        # points at the caller of design()
    return out


def silent(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error", TVOFWarning)
        return fn()


# =========================================================================================
# Silent wrong results (item 8): options that do nothing, weights that are not definite
# =========================================================================================

class TestUnusedOptions:
    def test_poles_with_lqr_warns_and_changes_nothing(self):
        ref = silent(lambda: tv.design(PR, K2="lqr"))
        d = one_warning(lambda: tv.design(PR, K2="lqr", poles=[-1.0, -2.0]),
                        r'^poles is ignored: it is not used with K2="lqr" \(poles go with '
                        r'K2="place", Q and R with K2="lqr"\)$')
        for a, b in zip(d.K2, ref.K2, strict=True):
            np.testing.assert_array_equal(a, b)
        assert d.k2_method == "lqr"

    def test_lqr_weights_with_place_warn_once_for_both(self):
        d = one_warning(lambda: tv.design(PR, K2="place", poles=POLES, Q=np.eye(2), R=np.eye(1)),
                        r'^Q and R are ignored: they are not used with K2="place"')
        np.testing.assert_allclose(np.sort(d.closed_loop_poles[1].real), [-3, -2, -1],
                                   atol=1e-9)

    def test_method_options_with_given_matrices(self):
        one_warning(lambda: tv.design(PR, K2=GIVEN, poles=POLES, Q=np.eye(2)),
                    r"^poles and Q are ignored: K2 is given as matrices")

    @pytest.mark.parametrize("K1, why", [(np.diag([0.5, 0.5]), "K1 is a given matrix"),
                                         (None, "K1 is None")])
    def test_lmi_options_without_lmi(self, K1, why):
        d = one_warning(lambda: tv.design(PR, K2=GIVEN, K1=K1,
                                          lmi_options={"method": "wirtinger"}),
                        rf'^lmi_options is ignored: {why} \(the options are used with '
                        r'K1="lmi"\)$')
        assert d.certificate is None

    def test_several_unused_options_are_one_warning(self):
        one_warning(lambda: tv.design(PR, K2="lqr", poles=POLES, K1=np.diag([0.5, 0.5]),
                                      lmi_options={"tol": 1e-2}, observer_poles=[-3.0, -4.0]),
                    r'^poles is ignored: .*; lmi_options is ignored: K1 is a given matrix .*; '
                    r'observer_poles is ignored: no follower uses G="place"$')

    def test_used_and_empty_options_say_nothing(self):
        silent(lambda: tv.design(PR, K2="place", poles=POLES))
        silent(lambda: tv.design(PR, K2="lqr", Q=[np.eye(2), 2 * np.eye(3)], R=[1.0, [[2.0]]]))
        silent(lambda: tv.design(PR, K2=GIVEN, K1=np.diag([0.5, 0.5]), lmi_options={}))
        silent(lambda: tv.design(PR, K2=GIVEN, G=["lqe", None], QN=np.eye(2), RN=[[2.0]]))


class TestDefiniteness:
    def test_indefinite_Q_is_refused_with_its_smallest_eigenvalue(self, no_work):
        Q = np.diag([1.0, -1.0])
        # python-control would return a gain for it without a word:
        K, _, _ = ct.lqr(*DOUBLE[:2], Q, np.eye(1))
        assert np.all(np.isfinite(K))
        quick(lambda: tv.design(PR, K2="lqr", Q=[Q, np.eye(3)]), GainError,
              r"^follower 1 \('cart'\): Q must be positive semidefinite \(Q >= 0\): its "
              r"smallest eigenvalue is -1$")
        quick(lambda: tv.design(PR, K2="lqr", Q=[np.eye(2), np.diag([2.0, -0.25, 1.0])]),
              GainError, r"^follower 2: Q must be positive semidefinite .* is -0\.25$")

    def test_indefinite_Q_off_the_diagonal(self, no_work):
        quick(lambda: tv.design(PR, K2="lqr", Q=[[[1.0, 2.0], [2.0, 1.0]], np.eye(3)]),
              GainError, r"^follower 1 \('cart'\): Q must be positive semidefinite \(Q >= 0\): "
                         r"its smallest eigenvalue is -1$")

    @pytest.mark.parametrize("R, smallest", [
        (0.0, "0"), (-2.0, "-2"), ([[-1e-300]], "-1e-300"), (np.inf, None)])
    def test_R_must_be_positive_definite(self, R, smallest, no_work):
        if smallest is None:
            quick(lambda: tv.design(PR, K2="lqr", R=[1.0, R]), GainError,
                  r"^follower 2: R contains NaN or infinite entries$")
            return
        quick(lambda: tv.design(PR, K2="lqr", R=[1.0, R]), GainError,
              rf"^follower 2: R must be positive definite \(R > 0\): its smallest eigenvalue is "
              rf"{smallest}$")

    def test_numerically_singular_R_is_refused_with_its_eigenvalues(self):
        from tvof_control.synthesis.options import weight

        with pytest.raises(GainError, match=r"^R must be positive definite \(R > 0\): its "
                                            r"smallest eigenvalue is 1e-13 \(not above 1e-12 x "
                                            r"its largest, 1: numerically singular\)$"):
            weight(np.diag([1.0, 1e-13]), "R", 2, "R", definite=True)
        np.testing.assert_array_equal(weight(np.diag([1.0, 1e-11]), "R", 2, "R", definite=True),
                                      np.diag([1.0, 1e-11]))
        # a tiny but well-conditioned R is positive definite: only the ratio matters
        np.testing.assert_array_equal(weight(1e-200, "R", 1, "R", definite=True), [[1e-200]])

    def test_semidefinite_Q_and_a_definite_R_are_accepted(self):
        d = silent(lambda: tv.design(PR, K2="lqr", Q=[np.diag([1.0, 0.0]), np.eye(3)],
                                     R=[[[0.5]], 3.0]))
        K, _, _ = ct.lqr(*DOUBLE[:2], np.diag([1.0, 0.0]), [[0.5]])
        np.testing.assert_allclose(d.K2[0], -K, rtol=1e-10)

    def test_asymmetric_weight_is_refused(self, no_work):
        quick(lambda: tv.design(PR, K2="lqr", Q=[[[1.0, 0.5], [0.0, 1.0]], np.eye(3)]),
              GainError, r"^follower 1 \('cart'\): Q must be symmetric, got max \|Q - Q\^T\| = "
                         r"0\.5")

    def test_noise_covariances_of_lqe(self, no_work):
        quick(lambda: tv.design(PR, K2=GIVEN, G="lqe", QN=np.diag([1.0, -3.0])), GainError,
              r"^follower 1 \('cart'\): QN must be positive semidefinite \(QN >= 0\): its "
              r"smallest eigenvalue is -3$")
        quick(lambda: tv.design(PR, K2=GIVEN, G=[None, "lqe"], RN=0.0), GainError,
              r"^follower 2: RN must be positive definite \(RN > 0\): its smallest eigenvalue "
              r"is 0$")
        quick(lambda: tv.design(PR, K2=GIVEN, G="lqe", RN=[[1.0, 0.0]]), ShapeError,
              r"^follower 1 \('cart'\): RN must be 1 x 1, got \(1, 2\)$")


# =========================================================================================
# Raw tracebacks (item 17): wrong types in design
# =========================================================================================

K2_FORMS = (r'K2 must be "place", "lqr", one real \(m_i, n_i\) matrix for every follower, or '
            r"a list of N such matrices; got ")


class TestWrongTypes:
    @pytest.mark.parametrize("K2, got", [
        (5.0, "the number 5.0"), (None, "None"), (1 + 2j, r"the complex number \(1\+2j\)"),
        (True, "the boolean True"), ({"a": 1}, r"a dict with keys \['a'\]"),
        ("placee", "'placee'")])
    def test_K2_not_a_method_nor_matrices(self, K2, got, no_work):
        quick(lambda: tv.design(PR, K2=K2), GainError, "^" + K2_FORMS + got + "$")

    def test_K2_complex_ragged_or_wrong_count(self, no_work):
        quick(lambda: tv.design(PR, K2=[[1j, 0.0]]), GainError,
              r"^K2 has complex entries; it must be a real m x n = 1 x 2 matrix \(complex "
              r"values are refused, not cast to their real parts\)$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, K2_TRIPLE + 0j]), GainError,
              r"^follower 2: K2 has complex entries")
        quick(lambda: tv.design(PR, K2=[[-1.0, -2.0], [-3.0]]), ShapeError,
              r"^K2 must be a real m x n = 1 x 2 matrix, got rows of different lengths "
              r"\[2, 1\]$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, [[-1.0, -2.0, 0.0], [0.0, -1.0]]]),
              ShapeError, r"^follower 2: K2 must be a real m x n = 1 x 3 matrix, got rows of "
                          r"different lengths \[3, 2\]$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE]), ShapeError,
              r"^K2: expected one value for all followers or a list of N = 2, got 1$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, None]), GainError,
              r"^follower 2: K2 must be a real m x n = 1 x 3 matrix, got None$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, "place"]), GainError,
              r"^follower 2: K2 must be a real m x n = 1 x 3 matrix, got the string 'place'$")
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, 5.0]), GainError,
              r"got the number 5\.0 \(a 1 x 1 matrix is written \[\[5\.0\]\]\)$")
        quick(lambda: tv.design(PR, K2=[[["a", "b"]], K2_TRIPLE]), GainError,
              r"^follower 1 \('cart'\): K2 must be a real m x n = 1 x 2 matrix, got entries of "
              r"type <U1$")
        quick(lambda: tv.design(PR, K2=[[[np.nan, -1.0]], K2_TRIPLE]), GainError,
              r"^follower 1 \('cart'\): K2 contains NaN or infinite entries$")
        # a wrong but well-typed shape is still reported by the gain check, per follower
        quick(lambda: tv.design(PR, K2=[K2_DOUBLE, K2_DOUBLE]), ShapeError,
              r"^follower 2: K2 must be m x n = 1 x 3, got \(1, 2\)$")

    @pytest.mark.parametrize("K1, exc, msg", [
        (np.diag([0.5, 0.5]) * (1 + 1j), GainError, r"^K1 has complex entries"),
        ([[0.5, 0.0], [0.5]], ShapeError, r"^K1 must be a real q x q = 2 x 2 matrix .*got rows "
                                          r"of different lengths \[2, 1\]$"),
        ("LMII", GainError, r'^K1 must be a \(q, q\) matrix, "lmi" or None, got \'LMII\'$'),
        (True, GainError, r"^K1 must be a real q x q = 2 x 2 matrix .*got the boolean True$"),
        (np.full((2, 2), np.inf), GainError, r"^K1 contains NaN or infinite entries$"),
        (np.eye(3), ShapeError, r"^K1 must be q x q = 2 x 2, got \(3, 3\)$"),
        ({"K1": 1}, GainError, r"^K1 must be a real .*got a dict"),
    ])
    def test_K1(self, K1, exc, msg, no_work):
        quick(lambda: tv.design(PR, K2=GIVEN, K1=K1), exc, msg)

    @pytest.mark.parametrize("poles, msg", [
        ("abc", r"""^K2="place" needs poles=\[\.\.\.\] \(one list, or one per follower\), got """
                r"'abc'$"),
        (["-1", "-2"], r"^poles\[0\] must be a number, got the string '-1' \(complex poles are "
                       r"Python complex numbers, e\.g\. -1\+2j, not strings\)$"),
        ([[-1.0, -2.0], ["-1+2j", "-1-2j", -3.0]], r"^poles\[1\]\[0\] must be a number, got the "
                                                   r"string '-1\+2j'"),
        ([True, -1.0], r"^poles\[0\] must be a number, got the boolean True$"),
        (-1.0, r"^poles must be a list of numbers or a list of N such lists; got the number "
               r"-1\.0$"),
        ([[-1.0, -2.0], None], r"""^follower 2: K2="place" needs poles, but poles\[1\] is """
                               r"None$"),
        ([[-1.0, np.nan], [-1.0, -2.0, -3.0]], r"^poles\[0\]\[1\] = \(nan\+0j\): poles must be "
                                               r"finite$"),
    ])
    def test_poles(self, poles, msg, no_work):
        quick(lambda: tv.design(PR, K2="place", poles=poles), GainError, msg)

    @pytest.mark.parametrize("Q, exc, msg", [
        ("eye", GainError, r"^Q must be a matrix or a list of N matrices; got the string "
                           r"'eye'$"),
        ([np.eye(2), "eye"], GainError, r"^follower 2: Q must be a real 3 x 3 matrix, got the "
                                        r"string 'eye'$"),
        ([np.eye(2) * 1j, np.eye(3)], GainError, r"^follower 1 \('cart'\): Q has complex "
                                                  r"entries"),
        (np.eye(2), ShapeError, r"^follower 2: Q must be 3 x 3, got \(2, 2\)$"),
    ])
    def test_lqr_weights(self, Q, exc, msg, no_work):
        quick(lambda: tv.design(PR, K2="lqr", Q=Q), exc, msg)

    def test_lmi_options(self, no_work):
        quick(lambda: tv.design(PR, K2=GIVEN, K1="lmi", lmi_options=["method", "jensen"]),
              LMIOptionError,
              r"^lmi_options must be a dict of keyword options of "
              r"tvof_control.lmi.observer_gain .*got a list of 2 entries$")
        quick(lambda: tv.design(PR, K2=GIVEN, K1="lmi", lmi_options={"methd": "jensen"}),
              LMIOptionError,
              r"^lmi_options: unknown option 'methd' \(did you mean 'method'\?\); the "
              r"options of tvof_control.lmi.observer_gain are method, objective, ")
        quick(lambda: tv.design(PR, K2=GIVEN, K1="lmi", lmi_options={1: 2}), LMIError,
              r"unknown option 1;")
        # unknown keys are refused even where the options would be ignored
        quick(lambda: tv.design(PR, K2=GIVEN, lmi_options={"sigma": 0.1}), LMIError,
              r"unknown option 'sigma'")

    def test_lmi_option_names_are_those_of_observer_gain_and_of_scenario_files(self):
        import inspect

        from tvof_control import lmi
        from tvof_control.io import scenario
        from tvof_control.synthesis.options import NETWORK_ONLY_LMI_OPTIONS, lmi_option_names

        sig = inspect.signature(lmi.observer_gain).parameters
        names = lmi_option_names()
        assert names == tuple(k for k in sig if k not in ("S", "lambda_range", "sigma", "delta"))
        assert {"method", "objective", "alpha", "gain_bound", "eps_grid", "tol"} <= set(names)
        # every option of the API can be written in a scenario file's [design.lmi]; the file
        # format already knows "order" (the Bessel-Legendre order of issue 10) where the
        # observer_gain of this branch does not have it yet; the options that only the
        # network LMI has (directed / per-link delay problems) are in the file format too
        # (except the dwell-time certificate's laplacians and dwell, which design() takes from
        # the problem -- a file's problem has its own topologies)
        assert set(names) - {"laplacians", "dwell"} <= set(scenario._LMI_OPTIONS)
        assert set(NETWORK_ONLY_LMI_OPTIONS) <= set(scenario._LMI_OPTIONS)
        # and the time limit of the whole synthesis (a run option; progress, a callable,
        # cannot be written in a file)
        assert set(scenario._LMI_OPTIONS) - set(names) <= {"order", *NETWORK_ONLY_LMI_OPTIONS,
                                                           "max_seconds"}
        assert "progress" not in scenario._LMI_OPTIONS

    @pytest.mark.parametrize("window, msg", [
        ((0.0, 5.0, 10.0), r"^feasibility_window must be a pair \(t_start, t_end\) of finite "
                           r"numbers with 0 <= t_start < t_end, got 3 values$"),
        (5.0, r"^feasibility_window must be a pair .*, got the number 5\.0$"),
        ("0, 5", r"^feasibility_window must be a pair .*, got the string '0, 5'$"),
        (("0", 5.0), r"^feasibility_window\[0\] must be a real number, got the string '0'$"),
        ((0.0, np.nan), r"^feasibility_window\[1\] must be finite, got nan$"),
        ((0.0, 1j), r"^feasibility_window\[1\] must be a real number, got the complex number"),
        ((-1.0, 5.0), r"^feasibility_window must start at t >= 0, got t_start = -1$"),
        ((5.0, 1.0), r"^feasibility_window must have t_end > t_start, got \(5\.0, 1\.0\)$"),
    ])
    def test_feasibility_window(self, window, msg, no_work):
        quick(lambda: tv.design(PR, K2=GIVEN, feasibility_window=window), ShapeError, msg)

    def test_feasibility_window_is_used(self):
        d = silent(lambda: tv.design(PR, K2=GIVEN, feasibility_window=np.array([2.0, 4.0])))
        assert d.feasibility[0].window == (2.0, 4.0)

    @pytest.mark.parametrize("kw, exc, msg", [
        (dict(G=5.0), GainError, r'^G must be None, "place", "lqe", an \(n_i, p\) matrix, or a '
                                 r"list of N of these; got the number 5\.0$"),
        (dict(G=[[[1j], [1.0]], None]), GainError, r"^follower 1 \('cart'\), observer gain G "
                                                    r"has complex entries"),
        (dict(G=[[[1.0, 2.0, 3.0]], None]), ShapeError, r"^follower 1 \('cart'\), observer "
                                                       r"gain G: the observer gain G must be n x "
                                                       r"p = 2 x 1, got \(1, 3\)$"),
        (dict(G="place", observer_poles=["-3", "-4"]), GainError,
         r"^observer_poles\[0\] must be a number, got the string '-3'"),
        (dict(G="lqe", QN="I"), GainError, r"^QN must be a matrix or a list of N matrices "
                                           r"\(None allowed\); got the string 'I'$"),
        (dict(observer_poles=7.0), GainError, r"^observer_poles must be a list of numbers or a "
                                              r"list of N such lists \(None allowed\); got the "
                                              r"number 7\.0$"),
    ])
    def test_observer_options(self, kw, exc, msg, no_work):
        quick(lambda: tv.design(PR, K2=GIVEN, **kw), exc, msg)

    def test_not_a_problem(self):
        quick(lambda: tv.design(None), ShapeError, r"^design\(\) needs a TVOFProblem, got "
                                                   r"NoneType$")

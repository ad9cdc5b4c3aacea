"""Every numeric option of the LMI API is validated at the boundary (issue 13, items 5,
10, 20): invalid options are LMIOptionError (never "infeasible", never an endless
loop), and no solver output reaches stdout/stderr."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tvof_control as tv
from tvof_control import lmi
from tvof_control.errors import LMIError, LMIInfeasibleError, LMIOptionError, TVOFError

A_B = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_B = np.array([[-1.0, 0.0], [-1.0, -1.0]])
SQ = np.array([[0.0, 1.0], [-1.0, 0.0]])
K = 0.5 * np.eye(2)
LAM = (0.5, 2.0)

BAD_TOL = [0.0, -1e-3, math.nan, math.inf, "0.1", None, 1e-12]


@pytest.mark.parametrize("tol", BAD_TOL)
def test_bad_tol_is_an_option_error(tol):
    with pytest.raises(lmi.LMIOptionError, match="tol"):
        lmi.max_certified_delay(SQ, K, LAM, 0.0, tol=tol)
    with pytest.raises(lmi.LMIOptionError, match="tol"):
        lmi.max_certified_delay_system(A_B, AD_B, 0.0, tol=tol)
    with pytest.raises(lmi.LMIOptionError, match="tol"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, objective="max_delay", tol=tol)


def test_option_error_is_a_value_error_and_lmi_error():
    assert issubclass(lmi.LMIOptionError, ValueError)
    assert issubclass(lmi.LMIOptionError, LMIError) and issubclass(lmi.LMIOptionError, TVOFError)
    assert not issubclass(lmi.LMIOptionError, LMIInfeasibleError)


@pytest.mark.parametrize("smax", [0.0, -1.0, math.nan, math.inf, 1e9])
def test_bad_sigma_max(smax):
    with pytest.raises(lmi.LMIOptionError, match="sigma_max"):
        lmi.max_certified_delay(SQ, K, LAM, 0.0, sigma_max=smax)


@pytest.mark.parametrize("gb", [-1.0, 0.0, math.nan, math.inf])
def test_bad_gain_bound_is_not_reported_as_infeasible(gb):
    with pytest.raises(lmi.LMIOptionError, match="gain_bound"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, gain_bound=gb)


@pytest.mark.parametrize("grid", [(), (0.0,), (1.0, -1.0), (math.nan,), ("a",)])
def test_bad_eps_grid(grid):
    with pytest.raises(lmi.LMIOptionError, match="eps_grid"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, eps_grid=grid)


@pytest.mark.parametrize("alpha", [-0.1, math.nan, math.inf])
def test_bad_alpha(alpha):
    with pytest.raises(lmi.LMIOptionError, match="alpha"):
        lmi.certify_observer_gain(SQ, K, LAM, 0.1, 0.0, alpha=alpha)
    with pytest.raises(lmi.LMIOptionError, match="alpha"):
        lmi.certify_delay_system(A_B, AD_B, 1.0, 0.0, alpha=alpha)


@pytest.mark.parametrize("solver", ["NOPE", "ECOS", "OSQP", 3])
def test_unknown_or_unsuitable_solver_is_an_option_error(solver):
    with pytest.raises(lmi.LMIOptionError, match="solver"):
        lmi.certify_delay_system(A_B, AD_B, 1.0, 0.0, solver=solver)
    with pytest.raises(lmi.LMIOptionError, match="solver"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, solver=solver)


def test_solver_names_are_case_insensitive():
    assert lmi.certify_delay_system(A_B, AD_B, 1.0, 0.0, "jensen", solver="clarabel").feasible


@pytest.mark.parametrize(("method", "order", "match"), [
    ("wirtinger", 2, "no order 2"), ("jensen", 1, "no order 1"), ("bessel-legendre", 99, "0..8"),
    ("bessel-legendre", -1, "0..8"), ("bessel-legendre", 1.5, "integer"), ("nope", None, "method"),
])
def test_bad_method_or_order(method, order, match):
    with pytest.raises(lmi.LMIOptionError, match=match):
        lmi.certify_delay_system(A_B, AD_B, 1.0, 0.0, method, order=order)


def test_other_options():
    with pytest.raises(lmi.LMIOptionError, match="objective"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, objective="fast")
    with pytest.raises(lmi.LMIOptionError, match="lyapunov"):
        lmi.certify_observer_gain(SQ, K, LAM, 0.1, 0.0, lyapunov="magic")
    with pytest.raises(lmi.LMIOptionError, match="alpha = 0"):
        lmi.certify_observer_gain(SQ, K, LAM, 0.1, 0.0, alpha=0.1, lyapunov="parameter-dependent")
    with pytest.raises(lmi.LMIOptionError, match="certificate must come"):
        lmi.observer_gain(SQ, LAM, 0.1, 0.0, certify_method="paper")


def test_design_certified_delay_rejects_nan_tol():
    d = tv.examples.example1().design()
    for tol in (math.nan, 0.0, -1.0):
        with pytest.raises(lmi.LMIOptionError, match="tol"):
            d.certified_delay(tol=tol)
        with pytest.raises(lmi.LMIOptionError, match="tol"):
            d.delay_report(tol=tol)


def test_no_solver_output_reaches_stdout(capfd):
    cert = lmi.certify_delay_system(A_B, AD_B, 2.0, 0.5, "wirtinger", solver="SCS")
    lmi.certify_delay_system(A_B, AD_B, 2.0, 0.5, "jensen")
    lmi.observer_gain(SQ, LAM, 0.1, 0.0, "jensen", solver="SCS")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert cert.solver == "SCS"


def test_solver_that_prints_is_silenced(capfd, monkeypatch):
    """A solver writing to Python's stdout and to file descriptors 1 and 2 is muted."""
    import os

    import cvxpy as cp

    real = cp.Problem.solve

    def chatty(self, *args, **kwargs):
        print("iteration 1 ...")
        os.write(1, b"C-level stdout\n")
        os.write(2, b"C-level stderr\n")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", chatty)
    assert lmi.certify_delay_system(A_B, AD_B, 2.0, 0.0, "jensen").feasible
    print("after")  # output outside the solve still goes through
    out, err = capfd.readouterr()
    assert out == "after\n" and err == ""


# ------------------------------------------------ LMIOptions: design()'s typed lmi_options


def test_lmi_options_fields_are_the_options_of_observer_gain_then_network_then_run():
    import inspect

    params = list(inspect.signature(lmi.observer_gain).parameters)[4:]
    # observer_gain's keywords, the network LMI's own, then the time limit and progress
    # reports of the whole synthesis (run options, tests/test_time_limit.py)
    assert lmi.LMIOptions.names() == (*params, "structure", "merge_groups", "max_seconds",
                                      "progress")
    assert tv.LMIOptions is lmi.LMIOptions


def test_lmi_options_keep_only_what_is_given_normalized():
    o = tv.LMIOptions(method="bessel-legendre", order=np.int64(3), gain_bound=20,
                      eps_grid=[1, 0.3], solver="clarabel", structure=["agent", "kron"])
    assert o.as_dict() == {"method": "bessel-legendre", "order": 3, "gain_bound": 20.0,
                           "eps_grid": (1.0, 0.3), "solver": "CLARABEL",
                           "structure": ("agent", "kron")}
    assert type(o.order) is int and type(o.gain_bound) is float
    assert repr(o) == ("LMIOptions(method='bessel-legendre', order=3, gain_bound=20.0, "
                       "eps_grid=(1.0, 0.3), solver='CLARABEL', structure=('agent', 'kron'))")
    assert tv.LMIOptions().as_dict() == {} and repr(tv.LMIOptions()) == "LMIOptions()"
    assert lmi.LMIOptions.from_mapping(o.as_dict()) == o
    with pytest.raises(AttributeError):
        o.method = "jensen"  # frozen


@pytest.mark.parametrize(("kw", "match"), [
    ({"method": "nope"}, r"^unknown method 'nope'; choose one of"),
    ({"method": "wirtinger", "order": 2}, r"^method='wirtinger' has no order 2"),
    ({"order": 99}, r"^order must be in 0\.\.8"),
    ({"order": 1.5}, r"^order must be an integer, got 1\.5$"),
    ({"objective": "fast"}, r"^unknown objective 'fast'; choose 'feasibility'"),
    ({"alpha": -0.1}, r"^alpha must be >= 0"),
    ({"gain_bound": math.inf}, r"^gain_bound must be finite"),
    ({"gain_bound": 0.0}, r"^gain_bound must be > 0"),
    ({"eps_grid": ()}, r"^eps_grid must hold positive finite numbers, got \(\)$"),
    ({"eps_grid": "13"}, r"^eps_grid must hold positive finite numbers, got '13'$"),
    ({"eps_grid": 3.0}, r"^eps_grid must hold positive finite numbers, got 3\.0$"),
    ({"certify_method": "paper"}, r"^the returned certificate must come from 'jensen'"),
    ({"certify_method": "x"}, r"^unknown certify_method 'x'; choose one of"),
    ({"tol": 1e-12}, r"^tol = 1e-12 is below the smallest supported"),
    ({"solver": "NOPE"}, r"^solver 'NOPE' is not a semidefinite-programming solver"),
    ({"structure": "diag"}, r"^LMIOptions\.structure = 'diag' is not a structure"),
    ({"structure": []}, r"^LMIOptions\.structure = \[\]: use 'auto'"),
])
def test_lmi_options_refuse_a_bad_value_at_once(kw, match):
    with pytest.raises(lmi.LMIOptionError, match=match):
        tv.LMIOptions(**kw)


def test_lmi_options_from_a_mapping():
    with pytest.raises(lmi.LMIOptionError, match=r"^lmi_options: unknown option 'tool' "
                                                 r"\(did you mean 'tol'\?\)"):
        lmi.LMIOptions.from_mapping({"tool": 1e-3})
    with pytest.raises(lmi.LMIOptionError, match=r"^lmi_options\['method'\] = None is not a "
                                                 r"value of the option"):
        lmi.LMIOptions.from_mapping({"method": None})
    # None where the LMI's own default is None: the same as not given
    assert lmi.LMIOptions.from_mapping({"solver": None, "order": None}) == lmi.LMIOptions()


def test_design_takes_lmi_options_as_the_dict_gives_the_same_gain():
    sc = tv.examples.example1()
    opts = tv.LMIOptions(method="wirtinger", eps_grid=(1.0,))
    d1 = sc.design(K1="lmi", lmi_options=opts)
    d2 = sc.design(K1="lmi", lmi_options={"method": "wirtinger", "eps_grid": [1.0]})
    assert d1.certificate.label == "wirtinger" and d1.certified
    np.testing.assert_array_equal(d1.K1, d2.K1)
    # a bad value is refused before any step of Algorithm 1, even where it would be ignored
    with pytest.raises(lmi.LMIOptionError, match=r"^tol must be > 0"):
        sc.design(K1=0.5 * np.eye(3), lmi_options={"tol": 0.0})


def test_lmi_options_merge_groups_and_max_seconds_are_checked():
    o = tv.LMIOptions(merge_groups=[[0, 1], [2]], max_seconds=np.int64(30))
    assert o.merge_groups == ((0, 1), (2,)) and o.max_seconds == 30.0
    assert tv.LMIOptions(merge_groups="auto").merge_groups == "auto"
    for bad in ("some", 0, -2, 1.5, [[0, "a"]], True):
        with pytest.raises(LMIOptionError, match="merge_groups"):
            tv.LMIOptions(merge_groups=bad)
    with pytest.raises(LMIOptionError, match="max_seconds"):
        tv.LMIOptions(max_seconds=0)

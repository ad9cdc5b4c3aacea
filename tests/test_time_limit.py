"""Issue 25 item 3: LMI solves report progress and honour a time limit
(tvof_control.utils.time_limit, design's lmi_options max_seconds / progress)."""

from __future__ import annotations

import logging
import time

import cvxpy as cp
import numpy as np
import pytest

import tvof_control as tv
from tvof_control.errors import LMIOptionError, LMITimeLimitError, ResourceError
from tvof_control.lmi import LMIOptions, SolveProgress, time_limit
from tvof_control.lmi.core import solve
from tvof_control.utils.time_limit import remaining_seconds, report_progress, solver_time_options

S = np.array([[0.0, 1.0], [-1.0, 0.0]])


def _sleepy(seconds):
    return lambda event: time.sleep(seconds)


def test_progress_reports_every_attempt_of_a_paper_class_synthesis():
    reports = []
    with time_limit(120, progress=reports.append):
        K1, cert = tv.lmi.observer_gain(S, (0.5, 2.0), 0.1, 0.0, objective="max_delay")
    assert cert.feasible
    stages = {r.stage for r in reports}
    assert stages == {"observer gain"}
    assert [r.attempt for r in reports][:1] == [1]
    assert all(isinstance(r, SolveProgress) and r.limit == 120.0 for r in reports)
    # the bisection of max_delay: several sigmas, each reported, elapsed increasing
    assert len({r.step for r in reports}) >= 3
    assert all(b.elapsed >= a.elapsed for a, b in zip(reports, reports[1:], strict=False))


def test_design_runs_step_4_within_the_limit_and_reports():
    sc = tv.examples.example1()
    reports = []
    d = tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"max_seconds": 300, "progress": reports.append})
    assert d.certificate.feasible
    assert reports and reports[0].step.startswith("sigma = 0.06")
    # the step 4 limit wraps the search; the error names the stage that was running
    with pytest.raises(LMITimeLimitError, match=r"design\(\): the observer gain K1 \(step 4\)"
                       r".*observer gain \(sigma = 0.06, eps = 1\).*time limit of 0.2 s"):
        tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"max_seconds": 0.2, "progress": _sleepy(0.3)})


def test_network_synthesis_reports_and_stops_at_the_limit():
    sc = tv.examples.directed_example()
    reports = []
    d = tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"max_seconds": 300, "progress": reports.append})
    assert d.certificate.feasible
    assert reports[0].stage == "network synthesis"
    assert reports[0].step == "structure 'kron', eps = 1"
    with pytest.raises(LMITimeLimitError, match="network synthesis"):
        tv.design(sc.problem, K2=sc.K2, K1="lmi",
                  lmi_options={"max_seconds": 0.2, "progress": _sleepy(0.3)})


@pytest.mark.parametrize("solver", ["sparse", "dense"])
def test_the_interior_point_checks_the_deadline_at_every_iteration(solver):
    """Both interior points: the sparse one the network LMI solves with, and the dense
    one kept as the tests' reference."""
    pytest.importorskip("cvxopt")
    import scipy.sparse as sps

    from tvof_control.lmi.network_blocks import _ipm_max_t
    from tvof_control.lmi.network_ipm import ipm_max_t_sparse

    # maximize t s.t. diag(1, 2) + x A - t I >= 0: an ordinary small LMI
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    if solver == "sparse":
        blocks = [(np.diag([1.0, 2.0]), sps.csr_array(A.reshape(1, -1)), 1.0)]
        run = ipm_max_t_sparse
    else:
        blocks = [(np.diag([1.0, 2.0]), A[None], 1.0)]
        run = _ipm_max_t
    x, t, status, _ = run(blocks)
    assert status == "optimal" and abs(t - 1.5) < 1e-6      # x = 0.5: both eigenvalues 1.5
    with time_limit(0.01), pytest.raises(LMITimeLimitError, match="interior point"):
        time.sleep(0.02)
        run(blocks)


def test_cvxpy_solves_check_the_deadline_and_get_the_remaining_time():
    X = cp.Variable((2, 2), symmetric=True)
    prob = cp.Problem(cp.Minimize(cp.trace(X)), [X >> np.eye(2)])
    with time_limit(0.01), pytest.raises(LMITimeLimitError, match="CLARABEL solve"):
        time.sleep(0.02)
        solve(prob, "CLARABEL")
    with time_limit(50):
        left = remaining_seconds()
        opts = solver_time_options("CLARABEL", {"max_iter": 3})
        assert opts["max_iter"] == 3 and 0 < opts["time_limit"] <= left <= 50
        assert "time_limit_secs" in solver_time_options("SCS", {})
        assert solver_time_options("CVXOPT", {}) == {}
    assert remaining_seconds() is None and solver_time_options("CLARABEL", {}) == {}


def test_limits_nest_without_extending_and_keep_the_outer_callback():
    outer = []
    with time_limit(30, progress=outer.append), time_limit(100, stage="inner"):
        assert remaining_seconds() <= 30
        report_progress("stage", "step", 1)
    assert len(outer) == 1 and outer[0].limit == 30.0
    with time_limit(0.01), time_limit(100, stage="inner"):
        time.sleep(0.02)
        with pytest.raises(LMITimeLimitError, match="inner: stopped in stage"):
            report_progress("stage", "step", 1)
    with time_limit(None):
        assert remaining_seconds() is None


def test_reports_go_to_the_logger(caplog):
    with caplog.at_level(logging.INFO, logger="tvof_control.lmi"):
        tv.lmi.observer_gain(S, (0.5, 2.0), 0.1, 0.0)
    assert any("observer gain: sigma = 0.1, eps = 1" in r.getMessage() for r in caplog.records)


def test_the_error_is_a_resource_and_an_lmi_error():
    assert issubclass(LMITimeLimitError, ResourceError)
    assert issubclass(LMITimeLimitError, tv.errors.LMIError)


@pytest.mark.parametrize("seconds", [0, -1, float("nan"), float("inf"), "10", True, 1j])
def test_bad_limits_are_refused(seconds):
    with pytest.raises(LMIOptionError, match="seconds"), time_limit(seconds):
        pass
    with pytest.raises(LMIOptionError, match="max_seconds"):
        LMIOptions(max_seconds=seconds)


@pytest.mark.parametrize("progress", [3, "print", [print]])
def test_bad_progress_callbacks_are_refused(progress):
    with pytest.raises(LMIOptionError, match="progress must be a callable"):
        LMIOptions(progress=progress)
    sc = tv.examples.example1()
    with pytest.raises(LMIOptionError, match="progress must be a callable"):
        tv.design(sc.problem, K2=sc.K2, K1="lmi", lmi_options={"progress": progress})


def test_solve_progress_repr():
    r = SolveProgress("network synthesis", "structure 'kron', eps = 1", 2, 1.25, None)
    assert repr(r) == ("SolveProgress(network synthesis: structure 'kron', eps = 1 "
                       "(attempt 2, 1.2 s))")


def test_max_certified_delay_enforces_its_max_seconds_while_it_runs():
    """max_seconds refused a search by its estimate; it now also stops one that runs past
    it (here each bisection step is made slow by a sleeping progress callback)."""
    with time_limit(None, progress=_sleepy(0.4)), \
            pytest.raises(LMITimeLimitError, match=r"max_certified_delay: stopped in .*"
                          r"time limit of 1 s"):
        tv.lmi.max_certified_delay(S, 0.5 * np.eye(2), (0.5, 2.0), 0.0, "jensen",
                                   tol=1e-4, max_seconds=1.0)
    A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    with time_limit(None, progress=_sleepy(0.4)), \
            pytest.raises(LMITimeLimitError, match="max_certified_delay_system: stopped"):
        tv.lmi.max_certified_delay_system(A, Ad, 0.0, "jensen", tol=1e-4, max_seconds=1.0)

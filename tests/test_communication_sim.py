"""The simulator with networked links (issue 26): sampled, lossy, event-triggered and
quantized links against the independent piecewise reference
(tests/communication_reference.py, written from the model text by another hand), and
the properties the model promises (continuous case untouched, zero threshold ==
sampling, first-order convergence as the period shrinks, reproducible Bernoulli loss)."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from communication_reference import bernoulli_lost, reference_run

import tvof_control as tv
from tvof_control.errors import ResourceError, SimulationError, UnusedOptionWarning
from tvof_control.model import Formation, SwitchingSignal, TVOFProblem

T_REF = 3.0
TE_REF = np.linspace(0.0, T_REF, 31)
TOL = 1e-6


def _loss20(i, j, m):
    """A fixed 20 % loss schedule: every fifth packet (m = 3, 8, 13, ...) of every link."""
    return m % 5 == 3


CASES = {
    "sampled": tv.Communication(period=0.1),
    "sampled_loss20": tv.Communication(period=0.1, loss=_loss20),
    "quantized": tv.Communication(period=0.1, quantization=0.01),
    "triggered": tv.Communication(check_period=0.01,
                                  trigger=tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1)),
    "triggered_quantized_lossy": tv.Communication(
        check_period=0.01, trigger=tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1),
        quantization=0.01, loss=0.2, seed=7),
}


@pytest.fixture(scope="module")
def ex1():
    sc = tv.examples.example1()
    return sc, sc.design()


@pytest.fixture(scope="module")
def refs(ex1):
    sc, d = ex1
    return {k: reference_run(d, c, sc.x0, sc.z0, sc.zeta0, T_REF, TE_REF)
            for k, c in CASES.items()}


def _run(ex1, comm, t_final=T_REF, t_eval=TE_REF, **kw):
    sc, d = ex1
    return tv.simulate(d, t_final, sc.x0, sc.z0, sc.zeta0, t_eval=t_eval, communication=comm,
                       **kw)


@pytest.mark.parametrize("method", ["rk4", "adaptive"])
@pytest.mark.parametrize("case", list(CASES))
def test_matches_independent_reference(ex1, refs, case, method):
    ref = refs[case]
    sim = _run(ex1, CASES[case], method=method)
    for name in ("y", "zeta", "z"):
        err = np.abs(getattr(sim, name) - ref[name]).max()
        assert err <= TOL, f"{case}/{method}: max |{name} - reference| = {err:.3g}"
    np.testing.assert_array_equal(sim.sends, ref["sends"])
    for j, (a, b) in enumerate(zip(sim.send_times, ref["send_times"], strict=True)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=f"agent {j}")
    assert sim.packets.links == tuple(ref["links"])
    np.testing.assert_array_equal(sim.packets.delivered,
                                  [ref["delivered"][k] for k in ref["links"]])
    np.testing.assert_array_equal(sim.packets.lost, [ref["lost"][k] for k in ref["links"]])
    assert sim.communication is CASES[case]
    assert sim.stats["backend"] == "numpy"


def test_cases_exercise_what_they_name(refs):
    """The cases are not degenerate: triggering saves packets, the schedule loses some,
    quantization changes the run."""
    n_checks = round(T_REF / 0.01) + 1
    assert (refs["triggered"]["sends"] < n_checks // 2).all()
    assert (refs["triggered"]["sends"] > 3).all()
    lost = sum(refs["sampled_loss20"]["lost"].values())
    sent = lost + sum(refs["sampled_loss20"]["delivered"].values())
    assert lost * 5 == sent            # 30 packets per link (m = 0..29), 6 of them lost
    assert np.abs(refs["quantized"]["y"] - refs["sampled"]["y"]).max() > 1e-4
    assert sum(refs["triggered_quantized_lossy"]["lost"].values()) > 0


def test_per_link_delays_directed_against_reference():
    """Directed switching topologies with per-link delays (the leader links slower); the
    example's output feedback is dropped (the reference is written for state feedback)."""
    sc = tv.examples.directed_example()
    d = dataclasses.replace(sc.design(), G=None)
    te = np.linspace(0.0, 3.0, 31)
    comm = tv.Communication(period=0.1, loss=0.1, seed=2)
    ref = reference_run(d, comm, sc.x0, sc.z0, sc.zeta0, 3.0, te)
    for method in ("rk4", "adaptive"):
        sim = tv.simulate(d, 3.0, sc.x0, sc.z0, sc.zeta0, t_eval=te, method=method,
                          communication=comm)
        for name in ("y", "zeta", "z"):
            assert np.abs(getattr(sim, name) - ref[name]).max() <= TOL, (method, name)
        np.testing.assert_array_equal(sim.sends, ref["sends"])
        np.testing.assert_array_equal(sim.packets.lost, [ref["lost"][k] for k in ref["links"]])


@pytest.mark.parametrize("case", ["sampled_loss20", "triggered_quantized_lossy"])
def test_switching_every_0_7_s_against_reference(ex1, case):
    """Example 1's three topologies cycled every 0.7 s (four switches in 3 s; the links
    and weights change between packets): both methods <= 1e-6, equal send counts."""
    sc, d = ex1
    pb = d.problem
    sw = SwitchingSignal.periodic(pb.switching.topologies, dwell=0.7, t_final=3.0)
    dd = dataclasses.replace(d, problem=TVOFProblem(pb.followers, pb.leaders, sw, pb.delay,
                                                    pb.formation))
    assert len(sw.intervals(3.0)) == 5
    ref = reference_run(dd, CASES[case], sc.x0, sc.z0, sc.zeta0, 3.0, TE_REF)
    for method in ("rk4", "adaptive"):
        sim = tv.simulate(dd, 3.0, sc.x0, sc.z0, sc.zeta0, t_eval=TE_REF, method=method,
                          communication=CASES[case])
        for name in ("y", "zeta", "z"):
            err = np.abs(getattr(sim, name) - ref[name]).max()
            assert err <= TOL, (method, name, err)
        np.testing.assert_array_equal(sim.sends, ref["sends"])
        assert np.array_equal(sim.topology[[6, 8, 15]], [0, 1, 2])


def test_without_communication_bit_identical(ex1):
    sc, d = ex1
    for method in ("rk4", "adaptive"):
        a = tv.simulate(d, 2.0, sc.x0, sc.z0, sc.zeta0, method=method)
        b = tv.simulate(d, 2.0, sc.x0, sc.z0, sc.zeta0, method=method, communication=None)
        for name in ("t", "y", "zeta", "z", "tracking_error", "observer_error"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (method, name)
        assert all(np.array_equal(u, v) for u, v in zip(a.x, b.x, strict=True))
        assert b.communication is None and b.sends is None and b.send_times is None
        assert b.packets is None


@pytest.mark.parametrize("method", ["rk4", "adaptive"])
def test_zero_threshold_is_sampling_at_the_check_period_bit_for_bit(ex1, method):
    h = 0.05
    a = _run(ex1, tv.Communication(period=h), t_final=3.0, t_eval=None, method=method)
    b = _run(ex1, tv.Communication(check_period=h, trigger=tv.EventTrigger()),
             t_final=3.0, t_eval=None, method=method)
    for name in ("y", "zeta", "z", "tracking_error"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.sends, b.sends)
    assert all(np.array_equal(u, v) for u, v in zip(a.send_times, b.send_times, strict=True))
    assert a.packets == b.packets
    assert a.stats["steps"] == b.stats["steps"]


def test_period_to_zero_converges_at_first_order(ex1):
    """max |sampled - continuous| over 4 s halves with T: measured ratios 2.008 (T = 0.04
    -> 0.02) and 2.005 (0.02 -> 0.01); a first-order method must give 2 (a zeroth-order
    hold error ~ T), zeroth or second order would give 1 or 4."""
    sc, d = ex1
    te = np.linspace(0.0, 4.0, 41)
    cont = tv.simulate(d, 4.0, sc.x0, sc.z0, sc.zeta0, t_eval=te)
    errs = []
    for T in (0.04, 0.02, 0.01):
        s = _run(ex1, tv.Communication(period=T), t_final=4.0, t_eval=te)
        errs.append(max(np.abs(s.y - cont.y).max(), np.abs(s.zeta - cont.zeta).max()))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.9 <= r <= 2.1 for r in ratios), (errs, ratios)
    assert errs[-1] < 0.05


def test_bernoulli_loss_reproducible_and_within_binomial_bounds(ex1):
    p = 0.3
    c = tv.Communication(period=0.05, loss=p, seed=11)
    a = _run(ex1, c, t_final=3.0, t_eval=None)
    b = _run(ex1, tv.Communication(period=0.05, loss=p, seed=11), t_final=3.0, t_eval=None)
    other = _run(ex1, tv.Communication(period=0.05, loss=p, seed=12), t_final=3.0, t_eval=None)
    assert np.array_equal(a.y, b.y) and a.packets == b.packets
    assert not np.array_equal(a.packets.lost, other.packets.lost)
    assert np.abs(a.y - other.y).max() > 1e-6
    # the documented stream, recomputed per link without the simulator's code
    for (i, j), lost in zip(a.packets.links, a.packets.lost, strict=True):
        expect = sum(bernoulli_lost(11, p, i, j, m) for m in range(1, int(a.sends[j])))
        assert lost == expect, (i, j)
    n = int(a.packets.delivered.sum() + a.packets.lost.sum()) - len(a.packets.links)
    k = int(a.packets.lost.sum())                           # packet 0 is never lost
    assert abs(k - n * p) <= 4.0 * math.sqrt(n * p * (1 - p)), (k, n)


def test_packet_counts_sum_to_sends(ex1):
    s = _run(ex1, CASES["triggered_quantized_lossy"], t_final=2.0, t_eval=None)
    per_link = s.packets.delivered + s.packets.lost
    for (i, j), n in zip(s.packets.links, per_link, strict=True):
        assert n == s.sends[j], (i, j)
    assert [t.size for t in s.send_times] == s.sends.tolist()
    assert all((np.diff(t) > 0).all() and t[0] == 0.0 for t in s.send_times)


def test_bad_inputs_refused(ex1):
    sc, d = ex1
    with pytest.raises(SimulationError, match="communication must be a tvof_control"
                                              ".Communication.*got dict"):
        tv.simulate(d, 1.0, sc.x0, sc.z0, sc.zeta0, communication={"period": 0.1})
    with pytest.raises(ResourceError, match="keeping the packet logs.*sending instants"):
        tv.simulate(d, 1.0, sc.x0, sc.z0, sc.zeta0, max_memory=1e6,
                    communication=tv.Communication(period=1e-7))
    with pytest.raises(SimulationError, match=r"at least 2e\+06 integration steps.*"
                                              r"max_steps = 1e\+06"):
        tv.simulate(d, 10.0, sc.x0, sc.z0, sc.zeta0, max_steps=1e6,
                    communication=tv.Communication(period=1e-5))
    pb = d.problem

    def bad_h(t):                                   # follower 2's first entry: NaN after 0.3 s
        out = np.asarray(pb.formation.h(t), dtype=float).copy()
        out[..., 1, 0] = np.where(np.asarray(t) > 0.3, np.nan, out[..., 1, 0])
        return out

    problem = TVOFProblem(pb.followers, pb.leaders, pb.switching, pb.delay,
                          Formation(bad_h, pb.formation.hdot))
    dd = dataclasses.replace(d, problem=problem)
    with pytest.raises(SimulationError, match=r"formation h\(t\) of follower 2 is NaN at "
                                              r"t = 0\.3") as info:
        tv.simulate(dd, 1.0, sc.x0, sc.z0, sc.zeta0, communication=tv.Communication(period=0.1))
    part = info.value.partial                       # the samples and packets before 0.3 s
    assert part.stats["partial"] and part.t[-1] <= 0.3
    assert part.sends.tolist() == [3] * 7 and part.communication.period == 0.1
    with pytest.warns(UnusedOptionWarning, match="prehistory is not used"):
        tv.simulate(d, 0.2, sc.x0, sc.z0, sc.zeta0, communication=tv.Communication(period=0.1),
                    prehistory=lambda t: (np.asarray(sc.zeta0), np.asarray(sc.z0)))
    with pytest.warns(UnusedOptionWarning, match="numpy steppers; backend='numba' ignored"):
        tv.simulate(d, 0.2, sc.x0, sc.z0, sc.zeta0, communication=tv.Communication(period=0.1),
                    backend="numba")
    bad = tv.Communication(period=0.1, loss=lambda i, j, m: "yes")
    with pytest.raises(tv.errors.CommunicationError, match="must return a bool"):
        tv.simulate(d, 0.5, sc.x0, sc.z0, sc.zeta0, communication=bad)


def test_save_load_and_xarray_keep_the_packet_logs(ex1, tmp_path):
    s = _run(ex1, CASES["triggered_quantized_lossy"], t_final=1.0, t_eval=None)
    r = tv.Simulation.load(s.save(tmp_path / "net"))
    assert r.communication == s.communication
    assert np.array_equal(r.sends, s.sends) and r.packets == s.packets
    assert all(np.array_equal(u, v) for u, v in zip(r.send_times, s.send_times, strict=True))
    ds = s.to_xarray()
    assert ds["sends"].values.tolist() == s.sends.tolist()
    assert np.array_equal(ds["send_times"].values[2, :s.sends[2]], s.send_times[2])
    assert ds["packets_lost"].values.sum() == s.packets.lost.sum()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lossy = _run(ex1, CASES["sampled_loss20"], t_final=0.5, t_eval=None)
    with pytest.raises(SimulationError, match="callable loss cannot be written"):
        lossy.save(tmp_path / "callable")


def test_output_feedback_per_link_delays_converge_at_first_order():
    """The directed example: per-link delays, output feedback on followers 1 and 3 (their
    local observers stay local, only zeta is networked). max |sampled - continuous| in y,
    zeta and xhat over 3 s: measured ratios 2.041 (T = 0.04 -> 0.02), 2.026 (0.02 -> 0.01)."""
    sc = tv.examples.directed_example()
    d = sc.design()
    assert any(g is not None for g in d.G)
    te = np.linspace(0.0, 3.0, 31)
    cont = tv.simulate(d, 3.0, sc.x0, sc.z0, sc.zeta0, t_eval=te)
    errs = []
    for T in (0.04, 0.02, 0.01):
        s = tv.simulate(d, 3.0, sc.x0, sc.z0, sc.zeta0, t_eval=te,
                        communication=tv.Communication(period=T))
        errs.append(max(np.abs(s.y - cont.y).max(), np.abs(s.zeta - cont.zeta).max(),
                        max(np.abs(a - b).max() for a, b in zip(s.xhat, cont.xhat,
                                                                 strict=True))))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.9 <= r <= 2.1 for r in ratios), (errs, ratios)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["sampled_loss20", "triggered_quantized_lossy"])
def test_long_horizon_matches_reference(ex1, case):
    """20 s (the trigger threshold has decayed to c0 + 2 e^-2): both methods <= 1e-6."""
    sc, d = ex1
    te = np.linspace(0.0, 20.0, 201)
    ref = reference_run(d, CASES[case], sc.x0, sc.z0, sc.zeta0, 20.0, te)
    for method in ("rk4", "adaptive"):
        sim = _run(ex1, CASES[case], t_final=20.0, t_eval=te, method=method)
        for name in ("y", "zeta", "z"):
            err = np.abs(getattr(sim, name) - ref[name]).max()
            assert err <= TOL, (method, name, err)
        np.testing.assert_array_equal(sim.sends, ref["sends"])


def test_streamed_output_equals_the_kept_run(ex1):
    comm = CASES["triggered_quantized_lossy"]
    kept = _run(ex1, comm, t_final=3.0, t_eval=None)
    chunks = []
    last = _run(ex1, comm, t_final=3.0, t_eval=None, output=lambda t, c: chunks.append(c))
    assert len(chunks) == math.ceil(kept.t.size / 256)
    y = np.concatenate([c.y for c in chunks])
    assert np.array_equal(y, kept.y)
    assert np.array_equal(np.concatenate([c.zeta for c in chunks]), kept.zeta)
    assert np.array_equal(last.sends, kept.sends) and last.packets == kept.packets


def test_sparse_and_dense_assembly_agree(ex1):
    """Above 200 states the stepper keeps A sparse and steps stage by stage; below, one
    affine map per RK4 step (runs of >= 8 equal steps). Forced sparse on Example 1, with
    sampling slow enough for the affine maps to be used: the same run to rounding."""
    sc, d = ex1
    comm = tv.Communication(period=0.25, loss=0.2, seed=1, quantization=0.01)
    cl = tv.simulation.closed_loop(d)
    cl.sparse = True
    for method in ("rk4", "adaptive"):
        a = tv.simulate(d, 2.0, sc.x0, sc.z0, sc.zeta0, method=method, communication=comm)
        b = tv.simulate(cl, 2.0, sc.x0, sc.z0, sc.zeta0, method=method, communication=comm)
        assert np.abs(a.y - b.y).max() <= 1e-10 * np.abs(a.y).max()
        assert np.array_equal(a.sends, b.sends)

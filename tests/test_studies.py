"""Design studies: metrics against closed forms, failures, stores, resume, executors, CLI."""

from __future__ import annotations

import json
import math
import os
import pickle
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("zarr")
pytest.importorskip("distributed")

import study_cases as cases  # noqa: E402

import tvof_control as tv  # noqa: E402
from tvof_control.studies import (  # noqa: E402
    LatinHypercube,
    RandomUniform,
    ScenarioFile,
    SkipPoint,
    Study,
    StudyError,
    StudyStoreError,
    open_study,
    study_metric,
    to_timeresponse,
)

ROOT = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent
METRIC_NAMES = ("tracking_error_final", "settling_time", "control_effort", "delay_margin",
                "spectral_abscissa", "lambda_min", "follower_abscissa", "delay_bound")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS), env.get("PYTHONPATH", "")])
    return env


def _equal(a, b, names):
    for v in names:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)
    np.testing.assert_array_equal(a["status"].values, b["status"].values)


# ----------------------------------------------------------------------------- metrics


def test_metrics_match_closed_forms():
    """e(t) = (x0 - z0) exp(-k t): final error, settling time, effort; exact margin and
    rightmost root (Lambert W) of eta' = -w K1 eta(t - tau)."""
    from scipy.special import lambertw

    from tvof_control.spectral import delay_margin

    ks, ws = [0.5, 2.0], [1.0, 2.0]
    study = Study(cases.tiny_build(), {"design.K2.0.0": [-k for k in ks],
                                       "topologies.0.leader_weights.0": ws},
                  metrics=METRIC_NAMES, metric_options={"settling_time": {"rtol": 0.2}})
    ds = study.run()
    assert (ds.status.values == "ok").all(), ds.error.values
    T, e0, tau, K1 = 5.0, 2.0, 0.1, 0.5
    for k in ks:
        for w in ws:
            p = ds.sel({"design.K2.0.0": -k, "topologies.0.leader_weights.0": w}).isel(seed=0)
            assert abs(float(p.tracking_error_final) / (e0 * math.exp(-k * T)) - 1) < 1e-5
            # ||e|| = e0 exp(-k t) crosses 20 % of its peak at ln(5) / k (samples every 0.01 s)
            assert abs(float(p.settling_time) - math.log(5.0) / k) < 1e-4
            # int (k e)^2 dt, times the trapezoidal rule's exact factor for exp(-a t) on a
            # uniform grid of step h: (a h / 2) coth(a h / 2)
            a, h = 2 * k, T / 500
            effort = k * e0**2 / 2 * (1 - math.exp(-a * T)) * (a * h / 2) / math.tanh(a * h / 2)
            assert abs(float(p.control_effort) / effort - 1) < 1e-6
            g = w * K1
            assert abs(float(p.delay_margin) - math.pi / (2 * g)) < 1e-10
            assert abs(float(p.delay_margin) - delay_margin([[0.0]], [[-g]])) < 1e-12
            root = lambertw(-g * tau, 0).real / tau
            assert abs(float(p.spectral_abscissa) - root) < 1e-8
            assert float(p.lambda_min) == w and float(p.follower_abscissa) == -k
            assert float(p.delay_bound) == tau
    assert set(ds.tracking_error_final.attrs) >= {"units", "definition"}


def test_settling_time_edge_cases():
    from tvof_control.studies.metrics import settling_time

    t = np.linspace(0.0, 1.0, 11)
    assert settling_time(t, np.zeros(11)) == 0.0                   # never above 0
    assert settling_time(t, np.ones(11), rtol=1.0) == 0.0          # never above the peak
    assert settling_time(t, np.ones(11), rtol=0.5) == math.inf     # never below half of it
    assert settling_time(t, np.linspace(0.0, 1.0, 11), rtol=0.5) == math.inf
    # linear decay 1 - t crosses 0.25 exactly at t = 0.75 (interpolation is exact)
    assert abs(settling_time(t, 1.0 - t, rtol=0.25) - 0.75) < 1e-12


def test_tracking_error_final_is_the_simulations():
    study = Study(cases.example1_random_initial, {"t_final": [3.0]}, seeds=[4],
                  metrics=["tracking_error_final", "observer_error_final",
                           "formation_error_final", "tracking_error_history"],
                  simulate={"t_final": 3.0}, metric_options={"history": {"n": 31}})
    ds = study.run().isel({"t_final": 0, "seed": 0})
    sc = cases.example1_random_initial({"t_final": 3.0}, 4)
    sim = tv.simulate(sc.design(), 3.0, sc.x0, sc.z0, sc.zeta0)
    nrm = sim.error_norms()
    assert float(ds.tracking_error_final) == nrm["tracking"][-1]
    assert float(ds.observer_error_final) == nrm["observer"][-1]
    assert float(ds.formation_error_final) == nrm["formation"][-1]
    np.testing.assert_allclose(ds.time.values, np.linspace(0, 3, 31))
    np.testing.assert_allclose(ds.tracking_error_history.values,
                               np.interp(np.linspace(0, 3, 31), sim.t, nrm["tracking"]),
                               rtol=1e-15)
    resp = to_timeresponse(study.run())
    assert resp.ntraces == 1 and resp.output_labels == ["tracking_error_history"]
    assert resp.trace_labels == ["t_final=3, seed=4"]
    np.testing.assert_array_equal(resp.outputs[0, 0], ds.tracking_error_history.values)


def test_certification_metrics_are_sound_and_cached():
    """The certified sigma never exceeds the exact margin; 'certified' flips below it."""
    study = Study(cases.tiny_build(), {"delay.tau": [0.2, 1.0, 4.0]},
                  metrics=["certified_sigma", "certified", "delay_margin", "delay_bound"],
                  certify={"method": "jensen", "tol": 1e-2})
    ds = study.run().isel(seed=0)
    assert (ds.status.values == "ok").all(), ds.error.values
    margin = float(ds.delay_margin[0])                 # pi / (2 * 0.5) for every tau
    cert = ds.certified_sigma.values
    assert np.all(cert == cert[0]) and 0.5 * margin < cert[0] <= margin
    np.testing.assert_array_equal(ds.certified.values, [1.0, 1.0, 0.0])   # tau 4 > margin


# ----------------------------------------------------------------------------- failures


def _build_with_failures(params, seed):
    mode = params["mode"]
    if mode == "raise":
        raise RuntimeError("no scenario for this point")
    if mode == "skip":
        raise SkipPoint("makes no sense here")
    if mode == "bad_file":   # the scenario loader refuses it, naming the field
        return cases.tiny_build()({"design.K2.0.0": 1.0}, seed)
    sc = cases.tiny_build()({}, seed)
    if mode == "bad_gain":   # design() refuses it
        import dataclasses

        sc = dataclasses.replace(sc, design_options={**sc.design_options, "K2": [[[1.0]]]})
    return sc


def test_failing_points_are_recorded_not_raised():
    @study_metric(needs="design", units="1")
    def informed(scenario, design, simulation):
        assert simulation is None
        return len(scenario.problem.topologies[0].informed)

    study = Study(_build_with_failures, {"mode": ["ok", "raise", "skip", "bad_file",
                                                  "bad_gain"]},
                  metrics=[informed, "tracking_error_final"])
    ds = study.run().isel(seed=0)
    assert list(ds.status.values) == ["ok", "failed", "skipped", "failed", "failed"]
    err = list(ds.error.values)
    assert err[0] == ""
    assert err[1] == "build: RuntimeError: no scenario for this point"
    assert err[2] == "makes no sense here"
    assert err[3].startswith("build: ScenarioError: design.K2: follower 1")
    assert err[4].startswith("design: GainError: follower 1") and "not Hurwitz" in err[4]
    assert float(ds.informed[0]) == 1.0 and np.isnan(ds.informed[1:]).all()
    assert np.isnan(ds.tracking_error_final[1:]).all()
    assert ds.attrs["n_ok"] == 1 and ds.attrs["n_failed"] == 3 and ds.attrs["n_skipped"] == 1


def test_array_metrics_keep_their_shape():
    @study_metric(needs="design")
    def poles(scenario, design, simulation):
        n = 2 if scenario.problem.delay.sigma < 0.25 else 3
        return np.sort(np.abs(design.closed_loop_poles[0].real))[:1].repeat(n)

    ds = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2, 0.3]}, metrics=[poles]).run()
    assert ds.poles.dims == ("delay.tau", "seed", "poles_dim0")
    np.testing.assert_array_equal(ds.poles.isel(seed=0).values[:2], [[1.0, 1.0], [1.0, 1.0]])
    assert list(ds.status.values.ravel()) == ["ok", "ok", "failed"]
    assert "returned shape (3,), earlier points (2,)" in str(ds.error.values.ravel()[2])


def test_simulation_failure_keeps_design_metrics():
    def build(params, seed):
        sc = cases.tiny_build()({"delay.tau": 20.0, "delay.bound": 20.0}, seed)
        import dataclasses

        return dataclasses.replace(sc, zeta0=np.array([[50.0]]), t_final=400.0)

    ds = Study(build, {"x": [0]}, metrics=["delay_margin", "tracking_error_final"]).run()
    p = ds.isel(x=0, seed=0)
    assert str(p.status.values) == "failed"
    assert str(p.error.values).startswith("simulate: SimulationError")
    assert abs(float(p.delay_margin) - math.pi) < 1e-10          # kept
    assert np.isnan(float(p.tracking_error_final))
    assert "ObserverStabilityWarning" in str(p.warning.values)   # recorded, not shown


def test_bad_definitions_are_refused():
    b = cases.tiny_build()
    with pytest.raises(StudyError, match="unknown metric 'delay_marginn'.*did you mean "
                                         "'delay_margin'"):
        Study(b, {"delay.tau": [0.1]}, metrics=["delay_marginn"])
    with pytest.raises(StudyError, match="lists a value twice"):
        Study(b, {"delay.tau": [0.1, 0.1]})
    with pytest.raises(StudyError, match="reserved"):
        Study(b, {"seed": [1]})
    with pytest.raises(StudyError, match="history metrics need simulate"):
        Study(b, {"delay.tau": [0.1]}, metrics=["tracking_error_history"])
    with pytest.raises(StudyError, match="give a lambda a name"):
        Study(b, {"delay.tau": [0.1]}, metrics=[lambda s, d, m: 1.0])
    with pytest.raises(StudyError, match="both grid keys and sampled"):
        Study(b, {"delay.tau": [0.1]}, samples=[{"delay.tau": 0.2}])


# ----------------------------------------------------------------------------- definition


def test_hash_is_stable_and_tracks_the_definition():
    b = cases.tiny_build()
    s1 = Study(b, {"delay.tau": [0.1, 0.2]}, seeds=[0, 1])
    s2 = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2]}, seeds=[0, 1])
    assert s1.hash == s2.hash and len(s1.hash) == 64
    assert Study(b, {"delay.tau": [0.1, 0.3]}, seeds=[0, 1]).hash != s1.hash
    assert Study(b, {"delay.tau": [0.1, 0.2]}, seeds=[0, 2]).hash != s1.hash
    assert Study(b, {"delay.tau": [0.1, 0.2]}, seeds=[0, 1],
                 metrics=["delay_margin"]).hash != s1.hash
    other = ScenarioFile(cases.TINY.replace("x0 = [[3.0]]", "x0 = [[3.5]]"))
    assert Study(other, {"delay.tau": [0.1, 0.2]}, seeds=[0, 1]).hash != s1.hash
    d = json.loads(json.dumps(s1.definition))
    assert d["build"]["scenario_file_sha256"] and d["grid"] == [["delay.tau", [0.1, 0.2]]]
    fn = Study(cases.slow_tiny, {"x": [1]}).definition["build"]
    assert fn["callable"] == "study_cases.slow_tiny" and len(fn["source_sha256"]) == 64


def test_samplers():
    lhs = LatinHypercube({"a": (0.0, 1.0), "b": (1e-3, 1.0)}, log=["b"])
    pts = lhs(8, seed=3)
    assert pts == lhs(8, seed=3) and pts != lhs(8, seed=4)
    a = np.array([p["a"] for p in pts])
    lb = np.log10([p["b"] for p in pts])
    assert sorted(np.floor(8 * a).astype(int)) == list(range(8))          # one per stratum
    assert sorted(np.floor(8 * (lb + 3) / 3).astype(int)) == list(range(8))
    r = RandomUniform({"a": (2.0, 3.0)})(1000, seed=0)
    v = np.array([p["a"] for p in r])
    assert 2.0 <= v.min() and v.max() <= 3.0 and abs(v.mean() - 2.5) < 0.03
    study = Study(cases.tiny_build(), n_samples=5, sampler=LatinHypercube(
        {"delay.tau": (0.05, 0.5)}), sample_seed=1, metrics=["delay_bound"])
    ds = study.run()
    assert study.dims == ("sample", "seed")
    np.testing.assert_array_equal(ds["delay.tau"].values, ds.delay_bound.isel(seed=0).values)


# ----------------------------------------------------------------------------- stores


def test_store_resumes_and_refuses_another_study(tmp_path):
    store = tmp_path / "s.zarr"
    study = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2, 0.3]}, seeds=[0, 1],
                  metrics=["tracking_error_final", "delay_margin"])
    ds1 = study.run(store=store)
    assert ds1.attrs["points_computed"] == 6 and ds1.attrs["points_reused"] == 0
    ds2 = study.run(store=store)
    assert ds2.attrs["points_computed"] == 0 and ds2.attrs["points_reused"] == 6
    _equal(ds1, ds2, ("tracking_error_final", "delay_margin", "wall_time"))
    _equal(ds1, open_study(store), ("tracking_error_final", "delay_margin", "wall_time"))
    assert open_study(store).attrs["study_hash"] == study.hash
    other = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2, 0.4]}, seeds=[0, 1],
                  metrics=["tracking_error_final", "delay_margin"])
    with pytest.raises(StudyStoreError, match=r"different study definition \(they differ in: "
                                              r"grid\)"):
        other.run(store=store)
    ds3 = other.run(store=store, overwrite=True)
    assert ds3.attrs["points_computed"] == 6
    assert open_study(store).attrs["study_hash"] == other.hash
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "notes.txt").write_text("mine")
    with pytest.raises(StudyStoreError, match="not a zarr store"):
        study.run(store=tmp_path / "plain", overwrite=True)
    assert (tmp_path / "plain" / "notes.txt").read_text() == "mine"


def test_a_write_cut_short_leaves_finished_points_intact(tmp_path, monkeypatch):
    """A writer dying in the middle of a chunk write (the temporary file written, not yet
    renamed over the chunk) damages nothing: the finished points sharing that chunk keep
    their values, the point being written stays pending, and the temporary is removed
    when the store is opened again."""
    import pathlib

    from tvof_control.studies._worker import OK, PointResult
    from tvof_control.studies.store import StudyStore

    study = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2, 0.3]},
                  metrics=["delay_margin"])
    kw = dict(definition_json=json.dumps(study.definition), definition_hash=study.hash,
              layout=study.layout(), columns=["delay_margin", "wall_time"], version="x")
    st = StudyStore.open(tmp_path / "w.zarr", **kw)
    st.write([PointResult(0, OK, {"delay_margin": 1.5}, wall_time=0.1),
              PointResult(1, OK, {"delay_margin": 2.5}, wall_time=0.2)], {})

    def die(self, target):
        raise OSError("killed before the rename")

    monkeypatch.setattr(pathlib.Path, "replace", die)
    with pytest.raises(OSError, match="killed before the rename"):
        st.write([PointResult(2, OK, {"delay_margin": 9.9}, wall_time=0.3)], {})
    monkeypatch.undo()
    # what a kill -9 at that moment leaves behind: the temporary next to the chunk
    junk = tmp_path / "w.zarr" / "values" / "c" / "0" / "0.0123abcd.partial"
    junk.parent.mkdir(parents=True, exist_ok=True)
    junk.write_bytes(b"torn")
    st2 = StudyStore.open(tmp_path / "w.zarr", **kw)
    data = st2.load()
    assert list(data["status"]) == [OK, OK, 0]
    np.testing.assert_array_equal(data["values"][:2], [[1.5, 0.1], [2.5, 0.2]])
    assert np.isnan(data["values"][2]).all()
    assert not junk.exists() and not list((tmp_path / "w.zarr").rglob("*.partial"))


def test_retry_failed_recomputes_only_failed(tmp_path):
    store = tmp_path / "f.zarr"
    study = Study(_build_with_failures, {"mode": ["ok", "raise"]}, metrics=["delay_margin"])
    study.run(store=store)
    ds = study.run(store=store, retry_failed=True)
    assert ds.attrs["points_computed"] == 1 and ds.attrs["points_reused"] == 1
    assert list(ds.status.values.ravel()) == ["ok", "failed"]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill-9", "ctrl-c"])
def test_kill_9_then_resume_gives_the_uninterrupted_dataset(tmp_path, sig):
    """A serial run killed with SIGKILL (or interrupted with Ctrl-C) half-way loses at most
    the point in flight; the re-run gives the uninterrupted run's dataset."""
    import zarr

    store = tmp_path / "k.zarr"
    taus = [round(0.05 * i, 2) for i in range(1, 11)]
    script = (
        "import study_cases as c\n"
        "from tvof_control.studies import Study\n"
        f"Study(c.slow_tiny, {{'delay.tau': {taus}}}, metrics=['tracking_error_final', "
        f"'delay_margin']).run(store={str(store)!r})\n")
    env = _env()
    env["TVOF_TEST_PAUSE"] = "0.25"
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 90
        done = 0
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            try:
                done = int((zarr.open_group(str(store), mode="r")["status"][:] != 0).sum())
            except Exception:  # noqa: BLE001 - not created yet
                continue
            if done >= 3:
                break
        assert proc.poll() is None, "the run finished before it could be killed"
        assert done >= 3
        proc.send_signal(sig)
        assert proc.wait(timeout=30) != 0
    finally:
        if proc.poll() is None:
            proc.kill()
    finished = int((zarr.open_group(str(store), mode="r")["status"][:] != 0).sum())
    assert done <= finished <= done + 1 < len(taus)         # at most the point in flight
    study = Study(cases.slow_tiny, {"delay.tau": taus},
                  metrics=["tracking_error_final", "delay_margin"])
    os.environ["TVOF_TEST_PAUSE"] = "0"
    try:
        resumed = study.run(store=store)
    finally:
        del os.environ["TVOF_TEST_PAUSE"]
    assert resumed.attrs["points_computed"] == len(taus) - finished
    assert resumed.attrs["points_reused"] == finished
    fresh = Study(cases.slow_tiny, {"delay.tau": taus},
                  metrics=["tracking_error_final", "delay_margin"])
    os.environ["TVOF_TEST_PAUSE"] = "0"
    try:
        clean = fresh.run()
    finally:
        del os.environ["TVOF_TEST_PAUSE"]
    _equal(resumed, clean, ("tracking_error_final", "delay_margin"))
    assert not list(store.rglob("*.partial"))


# ----------------------------------------------------------------------------- executors


MC_METRICS = ("tracking_error_final", "settling_time", "delay_margin", "lambda_min",
              "lambda_max", "dwell_time", "control_effort")


def _mc_study():
    return Study(cases.random_topology_build, {"p": [0.2, 0.6]}, seeds=range(2),
                 metrics=MC_METRICS, simulate={"t_final": 4.0})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children() -> set[int]:
    """Child processes, without multiprocessing's resource tracker and the forkserver the
    study's clusters fork their workers from (both live as long as we do; the workers
    forked from the forkserver are its children, so they are counted)."""
    import psutil

    out = set()
    for p in psutil.Process().children(recursive=True):
        try:
            cmd = " ".join(p.cmdline())
            if "resource_tracker" not in cmd and "forkserver" not in cmd:
                out.add(p.pid)
        except psutil.Error:
            continue
    return out


def test_serial_localcluster_and_scheduler_address_agree(tmp_path):
    """The same numbers serially, on a LocalCluster the run starts (and closes), and on a
    cluster reached by its scheduler address (real dask scheduler and worker processes,
    started first so that they boot while the other runs compute)."""
    port = _free_port()
    env = _env()
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr,
                                       "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                       "--host", "127.0.0.1"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        serial = _mc_study().run()
        assert (serial.status.values == "ok").all(), serial.error.values
        assert np.unique(serial.lambda_max.values).size > 1        # the topologies are random
        before = _children()
        local = _mc_study().run(2, store=tmp_path / "local.zarr")
        _equal(serial, local, MC_METRICS)
        _equal(serial, open_study(tmp_path / "local.zarr"), MC_METRICS)
        deadline = time.monotonic() + 30
        while _children() - before and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _children() - before, "the LocalCluster's worker processes are still alive"
        from distributed import Client

        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(1, timeout=60)
            remote = _mc_study().run(addr)                       # the run's own Client
            _equal(serial, remote, MC_METRICS)
            _equal(serial, _mc_study().run(c, batch_size=3), MC_METRICS)   # a given Client
            assert c.status == "running"                         # ... left open
    finally:
        for p in procs[::-1]:
            if p.poll() is None:
                p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_unpicklable_closure_runs_in_worker_processes():
    """A build closing over a control.StateSpace (not picklable by the standard library,
    python-control #1162) is shipped with cloudpickle to a process pool; scenarios are
    built in the worker and only numbers come back."""
    import concurrent.futures as cf
    import multiprocessing

    import control as ct

    leader = ct.ss([[0.0]], [[0.0]], [[1.0]], [[0.0]], name="L")
    base = cases.tiny_build()

    def build(params, seed):
        assert leader.nstates == 1
        return base({"delay.tau": params["tau"]}, seed)

    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        pickle.dumps(build)
    study = Study(build, {"tau": [0.1, 0.2, 0.3]}, metrics=["tracking_error_final"])
    serial = study.run()
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        _equal(serial, study.run(ex), ("tracking_error_final",))


# ----------------------------------------------------------------------------- CLI


def _study_file(tmp_path: Path) -> Path:
    (tmp_path / "tiny.toml").write_text(cases.TINY)
    f = tmp_path / "tiny_study.toml"
    f.write_text("""
name = "tiny-sweep"
scenario = "tiny.toml"
seeds = 2
metrics = ["tracking_error_final", "settling_time", "delay_margin", "delay_bound"]
[set]
t_final = 4.0
[grid]
"delay.tau" = [0.5, 2.0, 2.5]
gain = [1.0, 2.0]
[derived]
"design.K2.0.0" = "-{gain}"
"delay.bound" = "{delay.tau}"
[random]
x0 = 1.0
[[charts]]
kind = "stability"
metric = "tracking_error_final"
x = "delay.tau"
y = "gain"
[[charts]]
kind = "monte_carlo"
metric = "settling_time"
""")
    return f


def test_cli_study_end_to_end(tmp_path):
    import pandas as pd
    from PIL import Image

    from tvof_control.cli import main

    out = tmp_path / "out"
    f = _study_file(tmp_path)
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    table = pd.read_csv(out / "summary.csv")
    assert len(table) == 12 and set(table.status) == {"ok"}
    assert list(table.columns[:3]) == ["delay.tau", "gain", "seed"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"] == {"ok": 12, "failed": 0, "skipped": 0}
    assert summary["dims"] == {"delay.tau": 3, "gain": 2, "seed": 2}
    assert abs(summary["metrics"]["delay_margin"]["max"] - math.pi) < 1e-9
    ds = open_study(out / "study.zarr")
    # derived keys reached the scenario: K2 = -gain, sigma = tau
    np.testing.assert_allclose(ds.delay_bound.isel(gain=0, seed=0).values, [0.5, 2.0, 2.5])
    # [random] x0 draws the initial state from the seed: two seeds, two errors
    assert ds.tracking_error_final.isel({"delay.tau": 0, "gain": 0}).values[0] != \
        ds.tracking_error_final.isel({"delay.tau": 0, "gain": 0}).values[1]
    pngs = sorted((out / "figures").glob("*.png"))
    assert {p.name.split("_")[0] for p in pngs} == {"stability", "monte"}
    for p in pngs:
        with Image.open(p) as im:
            assert np.asarray(im.convert("L"), dtype=float).std() > 5.0
    # a second run refuses to touch the store without --resume, and resumes with it
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 2
    assert main(["study", str(f), "--out", str(out), "--quiet", "--resume",
                 "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["points_computed"] == 0
    # a changed study file on the same store is refused
    f.write_text(f.read_text().replace("[0.5, 2.0, 2.5]", "[0.5, 2.0]"))
    assert main(["study", str(f), "--out", str(out), "--quiet", "--resume"]) == 2


def test_study_file_errors(tmp_path, capsys):
    from tvof_control.studies import load_study

    (tmp_path / "tiny.toml").write_text(cases.TINY)
    base = 'scenario = "tiny.toml"\n'
    bad = {
        "[grid]\n\"dealy.tau\" = [0.1]\n": "did you mean 'delay'",
        "[grid]\nfoo = [1.0]\n": "neither a scenario key",
        "[grid]\n\"design.K2.5.0\" = [1.0]\n": "index 5 is not in 0..0",
        "metrix = []\n": "unknown key 'metrix'",
        "[derived]\n\"delay.bound\" = \"{nope}\"\n": "not grid or sample keys",
    }
    for text, msg in bad.items():
        p = tmp_path / "s.toml"
        p.write_text(base + text)
        with pytest.raises(StudyError, match=msg):
            load_study(p)
    with pytest.raises(StudyError, match="no bundled example"):
        load_study('scenario = "nowhere"\n[grid]\n"delay.tau" = [1.0]\n')


def test_bundled_study_file_loads():
    from tvof_control.studies import load_study

    study = load_study("study_example1")
    assert study.shape == (5, 3, 1) and study.n_points == 15
    params, seed = study.point(14)
    assert params == {"delay.tau": 0.9, "design.poles.0": -4.0} and seed == 0
    sc = study.build(params, seed)
    assert sc.problem.delay.sigma == 0.9 and sc.t_final == 30.0
    assert sc.design_options["poles"][0][0] == -4.0


# ----------------------------------------------------------------------------- pictures


def test_stability_chart_draws_the_exact_boundary_where_the_margin_is():
    """margin - sigma is linear in sigma = tau, so on every grid row the zero contour sits
    exactly at the exact margin pi / w (K1 = 0.5)."""
    pytest.importorskip("matplotlib")
    from tvof_control.plotting.studies import StudyPlot, plot_stability_chart

    ws = [1.5, 2.0, 3.0]
    study = Study(cases.tiny_build(), {"delay.tau": [0.5, 1.0, 2.0, 2.5],
                                       "topologies.0.leader_weights.0": ws},
                  metrics=["delay_margin", "delay_bound"])
    ds = study.run()
    plot = plot_stability_chart(ds, "delay_margin", x="delay.tau",
                                y="topologies.0.leader_weights.0")
    assert isinstance(plot, StudyPlot) and plot.axes.shape == (1, 1)
    assert plot.data["exact_crossed"] and not plot.data["certified_crossed"]
    verts = np.concatenate([p.vertices for p in plot["exact"][0].get_paths()])
    for w in ws:
        row = verts[np.isclose(verts[:, 1], w)]
        assert row.size and np.allclose(row[:, 0], math.pi / w, atol=1e-9)
    assert plot.legend[0, 0].get_texts()[0].get_text().startswith("exact")
    np.testing.assert_array_equal(plot.data["values"], ds.delay_margin.isel(seed=0).values.T)


def _synthetic(values, status):
    import xarray as xr

    values = np.asarray(values, dtype=float)
    return xr.Dataset(
        {"m": (("a", "seed"), values, {"units": "s"}),
         "status": (("a", "seed"), np.asarray(status, dtype=object))},
        coords={"a": [1.0, 2.0, 3.0], "seed": np.arange(values.shape[1])})


def test_study_and_monte_carlo_pictures():
    pytest.importorskip("matplotlib")
    from tvof_control.plotting.studies import plot_monte_carlo, plot_study

    rng = np.random.default_rng(0)
    vals = rng.random((3, 40))
    vals[0, :3] = np.inf                      # three not settled
    status = np.full((3, 40), "ok", dtype=object)
    status[2, :10] = "failed"                 # excluded
    ds = _synthetic(vals, status)
    p = plot_study(ds, "m", x="a", quantiles=(0.25, 0.75))
    ok = np.where(status == "ok", vals, np.nan)
    np.testing.assert_allclose(p.data["center"][0], np.nanmedian(ok, axis=1))
    np.testing.assert_allclose(p.data["lower"][0], np.nanquantile(ok, 0.25, axis=1))
    assert p.data["n_excluded"] == 10 and len(p["bands"]) == 1
    np.testing.assert_allclose(p["lines"][0].get_ydata(), np.nanmedian(ok, axis=1))
    e = plot_monte_carlo(ds, "m", kind="ecdf")
    g = e.data["groups"]["m"]
    assert g["n"] == 110 and g["n_inf"] == 3
    y = e["steps"][0].get_ydata()
    assert abs(y[-1] - 107 / 110) < 1e-12    # the CDF stops below 1 by the inf share
    h = plot_monte_carlo(ds, "m", by="a")
    assert list(h.data["groups"]) == ["a = 1", "a = 2", "a = 3"]
    g3 = h.data["groups"]["a = 3"]
    assert g3["n"] == 30 and g3["counts"].sum() == 30
    np.testing.assert_array_equal(g3["counts"], np.histogram(vals[2, 10:], g3["edges"])[0])
    with pytest.raises(StudyError, match="select one first"):
        plot_study(_synthetic(vals, status).expand_dims(b=[0, 1]), "m", x="a")

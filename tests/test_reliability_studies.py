"""Issue 25 items 1, 3-6 for studies: stores never overwrite what is not theirs, one writer
at a time, whole-study validation before the first point, strict types, StudyErrors that
name the store or the address."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import study_cases as cases

from tvof_control.errors import TVOFError
from tvof_control.studies import LatinHypercube, RandomUniform, Study
from tvof_control.studies.errors import StudyError, StudyStoreError, StudyWarning
from tvof_control.studies.files import ScenarioFile, read_study_file
from tvof_control.studies.validation import MAX_POINTS, MAX_WORKERS_PER_CPU, connect_scheduler

zarr = pytest.importorskip("zarr")


@pytest.fixture(scope="module")
def build():
    return cases.tiny_build()


def small(build, **kw):
    return Study(build, {"delay.tau": [0.1, 0.2]}, metrics=["delay_margin"], **kw)


# ----------------------------------------------------------------------------- grids


@pytest.mark.parametrize(("grid", "words"), [
    ({"a": [1.0, float("nan")]}, ["grid['a'][1]", "not finite"]),
    ({"a": [float("inf")]}, ["grid['a'][0]", "not finite"]),
    ({"a": [1, 1.0]}, ["grid['a']", "twice", "1 and 1.0"]),
    ({"a": [0.0, -0.0]}, ["grid['a']", "twice", "0.0 and -0.0"]),
    ({"a": [1 + 2j]}, ["grid['a'][0]", "complex"]),
    ({"status": [1]}, ["'status' is reserved"]),
    ({"error": [1]}, ["'error' is reserved"]),
    ({"wall_time": [1]}, ["'wall_time' is reserved"]),
    ({"a": "abc"}, ["grid['a'] must be a list"]),
    ([("a", [1])], ["grid must be a mapping", "list"]),
    ("a=1", ["grid must be a mapping", "str"]),
    ({"a": []}, ["grid['a'] is empty"]),
])
def test_bad_grids_refused(build, grid, words):
    with pytest.raises(StudyError) as err:
        Study(build, grid, metrics=["delay_margin"])
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_huge_grids_refused_before_allocating_and_counted_in_python_ints(build):
    t0 = time.perf_counter()
    with pytest.raises(StudyError, match=f"more than {MAX_POINTS} points"):
        Study(build, {f"k{j}": range(1000) for j in range(7)}, metrics=["delay_margin"])
    with pytest.raises(StudyError, match="has 1000000000 values"):
        Study(build, {"a": range(10**9)}, metrics=["delay_margin"])
    with pytest.raises(StudyError, match="seeds has 1000000000 seeds"):
        Study(build, {"delay.tau": [0.1]}, seeds=range(10**9), metrics=["delay_margin"])
    assert time.perf_counter() - t0 < 10
    s = small(build, seeds=[0, 1, 2])
    assert s.n_points == 6 and type(s.n_points) is int


@pytest.mark.parametrize(("kw", "words"), [
    ({"seeds": [0, 1.5]}, ["seeds[1]", "integer", "not truncated"]),
    ({"seeds": [True]}, ["seeds[0]", "integer"]),
    ({"seeds": ["1"]}, ["seeds[0]", "integer"]),
    ({"seeds": 3}, ["seeds must be a list"]),
    ({"seeds": [-1]}, ["seeds[0]", "in 0..9223372036854775807, got -1"]),
    ({"sample_seed": 0.5}, ["sample_seed", "integer"]),
])
def test_seeds_are_integers(build, kw, words):
    with pytest.raises(StudyError) as err:
        small(build, **kw)
    for w in words:
        assert w in str(err.value)


def test_n_samples_and_point_indices_are_integers(build):
    from tvof_control.studies import LatinHypercube

    lh = LatinHypercube({"delay.tau": (0.05, 0.5)})
    for bad, words in ((2.5, "integer"), (0, "got 0"), (10**9, f"1..{MAX_POINTS}")):
        with pytest.raises(StudyError, match="n_samples") as err:
            Study(build, n_samples=bad, sampler=lh, metrics=["delay_margin"])
        assert words in str(err.value)
    s = small(build)
    assert s.point(1)[0] == {"delay.tau": 0.2}
    for bad in (1.0, 1.5, "1", True):
        with pytest.raises(StudyError, match="point index must be an integer"):
            s.point(bad)
    with pytest.raises(StudyError, match="point index 2 is not in 0..1"):
        s.point(2)


# ----------------------------------------------------------------------------- options


@pytest.mark.parametrize(("kw", "words"), [
    ({"simulate": {"t_finall": 1.0}}, ["unknown simulate option", "t_finall", "t_final"]),
    ({"simulate": {"t_final": -1.0}}, ["simulate['t_final']", "> 0"]),
    ({"simulate": {"t_final": float("nan")}}, ["simulate['t_final']", "finite"]),
    ({"simulate": {"t_final": "5"}}, ["simulate['t_final']", "str"]),
    ({"design": {"K11": "lmi"}}, ["unknown design option", "K11", "lmi_options"]),
    ({"certify": {"method": "nope"}}, ["certification method", "'nope'", "wirtinger"]),
    ({"certify": {"tol": -1}}, ["certify['tol']", "> 0"]),
    ({"metric_options": {"settling_time": {"rtol": 0.1}}}, ["not requested"]),
    ({"metric_options": {"delay_margin": {"x": 1}}}, ["takes no options"]),
])
def test_options_checked_before_the_first_point(build, kw, words):
    with pytest.raises(StudyError) as err:
        small(build, **kw)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize(("opts", "words"), [
    ({"rtoll": 0.1}, ["unknown option", "rtoll", "rtol"]),
    ({"rtol": -0.1}, ["['rtol']", ">= 0"]),
    ({"signal": "bogus"}, ["signal", "tracking"]),
])
def test_metric_option_values(build, opts, words):
    with pytest.raises(StudyError) as err:
        Study(build, {"delay.tau": [0.1]}, metrics=["settling_time"],
              metric_options={"settling_time": opts})
    for w in words:
        assert w in str(err.value)


def test_build_signature_checked(build):
    def one_arg(params):
        return build(params, 0)

    with pytest.raises(StudyError, match=r"build must be callable as build\(params, seed\)"):
        Study(one_arg, {"delay.tau": [0.1]}, metrics=["delay_margin"])


@pytest.mark.parametrize(("kw", "words"), [
    ({"batch_size": 0}, ["batch_size", "in 1..10000000, got 0"]),
    ({"batch_size": -1}, ["batch_size", "in 1..10000000, got -1"]),
    ({"batch_size": 1.5}, ["batch_size", "integer"]),
    ({"overwrite": "no"}, ["overwrite must be True or False"]),
    ({"retry_failed": 1}, ["retry_failed must be True or False"]),
    ({"executor": 10**6}, ["executor (the number of workers)",
                          f"1..{MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)}"]),
    ({"executor": 0}, ["executor (the number of workers)"]),
    ({"executor": 2.0}, ["must be an integer"]),
])
def test_run_arguments_checked_first(build, tmp_path, kw, words):
    with pytest.raises(StudyError) as err:
        small(build).run(store=tmp_path / "s", **kw)
    for w in words:
        assert w in str(err.value), (w, str(err.value))
    assert not (tmp_path / "s").exists()  # refused before the store was touched


def test_scheduler_addresses_named(build):
    with pytest.raises(StudyError, match="'not an address' is not a scheduler address"):
        connect_scheduler("not an address")
    t0 = time.perf_counter()
    with pytest.raises(StudyError, match=r"tcp://127\.0\.0\.1:9.*within 2 s"):
        connect_scheduler("tcp://127.0.0.1:9", timeout=2)
    assert time.perf_counter() - t0 < 10


# ----------------------------------------------------------------------------- stores


def test_store_arguments(build):
    for bad in (12, b"x", "bad\0path", ""):
        with pytest.raises(StudyStoreError):
            small(build).run(store=bad)


def test_a_zarr_array_or_foreign_group_is_never_replaced(build, tmp_path):
    arr = tmp_path / "arr"
    zarr.create_array(str(arr), shape=(3,), dtype="float64")[:] = [1, 2, 3]
    grp = tmp_path / "grp"
    g = zarr.open_group(str(grp), mode="w")
    g.create_array("values", shape=(2,), dtype="float64")[:] = [7, 8]
    for target, what in ((arr, "a zarr array"), (grp, "not written by tvof_control")):
        for overwrite in (False, True):
            with pytest.raises(StudyStoreError) as err:
                small(build).run(store=target, overwrite=overwrite)
            assert str(target) in str(err.value) and what in str(err.value)
    assert list(zarr.open_array(str(arr), mode="r")[:]) == [1, 2, 3]
    assert list(zarr.open_group(str(grp), mode="r")["values"][:]) == [7, 8]
    assert not any(p.name.endswith(".lock") for p in tmp_path.iterdir())


def test_a_second_writer_is_refused_with_the_pid(build, tmp_path):
    store = tmp_path / "s"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / "s.lock").write_text(str(holder.pid))
        with pytest.raises(StudyStoreError) as err:
            small(build).run(store=store)
        assert f"process {holder.pid}" in str(err.value) and "s.lock" in str(err.value)
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its stale lock is taken over, and released after the run
    ds = small(build).run(store=store)
    assert ds.attrs["points_computed"] == 2
    assert not (tmp_path / "s.lock").exists()
    ds2 = small(build).run(store=store)  # resumed: the study's own store
    assert ds2.attrs["points_reused"] == 2
    np.testing.assert_array_equal(ds2["delay_margin"].values, ds["delay_margin"].values)


def test_tampered_store_is_a_store_error(build, tmp_path):
    store = tmp_path / "s"
    small(build).run(store=store)
    chunks = [c for c in (store / "status" / "c").rglob("*") if c.is_file()]
    assert chunks
    for chunk in chunks:
        chunk.write_bytes(b"\x00garbage")
    with pytest.raises(StudyStoreError) as err:
        small(build).run(store=store)
    assert str(store) in str(err.value) and "damaged" in str(err.value)
    assert not (tmp_path / "s.lock").exists()


def test_a_deleted_values_chunk_is_computed_again_not_reported_as_nan(build, tmp_path):
    """A finished point whose stored row is missing (its values chunk deleted) was reported
    'ok' with NaN metrics; it is now recomputed, with a warning naming the points."""
    store = tmp_path / "s"
    ds = small(build).run(store=store)
    assert np.isfinite(ds["delay_margin"].values).all()
    chunks = [c for c in (store / "values" / "c").rglob("*") if c.is_file()]
    assert chunks
    for chunk in chunks:
        chunk.unlink()
    with pytest.warns(StudyWarning, match=r"2 finished point\(s\) have no stored values.*"
                      r"points 0, 1.*computed again"):
        ds2 = small(build).run(store=store)
    assert ds2.attrs["points_computed"] == 2
    np.testing.assert_array_equal(ds2["delay_margin"].values, ds["delay_margin"].values)
    ds3 = small(build).run(store=store)                      # repaired: reused as usual
    assert ds3.attrs["points_reused"] == 2


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True,
                    reason="root ignores folder permissions")
def test_read_only_folder_is_a_store_error(build, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(StudyStoreError, match="ro"):
            small(build).run(store=ro / "s")
    finally:
        ro.chmod(0o700)


def test_errors_are_tvof_errors():
    assert issubclass(StudyStoreError, StudyError) and issubclass(StudyError, TVOFError)


def test_cli_writes_only_into_an_empty_folder_or_its_own_output(tmp_path, capsys):
    from tvof_control.cli import main

    (tmp_path / "tiny.toml").write_text(cases.TINY)
    f = tmp_path / "s.toml"
    f.write_text('name = "t"\nscenario = "tiny.toml"\nmetrics = ["delay_margin"]\n'
                 '[grid]\n"delay.tau" = [0.1, 0.2]\n')
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.csv").write_text("my own table\n")
    (out / "notes.txt").write_text("mine\n")
    for flags in ([], ["--overwrite"], ["--resume"]):
        assert main(["study", str(f), "--out", str(out), "--quiet", "--no-figures",
                     *flags]) == 2
        err = capsys.readouterr().err
        assert "did not write" in err and "notes.txt" in err
    assert (out / "summary.csv").read_text() == "my own table\n"
    assert not (out / "study.zarr").exists()
    fresh = tmp_path / "fresh"
    assert main(["study", str(f), "--out", str(fresh), "--quiet", "--no-figures"]) == 0
    assert main(["study", str(f), "--out", str(fresh), "--quiet", "--no-figures"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["study", str(f), "--out", str(fresh), "--quiet", "--no-figures",
                 "--resume"]) == 0
    assert not (fresh / "study.zarr.lock").exists()


# ------------------------------------------------ scenario expressions checked up front

_BAD_EXPRESSION_TABLES = {
    "set": ('[set]\n"formation.h.0.0" = "15*sin(t"\n',
            r"set\['formation.h.0.0'\].*'\(' at position 6 is never closed"),
    "grid": ('[grid]\n"formation.h.0.0" = ["15*sin(t)", "15*sinn(t)"]\n',
             r"grid\['formation.h.0.0'\]\[1\].*unexpected 'sinn'"),
    "grid row": ('[grid]\n"formation.h.0" = [["15*sin(t)", "0", "0"], ["1", "2", "cos(t"]]\n',
                 r"grid\['formation.h.0'\]\[1\] \(formation.h.0.2\)"),
    "probe": ('[grid]\n"delay.tau" = ["0.05 + 0.01*cos(t)", "0.05 + log(t - 1)"]\n',
              r"grid\['delay.tau'\]\[1\].*not finite at t = 0"),
}


@pytest.mark.parametrize("case", sorted(_BAD_EXPRESSION_TABLES))
def test_a_bad_expression_fails_the_study_file_before_any_point(case):
    body, match = _BAD_EXPRESSION_TABLES[case]
    text = f'name = "bad"\nscenario = "example1"\nmetrics = ["tracking_error_final"]\n{body}'
    with pytest.raises(StudyError, match=match):
        read_study_file(text)


def test_a_bad_expression_fails_a_python_study_at_construction():
    good = ["15*sin(t)", "15*cos(t)"]
    Study(ScenarioFile("example1"), {"formation.h.0.0": good})       # accepted
    with pytest.raises(StudyError, match=r"grid\['formation.h.0.0'\]\[2\].*unexpected 'x'"):
        Study(ScenarioFile("example1"), {"formation.h.0.0": [*good, "x*t"]})
    with pytest.raises(StudyError, match=r"samples\[1\]\['delay.tau'\].*unexpected end"):
        Study(ScenarioFile("example1"), samples=[{"delay.tau": 0.1}, {"delay.tau": "0.1 +"}])
    with pytest.raises(StudyError, match=r"set\['delay.tau'\]"):
        ScenarioFile("example1", set={"delay.tau": "tau"})
    # names that are not expressions are left to the scenario loader
    Study(ScenarioFile("example1"), {"design.K2": ["place", "lqr"]})


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"simulate": {"t_final": float("nan")}}, r"simulate\['t_final'\].*got float 'nan'"),
    ({"certify": {"tol": float("inf")}}, r"certify\['tol'\].*got float 'inf'"),
    ({"simulate": [1]}, "simulate must be a dict of options, got list"),
    ({"certify": "wirtinger"}, "certify must be a dict of options, got str"),
    ({"design": ["K2"]}, "design must be a dict of options, got list"),
    ({"metrics": ["settling_time"], "metric_options": {"settling_time": 3}},
     r"metric_options\['settling_time'\] must be a dict of options, got int"),
])
def test_study_options_are_checked_as_given(kwargs, match):
    """Options are checked before they are converted to plain data: a NaN is named as the
    float it is (it was reported as a string), a non-mapping is refused by name."""
    with pytest.raises(StudyError, match=match):
        Study(ScenarioFile("example1"), {"delay.tau": [0.1]}, **kwargs)


# ----------------------------------------------------------------------------- timeout, exit


def _stall_study(how, stall=0.2, **kw):
    return Study(cases.stalling_tiny, {"delay.tau": [0.1, 0.2, 0.3], "stall": [stall],
                                       "how": [how]}, metrics=["delay_margin"], **kw)


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), "1", True, 1e9])
def test_timeout_must_be_a_positive_number_of_seconds(build, value):
    with pytest.raises(StudyError, match="timeout must be"):
        small(build).run(timeout=value)


@pytest.mark.parametrize("how", ["sleep", "spin", "swallow"])
def test_serial_timeout_fails_the_point_and_the_study_goes_on(how):
    import signal

    before = signal.getsignal(signal.SIGALRM)
    ref = _stall_study(how, stall=-1.0).run()          # no point stalls: the reference
    t0 = time.perf_counter()
    ds = _stall_study(how).run(timeout=0.5)
    took = time.perf_counter() - t0
    status = ds.status.values.ravel().tolist()
    assert status == ["ok", "failed", "ok"]
    err = ds.error.values.ravel()[1]
    assert err.startswith("timeout: the point did not finish within timeout=0.5 s")
    assert "stopped in build" in err
    wall = float(ds.wall_time.values.ravel()[1])
    # stopped at the limit (the swallowing build at the repeat, one second later)
    # stopped at the limit, the swallowing build at the repeat a second later: far below
    # the 60 s of the stall (the bound leaves room for a loaded machine's scheduling)
    assert 0.5 <= wall < 20
    assert took < 45                      # the whole run, below one 60 s stall
    m, r = ds.delay_margin.values.ravel(), ref.delay_margin.values.ravel()
    assert np.isnan(m[1]) and m[0] == r[0] and m[2] == r[2]
    assert m[0] == pytest.approx(np.pi / (2 * 0.5), rel=1e-9)   # pi / (2 w K1), w = 1
    assert signal.getsignal(signal.SIGALRM) is before           # the handler is restored
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)   # and no timer left


def test_timeout_in_a_metric_names_the_metric():
    from tvof_control.studies import study_metric

    @study_metric(needs="design")
    def spin(scenario, design, simulation):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 60:
            pass
        return 1.0

    ds = Study(cases.tiny_build(), {"delay.tau": [0.1]},
               metrics=["delay_margin", spin]).run(timeout=0.5)
    assert ds.status.values.ravel().tolist() == ["failed"]
    assert "stopped in metric 'spin'" in ds.error.values.ravel()[0]


@pytest.mark.parametrize("how", ["spin", "swallow"])
def test_timeout_in_worker_threads(how):
    """Points in a thread (thread pools, dask workers' task threads) are stopped by an
    exception raised in that thread."""
    import concurrent.futures as cf

    with cf.ThreadPoolExecutor(2) as ex:
        t0 = time.perf_counter()
        ds = _stall_study(how).run(ex, timeout=0.5)
        took = time.perf_counter() - t0
    assert ds.status.values.ravel().tolist() == ["ok", "failed", "ok"]
    assert ds.error.values.ravel()[1].startswith("timeout:")
    assert 0.5 <= float(ds.wall_time.values.ravel()[1]) < 20     # the 60 s stall cut short
    assert took < 45                      # the whole run, below one 60 s stall


def test_timeout_in_a_dask_worker():
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cl, Client(cl) as client:
        ds = _stall_study("spin").run(client, timeout=0.5, batch_size=1)
    assert ds.status.values.ravel().tolist() == ["ok", "failed", "ok"]
    assert "stopped in build" in ds.error.values.ravel()[1]


@pytest.mark.slow
def test_timeout_in_worker_processes_of_a_cluster_the_run_starts():
    ds = _stall_study("spin").run(2, timeout=1.0, batch_size=1)
    assert ds.status.values.ravel().tolist() == ["ok", "failed", "ok"]
    assert ds.error.values.ravel()[1].startswith("timeout:")
    assert ds.attrs["cluster_start_seconds"] > 0


def test_a_build_calling_sys_exit_fails_its_point_only():
    study = Study(cases.exiting_tiny, {"delay.tau": [0.1, 0.2], "exit": [0.2]},
                  metrics=["delay_margin"])
    ds = study.run()
    assert ds.status.values.ravel().tolist() == ["ok", "failed"]
    err = ds.error.values.ravel()[1]
    assert err.startswith("build: called sys.exit(3) (SystemExit)") and "study goes on" in err
    r = study.evaluate({"delay.tau": 0.2, "exit": 0.2})
    assert r.status == 2 and "sys.exit(3)" in r.error


def test_a_metric_calling_sys_exit_fails_its_point_only():
    from tvof_control.studies import study_metric

    @study_metric(needs="design")
    def bye(scenario, design, simulation):
        import sys

        sys.exit("bye")

    ds = Study(cases.tiny_build(), {"delay.tau": [0.1]}, metrics=["delay_margin", bye]).run()
    assert ds.status.values.ravel().tolist() == ["failed"]
    assert "metric 'bye': called sys.exit('bye')" in ds.error.values.ravel()[0]
    assert ds.delay_margin.values.ravel()[0] == pytest.approx(np.pi, rel=1e-9)  # kept


@pytest.mark.parametrize("kind", ["ThreadPoolExecutor", "ProcessPoolExecutor"])
def test_a_shut_down_executor_is_refused(build, tmp_path, kind):
    import concurrent.futures as cf

    ex = getattr(cf, kind)(1)
    ex.shutdown()
    with pytest.raises(StudyError, match=f"executor: the {kind} was shut down"):
        small(build).run(ex, store=tmp_path / "s")
    assert not (tmp_path / "s").exists()


def test_an_executor_refusing_work_mid_run_is_a_study_error(build):
    import concurrent.futures as cf

    class Closing(cf.ThreadPoolExecutor):
        def submit(self, *a, **kw):
            self.shutdown()                     # shut down by someone else mid-submit
            return super().submit(*a, **kw)

    with Closing(1) as ex, pytest.raises(StudyError, match="refused work.*shut down"):
        small(build).run(ex, batch_size=1)


def test_a_closed_dask_client_is_refused(build, tmp_path):
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cl:
        client = Client(cl)
        client.close()
        with pytest.raises(StudyError, match="executor: the dask Client .* is closed"):
            small(build).run(client, store=tmp_path / "s")
    assert not (tmp_path / "s").exists()


def test_cluster_start_seconds_is_zero_serially(build):
    assert small(build).run().attrs["cluster_start_seconds"] == 0.0


@pytest.mark.slow
def test_the_workers_of_a_cluster_the_run_starts_are_forked_warm():
    import multiprocessing

    from tvof_control.studies import study_metric

    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("no forkserver on this platform")
    warm = study_metric(needs="design")(cases.started_warm)
    study = Study(cases.tiny_build(), {"delay.tau": [0.1, 0.2, 0.3, 0.4]},
                  metrics=["delay_margin", warm])
    first = study.run(2, batch_size=1)
    second = study.run(2, batch_size=1)
    for ds in (first, second):
        assert ds.status.values.ravel().tolist() == ["ok"] * 4, ds.error.values
        assert (ds.started_warm.values == 1.0).all()
        assert ds.attrs["cluster_start_seconds"] > 0
    np.testing.assert_allclose(first.delay_margin.values.ravel(),
                               np.pi / (2 * 0.5) * np.ones(4), rtol=1e-9)
    assert study.evaluate({"delay.tau": 0.1}).values["started_warm"] == 0.0  # not here


def test_cli_timeout(tmp_path, capsys):
    from tvof_control.cli import main

    (tmp_path / "tiny.toml").write_text(cases.TINY)
    f = tmp_path / "s.toml"
    f.write_text('name = "t"\nscenario = "tiny.toml"\nmetrics = ["delay_margin"]\n'
                 '[grid]\n"delay.tau" = [0.1, 0.2]\n')
    assert main(["study", str(f), "--out", str(tmp_path / "a"), "--quiet", "--no-figures",
                 "--timeout", "0"]) == 2
    assert "timeout must be" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    assert main(["study", str(f), "--out", str(tmp_path / "b"), "--quiet", "--no-figures",
                 "--timeout", "30"]) == 0
    assert (tmp_path / "b" / "summary.csv").exists()


_PROBE = """
import multiprocessing as mp, sys
sys.path.insert(0, {d!r})
from tvof_control.studies._cluster import _start_forkserver

def nothing():
    pass

if __name__ == "__main__":
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["sigint_probe"])
    {start}
    p = ctx.Process(target=nothing)
    p.start()
    p.join()
"""


@pytest.mark.parametrize("start", ["_start_forkserver()",
                                   pytest.param("pass", marks=pytest.mark.slow)])
def test_the_forkserver_ignores_sigint_while_it_imports(tmp_path, start):
    """What the forkserver's preload sees of SIGINT: ignored when the study starts it (a
    Ctrl-C during its imports would end it with a traceback), Python's handler when
    multiprocessing starts it (the control case: the probe can tell them apart)."""
    (tmp_path / "sigint_probe.py").write_text(
        "import signal\n"
        f"open({str(tmp_path / 'seen')!r}, 'w').write("
        "str(signal.getsignal(signal.SIGINT) == signal.SIG_IGN))\n")
    script = tmp_path / "run.py"
    script.write_text(_PROBE.format(d=str(tmp_path), start=start))
    subprocess.run([sys.executable, str(script)], check=True, timeout=120,
                   env={**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path),
                                                                      *sys.path])})
    seen = (tmp_path / "seen").read_text()
    assert seen == ("True" if start != "pass" else "False")


def test_the_forkserver_imports_the_parents_copy_of_the_toolbox(tmp_path):
    """A toolbox found through a path the parent added at run time (not in PYTHONPATH) is
    the copy the forkserver preloads, so forked workers run the parent's code."""
    import tvof_control

    pkg_root = os.path.dirname(os.path.dirname(tvof_control.__file__))
    (tmp_path / "where_probe.py").write_text(
        "import sys\n"
        f"open({str(tmp_path / 'seen')!r}, 'w').write(sys.modules['tvof_control'].__file__ "
        "if 'tvof_control' in sys.modules else 'none')\n")
    script = tmp_path / "run.py"
    script.write_text(_PROBE.format(d=str(tmp_path), start="_start_forkserver()").replace(
        '"sigint_probe"', '"tvof_control.studies._warm", "where_probe"').replace(
        "sys.path.insert(0, ", f"sys.path.insert(0, {pkg_root!r}); sys.path.insert(0, "))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, str(script)], check=True, timeout=120, cwd=tmp_path,
                   env=env)
    assert (tmp_path / "seen").read_text() == tvof_control.__file__


def test_timeout_in_a_process_pool():
    """A ProcessPoolExecutor runs points in its workers' main threads: SIGALRM there."""
    import concurrent.futures as cf

    with cf.ProcessPoolExecutor(1) as ex:
        ds = _stall_study("sleep").run(ex, timeout=0.5, batch_size=1)
    assert ds.status.values.ravel().tolist() == ["ok", "failed", "ok"]
    err = ds.error.values.ravel()[1]
    assert err.startswith("timeout:") and "stopped in build" in err
    assert 0.5 <= float(ds.wall_time.values.ravel()[1]) < 20     # the 60 s sleep cut short


# ------------------------------------------------ samples, samplers, keys (review classes)
def _ex1(params, seed):
    return cases.tiny_build()(params, seed)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"seeds": [2**70]}, r"seeds\[0\] must be an integer in 0\.\.9223372036854775807"),
    ({"n_samples": 3, "sampler": lambda: 1}, r"sampler must be callable as sampler\(n, seed"),
    ({"n_samples": 3, "sampler": lambda n, seed: 1 / 0},
     "the sampler raised ZeroDivisionError"),
    ({"n_samples": 2, "sampler": lambda n, seed: 5}, "the sampler returned int"),
    ({"samples": [{"a": float("nan")}]}, r"samples\[0\]\['a'\] = nan is not finite"),
    ({"samples": [{"a": 1j}]}, r"samples\[0\]\['a'\] = 1j is complex"),
    ({"samples": [{"a": 1}, {"a": 1.0}]}, r"samples\[1\] repeats samples\[0\]"),
    ({"samples": [{"a/b": 1}]}, "key 'a/b' is not usable"),
    ({"grid": {".zattrs": [1]}}, "key '.zattrs' is not usable"),
    ({"grid": {"a ": [1]}}, "key 'a ' is not usable"),
    ({"grid": {"a": [1]}, "name": 5}, "name must be a non-empty string"),
])
def test_samples_samplers_seeds_keys_and_names_are_checked_like_the_grid(kwargs, match):
    with pytest.raises(StudyError, match=match):
        Study(_ex1, **kwargs)


def test_an_endless_sampler_and_a_huge_samples_list_are_not_read_to_the_end(monkeypatch):
    import tvof_control.studies.validation as validation

    with pytest.raises(StudyError, match="repeats"):       # read n + 1 items, then refused
        Study(_ex1, n_samples=3, sampler=lambda n, seed: iter(lambda: {"a": 1.0}, None))
    monkeypatch.setattr(validation, "MAX_POINTS", 1000)    # the cap, made small to be quick
    endless = ({"a": float(i)} for i in itertools.count())
    with pytest.raises(StudyError, match="more than 1000 samples"):
        Study(_ex1, samples=endless)


@pytest.mark.parametrize(("call", "match"), [
    (lambda: RandomUniform({"a": (0, 1)})(10**10, seed=0), r"n_samples must be an integer in"),
    (lambda: RandomUniform({"a": (0, 1)})(2.5, seed=0), "non-integers are refused"),
    (lambda: LatinHypercube({"a": (0, 1)})(2, seed=1.5), "seed must be an integer"),
    (lambda: RandomUniform({"a": ("0", "1")}), "must be a pair of real numbers"),
    (lambda: LatinHypercube({"a": (False, True)}), "must be a pair of real numbers"),
    (lambda: RandomUniform({"a": (1, 2)}, log="a"), "log must be a list of bound names"),
    (lambda: RandomUniform({"a": (-1e308, 1e308)}), "finite width"),
])
def test_samplers_refuse_what_they_would_truncate_or_overflow(call, match):
    with pytest.raises(StudyError, match=match):
        call()
    draws = LatinHypercube({"a": (0.0, 1.0)})(4, seed=0)
    assert len(draws) == 4 and all(0 <= d["a"] <= 1 for d in draws)


_FILE_HEAD = 'name = "bad"\nscenario = "example1"\nmetrics = ["tracking_error_final"]\n'


@pytest.mark.parametrize(("body", "match"), [
    ('[set]\nt_final = nan\n[grid]\n"delay.tau" = [0.1]\n',
     r"set\['t_final'\] = nan is not finite"),
    ('[set]\n"delay.rate_bound" = 0.0\n[grid]\n"delay.tau" = [0.1, -0.1]\n'
     '[derived]\n"delay.bound" = "{delay.tau}"\n',
     r"grid\['delay.tau'\]\[1\] = -0.1: delay.bound: expected a number >= 0"),
    ('[grid]\n"delay.tau" = [0.1]\n[[charts]]\nkind = "study"\n'
     'metric = "tracking_error_final"\nx = "nope"\n',
     r"charts\[0\].x = 'nope' is not a dimension of the study"),
])
def test_a_study_file_value_that_would_fail_every_point_fails_the_file(body, match):
    """These were accepted, and then every point failed (naming an internal function, or
    the derived key without the value the user wrote); a bad chart axis was accepted."""
    with pytest.raises(StudyError, match=match):
        read_study_file(_FILE_HEAD + body)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("layout", None, "attribute 'layout' is malformed"),
    ("layout", {"x": 1}, "attribute 'layout' is malformed"),
    ("columns", [1], "attribute 'columns' is malformed"),
    ("tvof_control.study-store/creating", True, "the store was never completed"),
    ("definition", "zz", "'definition' does not match its 'definition_hash'"),
    ("definition_hash", "00", "'definition' does not match its 'definition_hash'"),
    ("toolbox_version", 1e30, "'toolbox_version' must be text"),
])
def test_open_study_checks_the_store_attributes(build, tmp_path, key, value, match):
    """A tampered attribute raised TypeError / KeyError, or was read silently."""
    import json

    from tvof_control.studies import open_study

    store = tmp_path / "s"
    small(build).run(store=store)
    assert (open_study(store)["status"].values == "ok").all()
    meta = json.loads((store / "zarr.json").read_text())
    assert key in meta["attributes"]
    meta["attributes"][key] = value
    (store / "zarr.json").write_text(json.dumps(meta))
    with pytest.raises(StudyStoreError, match=match):
        open_study(store)


def test_grid_axes_of_booleans_and_numbers_and_huge_batches_are_refused(build):
    with pytest.raises(StudyError, match="mixes booleans and numbers"):
        Study(_ex1, grid={"a": [True, 1]})
    with pytest.raises(StudyError, match="batch_size must be an integer in 1..10000000"):
        small(build).run(batch_size=10**18)

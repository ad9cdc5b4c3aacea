"""Design-study benchmarks: runner overhead, LocalCluster speed-up, resume after kill -9,
a 1,000-point sweep.

    PYTHONPATH=. python benchmarks/bench_studies.py point      # one point / its simulation
    PYTHONPATH=. python benchmarks/bench_studies.py overhead   # 64 points, study vs direct calls
    PYTHONPATH=. python benchmarks/bench_studies.py parallel   # 128 points, 2 workers vs serial
    PYTHONPATH=. python benchmarks/bench_studies.py resume     # kill -9 half-way, re-run
    PYTHONPATH=. python benchmarks/bench_studies.py sweep1000  # 1,000 points, serial and 2 workers
    PYTHONPATH=. python benchmarks/bench_studies.py issue21 [--quick]  # every issue-21 figure

Every figure is a ratio measured side by side in one run (best of k), with the load
average printed before and after: the machine is shared.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import tvof_control as tv
from tvof_control.studies import ScenarioFile, Study

ROOT = Path(__file__).resolve().parents[1]


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} (2 cores)"


def variants(n_tau: int, n_pole: int, t_final: float) -> tuple[ScenarioFile, dict[str, list]]:
    """Example 1 with constant delays tau and K2 by pole placement (first pole swept)."""
    build = ScenarioFile("example1", set={"t_final": t_final, "delay.rate_bound": 0.0,
                                          "design.K2": "place",
                                          "design.poles": [-1.0, -2.0, -3.0]},
                         derived={"delay.bound": "{delay.tau}"})
    grid = {"delay.tau": list(np.round(np.linspace(0.02, 0.5, n_tau), 4)),
            "design.poles.0": list(np.round(np.linspace(-0.5, -4.5, n_pole), 4))}
    return build, grid


def direct(build: ScenarioFile, study: Study) -> None:
    """The same build + design + simulate calls in a plain loop, BLAS on one thread as in
    the study (design() is faster so on a loaded machine: no thread oversubscription)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        for i in range(study.n_points):
            params, seed = study.point(i)
            sc = build(params, seed)
            d = sc.design()
            tv.simulate(d, sc.t_final, sc.x0, sc.z0, sc.zeta0)


def _timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of fn(); CPU time (all threads of this process) does not count
    the time other jobs on the shared machine take from us."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def point(k: int = 5, rounds: int = 3) -> None:
    """One study point (Example 1: design() with the exact observer delay margin, then a
    50 s simulation) against the simulation alone, medians of k, interleaved. "cold": the
    margin cache is cleared before every design (the margin is computed); "warm": it is
    not (a study whose points share S, K1 and the lambda range computes it once)."""
    from tvof_control.spectral import batched as spectral_batched

    sc = tv.examples.example1()
    d0 = sc.design()
    tv.simulate(d0, 50.0, sc.x0, sc.z0, sc.zeta0)              # compile / warm caches

    def sim() -> None:
        tv.simulate(d0, 50.0, sc.x0, sc.z0, sc.zeta0)

    def cold() -> None:
        spectral_batched.clear_cache()
        d = sc.design()
        tv.simulate(d, 50.0, sc.x0, sc.z0, sc.zeta0)

    def warm() -> None:
        d = sc.design()
        tv.simulate(d, 50.0, sc.x0, sc.z0, sc.zeta0)

    def margin() -> None:
        spectral_batched.clear_cache()
        tv.spectral.observer_delay_margin(d0.problem.S, d0.K1, d0.lambda_range)

    from threadpoolctl import threadpool_limits

    runs = {"simulation": sim, "point (cold margin)": cold, "point (warm margin)": warm,
            "margin alone": margin}
    print(f"point: Example 1, design() with the exact delay margin + simulate 50 s, against "
          f"the simulation alone; medians of {k}, interleaved, BLAS on one thread as in a "
          f"study; {load()}")
    for r in range(rounds):
        times: dict[str, list[float]] = {n: [] for n in runs}
        with threadpool_limits(limits=1):
            for _ in range(k):
                for n, fn in runs.items():
                    w = time.perf_counter()
                    fn()
                    times[n].append(time.perf_counter() - w)
        med = {n: float(np.median(v)) for n, v in times.items()}
        s = med["simulation"]
        print(f"  round {r}: " + ", ".join(f"{n} {1e3 * v:.1f} ms" for n, v in med.items())
              + f"; point / simulation: cold {med['point (cold margin)'] / s:.2f}, warm "
              f"{med['point (warm margin)'] / s:.2f} (bar 2); {load()}")


def overhead(k: int = 5) -> None:
    build, grid = variants(8, 8, 20.0)
    study = Study(build, grid, metrics=["tracking_error_final"], name="overhead")
    print(f"overhead: {study.n_points} Example-1 variants, design + simulate (20 s), "
          f"best of {k}, order alternated; {load()}")
    tmp = Path(tempfile.mkdtemp())

    def with_store() -> None:
        shutil.rmtree(tmp / "o.zarr", ignore_errors=True)
        study.run(store=tmp / "o.zarr")

    runs = {"direct": lambda: direct(build, study), "study": study.run,
            "study+store": with_store}
    best = {n: [np.inf, np.inf] for n in runs}
    for rep in range(k):
        order = list(runs) if rep % 2 == 0 else list(runs)[::-1]
        this = {name: _timed(runs[name]) for name in order}
        for name, (w, c) in this.items():
            best[name] = [min(best[name][0], w), min(best[name][1], c)]
        print(f"  rep {rep}: " + ", ".join(f"{n} {this[n][0]:.2f} s wall / {this[n][1]:.2f} s "
                                           f"CPU" for n in runs) + f"; {load()}")
    dw, dc = best["direct"]
    for n in ("study", "study+store"):
        w, c = best[n]
        print(f"  {n}: ratio to the direct loop {w / dw:.3f} (wall, best {w:.2f} / {dw:.2f} s), "
              f"{c / dc:.3f} (CPU, best {c:.2f} / {dc:.2f} s); bar 1.1")
    print(f"  {load()}")
    shutil.rmtree(tmp, ignore_errors=True)


def _cpu() -> float:
    return time.process_time()


def parallel(k: int = 2, n_tau: int = 16, n_pole: int = 8) -> None:
    """Wall-clock speed-up of 2 workers over serial, and the CPU accounting that tells what
    it would be on an idle machine: the CPU seconds the serial run needs against the CPU
    seconds of the busiest worker (or half of all CPU spent, scheduler and client included)."""
    import dask
    from distributed import Client, LocalCluster

    from tvof_control.studies.study import WORKER_CONFIG

    build, grid = variants(n_tau, n_pole, 50.0)
    study = Study(build, grid, metrics=["tracking_error_final", "settling_time"],
                  name="parallel")
    print(f"parallel: {study.n_points} points (design + simulate 50 s), best of {k}; {load()}")
    res = {"serial": np.inf, "2 workers, run starts the cluster": np.inf,
           "2 workers, warm cluster": np.inf}
    cpu = {"serial": np.inf, "busiest worker": np.inf, "all": np.inf}
    for rep in range(k):
        w, c = time.perf_counter(), _cpu()
        ref = study.run()
        res["serial"] = min(res["serial"], time.perf_counter() - w)
        cpu["serial"] = min(cpu["serial"], _cpu() - c)
        w = time.perf_counter()
        ds = study.run(2)
        res["2 workers, run starts the cluster"] = min(
            res["2 workers, run starts the cluster"], time.perf_counter() - w)
        assert np.array_equal(ds.tracking_error_final.values, ref.tracking_error_final.values)
        with dask.config.set(WORKER_CONFIG), LocalCluster(
                n_workers=2, threads_per_worker=1, dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                silence_logs=40) as cl, Client(cl) as cli:
            study.run(cli, batch_size=1)               # warm: imports done, task cached
            before, c = cli.run(_cpu), _cpu()
            w = time.perf_counter()
            ds = study.run(cli)
            res["2 workers, warm cluster"] = min(res["2 workers, warm cluster"],
                                                 time.perf_counter() - w)
            spent = [cli.run(_cpu)[a] - before[a] for a in before]
            cpu["busiest worker"] = min(cpu["busiest worker"], max(spent))
            cpu["all"] = min(cpu["all"], sum(spent) + _cpu() - c)
        assert np.array_equal(ds.tracking_error_final.values, ref.tracking_error_final.values)
        print(f"  rep {rep}: " + ", ".join(f"{a} {b:.2f} s" for a, b in res.items())
              + "; CPU: " + ", ".join(f"{a} {b:.2f} s" for a, b in cpu.items()) + f"; {load()}")
    s = res["serial"]
    for a, b in res.items():
        if a != "serial":
            print(f"  wall-clock speed-up, {a}: {s / b:.2f}x (bar 1.6)")
    idle = cpu["serial"] / max(cpu["busiest worker"], cpu["all"] / 2)
    print(f"  CPU: serial {cpu['serial']:.2f} s; 2 workers: busiest {cpu['busiest worker']:.2f}"
          f" s, all processes {cpu['all']:.2f} s -> speed-up on an idle 2-core machine "
          f"{idle:.2f}x; same numbers as serial: yes; {load()}")


_RESUME_SCRIPT = """
import json, os, sys, time
import numpy as np
sys.path.insert(0, {root!r})
from benchmarks.bench_studies import variants
from tvof_control.studies import Study, study_metric
log = {log!r}

def build(params, seed, _b=variants(8, 8, 20.0)[0]):
    with open(log, "a") as f:
        f.write(json.dumps(params) + "\\n")
    return _b(params, seed)

_, grid = variants(8, 8, 20.0)
study = Study(build, grid, metrics=["tracking_error_final"], name="resume")
ex = {executor}
study.run(ex, store={store!r}, batch_size={batch})
"""


def _resume_once(executor: int | None, batch: int) -> dict[str, int]:
    """Kill -9 a run (and its workers) once half the points are committed, re-run it.

    Each build call logs its parameters, so the log tells which points were started by
    the killed run and which by the re-run."""
    import zarr

    tmp = Path(tempfile.mkdtemp())
    store, log = tmp / "r.zarr", tmp / "started.log"
    script = _RESUME_SCRIPT.format(root=str(ROOT), log=str(log), store=str(store),
                                   executor=repr(executor), batch=batch)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True)
    n, seen = 64, 0
    while proc.poll() is None:
        time.sleep(0.05)
        try:
            seen = int((zarr.open_group(str(store), mode="r")["status"][:] != 0).sum())
        except Exception:  # noqa: BLE001 - store not there yet
            continue
        if seen >= n // 2:
            break
    os.killpg(proc.pid, signal.SIGKILL)                 # the runner and its workers
    proc.wait()
    time.sleep(1.0)
    committed = int((zarr.open_group(str(store), mode="r")["status"][:] != 0).sum())
    started = len(log.read_text().splitlines())
    # the same study (same build source, same hash) resumed serially
    rerun = script.replace("ex = " + repr(executor), "ex = None")
    subprocess.run([sys.executable, "-c", rerun], env=env, check=True)
    total = len(log.read_text().splitlines())
    final = zarr.open_group(str(store), mode="r")["status"][:]
    shutil.rmtree(tmp, ignore_errors=True)
    return {"points": n, "committed_seen_before_kill": seen, "committed_at_kill": committed,
            "started_by_killed_run": started, "in_flight_at_kill": started - committed,
            "recomputed_by_rerun": total - started,
            "recomputed_that_had_started": (total - started) - (n - started),
            "all_ok_after_rerun": bool((final == 1).all())}


def resume() -> None:
    print(f"resume: 64 points (design + simulate 20 s) killed with SIGKILL once half are "
          f"committed, then re-run on the same store; {load()}")
    for executor, batch in ((None, 1), (2, 2)):
        r = _resume_once(executor, batch)
        where = "serial" if executor is None else f"LocalCluster 2 workers, batch {batch}"
        bound = 1 if executor is None else 2 * batch
        print(f"  {where}: " + json.dumps(r))
        print(f"    the re-run recomputed {r['recomputed_by_rerun']} points = "
              f"{r['points']} - {r['committed_at_kill']} committed; of them "
              f"{r['recomputed_that_had_started']} had been started by the killed run (in "
              f"flight; {bound} can run at once, plus results in transit); {load()}")


def sweep1000() -> None:
    build, grid = variants(10, 100, 50.0)
    study = Study(build, grid, metrics=["tracking_error_final", "delay_margin",
                                        "settling_time"], name="sweep1000")
    print(f"sweep1000: {study.n_points} points (design with the exact delay margin + "
          f"simulate 50 s); {load()}")
    t0 = time.perf_counter()
    ref = study.run()
    ts = time.perf_counter() - t0
    print(f"  serial: {ts:.1f} s ({1e3 * ts / study.n_points:.0f} ms/point); {load()}")
    t0 = time.perf_counter()
    ds = study.run(2)
    tp = time.perf_counter() - t0
    same = np.array_equal(ds.tracking_error_final.values, ref.tracking_error_final.values) \
        and np.array_equal(ds.delay_margin.values, ref.delay_margin.values)
    print(f"  2 workers (LocalCluster started by the run): {tp:.1f} s; speed-up "
          f"{ts / tp:.2f}x; same numbers: {same}; {load()}")
    print(f"  ok points: {int((ref.status == 'ok').sum())}")


# ----------------------------------------------------------------------------- issue 21

def _child(mode: str, *args: object) -> None:
    """Run ``bench_studies.py _<mode> args`` in a fresh interpreter: a cold start is only
    cold in a process that has not started a cluster (nor its forkserver) yet."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    subprocess.run([sys.executable, str(Path(__file__).resolve()), f"_{mode}",
                    *map(str, args)], env=env, check=True)


def _speedups(n_cold: str, n_warm: str) -> None:
    """Serial vs ``Study.run(2)`` starting its own cluster (first and second time in this
    fresh process) on n_cold points, and vs a warm 2-worker cluster on n_warm points."""
    import dask
    from distributed import Client, LocalCluster

    from tvof_control.studies.study import WORKER_CONFIG

    def study(n_points: int) -> Study:
        n_pole = 8 if n_points >= 64 else 4
        build, grid = variants(n_points // n_pole, n_pole, 50.0)
        return Study(build, grid, metrics=["tracking_error_final", "settling_time"],
                     name=f"speedup{n_points}")

    big, small = study(int(n_cold)), study(int(n_warm))
    print(f"  speed-ups: Example-1 variants, design (exact delay margin) + simulate 50 s; "
          f"fresh process; {load()}")
    res = {}
    for name, st in (("cold", big), ("warm", small)):
        w, c = time.perf_counter(), _cpu()
        ref = st.run()
        res[f"serial {name}"] = (time.perf_counter() - w, _cpu() - c)
        print(f"    serial, {st.n_points} points: {res[f'serial {name}'][0]:.2f} s wall, "
              f"{res[f'serial {name}'][1]:.2f} s CPU; {load()}")
        if name == "cold":
            for k in ("first", "second"):
                w = time.perf_counter()
                ds = st.run(2)
                t = time.perf_counter() - w
                assert np.array_equal(ds.tracking_error_final.values,
                                      ref.tracking_error_final.values)
                ts = res["serial cold"][0]
                print(f"    Study.run(2), {k} cluster of this process, cluster start included: "
                      f"{t:.2f} s (cluster start {ds.attrs['cluster_start_seconds']:.2f} s) -> "
                      f"speed-up {ts / t:.2f}x (bar 1.4 on >= 20 s of serial work; serial "
                      f"{ts:.1f} s: {'>=' if ts >= 20 else 'below'} 20 s); {load()}")
    with dask.config.set(WORKER_CONFIG), LocalCluster(
            n_workers=2, threads_per_worker=1, dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=40) as cl, Client(cl) as cli:
        small.run(cli, batch_size=1)                  # warm: imports done, task cached
        w = time.perf_counter()
        ds = small.run(cli)
        t = time.perf_counter() - w
    ts = res["serial warm"][0]
    print(f"    warm 2-worker cluster, {small.n_points} points: {t:.2f} s -> speed-up "
          f"{ts / t:.2f}x (bar 1.6); {load()}")


def _sweep(n_points: str) -> None:
    """n points (Example-1 variants) on 2 workers, cluster start included, against n
    simulations alone (serial, BLAS one thread)."""
    from threadpoolctl import threadpool_limits

    n = int(n_points)
    build, grid = variants(10, n // 10, 50.0)
    study = Study(build, grid, metrics=["tracking_error_final", "delay_margin",
                                        "settling_time"], name=f"sweep{n}")
    sc = tv.examples.example1()
    d0 = sc.design()
    tv.simulate(d0, 50.0, sc.x0, sc.z0, sc.zeta0)             # warm
    with threadpool_limits(limits=1):
        w = time.perf_counter()
        for _ in range(n):
            tv.simulate(d0, 50.0, sc.x0, sc.z0, sc.zeta0)
        tsim = time.perf_counter() - w
    w = time.perf_counter()
    ds = study.run(2)
    t = time.perf_counter() - w
    print(f"  sweep: {n} points on 2 workers (Study.run(2), cluster start "
          f"{ds.attrs['cluster_start_seconds']:.2f} s included): {t:.1f} s; {n} simulations "
          f"alone (serial): {tsim:.1f} s -> ratio {t / tsim:.2f}; ok points "
          f"{ds.attrs['n_ok']}; {load()}")


def _setup_share(rounds: str) -> None:
    """large_scenario(N) + design() + closed_loop against a 50 s simulation at N = 1000
    and 10,000, in CPU seconds of this process (BLAS one thread), best of rounds."""
    from threadpoolctl import threadpool_limits

    from tvof_control.examples.large import large_scenario
    from tvof_control.simulation import compile_kernels

    compile_kernels()
    te = np.linspace(0, 50, 101)
    best = {N: [np.inf, np.inf] for N in (1000, 10000)}
    with threadpool_limits(limits=1):
        for r in range(int(rounds)):
            for N in best:
                c = _cpu()
                sc = large_scenario(N)
                d = sc.design()
                cl = tv.closed_loop(d)
                setup = _cpu() - c
                if r == 0:
                    tv.simulate(cl, 50.0, sc.x0, sc.z0, sc.zeta0, t_eval=te)   # plan, pack
                c = _cpu()
                tv.simulate(cl, 50.0, sc.x0, sc.z0, sc.zeta0, t_eval=te)
                sim = _cpu() - c
                best[N] = [min(best[N][0], setup), min(best[N][1], sim)]
                print(f"    round {r}: N = {N}: set-up {setup:.2f} s CPU, simulate "
                      f"{sim:.2f} s CPU; {load()}")
                del sc, d, cl
    (s1, w1), (s2, w2) = best[1000], best[10000]
    print(f"  N = 10,000 (CPU, best of {rounds}): set-up {s2:.2f} s, simulate {w2:.2f} s -> "
          f"set-up share {s2 / (s2 + w2):.3f} (bar 0.22); total / N = 1000 total "
          f"{(s2 + w2) / (s1 + w1):.2f} (bar 12; N = 1000: {s1:.2f} + {w1:.2f} s); {load()}")


def issue21() -> None:
    """Every figure of issue 21 in one run; ``--quick`` (<= 3 min on a quiet machine): fewer
    repetitions and points (the bars' sizes need the full run)."""
    quick = "--quick" in sys.argv
    print(f"issue21{' --quick' if quick else ''}: {load()}")
    point(k=3 if quick else 5, rounds=1 if quick else 3)
    _child("speedups", 64 if quick else 256, 64)
    _child("sweep", 100 if quick else 1000)
    print("  N = 10,000 set-up share:")
    _child("setup_share", 1 if quick else 2)
    print(f"issue21 done; {load()}")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "overhead"
    if what.startswith("_"):
        {"_speedups": _speedups, "_sweep": _sweep,
         "_setup_share": _setup_share}[what](*sys.argv[2:])
    else:
        {"point": point, "overhead": overhead, "parallel": parallel, "resume": resume,
         "sweep1000": sweep1000, "issue21": issue21}[what]()

"""Benchmark of tvof_control.lmi: literature bars, Bessel-Legendre hierarchy, brackets, speed.

Run from the repository root:

    python benchmarks/bench_lmi.py tables      # certified sigma per method / order / delta
    python benchmarks/bench_lmi.py timevarying # only the time-varying table (every method,
                                               # falsified bound, ratio, seconds, load)
    python benchmarks/bench_lmi.py timevarying --only delay-product:2,extended-product:2
                                               # a subset of its rows
    python benchmarks/bench_lmi.py paper       # the paper's K1: conservatism, brackets
    python benchmarks/bench_lmi.py bracket     # delay brackets of the classic benchmark
    python benchmarks/bench_lmi.py speed [--ref main] [--repeat 3]
                                               # largest-sigma search, this tree vs a git ref
    python benchmarks/bench_lmi.py synthesis   # observer_gain timings per q

``speed`` extracts ``--ref`` with ``git archive`` into a temporary folder and times the same
search (Example 1 observer, wirtinger, delta = 0.01, tol 1e-4, sigma_max 1) in a fresh
interpreter for the reference and for this tree, alternating, best of ``--repeat``; it
prints both and their ratio (timings on a shared machine are noisy: only the ratio of
interleaved runs is meaningful).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tvof_control import lmi  # noqa: E402
from tvof_control.bracket import delay_bracket, delay_bracket_system  # noqa: E402
from tvof_control.spectral import delay_margin, observer_delay_margin  # noqa: E402

A_B = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_B = np.array([[-1.0, 0.0], [-1.0, -1.0]])
S1 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
K1_1 = np.array([[0.2712, -0.0051, 0.0], [0.0051, 0.2712, 0.0], [0.0, 0.0, -0.0396]])
S2 = np.kron(np.eye(2), [[0.0, 1.0], [-1.0, 0.0]])
K1_2 = np.kron(np.eye(2), [[0.3780, 0.0064], [-0.0064, 0.3780]])
EXAMPLES = {
    "Example 1": (S1, K1_1, (0.697, 6.000)),
    "Example 2": (S2, K1_2, (0.586, 5.236)),
}
METHODS = [("jensen", None), ("wirtinger", None), ("bessel-legendre", 2),
           ("bessel-legendre", 3), ("bessel-legendre", 4)]


TV_METHODS = [("bessel-legendre", 2), ("bessel-legendre", 4), ("generalized-rcc", 2),
              ("delay-product", 1), ("delay-product", 2), ("delay-product", 3),
              ("extended-product", 1), ("extended-product", 2)]


def _load() -> str:
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def _label(method, order):
    return f"{method} N={order}" if order is not None else method


def timevarying(quick: bool, tol: float = 1e-3, only: str | None = None) -> None:
    """Every time-varying method side by side: certified sigma and seconds per delta, then
    the falsified end of delay_bracket_system and the best certified / falsified ratio.

    ``only``: comma-separated ``method:order`` labels (e.g. ``delay-product:2``) to run a
    subset; the load is printed per row (timings are comparable within one row only on a
    shared machine)."""
    deltas = (0.1, 0.5, 0.8)
    print(f"\n## benchmark, time-varying delay: largest certified sigma (tol {tol:g}) and "
          f"search seconds; load {_load()}, 2 cores shared")
    print("| method | " + " | ".join(f"delta={d}" for d in deltas) + " | load |")
    best = dict.fromkeys(deltas, 0.0)
    keep = None if only is None else {tuple(x.split(":")) for x in only.split(",")}
    for method, order in TV_METHODS:
        if quick and order >= 3:
            continue
        if keep is not None and (method, str(order)) not in keep:
            continue
        load0 = _load()
        row = []
        for d in deltas:
            r = lmi.max_certified_delay_system(A_B, AD_B, d, method, order=order, tol=tol,
                                               sigma_max=8.0, full_output=True)
            best[d] = max(best[d], r.sigma)
            row.append(f"{r.sigma:.4f} ({r.search_time:.0f} s)")
        print(f"| {_label(method, order)} | " + " | ".join(row) + f" | {load0}-{_load()} |",
              flush=True)
    fals, ratio, brackets = [], [], []
    for d in deltas:
        t0 = time.perf_counter()
        b = delay_bracket_system(A_B, AD_B, d, certified=best[d], tol=tol)
        brackets.append(b)
        fals.append(f"{b.falsified:.4f} ({time.perf_counter() - t0:.0f} s)")
        ratio.append(f"{b.ratio:.3f}")
    wit = [b.witness.description if b.witness is not None else "none" for b in brackets]
    print("| falsified (delay_bracket_system) | " + " | ".join(fals) + f" | {_load()} |")
    print("| best certified / falsified | " + " | ".join(ratio) + " | |")
    for d, w in zip(deltas, wit, strict=True):
        print(f"witness delta={d}: {w}")
    print(f"load after: {_load()}")


def tables(quick: bool) -> None:
    exact = delay_margin(A_B, AD_B)
    print(f"## benchmark A=[[-2,0],[0,-0.9]], Ad=[[-1,0],[-1,-1]] (exact constant margin "
          f"{exact:.5f}); largest certified sigma, tol 1e-4 (delta = 0) / 1e-3")
    deltas = (0.0, 0.1, 0.5, 0.8, None)
    print("| method | " + " | ".join(f"delta={d}" for d in deltas) + " | s per search |")
    for method, order in METHODS:
        row, secs = [], []
        for d in deltas:
            if quick and order and order >= 3 and d not in (0.0,):
                row.append("-")
                continue
            r = lmi.max_certified_delay_system(A_B, AD_B, d, method, order=order,
                                               tol=1e-4 if d == 0 else 1e-3, sigma_max=8.0,
                                               full_output=True)
            row.append(f"{r.sigma:.4f}")
            secs.append(f"{r.search_time:.1f}")
        print(f"| {_label(method, order)} | " + " | ".join(row) + f" | {'/'.join(secs)} |")
    timevarying(quick)


def paper(quick: bool) -> None:
    print("\n## the paper's K1: largest certified sigma / exact margin (tol 1e-4, cap 1)")
    print("| example | method | delta=0.01 | delta=0 | delta=0, parameter-dependent |")
    for name, (S, K1, lam) in EXAMPLES.items():
        margin, _ = observer_delay_margin(S, K1, lam)
        for method, order in METHODS[:4]:
            cells = []
            for d in (0.01, 0.0):
                if quick and order == 3 and d:
                    cells.append("-")
                    continue
                s = lmi.max_certified_delay(S, K1, lam, d, method, order=order, tol=1e-4,
                                            sigma_max=1.0)
                cells.append(f"{s:.4f} ({s / margin:.4f})")
            if method == "bessel-legendre" and order == 2:
                s = lmi.max_certified_delay(S, K1, lam, 0.0, method, order=order, tol=1e-4,
                                            sigma_max=1.0, lyapunov="parameter-dependent")
                cells.append(f"{s:.4f} ({s / margin:.4f})")
            else:
                cells.append("")
            print(f"| {name} (margin {margin:.4f}) | {_label(method, order)} | "
                  + " | ".join(cells) + " |")
    print("\n## the paper's K1: delay brackets (certified by bessel-legendre N=2)")
    print("| example | delta | certified | falsified | ratio | witness | s |")
    for name, (S, K1, lam) in EXAMPLES.items():
        for d in (0.0, 0.01, 0.1, 0.5):
            b = delay_bracket(S, K1, lam, d, order=2, tol=1e-3)
            print(f"| {name} | {d} | {b.certified:.4f} | {b.falsified:.4f} | {b.ratio:.3f} | "
                  f"{b.witness.description} | {b.seconds:.0f} |")


def bracket() -> None:
    print("\n## benchmark: delay brackets (certified by bessel-legendre N=2, tol 1e-3)")
    print("| delta | certified | falsified | ratio | witness | evaluations | s |")
    for d in (0.0, 0.1, 0.5, 0.8):
        b = delay_bracket_system(A_B, AD_B, d, order=2, tol=1e-3)
        print(f"| {d} | {b.certified:.4f} | {b.falsified:.4f} | {b.ratio:.3f} | "
              f"{b.witness.description} | {b.searched} | {b.seconds:.0f} |")
    b = delay_bracket_system([[0.0]], [[-1.0]], 0.9, order=2, tol=1e-3)
    print(f"\nx' = -x(t - tau), delta = 0.9: [{b.certified:.4f}, {b.falsified:.4f}] "
          f"(3/2 theorem: truth in [1.5, pi/2]); witness {b.witness.description}")


_SPEED_CODE = """
import json, time, warnings, numpy as np
from threadpoolctl import threadpool_limits
from tvof_control import lmi
S1 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
K1 = np.array([[0.2712, -0.0051, 0.0], [0.0051, 0.2712, 0.0], [0.0, 0.0, -0.0396]])
with warnings.catch_warnings(), threadpool_limits(1):
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    s = lmi.max_certified_delay(S1, K1, (0.697, 6.0), 0.01, "wirtinger", tol=1e-4,
                                sigma_max=1.0)
    el = time.perf_counter() - t0
print(json.dumps({"sigma": float(s), "seconds": el}))
"""


def _timed(path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _SPEED_CODE], capture_output=True, text=True,
                         cwd=path, env={**os.environ, "PYTHONPATH": str(path)}, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def speed(ref: str, repeat: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "ref"
        base.mkdir()
        arch = subprocess.run(["git", "archive", ref], cwd=ROOT, capture_output=True, check=True)
        tar = Path(tmp) / "ref.tar"
        tar.write_bytes(arch.stdout)
        with tarfile.open(tar) as tf:
            tf.extractall(base, filter="data")
        ref_runs, new_runs = [], []
        for _ in range(repeat):
            ref_runs.append(_timed(base))
            new_runs.append(_timed(ROOT))
    rb = min(r["seconds"] for r in ref_runs)
    nb = min(r["seconds"] for r in new_runs)
    print(f"## largest-sigma search, Example 1 observer, wirtinger, delta=0.01, tol 1e-4, "
          f"sigma_max 1 (fresh interpreter each, BLAS 1 thread, best of {repeat})")
    print(f"{ref}: {rb:.2f} s (sigma {ref_runs[0]['sigma']:.5f}); runs "
          f"{[round(r['seconds'], 2) for r in ref_runs]}")
    print(f"this tree: {nb:.2f} s (sigma {new_runs[0]['sigma']:.5f}); runs "
          f"{[round(r['seconds'], 2) for r in new_runs]}")
    rm = float(np.median([r["seconds"] for r in ref_runs]))
    nm = float(np.median([r["seconds"] for r in new_runs]))
    print(f"ratio this / {ref}: best {nb / rb:.3f}, median {nm / rm:.3f}")
    r = lmi.max_certified_delay(S1, K1_1, (0.697, 6.0), 0.01, "wirtinger", tol=1e-4,
                                sigma_max=1.0, full_output=True)
    print("this tree, search record: " + r.summary())
    per = np.array(r.solve_times)
    print(f"  per solve: first {per[0]:.3f} s (compiles), others median {np.median(per[1:]):.3f} s")


def synthesis_speed() -> None:
    """Per-q timings of one synthesis (independent of N: two lambda vertices)."""
    from threadpoolctl import threadpool_limits

    print("\n## synthesis speed (objective='feasibility', sigma=0.06, delta=0.01, "
          "lambda in [0.5, 6], BLAS pinned to 1 thread; median of 3 runs)")
    print("| q | method | synthesis s | re-certification s | total s | eps tried | |K1| |")
    for q in (2, 3, 4, 6):
        S = np.zeros((q, q))
        for k in range(q // 2):
            w = 1.0 + k
            S[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, w], [-w, 0.0]]
        for method in ("jensen", "wirtinger"):
            runs = []
            for _ in range(3):
                with warnings.catch_warnings(), threadpool_limits(1):
                    warnings.simplefilter("ignore")
                    t0 = time.perf_counter()
                    K1, cert = lmi.observer_gain(S, (0.5, 6.0), 0.06, 0.01, method)
                    el = time.perf_counter() - t0
                assert cert.feasible
                d = cert.details
                runs.append((el, d["synthesis_time"], d["certification_time"]))
            el, syn, cer = sorted(runs)[1]
            print(f"| {q} | {method} | {syn:.3f} | {cer:.3f} | {el:.3f} | "
                  f"{d['eps_tried']} | {np.linalg.norm(K1, 2):.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", nargs="?", default="all",
                    choices=["all", "tables", "timevarying", "paper", "bracket", "speed",
                             "synthesis"])
    ap.add_argument("--quick", action="store_true", help="skip the slowest (order 3, TV) cells")
    ap.add_argument("--ref", default="main", help="git ref of the speed baseline")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default=None,
                    help="timevarying: comma-separated method:order rows, e.g. "
                         "delay-product:2,extended-product:2")
    args = ap.parse_args()
    if args.what in ("all", "speed"):
        speed(args.ref, args.repeat)
    if args.what in ("all", "tables"):
        tables(args.quick)
    if args.what == "timevarying":
        timevarying(args.quick, only=args.only)
    if args.what in ("all", "paper"):
        paper(args.quick)
    if args.what in ("all", "bracket"):
        bracket()
    if args.what in ("all", "synthesis"):
        synthesis_speed()


if __name__ == "__main__":
    main()

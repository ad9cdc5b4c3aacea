"""Benchmark of the network-level analysis (spectral network section, network_lmi).

Run from the repository root:
python benchmarks/bench_network.py [--quick] [--solver S] [--parts 1 2 3 4] [--repeat K]

Prints, each timing also as a ratio to a machine-speed probe (one 1000 x 1000 matmul on
one thread, best of 3) measured in the same run:

1. the 1e-8 agreement of the network roots / abscissa / ray margin (full multi-delay
   collocation of the N q system) with the per-eigenvalue factorization on a directed
   ring (one delay group, complex Laplacian eigenvalues), and the residuals;
2. roots, abscissa and ray margin of a two-group directed network (6 followers, q = 4);
3. synthesis + certification of K1 for a 6-follower, q = 4, 3-topology directed problem
   with two delay groups (network_observer_gain, Jensen; default solver: the structured
   Schur-complement interior point, LK matrices I_N (x) M0 first), best of --repeat runs,
   against the issue's target of 30 s;
4. (not with --quick) the paper's Example 1 (undirected, one group): network LMI versus
   the scalar-lambda vertex LMI of tvof_control.lmi at the paper's K1.
5. verdicts at realistic size (issue 20), each case in a child process that reports
   wall time, CPU time (user + system) and peak RSS (``resource.getrusage`` of the
   child), next to the machine load:
   5a. the 17-group problem (6 followers, q = 4, 3 directed topologies, a delay per
       link) given K1, through ``design()`` (target <= 120 s, <= 3 GiB);
   5b. the same with ``K1="lmi"`` (target <= 300 s, <= 6 GiB);
   5c. 12 followers on a directed ring with chords, 2 topologies, 6 delay groups at
       about 20 % of the exact ray margin of a reference gain: ``network_observer_gain``
       (target certified <= 300 s, <= 6 GiB), the certified K1 checked by the exact
       network roots at every corner of the delay box and at 16 random points.
   ``--parts 5 --cases 5a 5b 5c`` selects them; ``--solver`` applies to 5c (side by side:
   ``--solver CLARABEL`` / ``SCS`` through cvxpy).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from tvof_control import lmi
from tvof_control import network_lmi as nl
from tvof_control.spectral import (
    delay_margin,
    group_characteristic_roots,
    group_delay_margin,
    group_spectral_abscissa,
    link_delay_groups,
    observer_error_roots,
    spectral_abscissa,
)

S4 = np.zeros((4, 4))
S4[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]
S4[2:, 2:] = [[0.0, 0.5], [-0.5, 0.0]]
K4 = np.kron(np.eye(2), [[0.6, 0.1], [-0.1, 0.6]])


def probe() -> float:
    A = np.random.default_rng(0).standard_normal((1000, 1000))
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        A @ A
        best = min(best, time.perf_counter() - t0)
    return best


def timed(f, *args, **kwargs):
    t0 = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t0


def match(a, b):
    b = list(np.asarray(b, dtype=complex))
    worst = 0.0
    for x in np.asarray(a, dtype=complex):
        j = int(np.argmin([abs(x - y) for y in b]))
        worst = max(worst, abs(x - b[j]) / (1 + abs(x)))
        b.pop(j)
    return worst


def ring_topology(N, forward, backward, informed):
    """Directed ring: i -> i+1 with weight `forward`, i+1 -> i with `backward`."""
    W = np.zeros((N, N))
    for i in range(N):
        W[(i + 1) % N, i] = forward
        W[i, (i + 1) % N] = backward
    WE = np.zeros((N, 1))
    WE[list(informed), 0] = 1.0
    return W, WE


def benchmark_topologies(N=6):
    """Three directed topologies; group 0: leader links and i -> i+1 links (delay 1),
    group 1: i+1 -> i links (delay 2) (the delays are placeholders for the grouping)."""
    out = []
    for fwd, bwd, informed in ((1.0, 0.4, (0, 3)), (0.6, 1.2, (1, 4)), (1.5, 0.0, (2, 5))):
        W, WE = ring_topology(N, fwd, bwd, informed)
        tau_F = np.zeros((N, N))
        for i in range(N):
            tau_F[(i + 1) % N, i] = 1.0
            tau_F[i, (i + 1) % N] = 2.0
        Ls, taus = link_delay_groups(W, WE, tau_F, np.ones(N))
        full = np.zeros((2, N, N))
        full[np.searchsorted([1.0, 2.0], taus)] = Ls
        out.append(full)
    return out


def part1(unit):
    print("## 1. one delay group, directed ring N=6 (complex lambda), q=4: full collocation"
          " vs per-eigenvalue factorization")
    W, WE = ring_topology(6, 1.3, 0.0, (0, 3))
    L = np.diag(W.sum(1) + WE.sum(1)) - W
    lams = np.linalg.eigvals(L)
    print(f"eigenvalues of L^F: {np.array2string(lams, precision=3)}")
    for tau in (0.2, 0.6):
        full, t_full = timed(group_characteristic_roots, S4, K4, [L], [tau], n_roots=36,
                             structure=False)
        struct, t_struct = timed(group_characteristic_roots, S4, K4, [L], [tau], n_roots=36)
        factors = np.concatenate([observer_error_roots(S4, K4, lam, tau) for lam in lams])
        a_full = group_spectral_abscissa(S4, K4, [L], [tau], structure=False)
        a_fact = max(spectral_abscissa(S4, -lam * K4, tau) for lam in lams)
        m_full, t_m = timed(group_delay_margin, S4, K4, [L], [tau], structure=False)
        m_fact = min(delay_margin(S4, -lam * K4) for lam in lams) / tau
        worst = match(full.roots, factors)
        print(f"tau={tau}: 36 rightmost roots, worst |diff|/(1+|s|) = {worst:.1e}"
              f" (structured path {match(struct.roots, factors):.1e}); abscissa diff"
              f" {abs(a_full - a_fact):.1e}; margin diff {abs(m_full - m_fact) / m_fact:.1e} rel"
              f" (theta*={m_full:.10f}); max residual full {full.max_residual:.1e},"
              f" structured {struct.max_residual:.1e}; N={full.n_nodes}")
        print(f"   time: full roots {t_full:.2f} s ({t_full / unit:.0f} probes), structured"
              f" {t_struct:.3f} s, full crossing search {t_m:.2f} s ({t_m / unit:.0f} probes)")


def part2(unit):
    print("\n## 2. two delay groups, directed network N=6, q=4 (one topology)")
    Ls = benchmark_topologies()[0]
    taus = np.array([0.1, 0.25])
    r, t_r = timed(group_characteristic_roots, S4, K4, Ls, taus, n_roots=24)
    a, t_a = timed(group_spectral_abscissa, S4, K4, Ls, taus)
    m, t_m = timed(group_delay_margin, S4, K4, Ls, taus)
    print(f"abscissa {a:.12f} (roots: {r.abscissa:.12f}), max residual {r.max_residual:.1e},"
          f" N={r.n_nodes}, converged={r.converged}; ray margin theta*={m:.10f}")
    print(f"   time: roots {t_r:.2f} s ({t_r / unit:.0f} probes), abscissa {t_a:.2f} s, "
          f"margin {t_m:.2f} s ({t_m / unit:.0f} probes)")


def part3(unit, solver, sigmas, deltas, repeat=1):
    print(f"\n## 3. synthesis + certification, N=6, q=4, 3 directed topologies, 2 groups,"
          f" sigmas={sigmas}, deltas={deltas}, jensen, solver={solver or 'default (ipm)'}")
    tops = benchmark_topologies()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            K1, cert = nl.network_observer_gain(S4, tops, sigmas, deltas, "jensen",
                                                solver=solver)
        except Exception as exc:  # report, do not hide
            dt = time.perf_counter() - t0
            print(f"   {type(exc).__name__} after {dt:.1f} s ({dt / unit:.0f} probes): {exc}")
            return
        times.append(time.perf_counter() - t0)
    dt = min(times)
    print(cert.summary())
    print(f"   structure {cert.structure}, {cert.details['n_scalars']} scalar unknowns,"
          f" LMI rows {cert.details['lmi_size']}; runs: "
          + ", ".join(f"{t:.1f} s" for t in times))
    print(f"   K1 = {np.array2string(K1, precision=4)}")
    print(f"   best total {dt:.1f} s ({dt / unit:.0f} probes; target 30 s); synthesis"
          f" {cert.details['synthesis_time']:.1f} s, certification"
          f" {cert.details['certification_time']:.1f} s, eps={cert.details['eps']}")


def part4(unit):
    from tvof_control.examples import paper

    print("\n## 4. paper Example 1 (undirected, one group): network LMI vs vertex LMI, K1 of"
          " the paper, delta=0.01")
    S1 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    K1 = np.array([[0.2712, -0.0051, 0.0], [0.0051, 0.2712, 0.0], [0.0, 0.0, -0.0396]])
    pr = paper.example1().problem
    tops = [[t.L_F] for t in pr.switching.topologies]
    for method in ("jensen",):
        net, t_n = timed(nl.certify_network, S1, K1, tops, [0.06], [0.01], method)
        vert, t_v = timed(lmi.certify_observer_gain, S1, K1, pr.lambda_range, 0.06, 0.01, method)
        print(f"{method} at sigma=0.06: network feasible={net.feasible} (worst margin"
              f" {net.worst_margin:.2e}, {t_n:.1f} s), vertex feasible={vert.feasible} (worst"
              f" margin {vert.worst_margin:.2e}, {t_v:.2f} s)")

        def net_ok(s, method=method):
            return nl.certify_network(S1, K1, tops, [s], [0.01], method, exact_check=False).feasible

        def vert_ok(s, method=method):
            return lmi.certify_observer_gain(S1, K1, pr.lambda_range, s, 0.01, method).feasible

        for name, ok in (("network", net_ok), ("vertex", vert_ok)):
            lo, hi = 0.0, 1.0
            while hi - lo > 5e-3:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            print(f"   {name} LMI: largest certified sigma {lo:.4f} (to 5e-3; exact constant-"
                  f"delay margin 0.605)")


_ROOT = Path(__file__).resolve().parents[1]

_CHILD_HEAD = textwrap.dedent("""
    import json, sys, time, warnings
    sys.path.insert(0, {tests!r})
    import numpy as np
    import tvof_control as tv
    from tvof_control import network_lmi as nl
    out = {{}}
    t0, c0 = time.perf_counter(), time.process_time()
    caught = []
    def record(w):
        caught.extend(f"{{x.category.__name__}}: {{x.message}}" for x in w)
""")

_CASE_17 = textwrap.dedent("""
    from _network_large import seventeen_group_problem
    pr, K2, K1 = seventeen_group_problem(0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            d = tv.design(pr, K2=K2, K1={k1})
            c = d.certificate
            out.update(verdict="certified" if d.certified else "NOT certified",
                       theta=d.network_margin.theta,
                       grouping=None if c is None or c.grouping is None else repr(c.grouping),
                       worst_margin=None if c is None else c.worst_margin,
                       K1=np.asarray(d.K1).round(4).tolist())
        except tv.errors.TVOFError as exc:
            out.update(verdict=type(exc).__name__, message=str(exc))
        record(w)
""")

_CASE_RING = textwrap.dedent("""
    from tvof_control.spectral import group_delay_margin, group_spectral_abscissa
    N, q = 12, 4
    S = np.zeros((4, 4)); S[:2, :2] = [[0, 1], [-1, 0]]; S[2:, 2:] = [[0, 0.5], [-0.5, 0]]
    K_ref = np.kron(np.eye(2), [[0.6, 0.1], [-0.1, 0.6]])
    def topology(shift, chords, informed):
        W = np.zeros((N, N))
        for i in range(N):
            W[(i + shift) % N, i] = 1.0                    # ring: i -> i + shift
        for a, b in chords:
            W[b, a] = 0.5                                  # chord a -> b
        WE = np.zeros((N, 1)); WE[list(informed), 0] = 1.0
        return W, WE
    tops = [topology(1, [(0, 6), (3, 9), (6, 0), (9, 3)], (0, 6)),
            topology(-1, [(2, 8), (5, 11), (8, 2), (11, 5)], (3, 9))]
    # six delay groups: follower links by the sender's index mod 5 (groups 1..5), the
    # leader links group 0; base bounds, then all scaled to 20 % of the exact ray margin
    base = np.array([1.0, 1.2, 1.4, 1.6, 1.8, 2.0])
    Ls = np.zeros((2, 6, N, N))
    for p, (W, WE) in enumerate(tops):
        for i in range(N):
            for j in range(N):
                if W[i, j]:
                    g = 1 + j % 5
                    Ls[p, g, i, i] += W[i, j]; Ls[p, g, i, j] -= W[i, j]
            Ls[p, 0, i, i] += WE[i].sum()
    theta = min(group_delay_margin(S, K_ref, Ls[p], base) for p in range(2))
    sig = 0.2 * theta * base
    out["reference_theta"] = float(theta); out["sigmas"] = sig.round(5).tolist()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            K1, cert = nl.network_observer_gain(S, Ls, sig, [0.0] * 6, "jensen",
                                                solver={solver!r}, merge_groups="auto")
            t1 = time.perf_counter()
            rng = np.random.default_rng(0)
            corners = np.array(np.meshgrid(*[[0.0, s] for s in sig])).reshape(6, -1).T
            pts = np.vstack([corners, rng.uniform(0, 1, (16, 6)) * sig])
            worst = max(group_spectral_abscissa(S, K1, Ls[p], tau) for p in range(2)
                        for tau in pts)
            out.update(verdict="certified" if cert.feasible else "NOT certified",
                       grouping=None if cert.grouping is None else repr(cert.grouping),
                       worst_margin=cert.worst_margin, structure=cert.structure,
                       n_scalars=cert.details["n_scalars"], rows=cert.details["lmi_size"],
                       exact_points=int(len(pts)), worst_exact_abscissa=float(worst),
                       exact_check_seconds=time.perf_counter() - t1,
                       K1=np.asarray(K1).round(4).tolist())
        except tv.errors.TVOFError as exc:
            out.update(verdict=type(exc).__name__, message=str(exc))
        record(w)
""")

_CHILD_TAIL = textwrap.dedent("""
    out["wall"] = time.perf_counter() - t0
    out["cpu"] = time.process_time() - c0
    out["warnings"] = caught[:6]
    print("RESULT " + json.dumps(out, default=str))
""")


def child_case(name: str, solver: str | None) -> dict:
    """Run one case of part 5 in a fresh process; its own figures plus peak RSS."""
    body = {"5a": _CASE_17.format(k1="K1"), "5b": _CASE_17.format(k1="'lmi'"),
            "5c": _CASE_RING.format(solver=solver)}[name]
    code = _CHILD_HEAD.format(tests=str(_ROOT / "tests")) + body + _CHILD_TAIL
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PYTHONPATH=str(_ROOT))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=_ROOT, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = {}
    for line in r.stdout.splitlines():
        if line.startswith("RESULT "):
            res = json.loads(line[7:])
    res.update(process_wall=wall, returncode=r.returncode,
               process_cpu=(after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
               peak_rss_mib=after.ru_maxrss / 1024.0, load_before=load[0],
               load_after=os.getloadavg()[0])
    if r.returncode:
        res["stderr"] = r.stderr[-1500:]
    return res


def part5(cases, solver):
    print("\n## 5. verdicts at realistic size (child processes; peak RSS of each child)")
    targets = {"5a": (120, 3), "5b": (300, 6), "5c": (300, 6)}
    titles = {"5a": "17 delay groups, 6 followers, 3 topologies, K1 given (design)",
              "5b": "17 delay groups, 6 followers, 3 topologies, K1='lmi' (design)",
              "5c": "12 followers, ring with chords, 2 topologies, 6 groups at 20 % of the "
                    f"exact ray margin, K1 synthesized (solver {solver or 'ipm'})"}
    for name in cases:
        res = child_case(name, solver)
        sec, gib = targets[name]
        print(f"{name}. {titles[name]}")
        print(f"    verdict: {res.get('verdict')}  grouping: {res.get('grouping')}")
        for k in ("theta", "worst_margin", "reference_theta", "sigmas", "structure",
                  "n_scalars", "rows", "exact_points", "worst_exact_abscissa",
                  "exact_check_seconds", "K1", "message"):
            if k in res:
                print(f"    {k}: {res[k]}")
        for wmsg in res.get("warnings", []):
            print(f"    warning: {wmsg[:400]}")
        if "stderr" in res:
            print(f"    child failed (rc {res['returncode']}): {res['stderr']}")
        print(f"    wall {res['process_wall']:.1f} s (target <= {sec} s), CPU "
              f"{res['process_cpu']:.1f} s, peak RSS {res['peak_rss_mib']:.0f} MiB "
              f"(target <= {gib} GiB); load {res['load_before']:.1f} -> "
              f"{res['load_after']:.1f}")


def part6(unit):
    """Solvers side by side on one analysis LMI (CPU time: the machine is shared)."""
    from tvof_control.lmi.network import NetworkLMIProblem
    from tvof_control.lmi.network_blocks import _affine_blocks, _ipm_max_t, _Unknowns
    from tvof_control.lmi.network_ipm import ipm_max_t_sparse, sparse_affine_blocks

    print("\n## 6. one analysis LMI, solvers side by side: N=6, q=4, 3 directed topologies,"
          " 2 groups, sigmas (0.05, 0.1), deltas 0.1, K1 of part 3's gain family, kron")
    Ls = np.array(benchmark_topologies())
    sig, dl = np.array([0.05, 0.1]), (0.1, 0.1)
    prob = NetworkLMIProblem("jensen", S4, K4, Ls, sig, dl, ["a", "b", "c"], "kron")
    unk = _Unknowns(prob.spec)
    print(f"   {unk.size} unknowns, blocks of {prob.size // 3} rows; load "
          f"{os.getloadavg()[0]:.1f}")

    def cpu(f):
        c0, t0 = time.process_time(), time.perf_counter()
        out = f()
        return out, time.process_time() - c0, time.perf_counter() - t0

    (x, t, st, it), c, w = cpu(lambda: ipm_max_t_sparse(sparse_affine_blocks(
        prob._ipm_blocks, unk)))
    print(f"   ipm, sparse coefficients + structured Schur complement: t={t:.6e} ({st}, {it}"
          f" it.) CPU {c:.2f} s, wall {w:.2f} s")
    (x, t, st, it), c, w = cpu(lambda: _ipm_max_t(_affine_blocks(prob._ipm_blocks, unk)))
    print(f"   ipm, dense (m, r, r) coefficients (before issue 20): t={t:.6e} ({st}, {it} it.)"
          f" CPU {c:.2f} s, wall {w:.2f} s")
    for solver in ("CLARABEL", "SCS"):
        try:
            out, c, w = cpu(lambda solver=solver: NetworkLMIProblem(
                "jensen", S4, K4, Ls, sig, dl, ["a", "b", "c"], "kron").solve(solver))
            print(f"   {solver} through cvxpy: t={out[5]:.6e} ({out[4]}), numpy worst margin "
                  f"{out[2]:.2e}; CPU {c:.2f} s, wall {w:.2f} s")
        except Exception as exc:  # report, do not hide
            print(f"   {solver}: {type(exc).__name__}: {str(exc)[:300]}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip part 4")
    ap.add_argument("--solver", default=None,
                    help="solver for part 3: default the in-house interior point ('ipm'), or a "
                         "cvxpy solver (CLARABEL, SCS)")
    ap.add_argument("--sigmas", type=float, nargs=2, default=(0.05, 0.1))
    ap.add_argument("--parts", type=int, nargs="+", default=(1, 2, 3, 4),
                    help="parts to run (5: the verdicts of issue 20, minutes each)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of part 3 (best is reported)")
    ap.add_argument("--cases", nargs="+", default=("5a", "5b", "5c"),
                    help="cases of part 5 (5a, 5b, 5c)")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # figures survive a stopped run
    with threadpool_limits(1):
        unit = probe()
        print(f"machine-speed probe: 1000 x 1000 matmul, one thread: {unit * 1e3:.1f} ms\n")
        parts = set(args.parts)
        if 1 in parts:
            part1(unit)
        if 2 in parts:
            part2(unit)
        if 3 in parts:
            part3(unit, args.solver, list(args.sigmas), [0.1, 0.1], args.repeat)
        if 4 in parts and not args.quick:
            part4(unit)
    if 6 in set(args.parts):
        with threadpool_limits(1):
            part6(None)
    if 5 in set(args.parts):
        part5(args.cases, args.solver)


if __name__ == "__main__":
    main()

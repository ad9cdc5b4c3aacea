"""Scale work of issue 11 (N = 10,000): the set-up and the output assembly at large N.

The N = 10,000 figures themselves are in benchmarks/bench_simulate.py (scale --big); these
tests check, at small N, the properties the fast paths rely on.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import tvof_control as tv
from tvof_control.examples import example1
from tvof_control.simulation import run as runmod


def _blas_threads() -> list[int]:
    return [d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"]


@pytest.mark.parametrize("stream", [False, True])
def test_outputs_assembled_inside_the_blas_limit(monkeypatch, stream):
    """The output assembly (tall-skinny GEMMs, T N x n by n x p) runs with blas_threads
    threads, not the process default (threaded BLAS was ~100x slower at N = 10,000)."""
    sc = example1()
    cl = tv.closed_loop(sc.design())
    seen: list[list[int]] = []
    real = runmod._assemble

    def spy(*a, **k):
        seen.append(_blas_threads())
        return real(*a, **k)

    monkeypatch.setattr(runmod, "_assemble", spy)
    chunks = []
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        sim = tv.simulate(cl, 1.0, sc.x0, sc.z0, sc.zeta0, blas_threads=1,
                          output=(lambda t, c: chunks.append(t)) if stream else None)
        after = _blas_threads()
    assert seen and all(s and max(s) == 1 for s in seen)
    assert after == before                      # the limit is lifted after the run
    if not stream:
        assert sim.y.shape == (101, 4, 3)
        assert np.isfinite(sim.tracking_error).all()
    else:
        assert np.concatenate(chunks).size == 101


# ----------------------------------------------------------------------------- (21) at scale
@pytest.mark.parametrize("n", range(7))
def test_row_norm_is_numpys_norm_bit_for_bit(n):
    from tvof_control.synthesis.feasibility import _row_norm
    rng = np.random.default_rng(n)
    for shape in ((n,), (5, n), (3, 7, n)):
        x = rng.standard_normal(shape) * 10.0 ** rng.integers(-8, 8, size=shape)
        got, ref = _row_norm(x), np.linalg.norm(x, axis=-1)
        assert np.shape(got) == np.shape(ref)
        assert np.array_equal(got, ref)          # the same sums in the same order


def test_drift_residuals_are_feasibility_residuals():
    from tvof_control.synthesis.feasibility import drift_residuals, feasibility_residuals
    rng = np.random.default_rng(1)
    S, E, Bt = rng.standard_normal((4, 4)), rng.standard_normal((3, 4)), rng.standard_normal(
        (1, 3))
    h, hd = rng.standard_normal((6, 9, 4)), rng.standard_normal((6, 9, 4))
    a = feasibility_residuals(E, Bt, S, h, hd)
    b = drift_residuals(E, Bt, h @ S.T - hd)
    assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))


def _decaying_problem():
    """large_scenario's followers (three types) with h_i(t) = c_i exp(-t) (1 + i / N): the
    drift (S + I) h_i is outside range(B) for two types and decays, so (21) 'decays'."""
    from tvof_control.examples.large import large_scenario
    from tvof_control.model.formation import Formation
    from tvof_control.model.problem import TVOFProblem
    base = large_scenario(30, seed=2).problem
    N, q = base.N, base.q
    c = np.random.default_rng(3).standard_normal((N, q)) * (1 + np.arange(N) / N)[:, None]
    fm = Formation(lambda t: np.exp(-np.asarray(t))[..., None, None] * c,
                   lambda t: -np.exp(-np.asarray(t))[..., None, None] * c, vectorized=True)
    return TVOFProblem(base.followers, base.leaders, base.switching, base.delay, fm)


def test_feasibility_blocking_and_grouping_do_not_change_the_result(monkeypatch):
    """_feasibility in one chunk and in tiny chunks (many formation calls, down to one
    sample per call) gives the same numbers, and agrees with the per-follower check
    formation_feasibility (an independent path: one follower's samples at a time)."""
    import dataclasses

    from tvof_control.synthesis import algorithm as alg
    from tvof_control.synthesis.feasibility import (
        FeasibilityWarning,
        formation_feasibility,
        input_decomposition,
    )
    from tvof_control.synthesis.regulator import solve_regulator
    pr = _decaying_problem()
    fd = pr.follower_data
    regs = [solve_regulator(d.A, d.B, d.C, pr.S, pr.U, full_output=True) for d in fd]
    decomp = [input_decomposition(d.B) for d in fd]
    times = np.linspace(0.0, 20.0, 2001)
    with pytest.warns(FeasibilityWarning):
        one = alg._feasibility(pr, regs, decomp, times)
    for per_call in (7, 1):                      # samples per formation call (2001 = 7k + 6)
        monkeypatch.setattr(alg, "_FEAS_CHUNK", per_call * pr.N * pr.q)
        with pytest.warns(FeasibilityWarning):
            tiny = alg._feasibility(pr, regs, decomp, times)
        assert [dataclasses.astuple(r) for r in one] == [dataclasses.astuple(r) for r in tiny]
    status = {r.status for r in one}
    assert status == {"holds", "decays"}                     # both outcomes are exercised
    H, HD = pr.formation.h(times), pr.formation.hdot(times)
    for i, (d, reg, r) in enumerate(zip(fd, regs, one, strict=True)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FeasibilityWarning)
            ref = formation_feasibility(reg.E, d.B, pr.S, H[:, i], HD[:, i], times, follower=i)
        assert (r.follower, r.status) == (ref.follower, ref.status) == (i, ref.status)
        for f in ("max_residual", "head_residual", "tail_residual", "scale"):
            assert getattr(r, f) == pytest.approx(getattr(ref, f), rel=1e-13, abs=1e-300)
        if r.status == "decays":
            assert r.max_residual > 1e-3 > r.tail_residual > 0



# ----------------------------------------------------------------------------- per-type set-up
def test_followers_of_one_type_share_read_only_arrays():
    from tvof_control.examples.large import large_scenario
    pr = large_scenario(30, seed=4).problem
    fd = pr.follower_data
    by_n: dict[int, list[int]] = {}
    for i, d in enumerate(fd):
        by_n.setdefault(d.n, []).append(i)
    assert sorted(by_n) == [2, 3, 4]                       # the three types
    for idx in by_n.values():
        first = fd[idx[0]]
        for i in idx[1:]:
            assert fd[i].A is first.A and fd[i].B is first.B and fd[i].C is first.C
    a, b = (fd[by_n[n][0]] for n in (2, 4))
    assert a.A is not b.A
    assert not any(d.A.flags.writeable or d.B.flags.writeable for d in fd)
    # the StateSpace copies stay private: one per follower, with its own name
    assert len({id(s) for s in pr.followers}) == pr.N
    assert [s.name for s in pr.followers] == [f"f{i}" for i in range(pr.N)]


def test_fingerprints_cache_only_read_only_arrays():
    from tvof_control.synthesis.algorithm import _fingerprint, _Fingerprints
    fp = _Fingerprints()
    ro = np.arange(4.0)
    ro.setflags(write=False)
    assert fp(ro) == _fingerprint(ro) and fp(ro) is fp(ro)     # computed once
    rw = np.arange(4.0)
    before = fp(rw)
    rw[0] = 7.0                                               # a writeable array may change
    assert fp(rw) != before and fp(rw) == _fingerprint(rw)
    assert fp(None) == (None,) and fp([1.0, 2.0]) == _fingerprint([1.0, 2.0])

"""The formation in the simulator (issue 11): h(t) and h'(t) are evaluated once per chunk of
steps for all stage times and followers in one vectorized call (chunks above
``_compiled.FORMATION_BLOCK`` numbers in blocks: ``test_simulation_blocks.py``; the
compensation r(t) of (22) is formed in the kernel from them), and a formation given as a
per-time Python callable (``vectorized=False``) gives the same trajectories on both
backends."""

from __future__ import annotations

import numpy as np
import pytest

import tvof_control as tv
from tvof_control.model.formation import Formation
from tvof_control.model.problem import TVOFProblem
from tvof_control.simulation import RK4, closed_loop, kernels
from tvof_control.simulation.integrators import rk4_chunk_steps

T_FINAL = 4.0
TE = np.linspace(0.0, T_FINAL, 9)
BACKENDS = ["numpy"] + (["numba"] if kernels.available() else [])


class _Counting:
    """Wraps a formation callback and records the number of times of every call."""

    def __init__(self, f):
        self.f, self.sizes = f, []

    def __call__(self, t):
        self.sizes.append(int(np.size(t)))
        return self.f(t)


def _design(sc, h, hdot, vectorized):
    pb = sc.problem
    p = TVOFProblem(pb.followers, pb.leaders, pb.switching, pb.delay,
                    Formation(h, hdot, vectorized=vectorized))
    return tv.design(p, K2=sc.K2, K1=sc.K1)


@pytest.fixture(scope="module")
def ex1():
    return tv.examples.example1()


@pytest.mark.parametrize("backend", BACKENDS)
def test_formation_one_vectorized_call_per_chunk(ex1, backend):
    F0 = ex1.problem.formation
    h, hd = _Counting(F0.h), _Counting(F0.hdot)
    cl = closed_loop(_design(ex1, h, hd, True))
    h.sizes.clear()
    hd.sizes.clear()
    sim = tv.simulate(cl, 20.0, ex1.x0, ex1.z0, ex1.zeta0, t_eval=TE, backend=backend)
    steps = sim.stats["steps"]
    chunk = rk4_chunk_steps(cl, backend, RK4().block)
    chunks = -(-steps // chunk)
    assert chunks >= 3
    # the integrator's calls: one per chunk, each at the 2K + 1 stage times of its K steps;
    # beyond them only the outputs' evaluation at t_eval (tracking error, inputs)
    big = [n for n in h.sizes if n > TE.size]
    assert len(big) == chunks and sum(big) == 2 * steps + chunks, (h.sizes, steps, chunk)
    assert len(h.sizes) <= chunks + 2
    assert [n for n in hd.sizes if n > TE.size] == big


@pytest.mark.parametrize("backend", BACKENDS)
def test_formation_per_time_callable_matches_vectorized(ex1, backend):
    F0 = ex1.problem.formation
    calls = []

    def h_pt(t):                    # one time at a time, as a user would write it
        calls.append(np.ndim(t))
        t = float(t)
        return F0.h(t)

    def hd_pt(t):
        t = float(t)
        return F0.hdot(t)

    a = tv.simulate(_design(ex1, h_pt, hd_pt, False), T_FINAL, ex1.x0, ex1.z0, ex1.zeta0,
                    t_eval=TE, backend=backend)
    assert calls and set(calls) == {0}      # called point by point, never with an array
    b = tv.simulate(_design(ex1, F0.h, F0.hdot, True), T_FINAL, ex1.x0, ex1.z0, ex1.zeta0,
                    t_eval=TE, backend=backend)
    for k in ("y", "zeta", "z", "tracking_error"):
        x, y = getattr(a, k), getattr(b, k)
        assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(y).max()), k
    assert a.stats["steps"] == b.stats["steps"]

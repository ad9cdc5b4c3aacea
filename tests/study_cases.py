"""Build functions and scenarios shared by the study tests (importable by dask workers).

TINY is a scenario with closed-form answers: one single-integrator follower
(A = 0, B = C = 1, u = K2 x + K3 zeta, K2 = -k) tracks one constant leader
(S = 0, U = 1, z = z0) heard with weight w; the observer starts at z0, so the
observer error is zero for every delay and

    e(t) = (x0 - z0) exp(-k t),   u(t) = -k e(t),

while the observer error family eta' = -w K1 eta(t - tau) has the exact delay
margin pi / (2 w K1) and, at the constant delay tau, the rightmost root
W0(-w K1 tau) / tau (Lambert W, real for w K1 tau <= 1/e).
"""

from __future__ import annotations

import os
import time

import numpy as np

TINY = """
name = "tiny"
t_final = 5.0
[leaders]
S = [[0.0]]
U = [[1.0]]
z0 = [[1.0]]
[[followers]]
A = [[0.0]]
B = [[1.0]]
C = [[1.0]]
[[topologies]]
edges = []
informed = [0]
leader_weights = [1.0]
[delay]
tau = 0.1
[formation]
h = [[0.0]]
[initial]
x0 = [[3.0]]
zeta0 = [[1.0]]
[design]
K2 = [[-1.0]]
K1 = [[0.5]]
"""


def tiny_build():
    from tvof_control.studies import ScenarioFile

    return ScenarioFile(TINY)


def example1_random_initial(params, seed):
    """Example 1 with random follower initial states, horizon params['t_final']."""
    import dataclasses

    import tvof_control as tv
    from tvof_control.model.random import with_random_initial_states

    sc = with_random_initial_states(tv.examples.example1(), seed=seed, x0_scale=1.0)
    return dataclasses.replace(sc, t_final=float(params.get("t_final", 5.0)))


def random_topology_build(params, seed):
    """Example 1's agents on random switching topologies and a random admissible delay."""
    import dataclasses

    import tvof_control as tv
    from tvof_control.model.random import random_delay, random_switching, random_topologies

    base = tv.examples.example1()
    pr = base.problem
    rng = np.random.default_rng(seed)
    tops = random_topologies(3, pr.N, pr.M, seed=rng, edge_probability=params["p"])
    sw = random_switching(tops, 10.0, dwell=(2.0, 4.0), seed=rng)
    delay = random_delay(0.06, 0.01, seed=rng, t_final=10.0)
    problem = tv.TVOFProblem(pr.followers, pr.leaders, sw, delay, pr.formation)
    return dataclasses.replace(base, problem=problem, t_final=10.0)


def slow_tiny(params, seed):
    """TINY with a pause, so that a run can be killed half-way."""
    time.sleep(float(os.environ.get("TVOF_TEST_PAUSE", "0.15")))
    return tiny_build()(params, seed)


def interrupt_at(params, seed):
    """TINY, but Ctrl-C (a KeyboardInterrupt) while building the point whose
    ``design.K2.0.0`` equals ``params['stop']``: a deterministic interrupt at point k."""
    if params["design.K2.0.0"] == params["stop"]:
        raise KeyboardInterrupt
    return tiny_build()({k: v for k, v in params.items() if k != "stop"}, seed)


def stalling_tiny(params, seed):
    """TINY; the point whose ``delay.tau`` equals ``params['stall']`` stalls in its build:
    ``how = "sleep"`` blocks in ``time.sleep``, ``"spin"`` runs a Python loop, ``"swallow"``
    spins again after catching the first stop (``except BaseException``)."""
    tau, stall, how = params["delay.tau"], params["stall"], params["how"]

    def spin():
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 60:
            pass

    if tau == stall:
        if how == "sleep":
            time.sleep(60)
        elif how == "spin":
            spin()
        else:
            try:
                spin()
            except BaseException:  # noqa: BLE001 - what a careless build function does
                spin()
    return tiny_build()({"delay.tau": tau}, seed)


def exiting_tiny(params, seed):
    """TINY; the point whose ``delay.tau`` equals ``params['exit']`` calls ``sys.exit(3)``
    in its build."""
    import sys

    if params["delay.tau"] == params["exit"]:
        sys.exit(3)
    return tiny_build()({"delay.tau": params["delay.tau"]}, seed)


def started_warm(scenario, design, simulation):
    """A metric: 1 when this point's process holds the forkserver's warm-up module (it was
    forked from the preloaded forkserver; a spawned worker, or this test process, imports
    the toolbox but never that module), else 0."""
    import sys

    return float("tvof_control.studies._warm" in sys.modules)

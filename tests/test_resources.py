"""Memory budget (issue 20 item 2): sizes are estimated before any large allocation and
refused with a clear ResourceError / LMISizeError, never an OS kill or a MemoryError."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tvof_control.errors import LMIError, LMISizeError, ResourceError, TVOFError
from tvof_control.lmi import certify_network
from tvof_control.lmi.network_budget import network_lmi_estimate
from tvof_control.utils import resources

ROOT = Path(__file__).resolve().parents[1]


def test_parse_and_default_budget(monkeypatch):
    assert resources.parse_memory("2GiB") == 2 * 1024**3
    assert resources.parse_memory("500 MB") == 500 * 1000**2
    assert resources.parse_memory(1e9) == 10**9
    for bad in ("lots", -1, 0, float("nan"), "3 parsecs", None):
        with pytest.raises(ResourceError, match="max_memory"):
            resources.parse_memory(bad)
    monkeypatch.setenv("TVOF_MAX_MEMORY", "3GiB")
    assert resources.default_max_memory() == 3 * 1024**3
    monkeypatch.delenv("TVOF_MAX_MEMORY")
    avail = resources.available_memory()
    assert resources.default_max_memory() == int(0.5 * avail)
    assert 0 < avail


def test_estimate_matches_the_tensors_of_the_issue():
    # issue 20: (unknowns, n, n) = (792, 840, 840) for the 17-group problem, kron structure
    b, sec, sizes = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 17, "kron")
    assert (sizes["unknowns"], sizes["rows per block"]) == (792, 840)
    # cvxpy's CVXOPT holds dense coefficient tensors: (2P + 2) of (m + 1) r^2 doubles
    bd, _, _ = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 17, "kron", solver="CVXOPT")
    assert bd == pytest.approx(8 * 793 * 840**2 * 8)
    # the in-house interior point holds sparse coefficients and (13 P + 2) dense blocks,
    # the stacked row supports (792 x 0.6 x 24 x 2 rows of 840) and one chunk: < 1 GiB
    r = 840
    stacked = 792 * 0.6 * 24 * 2
    assert b > (13 * 3 + 2) * r * r * 8 + stacked * r * 8
    assert b < 2**30 < bd / 30
    # Clarabel holds the dense cone scaling: far larger
    bc, _, _ = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 17, "kron", solver="CLARABEL")
    assert bc > 3 * (840 * 841 / 2) ** 2 * 8


def test_certify_network_refuses_before_assembling():
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    L_a = np.array([[1.0, 0.0], [-1.0, 1.0]])
    with pytest.raises(LMISizeError) as exc:
        certify_network(S, 0.5 * np.eye(2), [[L_a]], [0.2], [0.1], max_memory=1000)
    msg = str(exc.value)
    assert "unknowns=16" in msg and "rows per block=12" in msg and "max_memory" in msg
    assert isinstance(exc.value, LMIError) and isinstance(exc.value, TVOFError)
    # and with room it certifies as before
    assert certify_network(S, 0.5 * np.eye(2), [[L_a]], [0.2], [0.1],
                           max_memory="1GiB").feasible


_CHILD = textwrap.dedent("""
    import resource, sys, warnings
    resource.setrlimit(resource.RLIMIT_AS, (2 * 1024**3, 2 * 1024**3))
    sys.path.insert(0, {tests!r})
    warnings.simplefilter("ignore")
    import tvof_control as tv
    from tvof_control.errors import ResourceError
    from _network_large import seventeen_group_problem
    pr, K2, K1 = seventeen_group_problem(0)
    assert len(pr.delay_groups) == 17
    try:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            d = tv.design(pr, K2=K2, K1={k1})
    except ResourceError as exc:
        print("REFUSED", type(exc).__name__, exc)
    except MemoryError as exc:
        print("MEMORYERROR", exc)
    else:
        theta, where = d.network_margin
        print("VERDICT certified=", d.certified, "theta=", theta)
        c = d.certificate
        print("GROUPING", None if c is None else c.grouping)
        print(" | ".join(str(x.message) for x in w))
""")


def _child(k1, code=None):
    code = code or _CHILD.format(tests=str(ROOT / "tests"), k1=k1)
    env = {k: v for k, v in os.environ.items() if k != "TVOF_MAX_MEMORY"}
    env["OMP_NUM_THREADS"] = env["OPENBLAS_NUM_THREADS"] = "1"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=400, cwd=ROOT, env=env)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])  # not killed
    out = r.stdout
    assert "MEMORYERROR" not in out, out
    return out


@pytest.mark.slow
def test_seventeen_groups_synthesis_under_an_address_space_cap():
    # the exact grouping is estimated far above the time budget: merged (sound envelope
    # bounds), then a certified gain or a clear error, never an OS kill
    out = _child("'lmi'")
    assert "VERDICT certified= True" in out or "REFUSED" in out, out
    if "VERDICT" in out:
        assert "GROUPING GroupMerge(17 delay groups ->" in out, out
        assert "merged into" in out  # the DelayGroupMergeWarning says why


@pytest.mark.slow
def test_seventeen_groups_given_k1_gets_a_verdict_under_a_cap():
    # the sparse LMI of a merged grouping fits under 2 GiB: a verdict with the exact ray
    # margin, the grouping certified recorded
    out = _child("K1")
    assert "VERDICT certified=" in out, out
    assert "GROUPING GroupMerge(17 delay groups ->" in out or "certified= False" in out, out


_CHILD_SPARSE = textwrap.dedent("""
    import resource, sys, warnings
    resource.setrlimit(resource.RLIMIT_AS, (2 * 1024**3, 2 * 1024**3))
    sys.path.insert(0, {tests!r})
    warnings.simplefilter("ignore")
    from tvof_control.lmi import certify_network, network_data
    from tvof_control.errors import ResourceError
    from _network_large import seventeen_group_problem
    pr, K2, K1 = seventeen_group_problem(0)
    nd = network_data(pr)
    try:
        c = certify_network(pr.S, K1, nd.topologies_groups, nd.sigmas, nd.deltas,
                            structure="kron", merge_groups=1, exact_check=False)
    except ResourceError as exc:
        print("REFUSED", type(exc).__name__, exc)
    except MemoryError as exc:
        print("MEMORYERROR", exc)
    else:
        print("VERDICT feasible=", c.feasible, "rows=", c.details["lmi_size"],
              "unknowns=", c.details["n_scalars"], "grouping=", c.grouping)
""")


@pytest.mark.slow
def test_seventeen_groups_merged_sparse_lmi_is_solved_under_a_cap():
    # the dense coefficient tensors of this LMI (3 blocks of 456 rows, 56 unknowns) were
    # (2P + 2) x 57 x 456^2 doubles = 0.7 GiB plus the Gram products; the sparse assembly
    # and the structured Schur complement solve it under a 2 GiB address-space cap
    out = _child(None, _CHILD_SPARSE.format(tests=str(ROOT / "tests")))
    assert "VERDICT feasible= True rows= 1368 unknowns= 56" in out, out
    assert "GroupMerge(17 delay groups -> 1 merged" in out


def test_exact_network_roots_refuse_a_huge_collocation(monkeypatch):
    from tvof_control.spectral import group_spectral_abscissa, multi_delay_roots

    monkeypatch.setenv("TVOF_MAX_MEMORY", "50MB")
    A0 = np.zeros((40, 40))
    As = [-0.5 * np.eye(40), -0.2 * np.eye(40)]
    with pytest.raises(ResourceError, match=r"state size n=40.*matrix order=3880"):
        multi_delay_roots(A0, As, [1.0, 0.5])
    # the structured path: a strongly connected block of 12 followers, two groups
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    N = 12
    ring = np.eye(N) - np.roll(np.eye(N), 1, axis=1)
    L1, L2 = np.tril(ring), np.triu(ring, 1)
    L1[0, 0] += 1.0
    with pytest.raises(ResourceError, match="a block of 12 followers"):
        group_spectral_abscissa(S, 0.5 * np.eye(2), [L1, L2], [0.1, 0.2])
    monkeypatch.delenv("TVOF_MAX_MEMORY")
    r = multi_delay_roots(np.zeros((2, 2)), [-0.5 * np.eye(2)], [1.0])
    assert r.converged


_CHILD_REFUSE = textwrap.dedent("""
    import resource, sys, time, warnings
    resource.setrlimit(resource.RLIMIT_AS, (2 * 1024**3, 2 * 1024**3))
    sys.path.insert(0, {tests!r})
    warnings.simplefilter("ignore")
    from tvof_control.lmi import certify_network, network_data
    from tvof_control.errors import LMISizeError
    from _network_large import seventeen_group_problem
    pr, K2, K1 = seventeen_group_problem(0)
    nd = network_data(pr)
    t0 = time.process_time()
    try:
        certify_network(pr.S, K1, nd.topologies_groups, nd.sigmas, nd.deltas,
                        structure="kron", max_memory="200MB")
    except LMISizeError as exc:
        print("REFUSED", round(time.process_time() - t0, 3), exc)
""")


def test_sparse_network_lmi_refused_before_assembly_under_a_cap():
    # the estimate of the sparse interior point (exact grouping: 792 unknowns, 840 rows)
    # is checked before the first block is evaluated: the refusal is immediate
    out = _child(None, _CHILD_REFUSE.format(tests=str(ROOT / "tests")))
    assert out.startswith("REFUSED"), out
    seconds = float(out.split()[1])
    assert seconds < 5.0, out     # one block evaluation alone takes ~0.15 s x 792 unknowns
    assert "unknowns=792" in out and "rows per block=840" in out and "max_memory" in out
    assert "delay groups=17" in out and "topologies=3" in out

"""Sparse assembly, the structured Schur complement and sound delay-group merging of the
network LMI (issue 20 items 1 and 3).

References computed another way: the dense (m, r, r) coefficient tensors and the dense
Schur-complement interior point of network_blocks, the formula tr(C_i W C_j W) evaluated
densely, Clarabel through cvxpy, the hand-built LMI of test_network_lmi (explicit selector
matrices) collapsed by an explicit dense 0/1 matrix, a brute-force search over all set
partitions, and the exact characteristic roots.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from test_network_lmi import ROT, hand_built_block, two_group_topologies

from tvof_control.errors import CertificateError, LMIError
from tvof_control.lmi import certify_network, network_observer_gain
from tvof_control.lmi.network import NetworkCertificate, NetworkLMIProblem
from tvof_control.lmi.network_blocks import _affine_blocks, _ipm_max_t, _Unknowns
from tvof_control.lmi.network_budget import fitting_grouping, network_lmi_estimate
from tvof_control.lmi.network_grouping import (
    DelayGroupMergeWarning,
    GroupMerge,
    collapse,
    merge_delay_groups,
)
from tvof_control.lmi.network_ipm import (
    _StackedRows,
    dense_coefficients,
    ipm_max_t_sparse,
    sparse_affine_blocks,
)
from tvof_control.spectral import group_spectral_abscissa

K05 = 0.5 * np.eye(2)


@pytest.fixture(autouse=True, scope="module")
def _single_blas_thread():
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        yield


def _problem(structure, grouping=None, method="jensen"):
    Ls = np.array(two_group_topologies())
    return NetworkLMIProblem(method, ROT, K05, Ls, np.array([0.1, 0.2]), (0.1, 0.1),
                             ["chain", "ring"], structure, grouping)


# ------------------------------------------------------------------ sparse assembly


@pytest.mark.parametrize("structure", ["kron", "agent", "full"])
def test_sparse_coefficients_equal_the_dense_tensors(structure):
    prob = _problem(structure)
    unk = _Unknowns(prob.spec)
    dense = _affine_blocks(prob._ipm_blocks, unk)
    sparse = sparse_affine_blocks(prob._ipm_blocks, unk)
    assert len(dense) == len(sparse)
    for (B, A, d), (Bs, As, ds) in zip(dense, dense_coefficients(sparse), strict=True):
        assert d == ds
        np.testing.assert_array_equal(B, Bs)
        np.testing.assert_array_equal(A, As)       # bit for bit: the same evaluations
    # and the coefficients are sparse: a few % of the entries of the topology blocks
    F = sparse[0][1]
    assert F.nnz < 0.1 * F.shape[0] * F.shape[1]


@pytest.mark.parametrize("structure", ["kron", "agent"])
def test_structured_and_dense_interior_points_agree(structure):
    prob = _problem(structure)
    unk = _Unknowns(prob.spec)
    x1, t1, s1, _ = _ipm_max_t(_affine_blocks(prob._ipm_blocks, unk))
    x2, t2, s2, _ = ipm_max_t_sparse(sparse_affine_blocks(prob._ipm_blocks, unk))
    assert s1 == s2 == "optimal"
    assert t2 == pytest.approx(t1, rel=1e-6, abs=1e-9)


def test_structured_interior_point_agrees_with_clarabel():
    Ls = two_group_topologies()
    a = certify_network(ROT, K05, Ls, [0.1, 0.2], [0.1, 0.1], exact_check=False,
                        structure="agent")
    b = certify_network(ROT, K05, Ls, [0.1, 0.2], [0.1, 0.1], exact_check=False,
                        structure="agent", solver="CLARABEL")
    assert a.solver == "ipm" and b.solver == "CLARABEL"
    assert a.feasible and b.feasible
    assert a.details["t"] == pytest.approx(b.details["t"], rel=1e-5)


@pytest.mark.parametrize("mode", ["gram", "pairs"])
def test_schur_complement_is_trace_of_scaled_coefficients(mode):
    # H_ij = tr(C_i W C_j W), W = R R^T, evaluated densely as the reference
    prob = _problem("agent")
    unk = _Unknowns(prob.spec)
    B, F, _ = sparse_affine_blocks(prob._ipm_blocks, unk)[1]
    n = B.shape[0]
    rng = np.random.default_rng(3)
    R = rng.standard_normal((n, n))
    W = R @ R.T
    st = _StackedRows(F, n)
    st.mode = mode
    H = np.zeros((unk.size, unk.size))
    st.schur(R, H)
    C = F.toarray().reshape(-1, n, n)
    CW = np.einsum("iab,bc->iac", C, W)
    ref = np.einsum("iab,jba->ij", CW, CW)
    np.testing.assert_allclose(H, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def test_estimate_of_the_seventeen_group_problem_fits_now():
    # the dense tensors were 33 GiB; the sparse interior point needs well under 1 GiB
    b, sec, sizes = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 17, "kron")
    assert (sizes["unknowns"], sizes["rows per block"]) == (792, 840)
    assert b < 2**30
    # merged into 3 groups: 504 rows (1 + 17 + 3 states of 24), 148 unknowns
    b3, sec3, s3 = network_lmi_estimate("jensen", 3, 6, 4, [0.0] * 3, "kron", n_links=17)
    assert (s3["unknowns"], s3["rows per block"], s3["merged groups"]) == (148, 504, 3)
    assert sec3 < sec / 10


# ------------------------------------------------------------------ merging


def _inflation(part, sig):
    return sum(max(sig[l] for l in c) - sig[l] for c in part for l in c)


def _set_partitions(items):
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for p in _set_partitions(rest):
        for i in range(len(p)):
            yield p[:i] + [[first] + p[i]] + p[i + 1:]
        yield [[first]] + p


@pytest.mark.parametrize("seed", range(4))
def test_merge_minimizes_the_inflation_over_all_partitions(seed):
    rng = np.random.default_rng(seed)
    sig = rng.uniform(0.01, 0.1, 6)
    for K in (1, 2, 3):
        gm = merge_delay_groups(sig, [0.0] * 6, K)
        assert gm.n_merged <= K
        assert sorted(l for c in gm.partition for l in c) == list(range(6))
        best = min(_inflation(p, sig) for p in _set_partitions(list(range(6)))
                   if len(p) <= K)
        assert _inflation(gm.partition, sig) == pytest.approx(best, abs=1e-12)
        for c, s in zip(gm.partition, gm.sigmas, strict=True):
            assert s == max(sig[l] for l in c)


def test_merge_envelopes_and_refusals():
    gm = merge_delay_groups([0.1, 0.2, 0.0, 0.3], [0.1, None, 0.0, 0.2], [[0, 1], [3]])
    assert gm.sigmas == (0.2, 0.3) and gm.deltas == (None, 0.2)   # None: rate unknown
    assert GroupMerge.from_json(gm.to_json()) == gm
    with pytest.raises(LMIError, match=r"not a partition of the delayed groups \[0, 1, 3\]"):
        merge_delay_groups([0.1, 0.2, 0.0, 0.3], [0.0] * 4, [[0, 1, 2], [3]])
    with pytest.raises(LMIError, match="integer >= 1"):
        merge_delay_groups([0.1, 0.2], [0.0] * 2, 0)
    with pytest.raises(LMIError, match="merge_groups"):
        certify_network(ROT, K05, two_group_topologies(), [0.1, 0.2], [0.1, 0.1],
                        merge_groups="some")


@pytest.mark.parametrize("method", ["jensen", "wirtinger"])
def test_merged_block_is_the_collapsed_hand_built_lmi(method):
    """The merged topology block equals T' Phi T, Phi the hand-built LMI at the envelope
    bounds with the shared matrices in every group, T an explicit dense 0/1 matrix."""
    gm = merge_delay_groups([0.1, 0.2], [0.1, 0.1], 1)
    prob = _problem("full", gm, method)
    n = prob.n
    rng = np.random.default_rng(1)
    mats = {}
    for name in ("P", "S0", "R0", "Q0"):
        A = rng.standard_normal((n, n))
        mats[name] = A @ A.T
    k = 1 if method == "jensen" else 2
    mats["X0"] = rng.standard_normal((k * n, k * n))
    shared = {"P": mats["P"]}
    for l in range(2):
        for base in ("S", "R", "Q", "X"):
            shared[f"{base}{l}"] = mats[f"{base}0"]
    Ls = np.array(two_group_topologies())
    per = 2 if method == "jensen" else 4
    kfull = 1 + per * 2
    # reduced coordinates: x, t0, [w0, v0], t1, [w1, v1], h (h0 = h1 = h)
    red = 1 + (per - 1) * 2 + 1
    Tsel = np.zeros((kfull, red))
    Tsel[0, 0] = 1
    col = 1
    for l in range(2):
        Tsel[1 + per * l, col] = 1                      # t_l
        col += 1
        if method == "wirtinger":
            Tsel[3 + per * l, col] = 1                  # w_l
            Tsel[4 + per * l, col + 1] = 1              # v_l
            col += 2
        Tsel[2 + per * l, red - 1] = 1                  # h_l -> h
    T = np.kron(Tsel, np.eye(n))
    blocks = prob.numeric_blocks(mats)
    for p in range(2):
        ref = T.T @ hand_built_block(ROT, K05, Ls[p], [0.2, 0.2], [0.1, 0.1], shared,
                                     method) @ T
        name, kind, M = blocks[p]
        assert kind == "negative"
        np.testing.assert_allclose(M, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # and the index-sum collapse is the dense congruence
    C = collapse(method, gm, [0, 1], n)
    np.testing.assert_array_equal(C.T.toarray(), T)


def test_merged_certificate_is_recorded_saved_and_verified(tmp_path):
    Ls = two_group_topologies()
    c = certify_network(ROT, K05, Ls, [0.1, 0.2], [0.1, 0.1], merge_groups=1)
    assert c.feasible and c.grouping is not None and c.grouping.partition == ((0, 1),)
    assert sorted(c.matrices) == ["P", "Q0", "R0", "S0", "X0"]   # one set for both groups
    n = 3 * 2
    assert c.details["lmi_size"] == 2 * (1 + 2 + 1) * n          # (1 + G + K) N q rows
    assert c.details["grouping"] == {"partition": [[0, 1]], "sigmas": [0.2],
                                     "deltas": [0.1]}
    assert c.verify().ok
    c2 = NetworkCertificate.load(c.save(tmp_path / "merged"))
    assert c2.grouping == c.grouping and c2.verify().ok
    # the same matrices do not make a certificate of the exact grouping
    plain = NetworkCertificate(**{**c.__dict__, "grouping": None})
    with pytest.raises(CertificateError, match="do not fit"):
        plain.verify()
    # a perturbed gain fails the merged check
    assert not c.verify(K1=3.0 * K05).ok


def test_auto_merges_when_the_exact_grouping_does_not_fit():
    Ls = two_group_topologies()
    exact, _, _ = network_lmi_estimate("jensen", 2, 3, 2, [0.1, 0.1], "kron")
    gm, rec = fitting_grouping("jensen", 2, 3, 2, [0.1, 0.2], [0.1, 0.1],
                               max_memory=int(0.99 * exact))
    assert gm is not None and gm.n_merged == 1
    assert "max_memory" in rec["reason"] and rec["merged_to"] == 1
    with pytest.warns(DelayGroupMergeWarning, match="merged into 1 groups"):
        c = certify_network(ROT, K05, Ls, [0.1, 0.2], [0.1, 0.1], merge_groups="auto",
                            max_memory=int(0.99 * exact), structure="kron")
    # (kron is not enough here, exact or merged: the record is what is tested)
    assert c.grouping == gm
    assert c.details["grouping_choice"]["merged_to"] == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", DelayGroupMergeWarning)  # fits: exact, no warning
        c = certify_network(ROT, K05, Ls, [0.1, 0.2], [0.1, 0.1], merge_groups="auto",
                            structure="kron")
    assert c.grouping is None and c.details["grouping_choice"]["grouping"] == "exact"


def test_merged_synthesis_certifies_the_original_delays():
    Ls = two_group_topologies()
    K1, c = network_observer_gain(ROT, Ls, [0.1, 0.2], [0.1, 0.1], merge_groups=1,
                                  structure="kron")
    assert c.feasible and c.grouping is not None and c.verify().ok
    assert c.worst_exact_abscissa < 0


# ------------------------------------------------------------------ soundness, random


def _random_case(rng):
    N, G = int(rng.integers(2, 4)), int(rng.integers(2, 4))
    S = rng.standard_normal((2, 2))
    S = 0.5 * (S - S.T) + 0.1 * rng.standard_normal((2, 2))
    K1 = np.eye(2) * rng.uniform(0.3, 1.0) + 0.2 * rng.standard_normal((2, 2))
    tops = []
    for _ in range(int(rng.integers(1, 3))):
        W = (rng.random((N, N)) < 0.6) * rng.uniform(0.3, 1.5, (N, N))
        np.fill_diagonal(W, 0.0)
        lead = (rng.random(N) < 0.5) * 1.0
        lead[int(rng.integers(N))] = 1.0
        group = rng.integers(0, G, (N, N))
        lg = rng.integers(0, G, N)
        Lp = np.zeros((G, N, N))
        for i in range(N):
            for j in range(N):
                if W[i, j]:
                    Lp[group[i, j], i, i] += W[i, j]
                    Lp[group[i, j], i, j] -= W[i, j]
            Lp[lg[i], i, i] += lead[i]
        tops.append(Lp)
    sig = rng.uniform(0.01, 0.15, G)
    dl = [float(d) for d in rng.choice([0.0, 0.2, 0.5], G)]
    return S, K1, np.array(tops), sig, dl


@pytest.mark.slow
def test_merged_certificates_never_contradicted_by_exact_roots():
    rng = np.random.default_rng(2026)
    n_feasible = 0
    for _ in range(40):
        S, K1, Ls, sig, dl = _random_case(rng)
        K = int(rng.integers(1, len(sig)))
        # certify_network raises LMIError if the exact roots at the corners and the
        # centre of the ORIGINAL box contradict a feasible certificate
        c = certify_network(S, K1, Ls, sig, dl, merge_groups=K)
        if not c.feasible:
            continue
        n_feasible += 1
        assert c.verify().ok
        pts = rng.uniform(0.0, 1.0, (6, len(sig))) * sig
        for p in range(len(Ls)):
            for tau in pts:
                assert group_spectral_abscissa(S, K1, Ls[p], tau) < 0
    assert n_feasible >= 5   # the test exercises certificates, not only refusals


def test_partition_enumeration_reference():
    # the reference enumerator itself: Bell numbers
    assert [sum(1 for _ in _set_partitions(list(range(k)))) for k in range(1, 6)] == \
        [1, 2, 5, 15, 52]
    assert list(itertools.islice(_set_partitions([0]), 2)) == [[[0]]]

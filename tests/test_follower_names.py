"""TVOFProblem(follower_names=): one system per follower type, the names as plain data
(issue 21 item 4: large_scenario no longer builds N python-control systems)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import tvof_control as tv
from tvof_control.errors import AgentError, ShapeError
from tvof_control.examples.large import _follower_types, large_scenario

S = np.array([[0.0, 1.0], [-1.0, 0.0]])


def _parts():
    leaders = [ct.ss(S, np.zeros((2, 1)), [[1.0, 0.0]], 0) for _ in range(2)]
    cart = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, name="cart", inputs="F")
    G = tv.Topology.from_edges(3, 2, [(0, 1), (1, 2)], informed=[0])
    phase = np.array([0.0, 2.1, 4.2])
    h = tv.Formation(lambda t: np.stack([np.cos(t + phase), -np.sin(t + phase)], -1))
    return cart, leaders, G, h


def test_names_replace_the_systems_names_everywhere():
    cart, leaders, G, h = _parts()
    pr = tv.TVOFProblem([cart] * 3, leaders, G, 0.1, h, follower_names=["a", "b", "c"])
    assert [d.label for d in pr.follower_data] == ["follower 1 ('a')", "follower 2 ('b')",
                                                   "follower 3 ('c')"]
    assert [f.name for f in pr.followers] == ["a", "b", "c"]
    assert all(f.input_labels == ["F"] for f in pr.followers)     # the labels are kept
    assert cart.name == "cart"                                      # the user's system alone
    plain = tv.TVOFProblem([cart] * 3, leaders, G, 0.1, h)
    assert [f.name for f in plain.followers] == ["cart"] * 3
    # the same problem otherwise: bounds and the designed gains
    assert np.array_equal(pr.lambda_range, plain.lambda_range)
    d1, d2 = tv.design(pr, poles=[-1, -2]), tv.design(plain, poles=[-1, -2])
    for a, b in zip(d1.K2 + d1.K3, d2.K2 + d2.K3, strict=True):
        assert np.array_equal(a, b)


def test_a_name_shows_in_error_messages():
    _, leaders, G, h = _parts()
    bad = ct.ss([[1.0, 0], [0, 1.0]], [[1.0], [0.0]], [[1.0, 0]], 0)   # mode 1 uncontrollable
    ok = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    with pytest.raises(AgentError, match=r"follower 2 \('wheel'\)"):
        tv.TVOFProblem([ok, bad, ok], leaders, G, 0.1, h, follower_names=["x", "wheel", "z"])


@pytest.mark.parametrize(("names", "error", "words"), [
    (["a", "b"], ShapeError, "follower_names has 2 names for 3 followers"),
    ("abc", ShapeError, "follower_names must be a list of 3 strings"),
    (["a", 2, "c"], AgentError, r"follower_names\[1\] \(follower 2\) must be a string"),
])
def test_bad_names_refused(names, error, words):
    cart, leaders, G, h = _parts()
    with pytest.raises(error, match=words):
        tv.TVOFProblem([cart] * 3, leaders, G, 0.1, h, follower_names=names)


def test_large_scenario_equals_one_system_per_follower():
    """The reference: the same problem from N separately built, named systems."""
    sc = large_scenario(200, seed=3)
    pr = sc.problem
    types = _follower_types()
    kind = [next(k for k, t in enumerate(types) if np.array_equal(t[0], d.A))
            for d in pr.follower_data]
    own = [ct.ss(*types[k][:3], np.zeros((2, 2)), name=f"f{i}") for i, k in enumerate(kind)]
    ref = tv.TVOFProblem(own, list(pr.leaders), pr.switching, pr.delay, pr.formation)
    assert [d.label for d in pr.follower_data] == [d.label for d in ref.follower_data]
    assert pr._follower_meta() == ref._follower_meta()
    for a, b in zip(pr.followers, ref.followers, strict=True):
        assert a.name == b.name and a.state_labels == b.state_labels
        assert all(np.array_equal(getattr(a, m), getattr(b, m)) for m in "ABCD")
    assert np.array_equal(pr.lambda_range, ref.lambda_range)

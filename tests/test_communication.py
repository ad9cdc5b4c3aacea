"""The communication model object (tv.Communication, tv.EventTrigger, tv.PacketCounts):
validation with named fields, the documented loss stream, quantization, files."""

import json
import math
import warnings

import numpy as np
import pytest

import tvof_control as tv
from tvof_control.errors import CommunicationError, TVOFError, UnusedOptionWarning


def test_exports_and_error_class():
    assert tv.Communication is tv.simulation.Communication
    assert tv.EventTrigger is tv.simulation.EventTrigger
    assert tv.PacketCounts is tv.simulation.PacketCounts
    assert issubclass(CommunicationError, TVOFError)
    assert issubclass(CommunicationError, ValueError)


def test_threshold_values():
    tr = tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1)
    assert tr.threshold(0.0) == 2.5
    assert tr.threshold(10.0) == pytest.approx(0.5 + 2.0 * math.exp(-1.0), rel=1e-15)
    np.testing.assert_allclose(tr.threshold(np.array([0.0, 10.0])),
                               [2.5, 0.5 + 2.0 * math.exp(-1.0)], rtol=1e-15)
    assert tv.EventTrigger().threshold(5.0) == 0.0


@pytest.mark.parametrize("kw, field", [
    ({"c0": -0.1}, "trigger.c0"), ({"c1": math.inf}, "trigger.c1"),
    ({"alpha": -1.0}, "trigger.alpha"), ({"c0": "1"}, "trigger.c0"),
    ({"alpha": True}, "trigger.alpha"), ({"c1": math.nan}, "trigger.c1"),
])
def test_trigger_refuses(kw, field):
    with pytest.raises(CommunicationError, match=field):
        tv.EventTrigger(**kw)


def test_sending_rules_refused():
    with pytest.raises(CommunicationError, match="give a sending rule"):
        tv.Communication()
    with pytest.raises(CommunicationError, match="exactly one sending rule"):
        tv.Communication(period=0.1, check_period=0.01, trigger=tv.EventTrigger())
    with pytest.raises(CommunicationError, match="needs trigger"):
        tv.Communication(check_period=0.01)
    with pytest.raises(CommunicationError, match="trigger needs check_period"):
        tv.Communication(trigger=tv.EventTrigger())
    with pytest.raises(CommunicationError, match="trigger is for event-triggered"):
        tv.Communication(period=0.1, trigger=tv.EventTrigger())


@pytest.mark.parametrize("kw, field", [
    ({"period": 0.0}, "period must be > 0"), ({"period": -1.0}, "period must be > 0"),
    ({"period": math.nan}, "period must be finite"), ({"period": "0.1"}, "period must be a real"),
    ({"period": 0.1, "loss": 1.0}, "loss must be a probability"),
    ({"period": 0.1, "loss": -0.1}, "loss must be >= 0"),
    ({"period": 0.1, "loss": 0.2, "seed": -1}, "seed must be a non-negative int"),
    ({"period": 0.1, "loss": 0.2, "seed": 1.5}, "seed must be a non-negative int"),
    ({"period": 0.1, "loss": 0.2, "seed": True}, "seed must be a non-negative int"),
    ({"period": 0.1, "quantization": 0.0}, "quantization must be > 0"),
    ({"period": 0.1, "quantization": math.inf}, "quantization must be finite"),
    ({"check_period": -0.01, "trigger": tv.EventTrigger()}, "check_period must be > 0"),
])
def test_fields_refused_by_name(kw, field):
    with pytest.raises(CommunicationError, match=field):
        tv.Communication(**kw)


def test_seed_default_and_unused_seed_warns():
    assert tv.Communication(period=0.1, loss=0.3).seed == 0
    with pytest.warns(UnusedOptionWarning, match="seed"):
        c = tv.Communication(period=0.1, seed=4)
    assert c.seed is None
    assert issubclass(UnusedOptionWarning, tv.TVOFWarning)


def test_send_instant_is_a_product():
    c = tv.Communication(period=0.1)
    acc = 0.0
    for m in range(1, 200):
        acc += 0.1
        assert c.send_instant(m) == m * 0.1
    assert acc != 199 * 0.1      # accumulation would drift off the grid
    z = tv.Communication(check_period=0.1, trigger=tv.EventTrigger())
    assert [z.send_instant(m) for m in range(50)] == [c.send_instant(m) for m in range(50)]


def test_loss_stream_is_the_documented_one():
    c = tv.Communication(period=0.1, loss=0.3, seed=11)
    for (i, j, m) in [(0, 1, 1), (3, 4, 17), (2, 0, 999)]:
        expect = np.random.default_rng([11, i, j, m]).random() < 0.3
        assert c.is_lost(i, j, m) == expect
    assert not any(c.is_lost(i, j, 0) for i in range(5) for j in range(5))
    # order-independent and reproducible
    a = [c.is_lost(0, 1, m) for m in range(1, 300)]
    b = [c.is_lost(0, 1, m) for m in reversed(range(1, 300))][::-1]
    assert a == b
    d = tv.Communication(period=0.1, loss=0.3, seed=12)
    assert a != [d.is_lost(0, 1, m) for m in range(1, 300)]


def test_bernoulli_fraction_within_four_sigma():
    p, n = 0.2, 20000
    c = tv.Communication(period=0.1, loss=p, seed=5)
    k = sum(c.is_lost(m % 4, (m + 1) % 4, 1 + m // 4) for m in range(n))
    assert abs(k - n * p) <= 4.0 * math.sqrt(n * p * (1 - p))


def test_callable_loss():
    c = tv.Communication(period=0.1, loss=lambda i, j, m: (m % 5) == 1)
    assert c.is_lost(1, 2, 1) and c.is_lost(1, 2, 6) and not c.is_lost(1, 2, 2)
    assert not tv.Communication(period=0.1, loss=lambda i, j, m: True).is_lost(0, 1, 0)
    bad = tv.Communication(period=0.1, loss=lambda i, j, m: 1)
    with pytest.raises(CommunicationError, match=r"loss callable must return a bool.*"
                                                 r"receiver=0, sender=1, m=2"):
        bad.is_lost(0, 1, 2)
    assert "<callable" in repr(c)


def test_quantize_half_to_even_and_identity():
    c = tv.Communication(period=0.1, quantization=0.5)
    np.testing.assert_array_equal(c.quantize(np.array([0.25, 0.75, -0.25, 0.3, 1.26])),
                                  [0.0, 1.0, -0.0, 0.5, 1.5])
    v = np.array([0.123456, -7.0])
    assert tv.Communication(period=0.1).quantize(v) is v
    q = tv.Communication(period=0.1, quantization=0.01).quantize(v)
    assert np.max(np.abs(q - v)) <= 0.005 + 1e-15


def test_trigger_decision():
    c = tv.Communication(check_period=0.01, trigger=tv.EventTrigger(c0=0.5))
    assert c.sends(1.0, np.array([0.3, 0.4]), np.zeros(2))       # norm 0.5 == threshold
    assert not c.sends(1.0, np.array([0.3, 0.39]), np.zeros(2))
    assert tv.Communication(period=0.1).sends(0.0, np.zeros(2), np.zeros(2))
    z = tv.Communication(check_period=0.01, trigger=tv.EventTrigger())
    assert z.sends(0.5, np.ones(3), np.ones(3))                    # zero threshold: always


def test_dict_round_trip_and_json():
    cases = [tv.Communication(period=0.1),
             tv.Communication(period=0.05, loss=0.2, seed=3, quantization=0.01),
             tv.Communication(check_period=0.01, trigger=tv.EventTrigger(0.5, 2.0, 0.1),
                              loss=0.1)]
    for c in cases:
        d = json.loads(json.dumps(c.to_dict()))
        assert tv.Communication.from_dict(d) == c
        assert eval(repr(c), {"Communication": tv.Communication,       # noqa: S307
                              "EventTrigger": tv.EventTrigger}) == c
    with pytest.raises(CommunicationError, match="callable loss cannot be written"):
        tv.Communication(period=0.1, loss=lambda i, j, m: False).to_dict()
    with pytest.raises(CommunicationError, match=r"unknown key\(s\) \['perod'\]"):
        tv.Communication.from_dict({"perod": 0.1})
    with pytest.raises(CommunicationError, match=r"trigger: unknown key\(s\) \['c2'\]"):
        tv.Communication.from_dict({"check_period": 0.1, "trigger": {"c2": 1}})
    with pytest.raises(CommunicationError, match="must be a mapping"):
        tv.Communication.from_dict([("period", 0.1)])


def test_packet_counts():
    pc = tv.PacketCounts(((1, 0), (0, 2)), [10, 6], [0, 4])
    assert pc.loss_fraction == 0.2
    assert pc.delivered.dtype == np.int64
    assert repr(pc) == "PacketCounts(2 links, 16 delivered, 4 lost, loss fraction 0.2)"
    assert tv.PacketCounts((), [], []).loss_fraction == 0.0
    with pytest.raises(CommunicationError, match=r"shape \(2,\)"):
        tv.PacketCounts(((1, 0), (0, 2)), [1], [0, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pc == tv.PacketCounts(((1, 0), (0, 2)), np.array([10, 6]), np.array([0, 4]))

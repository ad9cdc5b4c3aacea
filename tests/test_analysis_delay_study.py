"""tvof_control.analysis.delay_study: the certified bounds are those of the LMI bisection, the
margin the exact one, as a DelayStudy object (issue 19: computing apart from presenting);
with_bracket adds the bracket to certified values computed elsewhere."""

import numpy as np
import pytest

from tvof_control.analysis import DelayStudy, delay_study, estimate_certification_cost
from tvof_control.analysis.delays import with_bracket
from tvof_control.lmi import max_certified_delay

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
K1 = 0.5 * np.eye(2)
LR = (0.5, 2.0)


def test_same_numbers_as_the_bisection_and_the_bracket_added_later():
    new = delay_study(S, K1, LR, deltas=[0.0, 0.1], methods=["jensen"], tol=1e-2)
    assert isinstance(new, DelayStudy)
    bisected = [max_certified_delay(S, K1, LR, d, "jensen", tol=1e-2, sigma_max=new.margin)
                for d in (0.0, 0.1)]
    np.testing.assert_array_equal(new.certified["jensen"], bisected)
    np.testing.assert_array_equal(new.deltas, [0.0, 0.1])
    # the bracket searched from the certified values alone (no LMI solved) is the same
    bare = {k: new[k] for k in ("certified", "margin", "lambda_at_margin", "deltas")}
    later = with_bracket(bare, S, K1, LR)
    assert later.margin == new.margin and later.lambda_at_margin == new.lambda_at_margin
    np.testing.assert_array_equal(later.bracket["falsified"], new.bracket["falsified"])
    assert with_bracket(bare, S, K1, LR, None).bracket is None
    # exact constant-delay margin of eta' = S eta - 2 * 0.5 eta(t - tau): pi / 4
    assert new.margin == pytest.approx(np.pi / 4, rel=1e-9)
    # certified below the exact margin, and the bracket's falsified end at it (delta = 0)
    assert np.all(new.certified["jensen"] <= new.margin)
    assert new.bracket["falsified"][0] == pytest.approx(np.pi / 4, rel=1e-6)
    assert dict(new)["margin"] == new["margin"] == new.margin
    assert "DelayStudy: margin 0.785398" in repr(new)


def test_no_bracket_and_cost():
    res = delay_study(S, K1, LR, deltas=[0.0], methods=["jensen"], tol=1e-2, bracket=None)
    assert res.bracket is None and res.seconds > 0
    best, by = res.best_certified()
    assert by == ["jensen"] and best == [float(res.certified["jensen"][0])]
    assert estimate_certification_cost(S, K1, LR, 0.3, 0.0, "jensen") > 0
    with pytest.raises(KeyError):
        res["nope"]

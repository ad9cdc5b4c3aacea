"""The one JSON converter (utils.jsonio.jsonable) and the one number validator
(utils.validate.real_number) under the wordings of their callers.

The simulation archive and the study definition each apply their own policy to the same
converter; simulate() and the scenario reader each word the same validator. What they
returned and said before they shared the code is pinned here: the study definition hash
below was computed with the study's own converter before the merge, and the messages
are the ones users and the other tests read.
"""

from __future__ import annotations

import fractions
import json
import math

import numpy as np
import pytest

from tvof_control.errors import ScenarioError, SimulationError
from tvof_control.io.scenario import _real
from tvof_control.simulation._archive import jsonable as archive_json
from tvof_control.simulation.run import _number
from tvof_control.studies._definition import canonical_json, definition_hash
from tvof_control.studies._definition import jsonable as study_json
from tvof_control.studies.errors import StudyError
from tvof_control.utils.jsonio import jsonable, to_json
from tvof_control.utils.validate import real_number

# --- one JSON converter -------------------------------------------------------------------

DEFINITION = {
    "grid": [["tau", np.linspace(0.1, 0.3, 3)], ["K", [np.int64(2), 3.5]]],
    "simulate": {"t_final": np.float32(2.5), "rtol": float("nan"), "window": (0, np.inf)},
    "certify": {"method": "wirtinger", "tol": 1e-3}, "seeds": range(3),
    "design": {"poles": np.array([-1 + 2j, -1 - 2j]), "flag": np.bool_(True), "none": None},
    "extra": {"nested": [[{"a": [1, 2, {"b": -np.inf}]}]]},
}


def test_the_study_definition_hash_is_the_one_before_the_converters_were_merged():
    # a study store records this hash; a different one would make --resume refuse it
    assert definition_hash(DEFINITION) == (
        "5743d0cec4555dc094685a30bb7a56e19802b6ce2bb25be01fcf2818522f397d")
    text = canonical_json(DEFINITION)
    assert '"poles":[{"complex":[-1.0,2.0]},{"complex":[-1.0,-2.0]}]' in text
    assert '"rtol":"nan"' in text and '"window":[0,"inf"]' in text and '"seeds":[0,1,2]' in text
    json.loads(text)  # strict JSON (allow_nan=False wrote it)


def test_the_archive_keeps_non_finite_floats_and_gives_plain_python_numbers():
    stats = {"n": np.int32(7), "x": np.float64("nan"), "path": (np.float32(0.5), np.inf),
             "a": np.array([[1, 2], [3, 4]], dtype=np.uint8), "ok": np.bool_(False)}
    out = archive_json(stats, "Simulation.stats")
    assert out == {"n": 7, "x": out["x"], "path": [0.5, math.inf], "a": [[1, 2], [3, 4]],
                   "ok": False}
    assert math.isnan(out["x"])
    kinds = {type(v) for v in (out["n"], out["x"], out["path"][0], out["a"][0][0], out["ok"])}
    assert kinds == {int, float, bool}
    # the lenient converter agrees on plain data (an independent implementation)
    plain = {"n": 7, "path": [0.5, 2.0], "a": [[1, 2]], "s": "x", "none": None}
    assert archive_json(plain, "s") == to_json(plain) == study_json(plain)


@pytest.mark.parametrize("value, message", [
    ({"me": None}, r"^definition\.me contains itself \(a circular reference\); a study "),
    ("deep", r"^definition(\.k)+.* is nested more than 100 lists or dicts deep; a study "),
    ({1: 2}, r"^definition: mapping keys must be strings, got 1$"),
    ({"f": {1, 2}}, r"^definition\.f: set \{1, 2\} is not plain data \(numbers, strings, "),
    ({"big": 10**4300}, r"^definition\.big: an integer of more than 4200 digits cannot be"),
    ({"t": np.datetime64("2020-01-01")}, r"^definition\.t: datetime64 np\.datetime64"),
])
def test_a_study_definition_that_is_not_data_is_refused_by_name(value, message):
    if value == "deep":
        value = inner = {}
        for _ in range(120):
            inner["k"] = {}
            inner = inner["k"]
    elif "me" in value:
        value["me"] = [value]
    with pytest.raises(StudyError, match=message):
        study_json(value, "definition")


def test_a_study_definition_names_its_functions():
    out = study_json({"build": math.hypot, "xs": [np.float64(1.0)]}, "definition")
    assert out["build"]["callable"] == "math.hypot" and out["xs"] == [1.0]


def test_the_converter_hands_every_refusal_to_the_caller_with_where_it_is():
    seen = []

    def refuse(reason, where, value):
        seen.append((reason, where))
        return ValueError(reason)

    cases = [({"a": [1, {"b": np.complex64(1j)}]}, ("complex", "x['a'][1]['b']")),
             ({"a": np.array(["s"])}, ("dtype", "x['a']")),
             ({"a": {3: 1}}, ("key", "x['a']")),
             ({"a": 1 + 1j}, ("other", "x['a']")),       # a Python complex: not a number here
             ({"a": 10**4201}, ("big integer", "x['a']"))]
    for value, want in cases:
        with pytest.raises(ValueError, match=want[0]):
            jsonable(value, "x", refuse)
        assert seen[-1] == want
    loop: list = []
    loop.append(loop)
    with pytest.raises(ValueError, match="circular"):
        jsonable([0, loop], "x", refuse)
    assert seen[-1] == ("circular", "x[1][0]")
    # the caller's policy: tagged complex numbers, non-finite floats as strings
    assert jsonable([1 + 2j, -np.inf], "x", refuse, complex_as="tagged",
                    nonfinite="string") == [{"complex": [1.0, 2.0]}, "-inf"]


# --- one number validator -----------------------------------------------------------------

def test_real_number_checks_integers_bounds_and_magnitudes():
    assert real_number(3, "n", error=ValueError, integer=True, minimum=1) == 3.0
    assert real_number(1, "n", error=ValueError, minimum=1, strict=False) == 1.0
    with pytest.raises(ValueError, match=r"^n must be > 1, got 1$"):
        real_number(1, "n", error=ValueError, minimum=1)
    with pytest.raises(ValueError, match=r"^n must be an integer, got 2\.5$"):
        real_number(2.5, "n", error=ValueError, integer=True)
    with pytest.raises(ValueError, match=r"^w must be at most 1e\+10 in magnitude, got -1e\+11$"):
        real_number(-1e11, "w", error=ValueError, magnitude=1e10,
                    messages={"magnitude": "{name} must be at most {magnitude:g} in magnitude, "
                                           "got {x:g}"})
    with pytest.raises(ValueError, match="in magnitude"):     # before float() overflows
        real_number(10**400, "w", error=ValueError, magnitude=1e10)
    # accept= chooses the types; booleans are never numbers
    assert real_number(fractions.Fraction(3, 2), "f", error=ValueError,
                       accept=(fractions.Fraction,)) == 1.5
    with pytest.raises(ValueError, match="must be a real number"):
        real_number(np.int64(1), "f", error=ValueError, accept=(int, float))
    with pytest.raises(ValueError, match="must be a real number"):
        real_number(np.True_, "f", error=ValueError, accept=(int, float, np.bool_))
    # a message may be a function of the value and its float
    with pytest.raises(KeyError, match="x=inf"):
        real_number(math.inf, "f", error=KeyError, messages={"finite": lambda v, x: f"x={x}"})


@pytest.mark.parametrize("value, kw, message", [
    (0, {}, "max_steps must be a number > 0 (finite), got 0"),
    (2.5, {"integer": True, "minimum": 1, "strict": False},
     "max_steps must be an integer >= 1 (finite), got 2.5"),
    (math.nan, {}, "max_steps must be a number > 0 (finite), got nan"),
    (True, {}, "max_steps must be a number > 0 (finite), got True"),
    ("3", {}, "max_steps must be a number > 0 (finite), got '3'"),
])
def test_simulate_words_the_validator_as_before(value, kw, message):
    with pytest.raises(SimulationError) as exc:
        _number(value, "max_steps", **kw)
    assert str(exc.value) == message
    assert _number(fractions.Fraction(5, 2), "max_steps") == 2.5   # any numbers.Real


@pytest.mark.parametrize("value, kw, message", [
    ("5", {}, "t_final: expected a number, got a string"),
    (math.inf, {}, "t_final: expected a finite number, got inf"),
    (10**400, {}, "t_final: number 100000000000...000000 (401 digits) is too large"),
    (1e300, {}, "t_final: number 1e+300 is too large (magnitude at most"),
    (0.0, {"positive": True}, "t_final: expected a positive number, got 0"),
    (-1, {"nonnegative": True}, "t_final: expected a number >= 0, got -1"),
    (np.int64(3), {}, "t_final: expected a number, got"),   # TOML gives Python numbers
])
def test_the_scenario_reader_words_the_validator_as_before(value, kw, message):
    with pytest.raises(ScenarioError) as exc:
        _real(value, "t_final", **kw)
    assert str(exc.value).startswith(message)
    assert _real(2, "t_final") == 2.0

"""``tv.reproduce(NAME).save(DIR)`` writes what ``tvof-control reproduce NAME --out DIR`` does.

The library function and the command line share one pipeline (tvof_control.app): the
same files, the same numbers in ``summary.json`` and ``simulation.npz``, the same
``summary.txt`` except the timings and the folder's name.
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import tvof_control as tv
from tvof_control.app.cli import main

# measured durations differ from run to run; everything else must agree
_TIMED = {"timings", "seconds"}   # and every "..._time"


def _untimed(obj):
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items()
                if k not in _TIMED and not k.endswith("_time")}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def _lines(folder):
    return (folder / "summary.txt").read_text(encoding="utf-8").replace(
        str(folder), "DIR").splitlines()


def _same_but_durations(a, b):
    """The same text except the durations ("..., 6.54 s", "wall_time 0.03"); a duration
    of another length may wrap a line elsewhere, so words are compared, not lines."""
    def words(lines):
        return _DURATION.sub("T", "\n".join(lines)).split()

    assert words(a) == words(b)
    assert sum(x != y for x, y in zip(a, b, strict=False)) <= 8


_DURATION = re.compile(r"\d+(\.\d+)? s\b|(?<=_time )\d+(\.\d+)?(e-?\d+)?")


@pytest.mark.slow
def test_reproduce_saves_what_the_command_line_writes(tmp_path, capsys):
    lib, cmd = tmp_path / "lib", tmp_path / "cmd"
    report = tv.reproduce("example1", margin_tol=0.1)
    assert isinstance(report, tv.Report) and report.status == "complete"
    figs = report.figures()                             # Figures, before any file
    assert all(type(f).__name__ == "Figure" for f in figs.values())
    assert report.save(lib) == lib
    assert main(["reproduce", "example1", "--out", str(cmd), "--margin-tol", "0.1",
                 "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert _files(lib) == _files(cmd)
    files = report.json["figures"]["files"]
    assert len(files) > 10 and all((lib / f).is_file() for f in files)
    # figures() draws exactly the figures save() wrote (PNG and PDF of each), same notes
    assert list(figs) == [Path(f).stem for f in files if f.endswith(".png")]
    assert figs.notes == report.json["figures"]["notes"]
    a = json.loads((lib / "summary.json").read_text(encoding="utf-8"))
    b = json.loads((cmd / "summary.json").read_text(encoding="utf-8"))
    a["out"], b["out"] = "DIR", "DIR"
    assert _untimed(a) == _untimed(b)
    assert a["certification"]["certificate"]["feasible"] is True
    assert set(a["timings"]) == set(b["timings"])
    with np.load(lib / "simulation.npz") as x, np.load(cmd / "simulation.npz") as y:
        assert sorted(x.files) == sorted(y.files)
        for k in x.files:
            if x[k].dtype.kind in "fciub":
                np.testing.assert_array_equal(x[k], y[k], err_msg=k)
    _same_but_durations(_lines(lib), _lines(cmd))
    assert report.text == (lib / "summary.txt").read_text(encoding="utf-8")
    with pytest.raises(tv.TVOFError, match="saved already"):
        report.save(tmp_path / "again")


def test_reproduce_refuses_what_it_cannot_run(tmp_path):
    with pytest.raises(tv.errors.ScenarioError, match="no such file, and not the name"):
        tv.reproduce("example9")
    with pytest.raises(tv.errors.ScenarioError, match="expected an example name"):
        tv.reproduce(3.5)

"""Notebooks and their docs agree (issue 18, item 6): read statically, no kernel.

* the ``notebooks`` extra installs JupyterLab and ipywidgets, and the docs say to install
  it before ``jupyter lab notebooks/``;
* docs/notebooks.md and the README list every notebook;
* notebook 05's sigma slider covers the delays its text discusses, and its code passes
  the poles as chosen (no perturbation hack);
* notebook 03 runs the steps of Algorithm 1 in order and reads no internals.
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _cells(path: Path, kind: str | None = None) -> list[str]:
    nb = json.loads(path.read_text(encoding="utf-8"))
    return ["".join(c["source"]) for c in nb["cells"] if kind is None or c["cell_type"] == kind]


def test_notebooks_extra_and_the_install_line():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    names = {re.split(r"[<>=\[ ;]", r, maxsplit=1)[0].lower() for r in extras["notebooks"]}
    assert {"jupyterlab", "ipywidgets", "ipykernel"} <= names
    for doc in (ROOT / "docs" / "notebooks.md", ROOT / "README.md"):
        text = doc.read_text(encoding="utf-8")
        install, run = text.find('pip install ".[notebooks]"'), text.find("jupyter lab notebooks/")
        assert 0 <= install < run, doc.name


def test_every_notebook_is_listed():
    assert len(NOTEBOOKS) == 9
    docs = (ROOT / "docs" / "notebooks.md").read_text(encoding="utf-8")
    rows = [ln for ln in docs.splitlines() if ln.startswith("| *")]
    titles = [_cells(p, "markdown")[0].splitlines()[0].lstrip("# ").strip() for p in NOTEBOOKS]
    assert len(rows) == len(NOTEBOOKS)
    for row, title in zip(rows, titles, strict=True):     # in the notebooks' order
        shown = row.split("*")[1]
        assert shown.split()[0].lower() in title.lower(), (shown, title)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for p in NOTEBOOKS:
        assert f"`notebooks/{p.name}`" in readme


def test_interactive_slider_covers_the_text_and_poles_are_passed_as_chosen():
    (nb,) = [p for p in NOTEBOOKS if p.name.startswith("05")]
    code = "\n".join(_cells(nb, "code"))
    text = "\n".join(_cells(nb, "markdown"))
    m = re.search(r"sigma=widgets\.FloatSlider\([^)]*max=([\d.]+)", code)
    assert m
    discussed = [float(v) for v in re.findall(r"\\sigma = ([\d.]+)", text)]
    assert 0.8 in discussed and float(m.group(1)) >= max(discussed)
    assert "1e-9" not in code and "poles=[pole1, pole2]" in code


def test_algorithm_steps_in_order_without_internals():
    (nb,) = [p for p in NOTEBOOKS if p.name.startswith("03")]
    steps = [int(m.group(1)) for s in _cells(nb, "markdown")
             for m in [re.match(r"## Step (\d)", s)] if m]
    assert steps == [1, 2, 3, 4, 5]
    code = "\n".join(_cells(nb, "code"))
    assert "follower_data" not in code
    # no private attribute or module (a leading underscore after a dot)
    assert not re.search(r"\.\s*_[A-Za-z]", code), re.findall(r"\.\s*_\w+", code)

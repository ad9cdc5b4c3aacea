"""Every notebook in ``notebooks/`` runs top to bottom in a fresh kernel.

The same check as ``python -m pytest --nbmake notebooks/``, but part of the normal test
run. The notebooks are committed without outputs; executing them here does not write
them back.
"""

import os
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
NAMES = [
    "01_example1.ipynb",
    "02_example2_ugv_uav.ipynb",
    "03_algorithm1_step_by_step.ipynb",
    "04_lmi_design_study.ipynb",
    "05_interactive.ipynb",
    "06_design_study.ipynb",
    "07_directed_and_output_feedback.ipynb",
    "08_exercises.ipynb",
    "09_communication.ipynb",
]


def test_every_notebook_is_listed():
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs(name, monkeypatch):
    # the kernel imports this checkout's tvof_control, not whichever copy is installed
    root = str(NOTEBOOKS.parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        p for p in (root, os.environ.get("PYTHONPATH", "")) if p))
    path = NOTEBOOKS / name
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        f"{name} is committed with outputs; clear them")
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors

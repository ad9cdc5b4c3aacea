"""The documentation site builds without a warning and shows what the code has.

The build (``python -m sphinx -W --keep-going``, notebooks rendered without executing
them: ``tests/test_notebooks.py`` executes them) runs once per session in a temporary
folder; the tests below read its output. The generated parts are checked against the
code: an API page for every public name, every CLI option, every expression function
and limit, every key the scenario loader accepts. The package and the README cite the
project's own docs, never a file outside the repository.
"""

from __future__ import annotations

import argparse
import html
import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

import tvof_docs  # noqa: E402

# Pages other engineers' work cites by name (see the package's docstrings).
PAGES = ["index", "getting_started", "examples", "notebooks", "teaching", "scenario_files",
         "cli",
         "benchmarks", "api", "theory/model", "theory/algorithm", "theory/observer",
         "theory/lmi", "theory/generalized", "theory/numerics", "theory/communication",
         "theory/typos"]


def _build(out: Path, execution: str) -> Path:
    """``sphinx -b html -W --keep-going`` of docs/ into ``out``; returns the html folder."""
    html_dir, doctrees = out / "html", out / "doctrees"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))])}
    cmd = [sys.executable, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-q",
           "-j", "2", "-d", str(doctrees), "-D", f"nb_execution_mode={execution}",
           str(DOCS), str(html_dir)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 0, (
        f"the docs build failed (exit {proc.returncode}):\n{proc.stderr[-20000:]}")
    return html_dir


@pytest.fixture(scope="session")
def site(tmp_path_factory) -> Path:
    return _build(tmp_path_factory.mktemp("docs"), "off")


@pytest.mark.slow
def test_docs_build_with_executed_notebooks(tmp_path):
    # what `python -m sphinx -b html docs docs/_build/html` does, without a cache
    html_dir = _build(tmp_path, "force")
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        page = (html_dir / "notebooks" / f"{nb.stem}.html").read_text(encoding="utf-8")
        assert "cell_output" in page, f"{nb.name} rendered without outputs"


def _text(path: Path) -> str:
    """The visible text of an HTML page (tags stripped, entities decoded)."""
    s = path.read_text(encoding="utf-8")
    if "<article" in s:
        s = s[s.index("<article"):s.rindex("</article>")]
    return html.unescape(re.sub(r"<[^>]+>", "", s))


def test_pages_exist(site):
    for page in PAGES:
        assert (site / f"{page}.html").is_file(), page
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert (site / "notebooks" / f"{nb.stem}.html").is_file(), nb.name


def test_every_public_name_has_a_page(site):
    api = tvof_docs.public_api()
    assert len(api) > 100
    for p in api:
        if p.kind == "data":  # constants are documented on their module's page
            page = (site / "api" / f"{p.home}.html").read_text(encoding="utf-8")
            assert f'id="{p.target}"' in page, p.target
        else:
            page = site / "api" / "generated" / f"{p.target}.html"
            assert page.is_file(), p.target
            assert f'id="{p.target}"' in page.read_text(encoding="utf-8"), p.target
    for m in tvof_docs.public_modules():
        assert (site / "api" / f"{m}.html").is_file(), m


def test_the_api_list_is_complete_and_deterministic():
    api = tvof_docs.public_api()
    assert api == tvof_docs.public_api()
    targets = [p.target for p in api]
    assert len(targets) == len(set(targets))
    homes = {(p.name, p.home) for p in api}
    for module, names in tvof_docs.module_exports().items():
        mod = importlib.import_module(module)
        for n in names:
            obj = getattr(mod, n)  # every __all__ entry exists
            if not isinstance(obj, type(sys)):
                assert any(nm == n for nm, _ in homes), f"{module}.{n} has no API page"
    # the top level re-exports but is home to what only it exports
    assert {p.target for p in api if p.name == "Topology"} == {"tvof_control.model.Topology"}
    assert {p.target for p in api if p.name == "__version__"} == {"tvof_control.__version__"}
    assert "tvof_control.synthesis.design" in targets
    assert "tvof_control.simulation.simulate" in targets


def _option_strings(parser: argparse.ArgumentParser) -> set[str]:
    out = set()
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            out |= set(a.choices)
            for sub in a.choices.values():
                out |= _option_strings(sub)
        else:
            out |= set(a.option_strings)
    return out


def test_cli_page_lists_every_subcommand_and_option(site):
    from tvof_control.cli import build_parser

    text = _text(site / "cli.html")
    names = _option_strings(build_parser())
    assert {"reproduce", "design", "simulate", "--out", "--quiet"} <= names
    missing = sorted(n for n in names if n not in text)
    assert not missing, f"cli.html does not list {missing}"
    for sub in ("reproduce", "design", "simulate"):
        assert f"tvof-control {sub}" in text


def test_scenario_page_lists_the_grammar_and_limits(site):
    from tvof_control.io import expressions, scenario

    text = _text(site / "scenario_files.html")
    for f in expressions.FUNCTIONS:
        assert f"{f}(u)" in text, f
    for name in [n for n in expressions.__all__ if n.startswith("MAX_")]:
        assert name in text, name
    for key in scenario.LIMITS:
        assert key in text, key
    assert "expr    := term" in text  # the grammar block of the parser's docstring


def test_scenario_page_names_every_key_the_loader_accepts():
    source = (DOCS / "scenario_files.md").read_text(encoding="utf-8")
    # the "### ..." sections of "Every key", by table path
    sections = {}
    for part in source.split("\n### ")[1:]:
        head, _, body = part.partition("\n")
        body = body.split("\n## ")[0]
        path = head.strip().strip("`").strip("[]")
        sections["" if head.startswith("Top level") else path] = body
    sections["design.lmi"] = sections.get("design", "")
    tables = tvof_docs.scenario_tables()
    assert {"", "leaders", "followers", "topologies", "switching", "delay", "formation",
            "initial", "design", "design.lmi"} <= set(tables)
    assert "edges" in tables["topologies"][0]
    missing = []
    for path, (req, opt) in tables.items():
        body = sections.get(path)
        if body is None:
            missing.append(f"the section of [{path}]")
            continue
        for key in (*req, *opt):
            forms = (f"`{key}`", f"`[{key}]`", f"`[[{key}]]`", f"`[{path}.{key}]`")
            if not any(f in body for f in forms):
                missing.append(f"{path or '<top level>'}: {key}")
            elif key in req and not any(f"{f} (req.)" in body for f in forms):
                missing.append(f"{path or '<top level>'}: {key} is required")
    assert not missing, f"docs/scenario_files.md does not document {missing}"


def test_scenario_page_example_loads_and_designs():
    from tvof_control.io import load_scenario

    source = (DOCS / "scenario_files.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", source, re.S)
    assert blocks
    for text in blocks:
        sc = load_scenario(text)
        d = sc.design()
        assert sc.problem.N == 3 and d.K1 is not None and d.certificate.feasible


def test_getting_started_code_runs():
    source = (DOCS / "getting_started.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", source, re.S)
    assert len(blocks) == 2
    ns: dict = {}
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(blocks[0], "getting_started.md", "exec"), ns)  # noqa: S102 - our docs
    import numpy as np

    assert ns["report"].ok and ns["d"].certificate.feasible
    assert np.linalg.norm(ns["sim"].tracking_error[-1]) < 1e-4
    ns2: dict = {}
    exec(compile(blocks[1], "getting_started.md", "exec"), ns2)  # noqa: S102
    assert np.linalg.norm(ns2["sim"].tracking_error[-1]) < 1e-4


_CITATION = re.compile(r"\bSPEC\b|\.\./shared|shared/SPEC")


def test_package_and_readme_cite_only_the_projects_docs():
    files = [ROOT / "README.md", *sorted(p for p in (ROOT / "tvof_control").rglob("*")
                                         if p.is_file() and p.suffix != ".pyc")]
    hits = []
    for p in files:
        for k, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines()):
            if _CITATION.search(line):
                hits.append(f"{p.relative_to(ROOT)}:{k + 1}: {line.strip()}")
    assert not hits, "cite the docs pages instead:\n" + "\n".join(hits)


def test_docs_pages_cited_by_the_package_exist():
    cited = set()
    for p in (ROOT / "tvof_control").rglob("*.py"):
        cited |= set(re.findall(r":doc:`(/[a-z_/]+)`", p.read_text(encoding="utf-8")))
        cited |= {"/" + m for m in re.findall(r"docs/([a-z_/]+)\.md",
                                              p.read_text(encoding="utf-8"))}
    for p in (ROOT / "tvof_control" / "data").glob("*.toml"):
        cited |= {"/" + m for m in re.findall(r"docs/([a-z_/]+)\.md",
                                              p.read_text(encoding="utf-8"))}
    assert "/theory/model" in cited
    missing = sorted(c for c in cited if not (DOCS / f"{c.lstrip('/')}.md").is_file())
    assert not missing, f"the package cites docs pages that do not exist: {missing}"


# Modules whose name is taken by a function re-exported under the same name in their
# package, so ``import a.b.c as x`` gives the function (the owners are told to rename).
SHADOWED: dict[str, str] = {}


@pytest.fixture(scope="module")
def import_as() -> dict[str, str]:
    """``import m as x; x.__name__`` for every public module, in one fresh interpreter."""
    mods = tvof_docs.public_modules()
    code = ("import importlib, json, sys\nout = {}\n"
            f"for m in {mods!r}:\n"
            "    exec(f'import {m} as x', globals())\n"
            "    out[m] = getattr(x, '__name__', repr(x)) if isinstance(x, type(sys)) "
            "else 'not a module: ' + repr(x)\n"
            "print(json.dumps(out))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("module", [
    pytest.param(m, marks=pytest.mark.xfail(
        strict=True, reason=f"{m} is hidden by the {SHADOWED[m]} of its package"))
    if m in SHADOWED else m for m in tvof_docs.public_modules()])
def test_public_module_imports_as_itself(module, import_as):
    # The API pages name every public module: each must import with `import a.b.c as x`.
    assert import_as[module] == module
    assert (tvof_docs.shadowed(module) is None) == (module not in SHADOWED)

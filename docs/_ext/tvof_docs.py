"""Sphinx helpers of the tvof_control documentation.

Everything a page shows that the code also knows is generated here from the code,
so the docs cannot drift from it:

* :func:`public_api` -- every public name of the package, read from the ``__all__``
  lists of its public modules, each at one canonical home; :func:`write_api_pages`
  turns it into the API pages (one page per module, one autosummary stub per name).
* ``.. tvof-generated:: NAME`` -- a directive that inserts generated reStructuredText:
  ``cli`` (every subcommand and option of ``tvof-control``, from its argparse parser),
  ``expression-functions``, ``expression-constants``, ``expression-limits``,
  ``expression-grammar`` (from :mod:`tvof_control.io.expressions`) and
  ``scenario-limits`` (from :mod:`tvof_control.io.scenario`).
* :func:`sync_notebooks` -- copies ``notebooks/*.ipynb`` into the source tree.

The test suite imports this module too (``tests/test_docs.py``).
"""

from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import io
import os
import pkgutil
import re
import shutil
import tokenize
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PACKAGE = "tvof_control"

# Reading order of the API pages: the stages of the method. Modules not listed come
# after these, alphabetically; a submodule follows its parent.
STAGES = (
    "tvof_control",
    "tvof_control.model",
    "tvof_control.synthesis",
    "tvof_control.lmi",
    "tvof_control.spectral",
    "tvof_control.analysis",
    "tvof_control.examples",
    "tvof_control.simulation",
    "tvof_control.plotting",
    "tvof_control.io",
    "tvof_control.errors",
)


# --------------------------------------------------------------------------- public API


def public_modules() -> list[str]:
    """Every public module of the package, sorted: no component starts with ``_``."""
    pkg = importlib.import_module(PACKAGE)
    names = [PACKAGE]
    for info in pkgutil.walk_packages(pkg.__path__, PACKAGE + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return sorted(names)


def _stage_key(module: str) -> tuple[int, str]:
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        head = ".".join(parts[:k])
        if head in STAGES:
            return STAGES.index(head), module
    return len(STAGES), module


@dataclass(frozen=True)
class PublicName:
    """A public name at its canonical home.

    Attributes
    ----------
    home : str
        The module whose page documents it.
    name : str
        Its name there; ``f"{home}.{name}"`` is the documented target.
    kind : str
        ``"class"``, ``"exception"``, ``"function"`` or ``"data"``.
    exported_by : tuple of str
        Every public module whose ``__all__`` lists it.
    """

    home: str
    name: str
    kind: str
    exported_by: tuple[str, ...]

    @property
    def target(self) -> str:
        return f"{self.home}.{self.name}"


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


# Old import paths kept as thin re-export packages (issue 19): they document nothing
# themselves; their names live at the new homes.
OLD_PATHS = ("tvof_control.network_lmi", "tvof_control.bracket", "tvof_control.certificate")


def _home(candidates: list[str], obj: Any) -> str:
    """Shallowest exporting module below the top level (the top level only re-exports),
    preferring the one that defines the object, then alphabetical order; an old import
    path (:data:`OLD_PATHS`) only when nothing else exports the name."""
    below = [m for m in candidates if m != PACKAGE] or candidates
    below = [m for m in below if m not in OLD_PATHS] or below
    defined_in = getattr(obj, "__module__", "") or ""

    def key(m: str) -> tuple[int, int, str]:
        inside = defined_in == m or defined_in.startswith(m + ".")
        return m.count("."), 0 if inside else 1, m

    return min(below, key=key)


def module_exports() -> dict[str, list[str]]:
    """``__all__`` of every public module (modules without one export nothing)."""
    out: dict[str, list[str]] = {}
    for m in public_modules():
        mod = importlib.import_module(m)
        out[m] = [str(n) for n in getattr(mod, "__all__", [])]
    return out


def lazy_exports() -> list[str]:
    """Names the top-level package resolves on first use (``tvof_control.simulate`` ...)."""
    pkg = importlib.import_module(PACKAGE)
    return sorted(getattr(pkg, "_LAZY", {}))


def public_api() -> list[PublicName]:
    """Every object named in a public ``__all__``, once, at its canonical home.

    Submodules listed in an ``__all__`` (``tvof_control.errors`` ...) are not names
    here: they have module pages of their own. Deterministic: sorted by reading order.
    """
    found: dict[tuple[str, int], tuple[Any, list[str]]] = {}
    for m, names in module_exports().items():
        mod = importlib.import_module(m)
        for n in names:
            obj = getattr(mod, n)
            if inspect.ismodule(obj):
                continue
            found.setdefault((n, id(obj)), (obj, []))[1].append(m)
    out = []
    for (n, _), (obj, mods) in found.items():
        out.append(PublicName(_home(mods, obj), n, _kind(obj), tuple(sorted(mods))))
    return sorted(out, key=lambda p: (*_stage_key(p.home), p.name))


def shadowed(module: str) -> str | None:
    """What hides ``module`` behind its package's attribute of the same name, if anything.

    ``import a.b.c as x`` binds ``x = a.b.c`` by attribute access, so when package
    ``a.b`` has an attribute ``c`` that is not the submodule (a function re-exported
    under the module's name), the import-as gives that attribute.
    """
    if "." not in module:
        return None
    parent, _, last = module.rpartition(".")
    mod = importlib.import_module(module)
    attr = getattr(importlib.import_module(parent), last, mod)
    if attr is mod:
        return None
    return "function" if callable(attr) else type(attr).__name__


def _targets(api: list[PublicName]) -> dict[tuple[str, int], str]:
    """``(name, id(object)) -> documented target`` for every public name."""
    out = {}
    for p in api:
        obj = getattr(importlib.import_module(p.home), p.name)
        out[(p.name, id(obj))] = p.target
    return out


def _summary(obj: Any) -> str:
    """First sentence of a docstring, for tables."""
    if not (inspect.isclass(obj) or callable(obj) or inspect.ismodule(obj)):
        # data (a dict of metrics, a constant): its docstring is its type's, not its own
        return f"a constant ({type(obj).__name__}; see its home page)"
    doc = inspect.getdoc(obj) or ""
    para = doc.strip().split("\n\n")[0].replace("\n", " ").strip()
    return escape_bars([para])[0]


def _module_page(module: str, api: list[PublicName], exports: list[str]) -> str:
    mod = importlib.import_module(module)
    here = [p for p in api if p.home == module]
    targets = _targets(api)
    lines = [f".. _api-{module}:", "", module, "=" * len(module), ""]
    hidden_by = shadowed(module)
    if hidden_by:
        lines += [".. warning::", "",
                  f"   The name ``{module}`` is taken by the {hidden_by} of the same name in "
                  f"its package, so ``import {module} as m`` gives the {hidden_by}, not "
                  f"this module (``importlib.import_module(\"{module}\")`` gives the module).",
                  "", f".. automodule:: {module}", "   :no-members:", "   :no-index:", ""]
    else:
        lines += [f".. automodule:: {module}", "   :no-members:", ""]
    objs = [p for p in here if p.kind != "data"]
    data = [p for p in here if p.kind == "data"]
    if here:
        lines += [".. currentmodule:: " + module, ""]
    if objs:
        lines += [".. autosummary::", "   :toctree: generated", ""]
        lines += [f"   {p.name}" for p in objs]
        lines.append("")
    if data:
        title = "Constants"
        comments = _attr_docs(module)
        lines += [title, "-" * len(title), ""]
        for p in data:
            value = repr(getattr(mod, p.name))
            lines += [f".. py:data:: {p.name}", f"   :value: {value}", ""]
            if comments.get(p.name):
                lines += ["   " + escape_bars([comments[p.name]])[0], ""]
    names = list(exports)
    if module == PACKAGE:  # the lazily imported names are public too
        names += [n for n in lazy_exports() if n not in names]
    elsewhere = []
    for n in names:
        obj = getattr(mod, n)
        if inspect.ismodule(obj):
            elsewhere.append((n, obj.__name__, "mod", _summary(obj)))
        elif not any(p.name == n for p in here):
            target = targets.get((n, id(obj)))
            if target is None:
                raise ValueError(f"docs: {module}.{n} is public but no public module's "
                                 "__all__ lists it")
            elsewhere.append((n, target, "obj", _summary(obj)))
    if elsewhere:
        title = ("Also available here (documented at their home)" if here else
                 "Names of this module (documented at their home)")
        lines += [title, "-" * len(title), "", ".. list-table::", "   :widths: 35 65", ""]
        for n, target, role, summ in sorted(elsewhere):
            lines += [f"   * - :py:{role}:`{n} <{target}>`", f"     - {summ or ' '}"]
        lines.append("")
    return "\n".join(lines) + "\n"


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def write_api_pages(srcdir: Path) -> list[str]:
    """Write ``api/<module>.rst`` for every public module and ``api/_toc.md``.

    Files are rewritten only when their content changes (so incremental builds stay
    incremental); pages of modules that no longer exist are removed. Returns the
    module names in reading order.
    """
    api = public_api()
    exports = module_exports()
    modules = sorted(exports, key=_stage_key)
    outdir = srcdir / "api"
    outdir.mkdir(exist_ok=True)
    keep = set()
    for m in modules:
        path = outdir / f"{m}.rst"
        _write_if_changed(path, _module_page(m, api, exports[m]))
        keep.add(path.name)
    for old in outdir.glob("*.rst"):
        if old.name not in keep:
            old.unlink()
    gen = outdir / "generated"
    if gen.is_dir():  # stubs of names that are no longer public
        targets = {f"{p.target}.rst" for p in api if p.kind != "data"}
        for old in gen.glob("*.rst"):
            if old.name not in targets:
                old.unlink()
    toc = ["```{toctree}", ":maxdepth: 1", ""] + [f"api/{m}" for m in modules] + ["```", ""]
    _write_if_changed(outdir / "_toc.md", "\n".join(toc))
    return modules


# --------------------------------------------------------------------------- notebooks


def sync_notebooks(root: Path, srcdir: Path) -> list[str]:
    """Copy ``root/notebooks/*.ipynb`` to ``srcdir/notebooks`` (only what changed)."""
    src, dst = root / "notebooks", srcdir / "notebooks"
    dst.mkdir(exist_ok=True)
    names = sorted(p.name for p in src.glob("*.ipynb"))
    for n in names:
        a, b = src / n, dst / n
        if not b.exists() or a.read_bytes() != b.read_bytes():
            shutil.copy2(a, b)
    for old in dst.glob("*.ipynb"):
        if old.name not in names:
            old.unlink()
    return names


# --------------------------------------------------------------------------- generated text


def _rst_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`").replace("|", "\\|")


def _cli_actions(parser: argparse.ArgumentParser, prog: str, level: int) -> list[str]:
    marks = "=-~^\""
    fmt = parser._get_formatter()
    lines: list[str] = []
    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    # -h/--help is shown once, for the command itself
    args = [a for a in parser._actions if not isinstance(a, argparse._SubParsersAction)
            and (level == 1 or not isinstance(a, argparse._HelpAction))]
    lines += ["::", "", "    " + parser.format_usage().strip().replace("\n", "\n    "), ""]
    if parser.description:
        lines += [_rst_escape(parser.description), ""]
    if args:
        for a in args:
            inv = fmt._format_action_invocation(a)
            if not a.option_strings:  # positional: show the choices too
                metavar = a.metavar or a.dest
                inv = metavar if a.choices is None else (
                    f"{metavar} ({' | '.join(map(str, a.choices))})")
            lines.append(f"``{inv}``")
            text = fmt._expand_help(a) if a.help else ""
            extra = []
            if a.option_strings and a.required:
                extra.append("required")
            if (a.option_strings and a.default not in (None, False, argparse.SUPPRESS)
                    and "default" not in text):
                extra.append(f"default: ``{a.default}``")
            if a.choices is not None and a.option_strings:
                extra.append("one of " + ", ".join(f"``{c}``" for c in a.choices))
            body = _rst_escape(text) + (f" ({'; '.join(extra)})" if extra else "")
            lines += [f"    {body.strip() or ' '}", ""]
    for sp in subparsers:
        helps = {c.dest: c.help for c in sp._choices_actions}
        for name, sub in sp.choices.items():
            title = f"{prog} {name}"
            lines += [f".. _cli-{title.replace(' ', '-')}:", "", title,
                      marks[level] * len(title), ""]
            if helps.get(name):
                lines += [_rst_escape(helps[name][0].upper() + helps[name][1:]) + ".", ""]
            lines += _cli_actions(sub, title, level + 1)
    return lines


def gen_cli() -> str:
    """Every subcommand and option of ``tvof-control``, from its argparse parser."""
    from tvof_control.app.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "88"  # usage lines wrapped the same way on every machine
    try:
        parser = build_parser()
        return "\n".join(_cli_actions(parser, parser.prog, 1)) + "\n"
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


_FUNCTION_MEANING = {
    "sin": ("sine", "cos(u) u'"),
    "cos": ("cosine", "-sin(u) u'"),
    "tan": ("tangent", "u' / cos(u)**2"),
    "exp": ("exponential", "exp(u) u'"),
    "sqrt": ("square root (u >= 0 on the probe interval)", "u' / (2 sqrt(u))"),
    "abs": ("absolute value", "sign(u) u'"),
    "log": ("natural logarithm (u > 0 on the probe interval)", "u' / u"),
}


def gen_expression_functions() -> str:
    """Table of the whitelisted functions (``FUNCTIONS``) with their derivative rules."""
    from tvof_control.io import expressions as ex

    rows = []
    for f in ex.FUNCTIONS:
        if f not in _FUNCTION_MEANING:
            raise ValueError(f"docs: function {f!r} of tvof_control.io.expressions.FUNCTIONS "
                             "has no description in docs/_ext/tvof_docs.py _FUNCTION_MEANING")
        meaning, rule = _FUNCTION_MEANING[f]
        rows += [f"   * - ``{f}(u)``", f"     - {meaning}", f"     - ``{rule}``"]
    return "\n".join([".. list-table::", "   :header-rows: 1", "   :widths: 20 45 35", "",
                      "   * - function", "     - meaning", "     - exact derivative d/dt",
                      *rows]) + "\n"


def gen_expression_constants() -> str:
    """Table of the named constants of the grammar."""
    from tvof_control.io import expressions as ex

    rows = []
    for name, value in ex._CONSTANTS.items():
        rows += [f"   * - ``{name}``", f"     - ``{value!r}``"]
    return "\n".join([".. list-table::", "   :header-rows: 1", "   :widths: 20 80", "",
                      "   * - name", "     - value", *rows]) + "\n"


def _attr_docs(module: str) -> dict[str, str]:
    from sphinx.pycode import ModuleAnalyzer

    docs = ModuleAnalyzer.for_module(module).find_attr_docs()
    return {name: " ".join(lines).strip() for (_, name), lines in docs.items()}


def gen_expression_limits() -> str:
    """The ``MAX_*`` limits of the expression parser, with their ``#:`` comments."""
    from tvof_control.io import expressions as ex

    docs = _attr_docs("tvof_control.io.expressions")
    names = [n for n in ex.__all__ if n.startswith("MAX_")]
    rows = []
    for n in names:
        v = getattr(ex, n)
        shown = f"{v:g}" if isinstance(v, float) else repr(v)
        rows += [f"   * - ``{n}``", f"     - ``{shown}``", f"     - {docs.get(n, '')}"]
    return "\n".join([".. list-table::", "   :header-rows: 1", "   :widths: 25 20 55", "",
                      "   * - limit", "     - value", "     - meaning", *rows]) + "\n"


def gen_expression_grammar() -> str:
    """The grammar block of :mod:`tvof_control.io.expressions`' docstring, verbatim."""
    from tvof_control.io import expressions as ex

    doc = inspect.getdoc(ex) or ""
    lines = doc.splitlines()
    start = next((k for k, ln in enumerate(lines) if ln.startswith("Grammar")), None)
    if start is None or not lines[start].rstrip().endswith("::"):
        raise ValueError("docs: tvof_control.io.expressions' docstring has no 'Grammar ...::' "
                         "block")
    block = []
    for ln in lines[start + 1:]:
        if ln.strip() and not ln.startswith(" "):
            break
        block.append(ln)
    while block and not block[-1].strip():
        block.pop()
    return "\n".join(["::", *block, ""]) + "\n"


def _dict_comments(module: str, name: str) -> dict[str, str]:
    """Trailing ``# comments`` of the entries of a dict literal ``name = {...}``."""
    path = Path(importlib.import_module(module).__file__ or "")
    src = path.read_text(encoding="utf-8")
    tree = ast.parse(src)
    node = next(n for n in ast.walk(tree)
                if isinstance(n, (ast.Assign, ast.AnnAssign))
                and any(isinstance(t, ast.Name) and t.id == name
                        for t in (n.targets if isinstance(n, ast.Assign) else [n.target])))
    comments: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    out: dict[str, str] = {}
    assert isinstance(node.value, ast.Dict)
    for k in node.value.keys:
        if isinstance(k, ast.Constant):
            out[str(k.value)] = comments.get(k.lineno, "")
    return out


_LIMIT_MEANING = {
    "file_chars": "characters of TOML text",
    "matrix_dim": "rows or columns of any matrix",
    "agents": "followers (after ``copies``) or leaders",
    "topologies": "entries of ``[[topologies]]``",
    "intervals": "switching intervals up to ``t_final``",
    "edges": "edges of one topology",
    "t_final": "horizon, in seconds",
    "name_chars": "characters of a name",
    "text_chars": "characters of ``description`` and other strings",
}


def gen_scenario_limits() -> str:
    """The size limits ``LIMITS`` of :mod:`tvof_control.io.scenario` (defined in
    :mod:`tvof_control.io.scenario_fields`)."""
    from tvof_control.io import scenario as sc

    comments = _dict_comments("tvof_control.io.scenario_fields", "LIMITS")
    rows = []
    for k, v in sc.LIMITS.items():
        meaning = _LIMIT_MEANING.get(k) or _rst_escape(comments.get(k, ""))
        if not meaning:
            raise ValueError(f"docs: LIMITS[{k!r}] of tvof_control.io.scenario has no comment "
                             "and no description in docs/_ext/tvof_docs.py _LIMIT_MEANING")
        shown = f"{v:g}" if isinstance(v, float) else str(v)
        rows += [f"   * - ``{k}``", f"     - {shown}", f"     - {meaning}"]
    return "\n".join([".. list-table::", "   :header-rows: 1", "   :widths: 20 20 60", "",
                      "   * - limit", "     - value", "     - what it bounds", *rows]) + "\n"


GENERATORS: dict[str, Callable[[], str]] = {
    "cli": gen_cli,
    "expression-functions": gen_expression_functions,
    "expression-constants": gen_expression_constants,
    "expression-limits": gen_expression_limits,
    "expression-grammar": gen_expression_grammar,
    "scenario-limits": gen_scenario_limits,
}


# --------------------------------------------------------------------------- scenario keys


def scenario_tables() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """``{table path: (required keys, optional keys)}`` as the loader validates them.

    Read from the ``_table(value, path, required, optional)`` calls of
    :mod:`tvof_control.io.scenario` (literal tuples or module constants), so a test can
    check that ``docs/scenario_files.md`` names every key the loader accepts.
    """
    mod = importlib.import_module("tvof_control.io.scenario")
    tree = ast.parse(Path(mod.__file__ or "").read_text(encoding="utf-8"))

    def value(node: ast.AST) -> Any:
        if isinstance(node, ast.Name):
            return getattr(mod, node.id)
        return ast.literal_eval(node)

    def path_of(node: ast.AST) -> str:
        if isinstance(node, ast.Constant):
            return str(node.value)
        if isinstance(node, ast.JoinedStr):  # f"followers[{g}]" -> "followers"
            text = "".join(v.value if isinstance(v, ast.Constant) else "\0"
                           for v in node.values)
            return text.split("\0")[0].rstrip("[")
        if isinstance(node, ast.Name):
            return node.id
        raise ValueError(ast.dump(node))

    out: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    fstring_paths: dict[str, str] = {}
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef):
            continue
        for node in ast.walk(fn):  # path = f"..." assignments in this function
            if (isinstance(node, ast.Assign) and len(node.targets) == 1
                    and isinstance(node.targets[0], ast.Name) and node.targets[0].id == "path"):
                fstring_paths[fn.name] = path_of(node.value)
        for node in ast.walk(fn):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "_table" and len(node.args) >= 2):
                p = path_of(node.args[1])
                if p == "path":  # the function's own `path = f"..."`
                    p = fstring_paths.get(fn.name, f"<path of {fn.name}>")
                req = tuple(value(node.args[2])) if len(node.args) > 2 else ()
                opt = tuple(value(node.args[3])) if len(node.args) > 3 else ()
                out[p] = (req, opt)
    return out


# --------------------------------------------------------------------------- docstrings

_INLINE = re.compile(r"(``.+?``|:[a-zA-Z:_-]+:`[^`]*`|`[^`]*`_{0,2})")


def escape_bars(lines: list[str]) -> list[str]:
    """Escape ``|`` in running text, where the docstrings use it for norms and absolute
    values (``|tau'(t)| <= delta``) and reStructuredText would read a substitution.

    Literal blocks (after ``::``), directive bodies, doctest blocks, grid tables and
    inline literals or roles are left alone.
    """
    out: list[str] = []
    block_indent: int | None = None   # inside a literal block / directive body
    in_doctest = in_grid = False
    for ln in lines:
        stripped = ln.strip()
        indent = len(ln) - len(ln.lstrip())
        if block_indent is not None:
            if not stripped or indent > block_indent:
                out.append(ln)
                continue
            block_indent = None
        if not stripped:
            in_doctest = in_grid = False
            out.append(ln)
            continue
        if stripped.startswith(">>>") or in_doctest:
            in_doctest = True
            out.append(ln)
            continue
        if stripped.startswith(("+-", "+=")) or in_grid:
            in_grid = True
            out.append(ln)
            continue
        if stripped.endswith("::") or stripped.startswith(".. "):
            block_indent = indent
            if stripped.startswith(".. ") and not stripped.endswith("::"):
                out.append(ln)  # a one-line directive or comment: its body follows, indented
                continue
        parts = _INLINE.split(ln)
        out.append("".join(p if k % 2 else p.replace("|", "\\|") for k, p in enumerate(parts)))
    return out


def _process_docstring(app: Any, what: str, name: str, obj: Any, options: Any,
                       lines: list[str]) -> None:
    lines[:] = escape_bars(lines)


# --------------------------------------------------------------------------- Sphinx glue


def setup(app: Any) -> dict[str, Any]:
    from docutils.parsers.rst import Directive
    from docutils.statemachine import StringList
    from sphinx.directives.other import TocTree
    from sphinx.util.nodes import nested_parse_with_titles

    class Generated(Directive):
        """``.. tvof-generated:: NAME``: insert the text of ``GENERATORS[NAME]``."""

        required_arguments = 1
        has_content = False

        def run(self) -> list[Any]:
            name = self.arguments[0]
            if name not in GENERATORS:
                raise self.error(f"unknown generator {name!r}; known: {sorted(GENERATORS)}")
            try:
                text = GENERATORS[name]()
            except Exception as exc:  # noqa: BLE001 - report as a directive error
                raise self.error(f"tvof-generated {name}: {type(exc).__name__}: {exc}") from exc
            from docutils import nodes

            node = nodes.section() if name == "cli" else nodes.container()
            nested_parse_with_titles(self.state, StringList(text.splitlines(), source=name),
                                     node)
            return node.children

    class ToctreeIfPresent(Directive):
        """A toctree whose entries marked ``(if present)`` are kept only when the page exists.

        For pages other branches contribute (``studies``, ``theory/network``): the site
        builds without them and links them as soon as they are there.
        """

        has_content = True
        option_spec = TocTree.option_spec

        def run(self) -> list[Any]:
            env = self.state.document.settings.env
            here = env.docname.rpartition("/")[0]
            entries = []
            for line in self.content:
                entry = line.strip()
                if entry.endswith("(if present)"):
                    entry = entry[: -len("(if present)")].strip()
                    full = entry.lstrip("/") if entry.startswith("/") or not here else \
                        f"{here}/{entry}"
                    if full not in env.found_docs:
                        continue
                if entry:
                    entries.append(entry)
            toc = TocTree("toctree", [], dict(self.options), StringList(entries), self.lineno,
                          self.content_offset, self.block_text, self.state, self.state_machine)
            return toc.run()

    app.add_directive("tvof-generated", Generated)
    app.add_directive("tvof-toctree", ToctreeIfPresent)
    # after numpydoc (priority 500), on the reStructuredText it produced
    app.connect("autodoc-process-docstring", _process_docstring, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}

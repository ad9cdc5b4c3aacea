"""Canonical JSON of a study definition, its hash, and the identity of functions.

A study is identified by a SHA-256 hash of the canonical JSON of its
definition (sorted keys, no spaces, floats as ``repr``). Functions in the
definition (the ``build`` function, callable metrics, samplers) are identified
by their qualified name and a hash of their source text (see
:func:`callable_identity`), so editing a build function invalidates its
stores, and renaming a variable in a notebook cell does too.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
from collections.abc import Mapping
from typing import Any

from ..io.files import describe_path
from ..utils.jsonio import MAX_DEPTH, refusal
from ..utils.jsonio import jsonable as json_data
from .errors import StudyError

__all__ = ["callable_identity", "canonical_json", "definition_hash", "jsonable"]


# The study definition's wording of the refusals of tvof_control.utils.jsonio.jsonable.
_refuse = refusal(StudyError, {
    "key": "{where}: mapping keys must be strings, got {value!r}",
    "circular": "{where} contains itself (a circular reference); a study definition must be "
                "data",
    "deep": lambda where, value: (f"{describe_path(where)} is nested more than {MAX_DEPTH} "
                                  "lists or dicts deep; a study definition must be data"),
    "big integer": "{where}: an integer of more than 4200 digits cannot be written as JSON; "
                   "a study definition must be data",
    "other": "{where}: {kind} {value!r:.60} is not plain data (numbers, strings, booleans, "
             "lists, dicts); a study definition must be data",
})


def _identity(v: Any, where: str) -> Any:
    if callable(v):
        return callable_identity(v)
    raise _refuse("other", where, v)


def jsonable(v: Any, what: str = "value") -> Any:
    """``v`` as plain JSON data (numpy scalars and arrays become numbers and lists).

    Non-finite floats become the strings ``"nan"``, ``"inf"``, ``"-inf"``; complex
    numbers ``{"complex": [re, im]}``; functions their :func:`callable_identity`;
    anything else that is not numbers, strings, booleans, None, lists or
    string-keyed mappings is refused (the definition must be data).
    (:func:`tvof_control.utils.jsonio.jsonable` with the study's rules and wording.)
    """
    return json_data(v, what, _refuse, nonfinite="string", complex_as="tagged", dtypes=None,
                     mappings=(Mapping,), sequences=(list, tuple, range), paths=False,
                     other=_identity, index=lambda where, k: where,
                     key=lambda where, k: f"{where}.{k}")


def canonical_json(definition: Any) -> str:
    """The canonical JSON text: sorted keys, no whitespace, ASCII only."""
    return json.dumps(jsonable(definition, "definition"), sort_keys=True,
                      separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def definition_hash(definition: Any) -> str:
    """SHA-256 (hex) of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(definition).encode("ascii")).hexdigest()


def _source_hash(fn: Any) -> str:
    try:
        src = inspect.getsource(fn)
    except (OSError, TypeError):
        code = getattr(fn, "__code__", None)
        if code is None:
            src = repr(fn)
        else:  # no source (e.g. defined in an interactive session): the byte code and constants
            src = code.co_code.hex() + repr(code.co_consts) + repr(code.co_names)
    return hashlib.sha256(src.encode("utf-8", "surrogatepass")).hexdigest()


def callable_identity(fn: Any) -> dict[str, Any]:
    """How a function enters a study definition.

    * an object with a ``study_identity()`` method (e.g. a
      :class:`~tvof_control.studies.ScenarioFile` builder or a sampler):
      what that method returns;
    * a ``functools.partial``: the identity of its function and its arguments;
    * any other callable: ``{"callable": "module.qualname", "source_sha256": ...}``
      (a bound method or a callable instance also records its class).
    """
    ident = getattr(fn, "study_identity", None)
    if callable(ident) and not isinstance(fn, type):
        return jsonable(ident(), "study_identity()")
    if isinstance(fn, functools.partial):
        return {"partial": callable_identity(fn.func), "args": jsonable(list(fn.args), "args"),
                "keywords": jsonable(dict(fn.keywords), "keywords")}
    if not callable(fn):
        raise StudyError(f"expected a callable, got {type(fn).__name__}")
    target = fn
    if not (inspect.isfunction(fn) or inspect.ismethod(fn) or inspect.isbuiltin(fn)):
        target = type(fn)                     # a callable instance: its class
    mod = getattr(target, "__module__", None) or "?"
    qual = getattr(target, "__qualname__", None) or getattr(target, "__name__", repr(target))
    return {"callable": f"{mod}.{qual}", "source_sha256": _source_hash(
        target.__func__ if inspect.ismethod(target) else target)}

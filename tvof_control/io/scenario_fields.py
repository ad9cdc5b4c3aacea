"""The field validators of the scenario reader: every value of a scenario file is read
through these, which name the field's path (``followers[1].A[0][2]``) and say what is
accepted; the size limits that keep a hostile file from exhausting memory or time."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import ScenarioError, TVOFError
from ..utils.validate import real_number

__all__ = ["LIMITS"]

#: Size limits that keep a hostile file from exhausting memory or time.
LIMITS: dict[str, float] = {
    "file_chars": 1_000_000,    # characters of TOML text
    "matrix_dim": 200,          # rows or columns of any matrix
    "agents": 1000,             # followers (after copies) or leaders
    "topologies": 1000,
    "intervals": 100_000,       # switching intervals
    "edges": 100_000,
    "t_final": 1e5,             # s
    "t_final_min": 1e-3,        # s: a shorter horizon is refused
    "magnitude": 1e15,          # largest |number| anywhere in the file (as MAX_LITERAL)
    "name_chars": 200,
    "text_chars": 10_000,       # description and other strings
}


def _fail(path: str, message: str) -> ScenarioError:
    return ScenarioError(f"{path}: {message}" if path else message)


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return f"a {type(v).__name__}"


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _table(value: Any, path: str, required: Sequence[str] = (),
           optional: Sequence[str] = ()) -> dict[str, Any]:
    """Check that ``value`` is a table with exactly the allowed keys."""
    if not isinstance(value, dict):
        raise _fail(path or "scenario", f"expected a table, got {_kind(value)}")
    allowed = (*required, *optional)
    for key in value:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else (
                f" (allowed: {', '.join(allowed)})")
            raise _fail(_join(path, str(key)) if path else str(key),
                        f"unknown key {str(key)[:40]!r}{hint}")
    for key in required:
        if key not in value:
            raise _fail(_join(path, key), "missing required field")
    return value


def _show_int(v: int) -> str:
    text = str(v)
    return text if len(text) <= 30 else f"{text[:12]}...{text[-6:]} ({len(text)} digits)"


def _too_large(v: Any, x: float) -> str:
    shown = _show_int(v) if isinstance(v, int) else f"{x:g}"
    return f"number {shown} is too large (magnitude at most {LIMITS['magnitude']:g})"


# The scenario's wording of real_number's checks (the message follows "path: ").
_REAL_MESSAGES = {
    "type": lambda v, x: f"expected a number, got {_kind(v)}",
    "finite": lambda v, x: f"expected a finite number, got {x!r}",
    "magnitude": _too_large,
    "positive": lambda v, x: f"expected a positive number, got {x:g}",
    "nonnegative": lambda v, x: f"expected a number >= 0, got {x:g}",
}


def _real(v: Any, path: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    return real_number(v, path, error=lambda m: _fail(path, m), accept=(int, float),
                       positive=positive, nonnegative=nonnegative,
                       magnitude=LIMITS["magnitude"], messages=_REAL_MESSAGES)


def _int(v: Any, path: str, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(path, f"expected an integer, got {_kind(v)}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        lo_s = "" if lo is None else str(lo)
        hi_s = "" if hi is None else str(hi)
        raise _fail(path, f"expected an integer in [{lo_s}, {hi_s}], got {_show_int(v)}")
    return v


def _bool(v: Any, path: str) -> bool:
    if not isinstance(v, bool):
        raise _fail(path, f"expected true or false, got {_kind(v)}")
    return v


def _system_name(v: Any, path: str) -> str:
    """A name python-control accepts for a system (no '.': it separates signal names)."""
    name = _string(v, path)
    if "." in name:
        raise _fail(path, f"{name[:40]!r} is not a valid system name: python-control does not "
                    "allow '.' in names (use '_' or '-')")
    return name


def _string(v: Any, path: str, limit: float = LIMITS["name_chars"]) -> str:
    if not isinstance(v, str):
        raise _fail(path, f"expected a string, got {_kind(v)}")
    if len(v) > limit:
        raise _fail(path, f"string too long ({len(v)} characters, at most {int(limit)})")
    return v


def _list(v: Any, path: str, length: int | None = None, limit: float | None = None) -> list[Any]:
    if not isinstance(v, list):
        raise _fail(path, f"expected an array, got {_kind(v)}")
    if length is not None and len(v) != length:
        raise _fail(path, f"expected {length} entries, got {len(v)}")
    if limit is not None and len(v) > limit:
        raise _fail(path, f"too many entries ({len(v)}, at most {int(limit)})")
    return v


def _vector(v: Any, path: str, length: int | None = None) -> np.ndarray:
    vals = _list(v, path, limit=LIMITS["matrix_dim"])
    if length is not None and len(vals) != length:
        raise _fail(path, f"expected a vector of length {length}, got length {len(vals)}")
    if not vals:
        raise _fail(path, "expected a non-empty vector")
    return np.array([_real(x, _join(path, k)) for k, x in enumerate(vals)])


def _dim(d: int | None, name: str) -> str:
    return str(d) if d is not None else name


def _matrix(v: Any, path: str, rows: int | None = None, cols: int | None = None, *,
            names: tuple[str, str] = ("r", "c"), note: str = "",
            max_rows: str = "matrix_dim") -> np.ndarray:
    """A rectangular, finite, real matrix given as an array of rows (at most
    ``LIMITS[max_rows]`` of them: one per agent for initial states)."""
    want = f"{_dim(rows, names[0])} x {_dim(cols, names[1])} matrix{note}"
    if not isinstance(v, list) or not v or not all(isinstance(r, list) for r in v):
        raise _fail(path, f"expected a {want} (an array of rows), got {_kind(v)}"
                    + ("" if not isinstance(v, list) else
                       " that is empty" if not v else " whose rows are not arrays"))
    if len(v) > LIMITS[max_rows]:
        raise _fail(path, f"too many rows ({len(v)}, at most {int(LIMITS[max_rows])})")
    widths = {len(r) for r in v}
    if len(widths) != 1:
        raise _fail(path, f"rows of different lengths {sorted(widths)}; expected a {want}")
    c = widths.pop()
    if c == 0 or c > LIMITS["matrix_dim"]:
        raise _fail(path, f"expected a {want}, got {len(v)} x {c}")
    if (rows is not None and len(v) != rows) or (cols is not None and c != cols):
        raise _fail(path, f"expected {want}, got {len(v)} x {c}")
    return np.array([[_real(x, f"{path}[{i}][{j}]") for j, x in enumerate(r)]
                     for i, r in enumerate(v)])


def _wrap(path: str, fn: Callable[[], Any]) -> Any:
    """Run ``fn`` and prefix any toolbox error with the field path."""
    try:
        return fn()
    except ScenarioError:
        raise
    except TVOFError as exc:
        raise _fail(path, str(exc)) from exc

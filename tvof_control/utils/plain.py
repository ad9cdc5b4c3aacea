"""Plain-text pieces of the reports: numbers, wrapped lines and matrices for people.

Used by the text rendering of a Design (:mod:`tvof_control.synthesis.display`) and by the
run summaries of :mod:`tvof_control.app` (``summary.txt``), so both print numbers and
matrices the same way.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import numpy as np

__all__ = ["WIDTH", "num", "nums", "wrap", "matrix_lines"]

#: Width of a line of the text reports.
WIDTH = 100


def num(x: Any, digits: int = 4) -> str:
    """A number for people: ``0.2712``, ``-1+2j``, ``inf``; tiny round-off as 0.

    Examples
    --------
    >>> num(0.27118), num(complex(-1, 2)), num(float("inf")), num(0.0)
    ('0.2712', '-1+2j', 'inf', '0')
    """
    z = complex(x)
    if z.imag != 0:
        re_, im = num(z.real, digits), num(abs(z.imag), digits)
        return f"{re_}{'-' if z.imag < 0 else '+'}{im}j"
    v = float(z.real)
    if not math.isfinite(v):
        return str(v)
    return "0" if v == 0 else f"{v:.{digits}g}"


def nums(values: Any, digits: int = 4, cap: int = 12) -> str:
    """Numbers joined by commas, at most ``cap`` of them, then how many more.

    Examples
    --------
    >>> nums(range(15), cap=3)
    '0, 1, 2, ... (12 more)'
    """
    vals = list(np.ravel(np.asarray(values)))
    text = ", ".join(num(v, digits) for v in vals[:cap])
    return text + (f", ... ({len(vals) - cap} more)" if len(vals) > cap else "")


def wrap(text: str, indent: str = "  ", more: str | None = None) -> list[str]:
    """``text`` in lines of at most :data:`WIDTH` characters.

    Examples
    --------
    >>> wrap("a b", "  ")
    ['  a b']
    """
    more = indent + "  " if more is None else more
    return textwrap.wrap(text, WIDTH, initial_indent=indent, subsequent_indent=more,
                         break_on_hyphens=False) or [indent.rstrip()]


def matrix_lines(name: str, a: Any, indent: str = "    ",
                 elsewhere: str = "summary.json") -> list[str]:
    """``name =`` and the rows of a matrix, aligned; too wide: its shape only.

    Examples
    --------
    >>> matrix_lines("K", [[1.0, -0.5], [0.0, 2.0]])
    ['    K =', '         1  -0.5', '         0     2']
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    big = float(np.abs(a).max(initial=0.0)) if a.size else 0.0
    a = np.where(np.abs(a) <= 1e-12 * max(1.0, big), 0.0, a)
    cells = [[num(v) for v in row] for row in a]
    w = max((len(c) for row in cells for c in row), default=1)
    rows = [indent + "  " + "  ".join(c.rjust(w) for c in row) for row in cells]
    if a.shape[0] > 12 or any(len(r) > WIDTH for r in rows):
        return [f"{indent}{name}: {a.shape[0]} x {a.shape[1]} matrix (in {elsewhere})"]
    return [f"{indent}{name} ="] + rows

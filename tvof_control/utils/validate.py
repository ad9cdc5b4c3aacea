"""The package's one validator of real scalar arguments (internal-but-public).

Every stage checks scalar options the same way -- reject booleans, complex numbers
and strings, require a finite value, optionally a sign -- and words the error for its
own users (an LMI option, a delay bound, a scenario key). :func:`real_number` does
the checking once; the caller chooses the exception and, where its messages are part
of its interface, their wording.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["MESSAGES", "real_number"]

#: Default wording: ``{name}`` is the argument, ``{value!r}`` what was given, ``{x}``
#: its float value, ``{kind}`` its type name.
MESSAGES = {
    "type": "{name} must be a real number, got {value!r}",
    "finite": "{name} must be finite, got {value!r}",
    "positive": "{name} must be > 0, got {value!r}",
    "nonnegative": "{name} must be >= 0, got {value!r}",
    "integer": "{name} must be an integer, got {value!r}",
    "minimum": "{name} must be {cmp} {minimum:g}, got {value!r}",
    "magnitude": "{name} must be at most {magnitude:g} in magnitude, got {value!r}",
}

_NOT_REAL = (bool, np.bool_, complex, np.complexfloating, str, bytes)
_REAL_TYPES = (int, float, np.integer, np.floating)


def real_number(value: Any, name: str, *, error: Callable[[str], Exception],
                positive: bool = False, nonnegative: bool = False, convert: bool = False,
                messages: Mapping[str, str | Callable[[Any, float], str]] | None = None,
                accept: tuple[type, ...] = _REAL_TYPES, integer: bool = False,
                minimum: float | None = None, strict: bool = True,
                magnitude: float | None = None) -> float:
    """``value`` as a finite float, or ``error(message)`` raised.

    Parameters
    ----------
    value : object
        What the caller was given.
    name : str
        How the message names it (``"tol"``, ``"sigma"``, ``"design.lmi.tol"``).
    error : callable
        Builds the exception from the message (an exception class, or a function that
        adds a location).
    positive, nonnegative : bool
        Require ``x > 0`` / ``x >= 0``.
    convert : bool
        Accept anything ``float()`` converts (``Fraction``, 0-d arrays, ...) except
        booleans, complex numbers and strings; by default only the types of ``accept``.
    messages : mapping, optional
        Wording that replaces :data:`MESSAGES` key by key: a format string (fields
        ``name``, ``value``, ``x``, ``kind``, ``cmp``, ``minimum``, ``magnitude``) or a
        function ``(value, x) -> str``.
    accept : tuple of types, default (int, float, numpy integer, numpy floating)
        The types taken as real numbers without ``convert`` (booleans never are), e.g.
        ``(numbers.Real,)`` or ``(int, float)``.
    integer : bool
        Require an integral value (``float(value) == int(value)``).
    minimum : float, optional
        Require ``x > minimum`` (``x >= minimum`` when not ``strict``).
    magnitude : float, optional
        Require ``abs(x) <= magnitude``; a Python int is checked before its conversion
        to float, so that an integer too large for a float is refused by this rule.

    Returns
    -------
    float

    Examples
    --------
    >>> from tvof_control.utils.validate import real_number
    >>> real_number(3, "tol", error=ValueError, positive=True)
    3.0
    >>> real_number(True, "tol", error=ValueError)
    Traceback (most recent call last):
    ...
    ValueError: tol must be a real number, got True
    >>> real_number(2.5, "max_steps", error=ValueError, integer=True, minimum=1)
    Traceback (most recent call last):
    ...
    ValueError: max_steps must be an integer, got 2.5
    >>> real_number(10**400, "weight", error=ValueError, magnitude=1e300)
    Traceback (most recent call last):
    ...
    ValueError: weight must be at most 1e+300 in magnitude, got 1000...
    """
    text = MESSAGES if messages is None else {**MESSAGES, **messages}

    def fail(key: str, x: float = math.nan) -> Exception:
        msg = text[key]
        if callable(msg):
            return error(msg(value, x))
        return error(msg.format(name=name, value=value, x=x, kind=type(value).__name__,
                                cmp=">" if strict else ">=", minimum=minimum,
                                magnitude=magnitude))

    if convert:
        if isinstance(value, _NOT_REAL):
            raise fail("type")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise fail("type") from None
    else:
        if isinstance(value, _NOT_REAL) or not isinstance(value, accept):
            raise fail("type")
        if (magnitude is not None and isinstance(value, int) and not isinstance(value, bool)
                and abs(value) > magnitude):
            raise fail("magnitude")
        x = float(value)
    if not math.isfinite(x):
        raise fail("finite", x)
    if magnitude is not None and abs(x) > magnitude:
        raise fail("magnitude", x)
    if integer and x != int(value):
        raise fail("integer", x)
    if positive and not x > 0:
        raise fail("positive", x)
    if nonnegative and not x >= 0:
        raise fail("nonnegative", x)
    if minimum is not None and not (x > minimum if strict else x >= minimum):
        raise fail("minimum", x)
    return x

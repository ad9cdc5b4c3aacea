"""The package's converter of results to JSON data (internal-but-public).

Certificates, summaries and archives store numbers, numpy scalars and arrays,
complex numbers, paths and nested containers. Both functions here turn them into
plain JSON values (dict with string keys, list, str, int, float, bool, None):

* :func:`to_json` is lenient, for what is shown or reported: anything it does not
  know becomes its ``repr`` (or what the caller chooses);
* :func:`jsonable` is strict, for what is stored and read back (simulation archives,
  study definitions and their hashes): what is not plain data is refused with the
  caller's exception and wording, which names where in the value it sits.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["jsonable", "refusal", "to_json"]

#: Nesting depth of lists and dicts that :func:`jsonable` accepts (JSON readers recurse).
MAX_DEPTH = 100
#: Integers from here on are refused by :func:`jsonable` (Python's int-to-text limit is
#: about 4300 digits).
BIG_INT = 10**4200


def to_json(value: Any, *, nonfinite: str = "number", complex_as: str = "pair",
            other: str | Callable[[Any], Any] = "repr") -> Any:
    """``value`` as plain JSON data.

    Parameters
    ----------
    value : object
        dicts (keys become ``str(key)``), lists and tuples, numpy arrays (their
        ``tolist()``), numbers, numpy scalars, strings, None, ``os.PathLike``.
    nonfinite : {"number", "string"}
        A NaN or infinite float stays a float (``json.dumps`` writes ``NaN``) or
        becomes ``"nan"``, ``"inf"``, ``"-inf"``.
    complex_as : {"pair", "repr"}
        A complex number becomes its real part when the imaginary part is 0, else
        ``[re, im]``; or its ``repr``.
    other : {"repr", "str"} or callable
        What anything else becomes (``repr(v)``, ``str(v)``, or ``other(v)``, which
        may raise).

    Examples
    --------
    >>> import numpy as np
    >>> from tvof_control.utils.jsonio import to_json
    >>> to_json({"a": np.arange(2), 1: (np.float64(0.5), None)})
    {'a': [0, 1], '1': [0.5, None]}
    >>> to_json([float("inf"), 1 + 2j, 3 + 0j], nonfinite="string")
    ['inf', [1.0, 2.0], 3.0]
    """
    def conv(v: Any) -> Any:
        if isinstance(v, dict):
            return {str(k): conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, np.ndarray):
            return conv(v.tolist())
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        if isinstance(v, (float, np.floating)):
            x = float(v)
            return x if nonfinite == "number" or math.isfinite(x) else str(x)
        if isinstance(v, (complex, np.complexfloating)):
            if complex_as == "repr":
                return repr(v)
            z = complex(v)
            return conv(z.real) if z.imag == 0 else [conv(z.real), conv(z.imag)]
        if isinstance(v, str) or v is None:
            return v
        if isinstance(v, os.PathLike):
            return os.fspath(v)
        if callable(other):
            return other(v)
        return repr(v) if other == "repr" else str(v)

    return conv(value)


def refusal(error: Callable[[str], Exception],
            messages: Mapping[str, str | Callable[[str, Any], str]]
            ) -> Callable[[str, str, Any], Exception]:
    """The ``refuse`` argument of :func:`jsonable` from a caller's wording.

    Parameters
    ----------
    error : callable
        Builds the exception from the message (an exception class).
    messages : mapping
        For each reason (``"other"`` is required: it words the reasons not given), a
        format string with the fields ``where``, ``value`` and ``kind`` (the type name
        of ``value``), or a function ``(where, value) -> str``.

    Examples
    --------
    >>> from tvof_control.utils.jsonio import jsonable, refusal
    >>> refuse = refusal(ValueError, {"key": "{where}: key {value!r} is not a string",
    ...                               "other": "{where}: {kind} is not data"})
    >>> jsonable({"a": [1, {2: 3}]}, "options", refuse)
    Traceback (most recent call last):
    ...
    ValueError: options['a'][1]: key 2 is not a string
    >>> jsonable({"a": {1, 2}}, "options", refuse)
    Traceback (most recent call last):
    ...
    ValueError: options['a']: set is not data
    """
    def refuse(reason: str, where: str, value: Any) -> Exception:
        msg = messages.get(reason, messages["other"])
        if callable(msg):
            return error(msg(where, value))
        return error(msg.format(where=where, value=value, kind=type(value).__name__))

    return refuse


def _index(where: str, k: int) -> str:
    return f"{where}[{k}]"


def _key(where: str, k: str) -> str:
    return f"{where}[{k!r}]"


def jsonable(value: Any, where: str, refuse: Callable[[str, str, Any], Exception], *,
             nonfinite: str = "number", complex_as: str = "refuse",
             dtypes: str | None = "biuf", mappings: tuple[type, ...] = (dict,),
             sequences: tuple[type, ...] = (list, tuple), paths: bool = True,
             other: Callable[[Any, str], Any] | None = None,
             index: Callable[[str, int], str] = _index,
             key: Callable[[str, str], str] = _key) -> Any:
    """``value`` as plain JSON data, or the caller's exception naming where it fails.

    None, booleans and strings stay; numpy booleans, integers and floats become Python
    ones; arrays become (nested) lists; tuples and the ``sequences`` become lists;
    the ``mappings`` become dicts, whose keys must be strings.

    Parameters
    ----------
    value : object
    where : str
        How messages name ``value`` (``"Simulation.stats"``, ``"simulate"``); the
        parts inside it are named with ``index(where, k)`` and ``key(where, k)``.
    refuse : callable
        ``refuse(reason, where, offending) -> Exception`` builds the exception raised
        for what cannot be converted; ``reason`` is ``"key"`` (``offending`` is the
        key), ``"complex"`` (a numpy complex scalar), ``"dtype"`` (an array of another
        kind than ``dtypes``), ``"circular"``, ``"deep"`` (nested more than
        ``MAX_DEPTH``), ``"big integer"`` (beyond ``BIG_INT``) or ``"other"``.
    nonfinite : {"number", "string"}
        A NaN or infinite float stays a float, or becomes ``"nan"``, ``"inf"``,
        ``"-inf"``.
    complex_as : {"refuse", "tagged"}
        A complex number is refused (a numpy one with reason ``"complex"``, a Python one
        as ``"other"``), or becomes ``{"complex": [re, im]}``.
    dtypes : str or None, default "biuf"
        The array kinds accepted (``numpy.dtype.kind``); None: every kind, converted
        element by element.
    mappings, sequences : tuple of types
    paths : bool
        An ``os.PathLike`` becomes its path string (else it is ``"other"``).
    other : callable, optional
        ``other(value, where)``: what anything else becomes (it may raise); None:
        refused as ``"other"``.
    index, key : callable
        Name the items of a sequence and the values of a mapping.

    Returns
    -------
    object
        JSON data: ``json.dumps`` writes it (with ``allow_nan=False`` too when
        ``nonfinite="string"``).

    Examples
    --------
    >>> import numpy as np
    >>> from tvof_control.utils.jsonio import jsonable
    >>> def refuse(reason, where, v):
    ...     return ValueError(f"{where}: {reason} {v!r}")
    >>> jsonable({"a": np.arange(2), "b": (np.float32(0.5), np.inf)}, "stats", refuse)
    {'a': [0, 1], 'b': [0.5, inf]}
    >>> jsonable([np.nan, 1 + 2j], "grid", refuse, nonfinite="string", complex_as="tagged")
    ['nan', {'complex': [1.0, 2.0]}]
    >>> jsonable({"run": {1: 2}}, "stats", refuse)
    Traceback (most recent call last):
    ...
    ValueError: stats['run']: key 1
    """
    containers = sequences + mappings
    tagged = complex_as == "tagged"
    string = nonfinite == "string"

    def conv(v: Any, where: str, inside: tuple[int, ...]) -> Any:
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, np.bool_):
            return bool(v)
        if isinstance(v, int):
            if abs(v) >= BIG_INT:
                raise refuse("big integer", where, v)
            return int(v)
        if isinstance(v, float):
            x = float(v)
            return str(x) if string and not math.isfinite(x) else x
        if tagged and isinstance(v, (complex, np.complexfloating)):
            z = complex(v)
            return {"complex": [conv(z.real, where, inside), conv(z.imag, where, inside)]}
        if isinstance(v, np.generic):
            if np.iscomplexobj(v):
                raise refuse("complex", where, v)
            item = v.item()
            if isinstance(item, np.floating):  # longdouble: no Python type holds it exactly
                item = float(item)
            if item is None or isinstance(item, (bool, int, float, str)):
                return conv(item, where, inside)
            # a datetime64, bytes_, void, ...: what follows refuses it by its numpy type
        if isinstance(v, containers):
            if id(v) in inside:
                raise refuse("circular", where, v)
            if len(inside) >= MAX_DEPTH:
                raise refuse("deep", where, v)
            inside = (*inside, id(v))
        if isinstance(v, np.ndarray):
            if dtypes is not None and v.dtype.kind not in dtypes:
                raise refuse("dtype", where, v)
            if v.ndim == 0:
                return conv(v.item(), where, inside)
            return [conv(x, where, inside) for x in v.tolist()]
        if isinstance(v, sequences):
            return [conv(x, index(where, k), inside) for k, x in enumerate(v)]
        if isinstance(v, mappings):
            out = {}
            for k, x in v.items():
                if not isinstance(k, str):
                    raise refuse("key", where, k)
                out[k] = conv(x, key(where, k), inside)
            return out
        if paths and isinstance(v, os.PathLike):
            return os.fspath(v)
        if other is not None:
            return other(v, where)
        raise refuse("other", where, v)

    return conv(value, where, ())

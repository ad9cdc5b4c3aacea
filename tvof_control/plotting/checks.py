"""Checks of the arguments of the figure functions: a :class:`~tvof_control.errors.PlotError`
naming the argument and what is accepted, before anything is drawn.

Used by the simulation figures (:mod:`.figures`) and by :func:`.simulation.plot_simulation`
(behind :meth:`Simulation.plot <tvof_control.simulation.Simulation.plot>`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import PlotError
from ..model.naming import ProblemInfo, problem_of
from ..utils.validate import real_number

# internal helpers of the figure functions, not user API
__all__: list[str] = []


def check_flag(value: Any, name: str) -> bool:
    """``value`` if it is True or False (numpy bools too), else a PlotError.

    Examples
    --------
    >>> check_flag(True, "log")
    True
    >>> check_flag("yes", "log")
    Traceback (most recent call last):
    ...
    tvof_control.errors.PlotError: log must be True or False, got 'yes'
    """
    if not isinstance(value, (bool, np.bool_)):
        raise PlotError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _is_axes(ax: Any) -> bool:
    from matplotlib.axes import Axes  # matplotlib loads with the first figure

    return isinstance(ax, Axes)


def check_axes(ax: Any, name: str = "ax") -> Any:
    """``ax`` if it is a matplotlib Axes or None, else a PlotError.

    Examples
    --------
    >>> check_axes(None) is None
    True
    """
    if ax is not None and not _is_axes(ax):
        raise PlotError(f"{name} must be a matplotlib Axes or None, got "
                        f"{type(ax).__name__}")
    return ax


def check_axes_list(axes: Any, name: str) -> list[Any] | None:
    """None, one Axes (as a list of one) or a sequence / array of Axes, else a PlotError.

    Examples
    --------
    >>> check_axes_list(None, "axes") is None
    True
    """
    if axes is None:
        return None
    if _is_axes(axes):
        return [axes]
    if isinstance(axes, (str, bytes)) or not isinstance(axes, (Sequence, np.ndarray)):
        raise PlotError(f"{name} must be a matplotlib Axes or a sequence of Axes, got "
                        f"{type(axes).__name__}")
    flat = list(np.ravel(np.asarray(axes, dtype=object)))
    bad = [k for k, a in enumerate(flat) if not _is_axes(a)]
    if not flat or bad:
        what = "it is empty" if not flat else (f"item {bad[0]} is a "
                                               f"{type(flat[bad[0]]).__name__}")
        raise PlotError(f"{name} must be a matplotlib Axes or a sequence of Axes; {what}")
    return flat


def check_problem(obj: Any, name: str = "design_or_problem") -> Any:
    """``obj`` if it is None, a ProblemInfo, or has a TVOFProblem behind it, else a
    PlotError.

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> check_problem(sc) is sc
    True
    """
    if obj is None or isinstance(obj, ProblemInfo):
        return obj
    try:
        problem_of(obj)
    except TypeError:
        raise PlotError(f"{name} must be a TVOFProblem, a Design, a Scenario, a ProblemInfo "
                        f"or None, got {type(obj).__name__}") from None
    return obj


def check_real(value: Any, name: str, *, allow_none: bool = True) -> float | None:
    """A finite real number (not a bool, not complex), or None if allowed.

    Examples
    --------
    >>> check_real(2, "leader_height"), check_real(None, "leader_height")
    (2.0, None)
    """
    if value is None and allow_none:
        return None
    says = "{name} must be a finite real number" + " or None" * allow_none + ", got {value!r}"
    return real_number(value, name, error=PlotError, messages={"type": says, "finite": says})


def check_times(times: Any, t: np.ndarray, name: str = "times", *, distinct: bool = False,
                at_most: int | None = None) -> np.ndarray | None:
    """Instants inside the simulated horizon ``[t[0], t[-1]]``: real, finite, at least one
    (``distinct``: none twice; ``at_most``: at most that many).

    Examples
    --------
    >>> check_times([0, 1.5], np.linspace(0, 2, 5)).tolist()
    [0.0, 1.5]
    """
    if times is None:
        return None
    if isinstance(times, (str, bytes)):
        raise PlotError(f"{name} must be real instants in s (a number or a sequence), got "
                        f"the string {times!r}")
    arr = np.atleast_1d(np.asarray(times))
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number) \
            or np.issubdtype(arr.dtype, np.complexfloating) or arr.dtype == np.bool_:
        raise PlotError(f"{name} must be real instants in s, got {times!r}")
    arr = arr.astype(float).ravel()
    if arr.size == 0:
        raise PlotError(f"{name} must hold at least one instant, got none")
    if not np.all(np.isfinite(arr)):
        raise PlotError(f"{name} must be finite instants, got {arr.tolist()}")
    lo, hi = float(t[0]), float(t[-1])
    slack = 1e-9 * max(1.0, abs(hi))
    out = arr[(arr < lo - slack) | (arr > hi + slack)]
    if out.size:
        raise PlotError(f"{name}: {out[0]:g} s lies outside the simulated horizon "
                        f"[{lo:g}, {hi:g}] s")
    if distinct and np.unique(arr).size != arr.size:
        raise PlotError(f"{name} lists an instant twice ({arr.tolist()}); each snapshot "
                        "instant is drawn once")
    if at_most is not None and arr.size > at_most:
        raise PlotError(f"{name} has {arr.size} instants; a snapshot figure draws at most "
                        f"{at_most} (one panel, or one overlay, each)")
    return arr


def check_components(components: Any, p: int, name: str = "components") -> tuple[int, ...] | None:
    """Output components as 0-based integers in ``range(p)``, or None.

    Examples
    --------
    >>> check_components([0, 2], 3)
    (0, 2)
    """
    if components is None:
        return None
    if isinstance(components, (str, bytes)) or not isinstance(components,
                                                             (Sequence, np.ndarray)):
        raise PlotError(f"{name} must be a sequence of output indices (0-based, 0 to "
                        f"{p - 1}), got {components!r}")
    out = []
    for c in np.ravel(np.asarray(components, dtype=object)):
        if isinstance(c, (bool, np.bool_)) or not isinstance(c, (int, np.integer)):
            raise PlotError(f"{name} must hold integer output indices (0-based, 0 to "
                            f"{p - 1}), got {c!r}")
        if not 0 <= int(c) < p:
            raise PlotError(f"{name}: output index {int(c)} is out of range: the outputs "
                            f"have p = {p} components (indices 0 to {p - 1})")
        out.append(int(c))
    if not out:
        raise PlotError(f"{name} must name at least one output component")
    return tuple(out)

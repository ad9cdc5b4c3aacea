r"""Rate-limited bang-bang delay signals: the shape refinement of the falsifier.

A delay signal with :math:`|\dot\tau|\le\delta` and :math:`0\le\tau\le h` that
destabilizes :math:`\dot x = Ax + A_dx(t-\tau(t))` is sought at the smallest
height h. Optimal-control reasoning (the rate is the control, bounded by
:math:`\delta`; the height a state constraint) suggests the worst signals move
at the full rate or rest: this module optimizes the periodic signals

.. math::  \tau(t):\ h \xrightarrow{\ -\delta,\ a\ } h - \delta a
           \xrightarrow{\ 0,\ e\ } h - \delta a \xrightarrow{\ +\delta,\ a\ } h
           \xrightarrow{\ 0,\ b\ } h,

(fall at the full rate for a seconds, rest at the bottom for e, rise for a,
rest at the top for b; period :math:`2a + b + e`), over the three durations
(a, b, e), for the smallest destabilizing height. Triangle waves (b = e = 0)
and the quarter-period trapezoids of :mod:`~tvof_control.analysis.bracket` are
members. The search is a bisection on the height with a Nelder--Mead simplex
over the durations at each trial height (the growth rate is continuous in the
shape; the smallest destabilizing height of one shape is not: instability
regions are islands). It only returns a height and a shape; the caller confirms
the witness (two resolutions of the monodromy, :doc:`/theory/lmi` section 8).

This module is numerical only: the Floquet multiplier of a shape is a callable
given by the caller, so it imports nothing of the package.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

__all__ = ["bang_bang_shape", "refine_bang_bang"]

#: Shortest ramp (seconds) searched, as a fraction of the start's period.
_MIN_RAMP = 0.05
#: Longest duration of a piece, as a multiple of the start's period.
_MAX_PIECE = 3.0
#: Simplex evaluations (Floquet multipliers) per trial height.
_MAX_SHAPES = 60

#: ``(ramp, hold_high, hold_low)`` in seconds.
BangBangShape = tuple[float, float, float]


def bang_bang_shape(height: float, delta: float, ramp: float, hold_high: float,
                    hold_low: float) -> dict[str, float]:
    r"""The pieces of one rate-limited bang-bang signal of height ``height``.

    The amplitude is :math:`\min(\delta a, h)` (the signal stays :math:`\ge 0`)
    times :math:`1 - 10^{-12}`, so the slopes amplitude / ramp never exceed
    :math:`\delta` in floating point.

    Parameters
    ----------
    height : float
        h, the top of the signal.
    delta : float
        Rate bound.
    ramp, hold_high, hold_low : float
        a, b, e (seconds, >= 0; ``ramp`` > 0).

    Returns
    -------
    dict
        ``tau_low``, ``tau_high``, ``period``, ``rise``, ``fall``, ``hold_high``,
        ``hold_low`` (the keyword arguments of a piecewise-linear
        :class:`~tvof_control.analysis.bracket.DelayWitness`).

    Examples
    --------
    >>> s = bang_bang_shape(4.0, 0.5, 2.0, 0.4, 0.0)
    >>> round(s["tau_low"], 9), s["period"], (s["tau_high"] - s["tau_low"]) / s["rise"] <= 0.5
    (3.0, 4.4, True)
    """
    amp = min(delta * ramp, height) * (1.0 - 1e-12)
    rise = ramp if delta * ramp <= height else height / delta
    return {"tau_low": height - amp, "tau_high": height, "period": 2 * rise + hold_high + hold_low,
            "rise": rise, "fall": rise, "hold_high": hold_high, "hold_low": hold_low}


class _Found(Exception):
    """A destabilizing shape was met: the simplex stops there."""


def refine_bang_bang(growth: Callable[[float, BangBangShape], float], start: BangBangShape,
                     floor: float, best: float, tol: float,
                     max_shapes: int = _MAX_SHAPES) -> tuple[float, BangBangShape]:
    r"""Lower the destabilizing height by optimizing the durations of a bang-bang signal.

    A bisection on the height: at each trial height the simplex maximizes the
    growth rate over (a, b, e), from the best shape so far, and stops at the first
    shape that grows; the trial height is then destabilizing, else it counts as
    stable (a local search: the result is an upper bound found, not a proof).

    Parameters
    ----------
    growth : callable ``(height, (a, b, e)) -> float``
        Growth rate of the signal of that height and shape (log of the Floquet
        multiplier per second; > 0: destabilizing).
    start : (float, float, float)
        Initial durations (a, b, e), destabilizing at ``best``.
    floor : float
        A height known stable for every admissible signal (a certified bound).
    best : float
        A height at which ``start`` destabilizes.
    tol : float
        Relative resolution of the height.
    max_shapes : int
        Shapes the simplex may evaluate per trial height.

    Returns
    -------
    (float, (float, float, float))
        The smallest destabilizing height found and a shape that destabilizes
        there (by ``growth`` > 0); ``(best, start)`` if nothing lower was found.

    Examples
    --------
    A toy growth rate, positive when the height exceeds 2 + (a - 1)^2 + b + e:

    >>> def growth(h, s):
    ...     return h - 2 - (s[0] - 1) ** 2 - s[1] - s[2]
    >>> h, (a, b, e) = refine_bang_bang(growth, (2.0, 0.5, 0.5), 1.0, 4.0, 1e-4)
    >>> round(h, 2), round(a, 1), round(b, 1), round(e, 1)
    (2.0, 1.0, 0.0, 0.0)
    """
    period = 2 * start[0] + start[1] + start[2]
    lo_b = np.array([_MIN_RAMP * period, 0.0, 0.0])
    hi_b = np.full(3, _MAX_PIECE * period)

    def shape(p: np.ndarray) -> BangBangShape:
        q = np.clip(p, lo_b, hi_b)
        return float(q[0]), float(q[1]), float(q[2])

    def search(height: float, x0: np.ndarray) -> BangBangShape | None:
        def objective(p: np.ndarray) -> float:
            g = growth(height, shape(p))
            if g > 0:
                raise _Found(shape(p))
            return -g

        step = 0.1 * period
        simplex = np.array([x0, x0 + [step, 0, 0], x0 + [0, step, 0], x0 + [0, 0, step]])
        try:
            minimize(objective, x0, method="Nelder-Mead",
                     options={"maxfev": int(max_shapes), "initial_simplex": simplex,
                              "xatol": 1e-3 * period, "fatol": 1e-9})
        except _Found as found:
            return found.args[0]
        return None

    lo, hi = max(float(floor), 0.0), float(best)
    cur: BangBangShape = tuple(float(x) for x in start)  # type: ignore[assignment]
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        s = search(mid, np.asarray(cur, dtype=float))
        if s is None:
            lo = mid
        else:
            hi, cur = mid, s
    if not math.isfinite(hi):
        return best, start
    return hi, cur

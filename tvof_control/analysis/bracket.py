r"""Delay brackets: the certified delay bound beside a destabilizing delay signal.

For :math:`\dot x = A x(t) + A_d x(t-\tau(t))` with :math:`|\dot\tau|\le\delta`
the true largest stable delay bound :math:`\sigma^\star(\delta)` (every
admissible delay with :math:`0\le\tau\le\sigma` is stable iff
:math:`\sigma<\sigma^\star`) is unknown when the delay varies. Two numbers
bracket it:

* **certified**: the largest sigma of a delay-dependent LMI certificate
  (:func:`tvof_control.lmi.max_certified_delay`, Bessel--Legendre hierarchy):
  :math:`\text{certified}\le\sigma^\star`;
* **falsified**: the smallest sigma for which an admissible delay signal
  (:math:`0\le\tau(t)\le\sigma`, :math:`|\dot\tau|\le\delta`) was found that
  makes the system grow exponentially: :math:`\sigma^\star\le\text{falsified}`.

For a constant delay (delta = 0) the falsified value is the exact delay margin
(:func:`tvof_control.spectral.delay_margin`). Otherwise periodic signals are
searched -- triangle waves of slope :math:`\pm\delta`, asymmetric sawtooth
waves, trapezoidal (switched, jump-free) waves, sine waves -- over their period
and height, the best ones refined into rate-limited bang-bang waves (full-rate
ramps and rests of optimized lengths, :mod:`~tvof_control.analysis.bangbang`),
and a periodic delay is destabilizing iff its Floquet multiplier
(spectral radius of the monodromy operator over one period) exceeds 1. The
monodromy is computed by integrating the DDE over one period from every
history basis vector (RK4 on a uniform grid, cubic Lagrange interpolation of
the delayed state), at two resolutions; see :doc:`/theory/lmi` (section 8) for
the criterion and its margin against discretization error. The phase of a
periodic signal does not matter: the monodromy operators at two phases are
similar (conjugated by the solution operator between them), so they have the
same multipliers.

>>> import numpy as np
>>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
>>> b = delay_bracket_system(A, Ad, 0.0, order=1, tol=1e-3)
>>> abs(b.falsified - 6.17258) < 1e-3, 0.98 < b.ratio < 0.99   # the exact margin 6.17258
(True, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..errors import LMIOptionError, ShapeError
from ..lmi import max_certified_delay, max_certified_delay_system
from ..lmi.blocks import method_order
from ..lmi.core import check_delay, check_lambda_range, check_number, check_square, check_tol
from ..lmi.timevarying import TV_METHODS
from ..spectral import characteristic_roots, delay_margin, observer_delay_margin
from .bangbang import bang_bang_shape, refine_bang_bang

__all__ = [
    "DelayBracket",
    "DelayWitness",
    "bracket_study",
    "delay_bracket",
    "delay_bracket_system",
    "floquet_multiplier",
]

#: Families of periodic delay signals searched.
FAMILIES = ("triangle", "sawtooth-up", "sawtooth-down", "trapezoid", "sine")
#: Periods searched, as multiples of the critical period 2 pi / omega_c.
_PERIODS = (0.2, 0.27, 0.37, 0.5, 0.7, 1.0, 1.4, 2.0, 3.0)
#: Signal heights searched, as fractions of the exact constant-delay margin.
_HEIGHTS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.98)
#: Grid points per delay bound in the monodromy discretization (doubled to confirm).
_RESOLUTION = 24
#: Most lambdas delay_bracket searches besides the one of the exact margin.
_MAX_N_LAMBDA = 100
#: Most delay signals (families x periods x amplitudes) one bracket searches.
_MAX_SIGNALS = 1000
#: The quick falsification search (:meth:`tvof_control.Design.delay_report` and the
#: delay-study figure use it): two families, the largest slope-limited height only, no
#: bang-bang refinement.
QUICK_SEARCH: dict[str, Any] = {"families": ("triangle", "trapezoid"), "amplitudes": (1.0,),
                                "refine": False}
#: Named search settings of :func:`bracket_study` (options of :func:`delay_bracket`).
SEARCHES: dict[str, dict[str, Any]] = {"full": {}, "quick": QUICK_SEARCH}


# --------------------------------------------------------------------------- witness


@dataclass(frozen=True)
class DelayWitness:
    r"""A periodic delay signal :math:`\tau(t)`, callable (vectorized).

    Piecewise linear over one period ``T = rise + hold_high + fall + hold_low``:
    from ``tau_low`` up to ``tau_high`` in ``rise`` seconds, held, down in
    ``fall`` seconds, held; or (``kind="sine"``)
    :math:`\tau = \tfrac{1}{2}(\tau_{lo}+\tau_{hi}) + \tfrac{1}{2}(\tau_{hi}-\tau_{lo})
    \sin(2\pi t/T)`; or constant (``kind="constant"``). A witness of a delay
    bracket is admissible for a rate bound delta when :attr:`max_rate` <= delta and
    :attr:`sigma` <= the delay bound (:doc:`/theory/lmi`, section 8).

    Examples
    --------
    A triangle wave between 0.5 and 1 with period 2 (slopes +-0.5):

    >>> w = DelayWitness("triangle", 0.5, 1.0, 2.0, rise=1.0, fall=1.0)
    >>> w(np.array([0.0, 0.5, 1.0, 1.5])), w.derivative(np.array([0.25, 1.25]))
    (array([0.5 , 0.75, 1.  , 0.75]), array([ 0.5, -0.5]))
    >>> w.sigma, w.max_rate
    (1.0, 0.5)
    >>> w
    DelayWitness(triangle wave tau in [0.5, 1], period 2, |tau'| <= 0.5, Floquet multiplier 1)
    >>> DelayWitness("sine", 0.5, 1.5, 4.0).max_rate     # pi (hi - lo) / T
    0.7853981633974483

    Attributes
    ----------
    kind : str
        ``"constant"``, ``"triangle"``, ``"sawtooth-up"``, ``"sawtooth-down"``,
        ``"trapezoid"``, ``"sine"`` or ``"bang-bang"`` (full-rate ramps and rests of
        any lengths, the falsifier's refined shape:
        :mod:`~tvof_control.analysis.bangbang`).
    tau_low, tau_high : float
        Range of the signal (``tau_high`` is the sigma it needs).
    period : float
    rise, fall, hold_high, hold_low : float
        Durations of the pieces (piecewise-linear kinds).
    phase : float
        Time shift: ``tau(t) = base(t + phase)``.
    multiplier : float
        Floquet multiplier (spectral radius of the monodromy), > 1: destabilizing.
    lam : float or None
        The Laplacian eigenvalue of the observer error system it destabilizes.
    """

    kind: str
    tau_low: float
    tau_high: float
    period: float = math.inf
    rise: float = 0.0
    fall: float = 0.0
    hold_high: float = 0.0
    hold_low: float = 0.0
    phase: float = 0.0
    multiplier: float = 1.0
    lam: float | None = None
    details: dict[str, Any] = field(default_factory=dict, compare=False)

    def __call__(self, t: Any) -> Any:
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            out = np.full(t.shape, self.tau_high)
        elif self.kind == "sine":
            mid, amp = 0.5 * (self.tau_low + self.tau_high), 0.5 * (self.tau_high - self.tau_low)
            out = mid + amp * np.sin(2 * np.pi * (t + self.phase) / self.period)
        else:
            u = np.mod(t + self.phase, self.period)
            a = self.tau_high - self.tau_low
            r, hh, f = self.rise, self.hold_high, self.fall
            out = np.where(
                u < r, self.tau_low + a * u / max(r, 1e-300),
                np.where(u < r + hh, self.tau_high,
                         np.where(u < r + hh + f,
                                  self.tau_high - a * (u - r - hh) / max(f, 1e-300),
                                  self.tau_low)))
        return out if out.ndim else float(out)

    @property
    def sigma(self) -> float:
        """Largest value of the signal."""
        return self.tau_high

    @property
    def max_rate(self) -> float:
        """Largest :math:`|\\dot\\tau|`."""
        a = self.tau_high - self.tau_low
        if self.kind == "constant" or a == 0:
            return 0.0
        if self.kind == "sine":
            return math.pi * a / self.period
        return max(a / self.rise, a / self.fall)

    def derivative(self, t: Any) -> Any:
        """:math:`\\dot\\tau(t)` (the right derivative at the kinks).

        Parameters
        ----------
        t : float or array_like, shape (T,)

        Returns
        -------
        float or ndarray, shape (T,)
        """
        t = np.asarray(t, dtype=float)
        a = self.tau_high - self.tau_low
        if self.kind == "constant":
            out = np.zeros(t.shape)
        elif self.kind == "sine":
            out = np.pi * a / self.period * np.cos(2 * np.pi * (t + self.phase) / self.period)
        else:
            u = np.mod(t + self.phase, self.period)
            r, hh, f = self.rise, self.hold_high, self.fall
            out = np.where(u < r, a / max(r, 1e-300),
                           np.where(u < r + hh, 0.0,
                                    np.where(u < r + hh + f, -a / max(f, 1e-300), 0.0)))
        return out if out.ndim else float(out)

    @property
    def description(self) -> str:
        """The signal in words: shape, range, period, rate, Floquet multiplier, lambda."""
        lam = f", lambda = {self.lam:.6g}" if self.lam is not None else ""
        if self.kind == "constant":
            return f"constant delay tau = {self.tau_high:.6g}{lam}"
        if self.kind == "sine":
            shape = "sine wave"
        else:
            shape = {"triangle": "triangle wave", "sawtooth-up": "sawtooth (fast rise)",
                     "sawtooth-down": "sawtooth (fast fall)",
                     "trapezoid": "trapezoidal (switched) wave",
                     "bang-bang": "rate-limited bang-bang wave"}[self.kind]
            if self.kind == "bang-bang":
                shape += (f" (ramps {self.rise:.4g}, rests {self.hold_high:.4g} at the top, "
                          f"{self.hold_low:.4g} at the bottom)")
        return (f"{shape} tau in [{self.tau_low:.6g}, {self.tau_high:.6g}], period "
                f"{self.period:.6g}, |tau'| <= {self.max_rate:.4g}, Floquet multiplier "
                f"{self.multiplier:.6g}{lam}")

    @property
    def label(self) -> str:
        """A short description for a legend (shape, range, period; no multiplier).

        Examples
        --------
        >>> DelayWitness("constant", 0.605, 0.605).label
        'constant delay 0.605'
        >>> DelayWitness("triangle", 3.2, 4.0, 6.4, rise=3.2, fall=3.2).label
        'triangle wave in [3.2, 4], period 6.4'
        """
        if self.kind == "constant":
            return f"constant delay {self.tau_high:.3g}"
        shape = {"triangle": "triangle wave", "sawtooth-up": "sawtooth (fast rise)",
                 "sawtooth-down": "sawtooth (fast fall)", "trapezoid": "trapezoidal wave",
                 "sine": "sine wave", "bang-bang": "bang-bang wave"}[self.kind]
        return (f"{shape} in [{self.tau_low:.3g}, {self.tau_high:.3g}], period "
                f"{self.period:.3g}")

    def __repr__(self) -> str:
        return f"DelayWitness({self.description})"


def _profile(kind: str, lo: float, hi: float, T: float, lam: float | None = None) -> DelayWitness:
    """A witness of family ``kind`` between lo and hi with period T (slopes follow)."""
    if kind == "triangle":
        return DelayWitness(kind, lo, hi, T, rise=T / 2, fall=T / 2, lam=lam)
    if kind == "sawtooth-up":  # fast rise in T/4, slow fall in 3T/4
        return DelayWitness(kind, lo, hi, T, rise=T / 4, fall=3 * T / 4, lam=lam)
    if kind == "sawtooth-down":
        return DelayWitness(kind, lo, hi, T, rise=3 * T / 4, fall=T / 4, lam=lam)
    if kind == "trapezoid":
        return DelayWitness(kind, lo, hi, T, rise=T / 4, fall=T / 4, hold_high=T / 4,
                            hold_low=T / 4, lam=lam)
    if kind == "sine":
        return DelayWitness(kind, lo, hi, T, lam=lam)
    raise ShapeError(f"unknown delay family {kind!r}; one of {FAMILIES}")


def _amplitude(kind: str, T: float, delta: float) -> float:
    """Largest height of a family's signal with period T and |tau'| <= delta."""
    return delta * T * {"triangle": 0.5, "sawtooth-up": 0.25, "sawtooth-down": 0.25,
                        "trapezoid": 0.25, "sine": 1.0 / math.pi}[kind]


# --------------------------------------------------------------------------- monodromy


def _lagrange4(u: np.ndarray) -> np.ndarray:
    """Cubic Lagrange weights on nodes 0, 1, 2, 3 at u, shape (len(u), 4)."""
    return np.stack([-(u - 1) * (u - 2) * (u - 3) / 6, u * (u - 2) * (u - 3) / 2,
                     -u * (u - 1) * (u - 3) / 2, u * (u - 1) * (u - 2) / 6], axis=-1)


def _monodromy(A: np.ndarray, Ad: np.ndarray, tau: DelayWitness, steps: int) -> np.ndarray:
    r"""Discretized monodromy of (D) over one period of ``tau`` (``steps`` RK4 steps).

    The state is the history on the grid :math:`t_r = (r - M)h`, r = 0..M, with
    :math:`Mh \ge \max\tau + 4h`. Every basis vector of that space is integrated
    at once (the columns), the delayed value at each RK4 stage time
    :math:`s = t - \tau(t)` is the cubic Lagrange interpolant of the four grid
    values around s (extrapolated from the last four when s lies in the current
    step). Local error :math:`O(h^5)` where tau is smooth, :math:`O(h^3)` at
    its kinks.
    """
    n = A.shape[0]
    T = tau.period
    h = T / steps
    M = int(math.ceil(tau.tau_high / h)) + 4
    D = n * (M + 1)
    X = np.zeros((M + 1 + steps, n, D))
    X[: M + 1] = np.eye(D).reshape(M + 1, n, D)
    k = np.arange(steps)
    stage_t = np.stack([k * h, k * h + h / 2, k * h + h], axis=1)  # (steps, 3)
    s = stage_t - tau(stage_t)
    f = s / h + M  # fractional row index of the delayed time
    base = np.floor(f).astype(int) - 1
    cur = (M + k)[:, None]  # row of t_k
    base = np.minimum(base, cur - 3)
    base = np.maximum(base, 0)
    W = _lagrange4(f - base)  # (steps, 3, 4)
    for i in range(steps):
        r = M + i
        x = X[r]
        b = base[i]
        w = W[i]
        d0 = np.einsum("m,mnd->nd", w[0], X[b[0] : b[0] + 4])
        d1 = np.einsum("m,mnd->nd", w[1], X[b[1] : b[1] + 4])
        d2 = np.einsum("m,mnd->nd", w[2], X[b[2] : b[2] + 4])
        a0, a1, a2 = Ad @ d0, Ad @ d1, Ad @ d2
        k1 = A @ x + a0
        k2 = A @ (x + 0.5 * h * k1) + a1
        k3 = A @ (x + 0.5 * h * k2) + a1
        k4 = A @ (x + h * k3) + a2
        X[r + 1] = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return X[steps : steps + M + 1].reshape(D, D)


#: Most steps of one monodromy (its matrix grows with the delay's steps, its cost with
#: the period's): a longer period or a finer resolution is refused before allocating.
MAX_MONODROMY_STEPS = 200_000


def _steps(A: np.ndarray, Ad: np.ndarray, tau: DelayWitness, resolution: int) -> int:
    scale = max(np.abs(np.linalg.eigvals(A)).max(), np.abs(np.linalg.eigvals(Ad)).max(), 1e-12)
    h = min(max(tau.tau_high, 1e-9) / resolution, 0.25 / scale, tau.period / 16)
    steps = tau.period / h
    if not math.isfinite(steps) or steps > MAX_MONODROMY_STEPS:
        raise LMIOptionError(
            f"a delay signal of period {tau.period:g} s at resolution {resolution} needs "
            f"{steps:.3g} steps per monodromy, above {MAX_MONODROMY_STEPS}; give shorter "
            "periods (a few times the delay bound) or a coarser resolution")
    return max(16, int(math.ceil(steps)))


def floquet_multiplier(A: Any, Ad: Any, tau: DelayWitness, *, resolution: int = _RESOLUTION,
                       steps: int | None = None) -> float:
    r"""Spectral radius of the discretized monodromy of (D) over one period of ``tau``.

    > 1: the periodic delay ``tau`` destabilizes :math:`\dot x = Ax + A_dx(t-\tau(t))`
    (solutions grow like :math:`\rho^{t/T}`); < 1: exponentially stable.

    Parameters
    ----------
    A, Ad : array_like, shape (n, n)
    tau : DelayWitness
        A periodic signal (not ``kind="constant"``).
    resolution : int
        Grid points per ``tau.tau_high`` (the step is also at most
        ``0.25 / max|eig|`` and ``period / 16``).
    steps : int, optional
        RK4 steps per period (overrides ``resolution``).

    Returns
    -------
    float
        The largest modulus of an eigenvalue of the monodromy matrix.

    Raises
    ------
    ShapeError
        A constant (non-periodic) ``tau``.

    Examples
    --------
    :math:`\dot x = -x(t-\tau(t))`: a constant delay is stable below pi/2. A
    triangle wave in [1, 1.4] is stable; one in [1.4, 1.8], most of the time above
    pi/2, is not:

    >>> A, Ad = [[0.0]], [[-1.0]]
    >>> low = DelayWitness("triangle", 1.0, 1.4, 0.8, rise=0.4, fall=0.4)
    >>> high = DelayWitness("triangle", 1.4, 1.8, 0.8, rise=0.4, fall=0.4)
    >>> round(floquet_multiplier(A, Ad, low), 3), round(floquet_multiplier(A, Ad, high), 4)
    (0.882, 1.0008)
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    Ad = np.atleast_2d(np.asarray(Ad, dtype=float))
    if tau.kind == "constant" or not math.isfinite(tau.period):
        raise ShapeError("floquet_multiplier needs a periodic delay signal")
    K = steps if steps is not None else _steps(A, Ad, tau, resolution)
    mono = _monodromy(A, Ad, tau, K)
    return float(np.abs(np.linalg.eigvals(mono)).max())


def _confirmed(A, Ad, tau: DelayWitness, resolution: int) -> tuple[bool, float, float]:
    """Destabilizing beyond numerical doubt? (log rho at h/2 > 2 |its change from h|)."""
    K = _steps(A, Ad, tau, resolution)
    r1 = floquet_multiplier(A, Ad, tau, steps=K)
    r2 = floquet_multiplier(A, Ad, tau, steps=2 * K)
    l1, l2 = math.log(r1), math.log(r2)
    return bool(l2 > 2 * abs(l2 - l1) + 1e-9), r2, abs(l2 - l1)


# --------------------------------------------------------------------------- search


class _Search:
    """Falsification search for one system (A, Ad) below a given delay bound.

    A grid over (family, period, height fraction) x (signal height): for every
    shape the heights are tried in increasing order (only below the best found
    so far) until one destabilizes; the first destabilizing height is refined by
    bisection against the stable grid height below it, then the period is
    refined by a pattern search at the threshold. The instability regions are
    islands in (period, height) -- a signal that destabilizes at one height need
    not at a larger one -- hence the grid rather than a bisection from the top.
    """

    def __init__(self, A, Ad, delta, omega, resolution, tol, lam=None, families=FAMILIES,
                 periods=_PERIODS, heights=_HEIGHTS, fractions=(1.0, 0.5), refine=True):
        self.A, self.Ad, self.delta, self.lam = A, Ad, delta, lam
        self.refine = refine
        self.omega = omega
        self.resolution, self.tol = resolution, tol
        self.families, self.periods = families, periods
        self.heights, self.fractions = heights, fractions
        self.evaluations = 0

    def rho(self, w: DelayWitness) -> float:
        self.evaluations += 1
        return floquet_multiplier(self.A, self.Ad, w, resolution=self.resolution)

    def shape(self, kind, T, hi, frac=1.0) -> DelayWitness:
        a = frac * min(_amplitude(kind, T, self.delta), hi)
        return _profile(kind, hi - a, hi, T, self.lam)

    def threshold(self, kind, T, frac, lo, hi) -> float:
        """Smallest unstable height in (lo, hi] (hi unstable, lo stable), to tol."""
        while hi - lo > self.tol * hi:
            mid = 0.5 * (lo + hi)
            if self.rho(self.shape(kind, T, mid, frac)) > 1:
                hi = mid
            else:
                lo = mid
        return hi

    def run(self, bound: float, floor: float = 0.0) -> DelayWitness | None:
        """The confirmed destabilizing witness of smallest height in (floor, bound), or None.

        ``floor`` is a certified delay bound: no admissible signal below it can
        destabilize, so only heights above it are tried; the number of heights
        shrinks with the relative width of (floor, bound).
        """
        Pc = 2 * math.pi / self.omega if self.omega > 0 else max(bound, 1.0)
        floor = min(max(floor, 0.0), bound)
        width = (bound - floor) / bound
        k = int(np.clip(math.ceil(width / 0.07), 1, len(self.heights)))
        heights = [floor + (bound - floor) * c for c in np.linspace(0, 1, k + 1)[1:-1]]
        heights = [x for x in heights if x > floor] + [bound * (1 - self.tol)]
        best_hi = bound
        found = []
        for kind in self.families:
            for c in self.periods:
                for frac in self.fractions:
                    prev = floor
                    if _amplitude(kind, c * Pc, self.delta) * frac < self.tol * floor:
                        continue  # a (nearly) constant delay below the margin: stable
                    for x in heights:
                        if x >= best_hi:
                            break
                        if self.rho(self.shape(kind, c * Pc, x, frac)) > 1:
                            th = self.threshold(kind, c * Pc, frac, prev, x)
                            found.append((th, kind, c * Pc, frac))
                            best_hi = min(best_hi, th)
                            break
                        prev = x
        found.sort()
        for th, kind, T, frac in found[:3]:
            # pattern search on the period at the threshold height
            step = 0.1
            while step > 0.01:
                moved = False
                for Tn in (T * (1 + step), T * (1 - step)):
                    x = th * (1 - 2 * self.tol)
                    if x > floor and self.rho(self.shape(kind, Tn, x, frac)) > 1:
                        th, T, moved = self.threshold(kind, Tn, frac, floor, x), Tn, True
                        break
                if not moved:
                    step /= 2
            def build(x, kind=kind, T=T, frac=frac):
                return self.shape(kind, T, x, frac)

            if self.refine:
                th, build = self._bang_bang(self.shape(kind, T, th, frac), th, floor, build)
            w = self._confirm(build, th, bound)
            if w is not None:
                return w
        return None

    def bang_bang(self, x: float, s: tuple[float, float, float]) -> DelayWitness:
        """The rate-limited bang-bang signal of height x and durations s."""
        return DelayWitness("bang-bang", **bang_bang_shape(x, self.delta, *s), lam=self.lam)

    def _bang_bang(self, w: DelayWitness, th: float, floor: float, build):
        """Refine a threshold signal w into the best full-rate ramps-and-rests shape.

        Start: w's amplitude at the full rate, the rest of its period split into two
        equal rests (a triangle of full slope is itself). Returns (threshold, builder)
        of the better of the two."""
        amp = w.tau_high - w.tau_low
        if amp <= 0:
            return th, build
        ramp = amp / self.delta
        rest = max(0.0, 0.5 * (w.period - 2 * ramp))
        def growth(x, s):
            w = self.bang_bang(x, s)
            return math.log(self.rho(w)) / w.period

        h, s = refine_bang_bang(growth, (ramp, rest, rest), floor, th, self.tol)
        if h < th:
            return h, lambda x, s=s: self.bang_bang(x, s)
        return th, build

    def _confirm(self, build, th, bound) -> DelayWitness | None:
        """Step the height up from the threshold until the refined criterion holds."""
        x = th
        for _ in range(8):
            if x >= bound:
                return None
            w = build(x)
            ok, r2, err = _confirmed(self.A, self.Ad, w, self.resolution)
            if ok:
                return DelayWitness(w.kind, w.tau_low, w.tau_high, w.period, w.rise, w.fall,
                                    w.hold_high, w.hold_low, 0.0, r2, self.lam,
                                    {"log_multiplier_error": err,
                                     "resolution": 2 * self.resolution})
            x += self.tol * x
        return None


class _BracketTuple(NamedTuple):
    certified: float
    falsified: float
    witness: Any


class DelayBracket(_BracketTuple):
    """``(certified, falsified, witness)``: the true delay bound lies in between.

    Unpacks as a 3-tuple; also carries ``ratio`` (certified / falsified),
    ``method`` (the LMI that certified, or ``"given"``), ``delta``,
    ``exact_margin`` (constant delays), ``searched`` (number of Floquet
    evaluations), ``seconds`` and ``certificate`` (the LMI certificate of the
    certified end, when it was computed).

    Parameters
    ----------
    certified : float
        Largest delay bound certified (every admissible delay below it is stable).
    falsified : float
        Smallest bound of a destabilizing admissible delay signal found.
    witness : DelayWitness or None
        That signal.
    method : str, optional
    delta : float, optional
    exact_margin : float, optional
    searched : int, optional
    seconds : float, optional
    certificate : Certificate, optional

    Examples
    --------
    >>> b = DelayBracket(1.5, np.pi / 2, DelayWitness("constant", np.pi / 2, np.pi / 2),
    ...                  method="3/2 theorem", delta=0.5, exact_margin=np.pi / 2)
    >>> certified, falsified, witness = b
    >>> round(b.ratio, 4), witness.label
    (0.9549, 'constant delay 1.57')
    >>> print(b.summary())
    delay bracket (delta = 0.5): certified 1.5 (3/2 theorem) <= true bound <= falsified
    1.5708; ratio 0.9549; exact constant-delay margin 1.5708
      witness: constant delay tau = 1.5708
    """

    def __new__(cls, certified, falsified, witness, *, method="", delta=0.0, exact_margin=np.nan,
                searched=0, seconds=0.0, certificate=None):
        self = super().__new__(cls, float(certified), float(falsified), witness)
        self.method = method
        self.delta = delta
        self.exact_margin = float(exact_margin)
        self.searched = int(searched)
        self.seconds = float(seconds)
        self.certificate = certificate
        return self

    @property
    def ratio(self) -> float:
        """certified / falsified (1: the bracket is closed; nan if falsified is inf)."""
        return self.certified / self.falsified if math.isfinite(self.falsified) and \
            self.falsified > 0 else float("nan")

    def summary(self) -> str:
        """Two lines: the bracket with its ratio, and the witness.

        Returns
        -------
        str
        """
        wit = self.witness.description if self.witness is not None else "none found"
        return (f"delay bracket (delta = {self.delta}): certified {self.certified:.6g} "
                f"({self.method}) <= true bound <= falsified {self.falsified:.6g}; ratio "
                f"{self.ratio:.4f}; exact constant-delay margin {self.exact_margin:.6g}\n"
                f"  witness: {wit}")

    def __repr__(self) -> str:
        return (f"DelayBracket(certified={self.certified:.6g}, falsified={self.falsified:.6g}, "
                f"ratio={self.ratio:.4f}, method={self.method!r}, witness={self.witness!r})")


def _label(method: str, order: int | None, given: bool) -> str:
    """Name of what certified the lower end ("given" when the caller supplied it)."""
    if given:
        return "given"
    if method == "bessel-legendre" or method in TV_METHODS:

        return f"{method} N={method_order(method, order)}"  # order None: the default
    return method


def _critical_omega(A, Ad, margin) -> float:
    """Frequency of the root on the imaginary axis at the exact margin."""

    if not math.isfinite(margin) or margin <= 0:
        return 1.0
    roots = characteristic_roots(A, Ad, margin)
    k = int(np.argmax(roots.real))
    return float(abs(roots[k].imag)) or 1.0


def _check_families(families, periods, amplitudes):

    if isinstance(families, str):
        raise LMIOptionError(f"families must be a sequence of family names, got the string "
                             f"{families!r}; e.g. ({families!r},)")
    bad = [f for f in families if f not in FAMILIES]
    if bad or not families:
        raise LMIOptionError(f"unknown delay families {bad}; choose from {FAMILIES}")
    sizes = []
    for name, vals in (("periods", periods), ("amplitudes", amplitudes)):
        v = np.asarray(vals)
        if v.dtype.kind not in "fiu" or v.ndim != 1:
            raise LMIOptionError(f"{name} must be a 1-D sequence of real numbers, got "
                                 f"{str(vals)[:80]!r}" + (" (complex values are refused)"
                                                        if v.dtype.kind == "c" else ""))
        v = v.astype(float)
        if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise LMIOptionError(f"{name} must hold positive finite numbers, got {vals!r}")
        sizes.append(v.size)
    signals = len(families) * sizes[0] * sizes[1]
    if signals > _MAX_SIGNALS:
        raise LMIOptionError(
            f"{len(families)} families x {sizes[0]} periods x {sizes[1]} amplitudes = "
            f"{signals} delay signals, each a bisection of Floquet computations; at most "
            f"{_MAX_SIGNALS} are accepted (the defaults search "
            f"{len(FAMILIES) * len(_PERIODS) * 2})")
    if np.any(np.asarray(amplitudes, dtype=float) > 1):
        raise LMIOptionError(f"amplitudes are fractions of the slope-limited height, <= 1; "
                             f"got {amplitudes!r}")


def _check_options(delta, tol, resolution):

    _, delta = check_delay(0.0, delta)
    tol = check_tol(tol)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) \
            or not 8 <= resolution <= 400:
        raise LMIOptionError(f"resolution must be an integer in 8..400, got {resolution!r}")
    return delta, tol, int(resolution)


def _check_given(certified, margin, n_lambda=None):
    """A given certified bound is a number in [0, exact constant-delay margin]; n_lambda a
    small count. Returns n_lambda."""

    if certified is not None:
        c = check_number(certified, "certified", nonneg=True)
        if math.isfinite(margin) and c > margin * (1 + 1e-6):
            raise LMIOptionError(
                f"certified = {c:g} is above the exact delay margin {margin:g} of constant "
                "delays (they are among the delays |tau'| <= delta allows), so it cannot be a "
                "certified bound")
    if n_lambda is not None:
        if isinstance(n_lambda, bool) or not isinstance(n_lambda, (int, np.integer)) \
                or not 0 <= n_lambda <= _MAX_N_LAMBDA:
            raise LMIOptionError(f"n_lambda must be an integer in 0..{_MAX_N_LAMBDA}, got "
                                 f"{n_lambda!r}")
        n_lambda = int(n_lambda)
    return n_lambda


def delay_bracket_system(
    A: Any,
    Ad: Any,
    delta: float | None,
    *,
    method: str = "extended-product",
    order: int | None = 2,
    tol: float = 1e-3,
    resolution: int = _RESOLUTION,
    families: Sequence[str] = FAMILIES,
    periods: Sequence[float] = _PERIODS,
    amplitudes: Sequence[float] = (1.0, 0.5),
    certified: float | None = None,
    solver: str | None = None,
    refine: bool = True,
) -> DelayBracket:
    r"""Bracket the largest stable delay bound of :math:`\dot x = Ax + A_dx(t-\tau(t))`.

    Parameters
    ----------
    A, Ad : array_like, shape (n, n)
    delta : float or None
        Bound on :math:`|\dot\tau|` (0: constant delay; None: unknown, searched
        with slopes up to 0.999).
    method, order : str, int
        The LMI of the certified end (default ``"extended-product"`` of order 2, the
        strongest LMI whose search takes under 120 s on a 2 x 2 system,
        ``benchmarks/README.md``; for a constant delay it is the Bessel-Legendre
        LMI of order 2).
    tol : float
        Relative resolution of both ends (bisection tolerance).
    resolution : int
        Grid points per delay bound of the Floquet computation (doubled to
        confirm a witness).
    families : sequence of str
        Delay families searched (subset of :data:`FAMILIES`).
    periods : sequence of float
        Periods searched, in multiples of :math:`2\pi/\omega_c` (the root on the
        imaginary axis at the exact margin is :math:`\pm i\omega_c`).
    amplitudes : sequence of float
        Signal heights as fractions of the largest the slope bound allows.
    certified : float, optional
        A certified bound already computed (skips the LMI search). Only signals
        higher than the certified bound are searched (lower ones cannot
        destabilize).
    solver : str, optional
    refine : bool, default True
        Refine the best threshold signals into rate-limited bang-bang waves
        (:mod:`~tvof_control.analysis.bangbang`: full-rate ramps and rests of
        optimized lengths; a few hundred more Floquet evaluations).

    Returns
    -------
    DelayBracket
        ``(certified, falsified, witness)``; ``witness`` is the destabilizing
        :class:`DelayWitness` (constant at the exact margin when no periodic
        signal does better; None if the system is delay-independently stable
        and nothing was found).

    Raises
    ------
    ShapeError
        ``A`` or ``Ad`` not square of one size.
    LMIOptionError
        An invalid ``delta``, ``tol``, ``resolution``, family, period or amplitude.

    Examples
    --------
    :math:`\dot x = -x(t-\tau(t))` with :math:`|\dot\tau| \le 0.5`: the 3/2
    theorem certifies 1.5 for every delay signal (given, so no LMI is solved), and
    the exact constant-delay margin is pi/2. One family at one period is searched:

    >>> b = delay_bracket_system([[0.0]], [[-1.0]], 0.5, certified=1.5, tol=1e-2,
    ...                          families=("triangle",), periods=(1.0,), amplitudes=(1.0,))
    >>> b
    DelayBracket(certified=1.5, falsified=1.5708, ratio=0.9549, method='given',
                 witness=DelayWitness(constant delay tau = 1.5708))
    >>> b.searched, b.exact_margin == b.falsified
    (1, True)
    """

    t0 = time.perf_counter()
    delta, tol, resolution = _check_options(delta, tol, resolution)
    _check_families(families, periods, amplitudes)  # before any work
    A = check_square(A, "A")
    Ad = check_square(Ad, "Ad", A.shape[0])
    margin = float(delay_margin(A, Ad))
    cap = margin * (1 + 1e-6) if math.isfinite(margin) else None
    cert_obj = None
    given = certified is not None
    _check_given(certified, margin)
    if delta == 0 and method in TV_METHODS:
        method = "bessel-legendre"  # the same LMI for a constant delay (theory/lmi 3b)
    if certified is None:
        res = max_certified_delay_system(A, Ad, delta, method, order=order,
                                         tol=tol * max(1.0, margin if cap else 1.0),
                                         sigma_max=cap, solver=solver, full_output=True)
        certified, cert_obj = res.sigma, res.certificate
    label = _label(method, order, given)
    wit, fals, nev = _falsify(A, Ad, delta, margin, tol, resolution, tuple(families), None,
                              floor=certified, periods=tuple(periods),
                              fractions=tuple(amplitudes), refine=bool(refine))
    return DelayBracket(certified, fals, wit, method=label, delta=delta, exact_margin=margin,
                        searched=nev, seconds=time.perf_counter() - t0, certificate=cert_obj)


def _falsify(A, Ad, delta, margin, tol, resolution, families, lam, bound=None, floor=0.0,
             periods=_PERIODS, fractions=(1.0, 0.5), refine=True):
    """(witness, falsified, evaluations) for one system."""
    bound = margin if bound is None else bound
    const = (DelayWitness("constant", margin, margin, lam=lam,
                          details={"why": "exact constant-delay margin (root on the axis)"})
             if math.isfinite(margin) else None)
    if delta == 0 or not math.isfinite(bound):
        return const, margin, 0
    rate = 0.999 if delta is None else delta
    omega = _critical_omega(A, Ad, margin)
    s = _Search(A, Ad, rate, omega, resolution, tol, lam, families, periods,
                fractions=fractions, refine=refine)
    # The monodromy matrices are small (tens to hundreds of rows): BLAS threads only
    # contend there (measured 6x slower with the default threads on a loaded 2-core
    # machine), so the search runs on one.
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        w = s.run(bound, floor)
    if w is not None and w.tau_high < margin:
        return w, w.tau_high, s.evaluations
    return const, margin, s.evaluations


def delay_bracket(
    S: Any,
    K1: Any,
    lambda_range: Sequence[float],
    delta: float | None,
    *,
    method: str = "bessel-legendre",
    order: int | None = 2,
    tol: float = 1e-3,
    resolution: int = _RESOLUTION,
    n_lambda: int = 2,
    families: Sequence[str] = FAMILIES,
    periods: Sequence[float] = _PERIODS,
    amplitudes: Sequence[float] = (1.0, 0.5),
    certified: float | None = None,
    solver: str | None = None,
    refine: bool = True,
) -> DelayBracket:
    r"""Bracket the largest stable delay bound of the observer error systems.

    :math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau(t))` for every
    :math:`\lambda\in[\lambda_{\min},\lambda_{\max}]` (:doc:`/theory/observer`).
    The certified end is :func:`tvof_control.lmi.max_certified_delay` (common LK
    matrices: valid under switching); the falsified end searches the delay
    families for the lambda of the exact margin and for ``n_lambda`` lambdas
    evenly spread over the range (each only below the best height found so far).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_range : (float, float)
        Bounds of the Laplacian eigenvalues, ``0 < lambda_min <= lambda_max``.
    delta : float or None
        Bound on :math:`|\dot\tau|` (0: constant delay; None: unknown).
    method, order, tol, resolution, families, periods, amplitudes, certified, solver, refine
        As in :func:`delay_bracket_system` (optional).
    n_lambda : int
        Lambdas searched besides the one of the exact margin (>= 2: the ends).

    Returns
    -------
    DelayBracket
        The witness's ``lam`` names the Laplacian eigenvalue it destabilizes.

    Raises
    ------
    ShapeError
        ``S`` or ``K1`` not square of one size.
    LMIOptionError
        An invalid lambda range, ``delta``, ``tol`` or search option.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> b = delay_bracket(S, K1, (0.5, 2.0), 0.0, order=1, tol=1e-2)
    >>> b.certified <= b.falsified
    True
    """

    t0 = time.perf_counter()
    delta, tol, resolution = _check_options(delta, tol, resolution)
    _check_families(families, periods, amplitudes)  # before any work
    S = check_square(S, "S")
    K1 = check_square(K1, "K1", S.shape[0])
    lo, hi = check_lambda_range(lambda_range)
    margin, lam_star = observer_delay_margin(S, K1, (lo, hi))
    margin = float(margin)
    cap = margin * (1 + 1e-6) if math.isfinite(margin) else None
    cert_obj = None
    given = certified is not None
    n_lambda = _check_given(certified, margin, n_lambda)
    if certified is None:
        res = max_certified_delay(S, K1, (lo, hi), delta, method, order=order,
                                  tol=tol * max(1.0, margin if cap else 1.0), sigma_max=cap,
                                  solver=solver, full_output=True)
        certified, cert_obj = res.sigma, res.certificate
    label = _label(method, order, given)
    lam0 = float(lam_star) if math.isfinite(margin) else hi
    opts = {"floor": certified, "periods": tuple(periods), "fractions": tuple(amplitudes),
            "refine": bool(refine)}
    wit, fals, nev = _falsify(S, -lam0 * K1, delta, margin, tol, resolution, tuple(families),
                              lam0, **opts)
    if delta != 0 and math.isfinite(fals):
        for lam in np.linspace(lo, hi, max(2, int(n_lambda))):
            if abs(lam - lam0) <= 1e-12 * hi:
                continue
            Ad = -lam * K1
            w2, f2, n2 = _falsify(S, Ad, delta, margin, tol, resolution, tuple(families),
                                  float(lam), bound=fals, **opts)
            nev += n2
            if w2 is not None and w2.kind != "constant" and f2 < fals:
                wit, fals = w2, f2
    return DelayBracket(certified, fals, wit, method=label, delta=delta, exact_margin=margin,
                        searched=nev, seconds=time.perf_counter() - t0, certificate=cert_obj)


def bracket_study(S: Any, K1: Any, lambda_range: Sequence[float],
                  deltas: Sequence[float] = (0.0, 0.01, 0.1, 0.5), *,
                  certified: float | Sequence[float] | None = None,
                  certified_by: str | Sequence[str] | None = None,
                  search: str = "full", **kwargs: Any) -> dict[str, Any]:
    r"""The data of the delay-bracket table / figure for an observer gain.

    For each delta, :func:`delay_bracket`: the true largest stable delay bound
    :math:`\sigma^\star(\delta)` of :math:`\dot\eta = S\eta - \lambda K_1
    \eta(t-\tau(t))`, :math:`\lambda\in[\lambda_{\min},\lambda_{\max}]`,
    :math:`|\dot\tau|\le\delta`, lies in [certified, falsified]
    (:doc:`/theory/lmi`, section 8). This is what the CLI summary prints (one line
    per delta) and what the delay-study figure draws
    (:func:`tvof_control.plotting.plot_delay_study`: a bar from certified to
    falsified per delta, the witness named in the legend, the exact margin as a
    horizontal line).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_range : (float, float)
        Bounds of the Laplacian eigenvalues, ``0 < lambda_min <= lambda_max``.
    deltas : sequence of float, shape (D,)
        Bounds on :math:`|\dot\tau|` (0: constant delay).
    certified : float or sequence of float, shape (D,), optional
        Certified bounds already computed, one per delta (a float: the same for
        every delta); skips the LMI searches.
    certified_by : str or sequence of str, optional
        What certified them (one name, or one per delta), for the ``methods``
        entry; default the LMI method of ``kwargs``.
    search : {"full", "quick"}, default "full"
        ``"full"``: every family of :data:`FAMILIES` at both amplitude fractions
        (the defaults of :func:`delay_bracket`); ``"quick"``: the settings of
        :data:`QUICK_SEARCH` (triangle and trapezoidal waves at the largest
        slope-limited height: about a fifth of the Floquet evaluations). Options
        in ``kwargs`` override either.
    **kwargs
        Passed to :func:`delay_bracket` (``method``, ``order``, ``tol``, ...).

    Returns
    -------
    dict
        ``deltas`` (ndarray, shape (D,)), ``certified``, ``falsified``, ``ratio``
        (ndarrays, shape (D,)), ``method`` (str: the first row's), ``methods``
        (list of str, one per delta), ``witness`` (list of str: descriptions),
        ``witnesses`` (list of :class:`DelayWitness` or None), ``exact_margin``
        (float), ``searched`` (ndarray of int: Floquet evaluations per delta),
        ``search`` (str), ``seconds`` (float).

    Raises
    ------
    LMIOptionError
        An unknown ``search``, ``certified`` or ``certified_by`` of the wrong
        length, or an invalid option of :func:`delay_bracket`.

    Examples
    --------
    A constant delay costs no search: the falsified end is the exact margin.

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> d = bracket_study(S, K1, (0.5, 2.0), deltas=(0.0,), certified=0.7,
    ...                   certified_by="wirtinger")
    >>> d["certified"].tolist(), d["falsified"].round(4).tolist(), d["methods"]
    ([0.7], [0.7854], ['wirtinger'])
    >>> d["witness"][0]
    'constant delay tau = 0.785398, lambda = 2'
    """

    if search not in SEARCHES:
        raise LMIOptionError(f"search must be one of {sorted(SEARCHES)}, got {search!r}")
    opts = {**SEARCHES[search], **kwargs}
    ds = [float(d) for d in deltas]
    cert = _per_delta(certified, len(ds), "certified")
    by = _per_delta(certified_by, len(ds), "certified_by")
    t0 = time.perf_counter()
    rows = []
    for d, c, m in zip(ds, cert, by, strict=True):
        b = delay_bracket(S, K1, lambda_range, d, certified=c, **opts)
        if m is not None:
            b.method = str(m)
        rows.append(b)
    return {
        "deltas": np.asarray(ds, dtype=float),
        "certified": np.array([b.certified for b in rows]),
        "falsified": np.array([b.falsified for b in rows]),
        "ratio": np.array([b.ratio for b in rows]),
        "method": rows[0].method if rows else "",
        "methods": [b.method for b in rows],
        "witness": [b.witness.description if b.witness is not None else "" for b in rows],
        "witnesses": [b.witness for b in rows],
        "exact_margin": rows[0].exact_margin if rows else float("nan"),
        "searched": np.array([b.searched for b in rows], dtype=int),
        "search": search,
        "seconds": time.perf_counter() - t0,
    }


def _per_delta(value: Any, n: int, name: str) -> list[Any]:
    """``value`` repeated n times (None or a scalar), or checked to be n long."""
    if value is None or isinstance(value, (str, int, float, np.floating, np.integer)):
        return [value] * n
    out = list(value)
    if len(out) != n:

        raise LMIOptionError(f"{name} needs one value per delta ({n}), got {len(out)}")
    return out

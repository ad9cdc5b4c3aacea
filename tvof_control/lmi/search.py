"""The largest certified delay: bisection over one compiled problem (internal).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from ..errors import LMIOptionError
from ..spectral import UnstableAtZeroDelayError
from ..utils.time_limit import report_progress
from .blocks import method_order
from .certificate import Certificate
from .core import check_number, check_tol
from .problem import DelaySearch

# --------------------------------------------------------------------------- largest sigma


def _bisect(feasible, lo: float, hi: float, tol: float) -> float:
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _max_delay(feasible, tol: float, sigma_max: float | None) -> float:
    """Bisection on a feasibility oracle (used by the synthesis objective)."""
    if not feasible(0.0):
        return 0.0
    if sigma_max is not None:
        hi = float(sigma_max)
        if feasible(hi):
            return hi
    else:
        hi = 0.5
        while feasible(hi):
            hi *= 2.0
            if hi > 1e4:
                return hi / 2
    return _bisect(feasible, 0.0, hi, tol)


#: Doubling stops here: a delay bound beyond it is reported as the bound itself.
_SIGMA_CAP = 1e4


def _search_sigma(evaluate: Callable[[float], Certificate], tol: float,
                  sigma_max: float | None,
                  lower: float = 0.0) -> tuple[float, Certificate | None, tuple[float, float]]:
    """Largest sigma with a feasible certificate, to ``tol``, from below (bisection).

    ``lower`` is a sigma known to be certifiable (by a cheaper member of the
    hierarchy); the bisection starts from it, and if no probe above it succeeds
    it is certified itself at the end (searching below it if, numerically, it is
    not). No solve is spent at sigma = 0: if nothing in (0, hi] is certified the
    search descends to within ``tol`` of 0 and reports 0.0 without a certificate.
    (The solver's margin t(sigma) is no help for a secant step: it is flat, about
    -1e-9, on the infeasible side.) Every accepted sigma carries a numpy-checked
    certificate.
    """
    lo, clo = lower, None
    if sigma_max is not None:
        hi = float(sigma_max)
        if hi <= lo:
            lo = 0.0
        chi = evaluate(hi)
        if chi.feasible:
            return hi, chi, (hi, hi)
    else:
        hi = max(0.5, 2.0 * lo)
        while True:
            chi = evaluate(hi)
            if not chi.feasible:
                break
            lo, clo = hi, chi
            hi *= 2.0
            if hi > _SIGMA_CAP:
                return lo, clo, (lo, lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        c = evaluate(mid)
        if c.feasible:
            lo, clo = mid, c
        else:
            hi = mid
    if clo is None and lo > 0:
        c = evaluate(lo)
        if c.feasible:
            return lo, c, (lo, hi)
        return _search_sigma(evaluate, tol, lo)
    return (lo, clo, (lo, hi)) if clo is not None else (0.0, None, (0.0, hi))


def _run_search(make_problem, tol, sigma_max, solver, lower=0.0, extra_time=0.0) -> DelaySearch:
    """Bisection on ONE parametrized problem (built at the first sigma, then moved)."""
    t_start = time.perf_counter() - extra_time
    times: list[float] = []
    state: dict[str, Any] = {}

    def evaluate(s: float) -> Certificate:
        t0 = time.perf_counter()
        if "p" not in state:
            state["p"] = make_problem(s)
            state["compile"] = time.perf_counter() - t0
        elif state["p"].parametric:
            state["p"].set_sigma(s)
        else:  # "paper" or a decay rate: the vertices themselves depend on sigma
            state["p"] = make_problem(s)
        report_progress("delay search", f"sigma = {s:.6g}", len(times) + 1)
        cert = state["p"].solve(solver)
        times.append(time.perf_counter() - t0)
        return cert

    sigma, cert, bracket = _search_sigma(evaluate, tol, sigma_max, lower)
    return DelaySearch(float(sigma), cert, len(times), tuple(times), state.get("compile", 0.0),
                       time.perf_counter() - t_start, bracket)


def _warm_bracket(margin_fn, cheap_search, sigma_max, method, order, lyapunov):
    """(lower, upper, seconds): a cheap certified lower bound and the exact upper bound.

    Upper: no sound certificate exceeds the exact constant-delay margin (constant
    delays are admissible for every delta), so the search stops there (a
    certificate AT it would expose an unsound LMI; the soundness tests look).
    Lower: order N >= 1 certifies everything order 0 (jensen) does (the hierarchy
    is monotone, :doc:`/theory/lmi` section 3), and the jensen LMI is several
    times cheaper, so its largest sigma starts the bisection.
    """

    t0 = time.perf_counter()
    try:
        margin = float(margin_fn())
    except UnstableAtZeroDelayError:
        return 0.0, 0.0, time.perf_counter() - t0
    upper = sigma_max
    if math.isfinite(margin):
        cap = margin * (1 + 1e-6)
        upper = cap if upper is None else min(upper, cap)
    lower = 0.0
    if method != "paper" and method_order(method, order) >= 1 and lyapunov == "common":
        lower = cheap_search(upper).sigma
    return lower, upper, time.perf_counter() - t0


def _check_search_options(tol, sigma_max):
    tol = check_tol(tol)
    if sigma_max is not None:
        sigma_max = check_number(sigma_max, "sigma_max", positive=True)
        if sigma_max > _SIGMA_CAP:
            raise LMIOptionError(f"sigma_max must be <= {_SIGMA_CAP:g}, got {sigma_max:g}")
    return tol, sigma_max

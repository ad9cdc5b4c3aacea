"""The LMI core: tolerances and bounds, argument checks, symmetrization and the solve loop.

Internal-but-public: every certification module (observer, system, network) and the
analysis package share these; they are not part of the user-facing API.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import sys
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import LMIError, LMIOptionError, ShapeError
from ..model.delay import check_delay_bounds
from ..utils.time_limit import check_time, solver_time_options
from ..utils.validate import real_number
from .blocks import MAX_ORDER, METHODS, method_order
from .budget import solvers_within_budget
from .certificate import finite_square
from .timevarying import TV_METHODS

#: Bound on the LK matrices once the Lyapunov matrix is normalized (P <= I).
RHO = 1e4


#: Synthesis normalization: 1 <= sigma(X) <= RHO_X, other matrices <= RHO_SYN.
RHO_X = 3.0


RHO_SYN = 100.0


#: Default line-search grid for the descriptor scalar eps (P3 = eps * P2).
EPS_GRID = (0.1, 0.3, 1.0, 3.0)


#: An eps whose synthesis margin t exceeds this (LK matrices <= 100 I, 1 <= X <= 3)
#: and whose K1 re-certifies ends the eps line search.
GOOD_MARGIN = 1e-3


#: Methods that take ``order=N`` (the Bessel-Legendre order).
ORDER_METHODS = ("bessel-legendre",) + TV_METHODS




#: Smallest bisection tolerance accepted (relative to max(1, sigma)).
MIN_TOL = 1e-9


#: Solvers that handle the semidefinite cone and are known to cvxpy.
SDP_SOLVERS = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA")


# One thread: these SDPs are small and threading overhead dominates. (Clarabel is an
# interior-point solver: cvxpy's warm_start=True only lets it update the data of a
# solver already set up, when presolve and chordal decomposition are off; measured,
# that did not pay on these problems -- benchmarks/README.md.)
SOLVER_OPTIONS = {cp.CLARABEL: {"max_threads": 1}}


# the synthesis only has to produce K1 (re-certified afterwards): looser tolerances
SYNTHESIS_OPTIONS = {
    cp.CLARABEL: {"max_threads": 1, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7}
}


# --------------------------------------------------------------------------- checks


def check_delay(sigma: float, delta: float | None) -> tuple[float, float | None]:
    # one checker for Assumption 4's bounds; delta=None: derivative unknown
    return check_delay_bounds(sigma, delta, unknown_rate=True)


def check_number(x: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """A finite real option value (``positive``: > 0, ``nonneg``: >= 0), else LMIOptionError."""
    return real_number(x, name, error=LMIOptionError, positive=positive, nonnegative=nonneg)


def check_tol(tol: Any, name: str = "tol") -> float:
    v = check_number(tol, name, positive=True)
    if v < MIN_TOL:
        raise LMIOptionError(f"{name} = {v:g} is below the smallest supported {MIN_TOL:g} "
                             "(the bisection could not terminate in floating point)")
    return v


def check_solver(solver: Any) -> str | None:
    if solver is None:
        return None
    if not isinstance(solver, str):
        raise LMIOptionError(f"solver must be a solver name (str) or None, got {solver!r}")
    name = solver.upper()
    usable = [s for s in SDP_SOLVERS if s in cp.installed_solvers()]
    if name not in usable:
        why = ("is not installed" if name in SDP_SOLVERS
               else "is not a semidefinite-programming solver known to cvxpy")
        raise LMIOptionError(f"solver {solver!r} {why}; choose one of {usable} or None "
                             "(Clarabel, SCS as fallback)")
    return name


def check_square(M: Any, name: str, n: int | None = None) -> np.ndarray:
    return finite_square(M, name, n, ShapeError)


def check_method(method: Any, order: Any = None) -> tuple[str, int]:
    """Validate ``method`` and ``order``; returns (method, Bessel-Legendre order)."""
    if method not in METHODS:
        raise LMIOptionError(f"unknown method {method!r}; choose one of {METHODS}")
    if order is not None:
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
            raise LMIOptionError(f"order must be an integer, got {order!r}")
        order = int(order)
        if method in ORDER_METHODS and not 0 <= order <= MAX_ORDER:
            raise LMIOptionError(f"order must be in 0..{MAX_ORDER} for {method!r}, "
                                 f"got {order}")
        own = {"jensen": 0, "wirtinger": 1}.get(method)
        if method == "paper" or (own is not None and order != own):
            raise LMIOptionError(
                f"method={method!r} has no order {order}; use method='bessel-legendre', "
                f"order={order} (jensen is order 0, wirtinger order 1)")
    if method == "paper":
        warnings.warn(
            "method='paper' is the printed LMI (7) reconstructed as printed; its soundness "
            "is unknown (see the LMI theory page). Do not rely on it.",
            UserWarning,
            stacklevel=3,
        )
    return method, method_order(method, order)


def check_lambda_range(lambda_range: Sequence[float]) -> tuple[float, float]:
    """``(lo, hi)``: a pair of finite real numbers ``0 < lo <= hi`` (ShapeError otherwise)."""
    pair = ("lambda_range must be a pair (lambda_min, lambda_max) of finite real numbers "
            "with 0 < lambda_min <= lambda_max (the extreme Laplacian eigenvalues)")
    complex_values = False
    with contextlib.suppress(TypeError, ValueError):
        complex_values = np.iscomplexobj(np.asarray(lambda_range))
    if complex_values:
        raise ShapeError(f"lambda_range must hold real numbers (Laplacian eigenvalues of an "
                         f"undirected graph), got complex values {lambda_range!r}")
    try:
        ndim = np.ndim(lambda_range)
    except (TypeError, ValueError):  # ragged nesting
        ndim = -1
    if isinstance(lambda_range, (str, bytes, Mapping)) or ndim != 1:
        raise ShapeError(f"{pair}, got {lambda_range!r}")
    vals = list(lambda_range)
    if len(vals) != 2:
        raise ShapeError(f"{pair}, got {len(vals)} values {lambda_range!r}")
    for k, x in enumerate(vals):
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer,
                                                                  np.floating)):
            raise ShapeError(f"lambda_range[{k}] must be a real number, got {x!r}")
        if not math.isfinite(float(x)):
            raise ShapeError(f"lambda_range[{k}] must be finite, got {x!r}")
    lo, hi = (float(x) for x in vals)
    if lo <= 0:
        raise ShapeError(f"Laplacian eigenvalues must be > 0 (Assumption 1), got "
                         f"lambda_range[0] = {lo:g}")
    if lo > hi:
        raise ShapeError(f"{pair}, got lambda_min = {lo:g} > lambda_max = {hi:g}")
    return lo, hi


def check_flag(value: Any, name: str) -> bool:
    """A bool option (True / False, numpy bools too); anything else is LMIOptionError
    (``augmented="yes"`` or ``1`` would otherwise be truthy by accident)."""
    if not isinstance(value, (bool, np.bool_)):
        raise LMIOptionError(f"{name} must be True or False, got {value!r}")
    return bool(value)


# --------------------------------------------------------------------------- algebra


def bmat(rows: list[list[Any]]) -> Any:
    """``cp.bmat`` when any block is a cvxpy expression, ``np.block`` otherwise."""
    if any(isinstance(b, cp.Expression) for row in rows for b in row):
        return cp.bmat(rows)
    return np.block(rows)




def value_of(x: cp.Variable) -> float:
    return float(x.value) if x.value is not None else float("nan")


def norm_bound(M: Any, rho: float) -> Any:
    r, c = M.shape
    return cp.bmat([[rho * np.eye(r), M], [M.T, rho * np.eye(c)]]) >> 0


@contextlib.contextmanager
def silenced():
    """Keep solver output off stdout/stderr (Python streams and file descriptors 1, 2)."""
    saved: list[tuple[int, int]] = []
    devnull = None
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            for stream in (sys.__stdout__, sys.__stderr__):
                with contextlib.suppress(AttributeError, OSError, ValueError):
                    stream.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            for fd in (1, 2):
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(devnull, fd)
                except OSError:
                    continue
            yield
        finally:
            for fd, dup in saved:
                os.dup2(dup, fd)
                os.close(dup)
            if devnull is not None:
                os.close(devnull)


def solve(problem: cp.Problem, solver: str | None,
           options: dict | None = None, max_memory: Any = None) -> tuple[str, str]:
    options = SOLVER_OPTIONS if options is None else options
    order = [solver] if solver is not None else [cp.CLARABEL, cp.SCS]
    # sized before the solver allocates (LMISizeError when no solver of the order fits)
    order = solvers_within_budget(problem, order, "the LMI", max_memory)
    status = "not solved"
    used = order[0]
    for s in order:
        used = s
        check_time(f"the {s} solve")
        try:
            with warnings.catch_warnings(), silenced():
                warnings.simplefilter("ignore")
                problem.solve(solver=s, verbose=False,
                              **solver_time_options(s, options.get(s, {})))
            status = str(problem.status)
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}"
            continue
        except ValueError as exc:
            if "NaN or Inf" not in str(exc):
                raise
            raise LMIError("the LMI's coefficients are not finite numbers (an overflow): a "
                           "delay bound, a Laplacian eigenvalue or a gain is too large; "
                           "rescale the problem (e.g. time in other units)") from None
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.UNBOUNDED):
            break
        check_time(f"the {s} solve (status {status})")  # a solver stopped by its time limit
    return str(used), status


def eps_search_order(eps_grid: Sequence[float]) -> list[float]:
    """The eps grid ordered by distance from 1 in log scale (ties: the smaller first)."""
    if isinstance(eps_grid, (str, bytes)):
        raise LMIOptionError(f"eps_grid must hold positive finite numbers, got {eps_grid!r}")
    try:
        grid = [real_number(e, "eps_grid", error=LMIOptionError) for e in eps_grid]
    except (TypeError, ValueError) as exc:
        raise LMIOptionError(f"eps_grid must hold positive finite numbers, got {eps_grid!r}") \
            from exc
    if not grid or not all(math.isfinite(e) and e > 0 for e in grid):
        raise LMIOptionError(f"eps_grid must hold positive finite numbers, got {eps_grid!r}")
    return sorted(dict.fromkeys(grid), key=lambda e: (abs(math.log(e)), e))

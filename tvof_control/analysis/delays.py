r"""The delay study of an observer gain as a result object: certified delay bounds per LMI
method and delay-rate bound, the exact constant-delay margin and the certified-vs-falsified
bracket.

Computing lives here; :mod:`tvof_control.plotting` only draws a :class:`DelayStudy` it
is given (a :class:`DelayStudy` is a read-only mapping with the keys of the dict that
``plot_delay_study(results=...)`` takes).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..lmi import certify_observer_gain, max_certified_delay
from ..spectral import observer_delay_margin
from .bracket import bracket_study

__all__ = ["BRACKET_TOL", "DelayStudy", "delay_study", "estimate_certification_cost",
           "with_bracket"]

#: Relative resolution of the bracket's falsified end in a delay study.
BRACKET_TOL = 1e-2

_KEYS = ("certified", "margin", "lambda_at_margin", "deltas", "bracket", "seconds")


@dataclass(frozen=True, eq=False)
class DelayStudy(Mapping):
    """Result of :func:`delay_study`.

    Attributes
    ----------
    certified : dict of str to ndarray, shape (D,)
        Per LMI method, the largest certified sigma at each delta.
    margin : float
        The exact constant-delay margin over the lambda range (inf if none).
    lambda_at_margin : float
        The Laplacian eigenvalue where it is reached.
    deltas : ndarray, shape (D,)
        The delay-rate bounds.
    bracket : dict or None
        :func:`~tvof_control.analysis.bracket_study` at the study's deltas (its certified
        end the best certified sigma per delta), or None.
    seconds : float
        Wall time of the study.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> res = delay_study(S, 0.5 * np.eye(2), (0.5, 2.0), deltas=[0.0], methods=["jensen"],
    ...                   tol=1e-2, bracket=None)
    >>> sorted(res), round(res["margin"], 4)
    (['bracket', 'certified', 'deltas', 'lambda_at_margin', 'margin', 'seconds'], 0.7854)
    """

    certified: dict[str, np.ndarray]
    margin: float
    lambda_at_margin: float
    deltas: np.ndarray
    bracket: dict[str, Any] | None
    seconds: float

    def __getitem__(self, key: str) -> Any:
        if key not in _KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(_KEYS)

    def __len__(self) -> int:
        return len(_KEYS)

    def best_certified(self) -> tuple[list[float], list[str]]:
        """Per delta, the largest certified sigma over the methods and that method's name."""
        return best_certified(self.certified, self.deltas.size)

    def plot(self, ax: Any = None, *, sigma: float | None = None) -> Any:
        """Draw this study (:func:`tvof_control.plotting.plot_delay_study`)."""
        # python-control style convenience: plotting sits above analysis, so the
        # method imports it at call time (matplotlib loads only when a figure is drawn)
        from ..plotting.delays import plot_delay_study

        return plot_delay_study(self, ax=ax, sigma=sigma)

    def __repr__(self) -> str:
        methods = ", ".join(self.certified) or "no LMI"
        return (f"<DelayStudy: margin {self.margin:.6g} at lambda = {self.lambda_at_margin:.4g}, "
                f"{self.deltas.size} deltas, {methods}, bracket "
                f"{'yes' if self.bracket is not None else 'no'}, {self.seconds:.2f} s>")


def best_certified(certified: Mapping[str, Any], n: int) -> tuple[list[float], list[str]]:
    """Per delta, the largest certified sigma over the methods and the method's name."""
    best, by = [], []
    for k in range(n):
        vals = {m: float(np.asarray(v, dtype=float).ravel()[k]) for m, v in certified.items()}
        m = max(vals, key=lambda name: vals[name])
        best.append(vals[m])
        by.append(m)
    return best, by


def delay_study(S: Any, K1: Any, lambda_range: Sequence[float], deltas: Sequence[float] = (
        0.0, 0.01, 0.1, 0.5), methods: Sequence[str] = ("jensen", "wirtinger"), *,
        tol: float = 5e-3, bracket: str | None = "quick") -> DelayStudy:
    r"""Certified delay bounds per LMI method and delay-rate bound, the exact margin and the
    certified-vs-falsified bracket of the observer error systems.

    For :math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau(t))`,
    :math:`\lambda\in[\lambda_{\min},\lambda_{\max}]`, :math:`0\le\tau(t)\le\sigma`,
    :math:`|\dot\tau|\le\delta`: per method the largest sigma whose LMI is feasible
    (:func:`tvof_control.lmi.max_certified_delay`, bisection to ``tol``, capped at the
    exact margin), the exact constant-delay margin
    (:func:`tvof_control.spectral.observer_delay_margin`) and, with ``bracket``, the
    smallest destabilizing admissible delay found above the best certified sigma
    (:func:`tvof_control.analysis.bracket_study`, relative resolution
    :data:`BRACKET_TOL`).

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_range : (float, float)
        Bounds of the Laplacian eigenvalues, ``0 < lambda_min <= lambda_max``.
    deltas : sequence of float, shape (D,)
        Bounds on :math:`|\dot\tau|` (each < 1; 0 means a constant delay).
    methods : sequence of str
        LMI methods of :func:`tvof_control.lmi.max_certified_delay`.
    tol : float, default 5e-3
        Bisection tolerance on sigma.
    bracket : {"quick", "full"} or None, default "quick"
        The falsification search; None: no bracket.

    Returns
    -------
    DelayStudy

    Raises
    ------
    LMIOptionError
        An invalid delta, tolerance, method or search.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> res = delay_study(S, K1, (0.5, 2.0), deltas=[0.0], methods=["jensen"], tol=1e-2)
    >>> round(res.margin, 4), res.certified["jensen"].round(2).tolist()
    (0.7854, [0.69])
    >>> res.bracket["falsified"].round(4).tolist()
    [0.7854]
    """
    wall = time.perf_counter()
    margin, lam = observer_delay_margin(S, K1, lambda_range)
    cap = float(margin) if np.isfinite(margin) else None
    cert = {m: np.array([max_certified_delay(S, K1, lambda_range, float(d), m, tol=tol,
                                             sigma_max=cap) for d in deltas])
            for m in methods}
    ds = np.asarray(deltas, dtype=float)
    found = None
    if bracket is not None and cert:
        best, by = best_certified(cert, ds.size)
        found = bracket_study(S, K1, lambda_range, ds, certified=best, certified_by=by,
                              search=bracket, tol=BRACKET_TOL)
    return DelayStudy(cert, float(margin), float(lam), ds, found, time.perf_counter() - wall)


def with_bracket(results: Mapping[str, Any], S: Any, K1: Any, lambda_range: Sequence[float],
                 search: str | None = "quick") -> DelayStudy:
    """A :class:`DelayStudy` of certified delays computed elsewhere, with their bracket.

    ``results`` holds ``"certified"``, ``"margin"``, ``"lambda_at_margin"`` and
    ``"deltas"`` (the keys of a :class:`DelayStudy`); when it has no ``"bracket"`` and
    ``search`` is not None, the bracket is searched from the best certified sigma per
    delta (:func:`~tvof_control.analysis.bracket_study`; no LMI is solved).

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> res = {"certified": {"jensen": np.array([0.69])}, "margin": 0.785398,
    ...        "lambda_at_margin": 2.0, "deltas": np.array([0.0])}
    >>> with_bracket(res, S, 0.5 * np.eye(2), (0.5, 2.0)).bracket["falsified"].round(4)
    array([0.7854])
    """
    wall = time.perf_counter()
    ds = np.atleast_1d(np.asarray(results["deltas"], dtype=float))
    cert = {m: np.asarray(v, dtype=float) for m, v in results["certified"].items()}
    found = results.get("bracket")
    if found is None and search is not None and cert:
        best, by = best_certified(cert, ds.size)
        found = bracket_study(S, K1, lambda_range, ds, certified=best, certified_by=by,
                              search=search, tol=BRACKET_TOL)
    seconds = float(results.get("seconds", 0.0)) + time.perf_counter() - wall
    return DelayStudy(cert, float(results["margin"]), float(results["lambda_at_margin"]), ds,
                      found, seconds)


def estimate_certification_cost(S: Any, K1: Any, lambda_range: Sequence[float], sigma: float,
                                delta: float | None, method: str) -> float:
    """Wall time in seconds of one :func:`tvof_control.lmi.certify_observer_gain` solve,
    to budget a delay study (one study costs some tens of them).

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> estimate_certification_cost(S, 0.5 * np.eye(2), (0.5, 2.0), 0.3, 0.0, "jensen") > 0
    True
    """
    t0 = time.perf_counter()
    certify_observer_gain(S, K1, lambda_range, sigma, delta, method)
    return time.perf_counter() - t0

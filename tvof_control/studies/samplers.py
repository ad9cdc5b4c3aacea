"""Samplers for ``Study(n_samples=..., sampler=...)``: random and Latin-hypercube designs.

A sampler is any callable ``sampler(n, seed) -> list of n parameter dicts``;
the two here draw continuous parameters in boxes with
:mod:`scipy.stats.qmc` (Latin hypercube) or a seeded numpy Generator
(independent uniform draws). ``log=`` samples a parameter uniformly in its
logarithm (for bounds spanning decades). Both have a ``study_identity()`` so a
study's hash records the bounds, not just the class name.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from .errors import StudyError
from .validation import MAX_POINTS, MAX_SEED, check_count

__all__ = ["LatinHypercube", "RandomUniform"]


class _BoxSampler:
    kind = "box"

    def __init__(self, bounds: Mapping[str, tuple[float, float]], *,
                 log: Iterable[str] = ()) -> None:
        if not isinstance(bounds, Mapping) or not bounds:
            raise StudyError(f"{type(self).__name__} needs bounds={{name: (lo, hi), ...}}")
        self.bounds: dict[str, tuple[float, float]] = {}
        if isinstance(log, (str, bytes)) or not isinstance(log, Iterable):
            raise StudyError(f"log must be a list of bound names, got {log!r:.60}")
        self.log = tuple(log)
        for k, v in bounds.items():
            pair = list(v) if isinstance(v, (list, tuple)) else None
            if pair is None or len(pair) != 2 or not all(
                    isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))
                    for x in pair):
                raise StudyError(f"bounds[{k!r}] must be a pair of real numbers (lo, hi), got "
                                 f"{v!r:.60}")
            lo, hi = (float(x) for x in pair)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi
                    and math.isfinite(hi - lo)):
                raise StudyError(f"bounds[{k!r}] must be finite with lo < hi (and a finite "
                                 f"width), got ({lo}, {hi})")
            if k in self.log and lo <= 0:
                raise StudyError(f"bounds[{k!r}] must be positive to be sampled in log scale")
            self.bounds[str(k)] = (lo, hi)
        unknown = [k for k in self.log if k not in self.bounds]
        if unknown:
            raise StudyError(f"log names {unknown} have no bounds")

    def _unit(self, n: int, seed: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, n: int, seed: int) -> list[dict[str, float]]:
        """``n`` parameter dicts drawn with ``seed``."""
        n = check_count(n, "n_samples", minimum=1, maximum=MAX_POINTS)
        seed = check_count(seed, "seed", minimum=0, maximum=MAX_SEED)
        u = self._unit(n, seed)
        out = [dict.fromkeys(self.bounds, 0.0) for _ in range(n)]
        for j, (k, (lo, hi)) in enumerate(self.bounds.items()):
            if k in self.log:
                col = np.exp(np.log(lo) + u[:, j] * (np.log(hi) - np.log(lo)))
            else:
                col = lo + u[:, j] * (hi - lo)
            for i in range(n):
                out[i][k] = float(col[i])
        return out

    def study_identity(self) -> dict[str, Any]:
        """What identifies this sampler in a study definition."""
        return {"sampler": self.kind, "bounds": {k: list(v) for k, v in self.bounds.items()},
                "log": list(self.log)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.bounds!r}, log={self.log!r})"


class LatinHypercube(_BoxSampler):
    """Latin-hypercube samples in a box (``scipy.stats.qmc.LatinHypercube``, scrambled).

    Parameters
    ----------
    bounds : mapping of str to (float, float)
        Parameter name -> (lo, hi).
    log : iterable of str
        Names sampled uniformly in log scale (bounds must be positive).

    Examples
    --------
    >>> s = LatinHypercube({"sigma": (0.01, 0.5)})
    >>> pts = s(4, seed=0)
    >>> sorted(int(4 * (p["sigma"] - 0.01) / 0.49) for p in pts)   # one per stratum
    [0, 1, 2, 3]
    """

    kind = "latin_hypercube"

    def _unit(self, n: int, seed: int) -> np.ndarray:
        from scipy.stats import qmc

        rng = np.random.default_rng(seed)
        try:
            lhs = qmc.LatinHypercube(d=len(self.bounds), rng=rng)
        except TypeError:  # pragma: no cover - scipy < 1.15 names it seed
            lhs = qmc.LatinHypercube(d=len(self.bounds), seed=rng)
        return lhs.random(n)


class RandomUniform(_BoxSampler):
    """Independent uniform samples in a box (``numpy.random.default_rng(seed)``).

    Parameters
    ----------
    bounds : mapping of str to (float, float)
        ``name: (lo, hi)`` with finite ``lo < hi``.
    log : iterable of str
        Names sampled uniformly in log scale (their bounds must be positive).

    Raises
    ------
    StudyError
        Bad bounds, or a log-scale name without positive bounds.

    Examples
    --------
    A sampler is called as ``sampler(n, seed)`` (``Study(..., sampler=s,
    n_samples=n)`` does it):

    >>> from tvof_control.studies import RandomUniform
    >>> s = RandomUniform({"sigma": (0.01, 0.5), "gain": (0.1, 10.0)}, log=["gain"])
    >>> pts = s(3, seed=0)
    >>> [round(p["sigma"], 4) for p in pts], [round(p["gain"], 4) for p in pts]
    ([0.3221, 0.0301, 0.4085], [0.3464, 0.1079, 6.6913])
    >>> RandomUniform({"gain": (0.0, 1.0)}, log=["gain"])
    Traceback (most recent call last):
    ...
    tvof_control.errors.StudyError: bounds['gain'] must be positive to be sampled in log
    scale
    """

    kind = "random"

    def _unit(self, n: int, seed: int) -> np.ndarray:
        return np.random.default_rng(seed).random((n, len(self.bounds)))

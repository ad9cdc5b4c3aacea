"""What the paper's figure set needs beyond the simulation, computed before anything is drawn.

:func:`figure_results` computes, for a design, the characteristic roots (paper class) or
the network roots (directed / per-link delays) and, within a time budget, the delay
study; :func:`tvof_control.plotting.save_all_figures` and
:meth:`tvof_control.app.Report.figures` draw the :class:`FigureResults` they are given.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import TVOFError
from ..model.naming import problem_of
from ..utils.validate import real_number
from .delays import DelayStudy, delay_study, estimate_certification_cost, with_bracket
from .roots import CharacteristicRoots, TopologyRoots, network_roots, observer_roots

__all__ = ["FigureResults", "figure_results"]

_MODES = (True, False, "auto")
_SEARCHES = ("quick", "full", None)


@dataclass(frozen=True, eq=False)
class FigureResults:
    """The computed inputs of the paper's design figures (made by :func:`figure_results`).

    Attributes
    ----------
    roots : CharacteristicRoots or None
        The observer error roots at sigma over every Laplacian eigenvalue (paper class).
    network_roots : TopologyRoots or None
        The network roots at the delay bounds, with the roots at the ray margin (directed
        or per-link delay designs).
    delay_study : DelayStudy or None
        Certified delay bounds, exact margin and bracket (paper class, when computed).
    sigma : float or None
        The delay bound the design needs (drawn on the delay study).
    notes : dict of str to str
        Figure stem -> why it is not drawn or drawn differently.

    Examples
    --------
    >>> import tvof_control as tv
    >>> r = figure_results(tv.examples.example1().design(), delay_study_mode=False)
    >>> r
    <FigureResults: roots, no delay study>
    """

    roots: CharacteristicRoots | None = None
    network_roots: TopologyRoots | None = None
    delay_study: DelayStudy | None = None
    sigma: float | None = None
    notes: dict[str, str] = field(default_factory=dict)

    def __repr__(self) -> str:
        parts = [name for name in ("roots", "network_roots") if getattr(self, name) is not None]
        parts.append("delay study" if self.delay_study is not None else "no delay study")
        return f"<FigureResults: {', '.join(parts)}>"


def _auto_methods(S: Any, K1: Any, lr: Any, sigma: float, delta: float,
                  budget: float) -> list[str]:
    """The LMI methods whose estimated delay-study cost fits in ``budget`` seconds."""
    # One delta; a bisection to 2 % of the margin takes about 7 solves, and the solves
    # near the feasibility boundary are about 3 times slower than at sigma.
    methods: list[str] = []
    est = 20 * estimate_certification_cost(S, K1, lr, sigma, delta, "jensen")
    if est <= budget:
        methods.append("jensen")
        # The Wirtinger LMI is larger (about 5 to 10 times slower): time it only when it
        # may fit.
        if est + 5 * est <= budget:
            est_w = 20 * estimate_certification_cost(S, K1, lr, sigma, delta, "wirtinger")
            if est + est_w <= budget:
                methods.append("wirtinger")
    return methods


def _check_options(delay_study_mode: Any, budget: Any, delay_study_results: Any,
                   bracket_search: Any) -> None:
    if not any(delay_study_mode is m or (isinstance(m, str) and delay_study_mode == m)
               for m in _MODES):
        raise TVOFError(f'delay_study_mode must be True, False or "auto", got '
                        f"{delay_study_mode!r}")
    says = "budget must be a finite number of seconds >= 0, got {value!r}"
    real_number(budget, "budget", error=TVOFError, nonnegative=True,
                messages=dict.fromkeys(("type", "finite", "nonnegative"), says))
    if delay_study_results is not None and not isinstance(delay_study_results, Mapping):
        raise TVOFError("delay_study_results must be a DelayStudy or a dict of its keys, got "
                        f"{type(delay_study_results).__name__}")
    if bracket_search not in _SEARCHES or isinstance(bracket_search, bool):
        raise TVOFError(f'bracket_search must be "quick", "full" or None, got '
                        f"{bracket_search!r}")


def figure_results(design: Any, *, delay_study_mode: bool | str = "auto",
                   budget: float = 5.0, delay_study_results: Mapping[str, Any] | None = None,
                   bracket_search: str | None = "quick") -> FigureResults:
    """Compute what the design figures of :func:`tvof_control.plotting.save_all_figures` draw.

    For a paper-class design with a K1: the characteristic roots at sigma over every
    Laplacian eigenvalue of the topologies (:func:`observer_roots`) and the delay study
    (see ``delay_study_mode``). For a directed or per-link delay design with a K1: the
    network roots at the delay bounds (:func:`network_roots`), with the roots at the ray
    margin when it is finite and positive; the characteristic roots and the delay study
    are then noted as not drawn. Without a K1 nothing is computed.

    Parameters
    ----------
    design : Design
    delay_study_mode : bool or "auto", default "auto"
        True: the LMI delay study (jensen and wirtinger, deltas 0 and the problem's
        delta); False: none; "auto": at the problem's delta, only the methods whose
        estimated cost (one certification timed, times 20 for the bisection) fits in
        ``budget`` seconds.
    budget : float, default 5.0
        Seconds allowed for the delay study in "auto" mode.
    delay_study_results : DelayStudy or dict, optional
        Certified delays already computed (the keys of a DelayStudy); used as they are
        instead of ``delay_study_mode`` (the bracket is searched from them when they have
        none, see :func:`~tvof_control.analysis.delays.with_bracket`).
    bracket_search : {"quick", "full"} or None, default "quick"
        The falsification search of the delay study's bracket; None: no bracket.

    Returns
    -------
    FigureResults

    Raises
    ------
    TVOFError
        An invalid mode, budget, results or search.

    Examples
    --------
    >>> import tvof_control as tv
    >>> r = figure_results(tv.examples.directed_example().design())
    >>> r.network_roots.labels, sorted(r.notes)
    (('ring', 'reverse ring'), ['characteristic_roots', 'delay_study'])
    """
    _check_options(delay_study_mode, budget, delay_study_results, bracket_search)
    problem = problem_of(design)
    K1 = getattr(design, "K1", None)
    if K1 is None:
        return FigureResults()
    if problem.directed or not problem.uniform_delay:
        # no real lambda range: the exact analysis is the network one (design.network)
        why = ("the problem is directed or has per-link delays, so the roots do not split "
               "over real Laplacian eigenvalues")
        notes = {"characteristic_roots": f"not drawn: {why}; network_roots shows the exact "
                                         "network roots instead",
                 "delay_study": f"not drawn: {why}; the exact network analysis is "
                                "design.network and the network certificate "
                                "design.certificate"}
        net = getattr(design, "network", None)
        theta = net.margin[0] if net is not None else np.nan
        nr = network_roots(design if hasattr(type(design), "network_margin") else problem,
                           K1=K1, margin=bool(np.isfinite(theta) and theta > 0))
        return FigureResults(network_roots=nr, notes=notes)
    S, lr, sigma = problem.S, problem.lambda_range, float(problem.delay.sigma)
    lams = np.unique(np.round(np.concatenate([G.eigenvalues for G in problem.topologies]), 10))
    roots = observer_roots(S, K1, lams, sigma)
    study = None
    if delay_study_results is not None:
        study = with_bracket(delay_study_results, S, K1, lr, bracket_search)
    elif delay_study_mode is True or delay_study_mode == "auto":
        delta = float(problem.delay.delta)
        if delay_study_mode is True:
            deltas: tuple[float, ...] = tuple(sorted({0.0, delta}))
            methods = ["jensen", "wirtinger"]
        else:
            deltas, methods = (delta,), _auto_methods(S, K1, lr, sigma, delta, budget)
        if methods:
            study = delay_study(S, K1, lr, deltas, methods, tol=2e-2, bracket=bracket_search)
    return FigureResults(roots=roots, delay_study=study, sigma=sigma)

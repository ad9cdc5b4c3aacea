"""One entry for the figures of a simulation: :func:`plot_simulation`, behind
:meth:`Simulation.plot <tvof_control.simulation.Simulation.plot>`."""

from __future__ import annotations

from typing import Any

from ..errors import PlotError
from .checks import check_problem
from .figures import plot_observer_errors, plot_snapshots, plot_tracking_errors, plot_trajectories

__all__ = ["PLOT_KINDS", "plot_simulation"]

#: The kinds of :func:`plot_simulation` and the keywords each passes on.
PLOT_KINDS: dict[str, tuple[str, ...]] = {
    "tracking": ("ax", "log", "total"),
    "formation": ("ax", "log", "total"),
    "observer": ("ax", "log", "total"),
    "trajectories": ("ax", "components"),
    "outputs": ("ax", "components"),
    "snapshots": ("times", "ax", "axes", "leader_height", "components", "trajectories",
                  "annotate", "legend"),
    "response": (),          # python-control's time_response_plot keywords, passed on
}


def _check_kind(kind: Any) -> str:
    names = ", ".join(f'"{k}"' for k in PLOT_KINDS)
    if not isinstance(kind, str):
        raise PlotError(f"kind must be a string, one of {names}; got {type(kind).__name__} "
                        f"{kind!r}")
    if kind not in PLOT_KINDS:
        raise PlotError(f"kind must be one of {names}; got {kind!r}")
    return kind


def plot_simulation(sim: Any, kind: str = "tracking", problem: Any = None,
                    **kwargs: Any) -> Any:
    """Draw a simulation: the figure of ``kind`` with the keywords it takes.

    Every argument is checked before anything is drawn: an unknown kind, a keyword the
    kind does not take, a ``problem`` that is not a problem, and (in the figure functions)
    axes that are not Axes, flags that are not booleans, instants outside the horizon or
    not finite, output components out of range each raise a
    :class:`~tvof_control.errors.PlotError` naming the argument and what is accepted.

    Parameters
    ----------
    sim : Simulation
    kind : str, default "tracking"
        One of :data:`PLOT_KINDS`: ``"tracking"`` / ``"formation"``
        (:func:`~tvof_control.plotting.plot_tracking_errors`), ``"observer"``
        (:func:`~tvof_control.plotting.plot_observer_errors`), ``"trajectories"`` or
        ``"outputs"`` (:func:`~tvof_control.plotting.plot_trajectories`), ``"snapshots"``
        (:func:`~tvof_control.plotting.plot_snapshots`) or ``"response"``
        (python-control's ``time_response_plot`` of ``sim.to_timeresponse(problem)``).
    problem : TVOFProblem, Design, Scenario or ProblemInfo, optional
        For the agents' names, beta and U; default ``sim.problem_info``. ``"snapshots"``
        needs one of the two.
    **kwargs
        The keywords of the kind (:data:`PLOT_KINDS`), passed to its figure function.

    Returns
    -------
    TVOFPlot or control.ControlPlot

    Raises
    ------
    PlotError
        See above.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 2.0, sc.x0, sc.z0, sc.zeta0)
    >>> plot_simulation(sim, "observer", log=True).ax.get_yscale()
    'log'
    >>> try:
    ...     plot_simulation(sim, "bogus")
    ... except tv.errors.PlotError as exc:
    ...     print(str(exc).partition(";")[2])
     got 'bogus'
    """
    kind = _check_kind(kind)
    check_problem(problem, "problem")
    if kind != "response":
        unknown = sorted(set(kwargs) - set(PLOT_KINDS[kind]))
        if unknown:
            raise PlotError(f'plot("{kind}") takes the keywords '
                            f"{', '.join(PLOT_KINDS[kind])}; got {', '.join(unknown)}")
    src = problem if problem is not None else getattr(sim, "problem_info", None)
    if kind in ("tracking", "formation"):
        return plot_tracking_errors(sim, kind=kind, design_or_problem=problem, **kwargs)
    if kind == "observer":
        return plot_observer_errors(sim, design_or_problem=problem, **kwargs)
    if kind in ("trajectories", "outputs"):
        return plot_trajectories(sim, design_or_problem=src, **kwargs)
    if kind == "snapshots":
        if src is None:
            raise PlotError('plot("snapshots") needs the problem: plot("snapshots", '
                            "problem=...) or set sim.problem_info")
        return plot_snapshots(sim, src, **kwargs)
    return sim.to_timeresponse(problem).plot(**kwargs)

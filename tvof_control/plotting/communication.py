"""The send instants of a networked simulation (an event raster) under its tracking errors.

Draws the :class:`~tvof_control.simulation.Simulation` of ``simulate(...,
communication=...)`` it is given (``t``, ``tracking_error``, ``topology``,
``communication``, ``send_times``, ``sends``); it computes nothing of the run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import TVOFError
from ._common import (
    LEADER_COLOR,
    TVOFPlot,
    _Context,
    _follower_color,
    _mark_switches,
    _new_grid,
    _stride,
    _switch_instants,
)

__all__ = ["plot_send_instants"]


def _rule(comm: Any) -> str:
    if comm.event_triggered:
        tr = comm.trigger
        text = (f"event-triggered: checks every h = {comm.check_period:g} s, threshold "
                f"{tr.c0:g} + {tr.c1:g} exp(-{tr.alpha:g} t)")
    else:
        text = f"sampled every T = {comm.period:g} s"
    if comm.loss is not None and (callable(comm.loss) or comm.loss > 0):
        text += ", lossy" if callable(comm.loss) else f", loss p = {comm.loss:g}"
    if comm.quantization is not None:
        text += f", quantized (step {comm.quantization:g})"
    return text


def plot_send_instants(sim: Any, axes: Any = None, *, log: bool = True,
                       design_or_problem: Any = None) -> TVOFPlot:
    r"""Tracking errors :math:`\|e_i(t)\|` above the send instants of every agent.

    The lower panel is an event raster: one row per agent (followers, then leaders), a
    tick at every send (packet ``m`` of agent ``j`` at ``sim.send_times[j][m]``), the
    number of sends at the row's right end. Under event-triggered sending the gaps show
    where the trigger saved packets; under sampling the rows are uniform.

    Parameters
    ----------
    sim : Simulation
        Of a networked run (``sim.communication`` set).
    axes : sequence of two matplotlib Axes, optional
        Errors and raster (default: a new figure with the two sharing the time axis).
    log : bool, default True
        Logarithmic error axis.
    design_or_problem : Design, TVOFProblem or Scenario, optional
        For the agents' names (default: the simulation's ``problem_info``).

    Returns
    -------
    TVOFPlot
        ``artists["errors"]`` (one line per follower), ``"sends"`` (one EventCollection
        per agent), ``"counts"`` (the count labels), ``"switches"``; ``data["sends"]``
        (the send counts) and ``data["rule"]`` (the sending rule in words).

    Raises
    ------
    TVOFError
        The simulation has continuous links (no send instants to draw).

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> comm = tv.Communication(check_period=0.05, trigger=tv.EventTrigger(c0=0.5, c1=2.0))
    >>> sim = tv.simulate(sc.design(), 4.0, sc.x0, sc.z0, sc.zeta0, communication=comm)
    >>> out = plot_send_instants(sim, design_or_problem=sc)
    >>> len(out["sends"]), out.data["sends"].tolist() == sim.sends.tolist()
    (7, True)
    """
    comm = getattr(sim, "communication", None)
    times = getattr(sim, "send_times", None)
    if comm is None or times is None:
        raise TVOFError("plot_send_instants: the simulation has continuous links (no "
                        "communication model), so there are no send instants; simulate with "
                        "communication=tv.Communication(...)")
    ctx = _Context(sim, design_or_problem)
    names = [*ctx.followers, *ctx.leaders]
    n_agents = len(times)
    if len(names) != n_agents:
        names = [f"agent {j}" for j in range(n_agents)]
    if axes is None:
        _, grid = _new_grid(2, 1, figsize=(6.4, 3.2 + 0.28 * n_agents), sharex=True)
        ax_e, ax_s = grid[0, 0], grid[1, 0]
    else:
        ax_e, ax_s = list(np.ravel(np.asarray(axes, dtype=object)))[:2]
    t = np.asarray(sim.t, dtype=float)
    norms = np.linalg.norm(np.asarray(sim.tracking_error, dtype=float), axis=-1)
    s = _stride(t.size)
    art: dict[str, list[Any]] = {"errors": [], "sends": [], "counts": [], "switches": []}
    for i in range(norms.shape[1]):
        (ln,) = ax_e.plot(t[s], norms[s, i], color=_follower_color(i), lw=1.2,
                          label=ctx.followers[i])
        art["errors"].append(ln)
    if log:
        ax_e.set_yscale("log")
    ax_e.set_ylabel(r"$\|e_i\|$")
    ax_e.grid(True, alpha=0.3)
    rule = _rule(comm)
    ax_e.set_title(f"links {rule}", fontsize=8.5)
    sends = np.array([len(x) for x in times], dtype=int)
    N = norms.shape[1]
    for j in range(n_agents):
        row = n_agents - 1 - j              # the first follower on top
        color = _follower_color(j) if j < N else LEADER_COLOR
        (coll,) = ax_s.eventplot([np.asarray(times[j], dtype=float)], lineoffsets=row,
                                 linelengths=0.7, linewidths=0.6, colors=color)
        art["sends"].append(coll)
        art["counts"].append(ax_s.text(1.005, (row + 0.5) / n_agents, str(sends[j]),
                                       transform=ax_s.transAxes, fontsize=7, va="center",
                                       ha="left", color="0.2"))
    ax_s.set_yticks(range(n_agents), [names[n_agents - 1 - r] for r in range(n_agents)],
                    fontsize=7)
    ax_s.set_ylim(-0.6, n_agents - 0.4)
    ax_s.set_xlabel("t (s)")
    ax_s.set_ylabel("sends")
    ax_s.set_xlim(t[0], t[-1])
    for ax in (ax_e, ax_s):
        art["switches"] += _mark_switches(ax, _switch_instants(sim))
    ax_e.legend(fontsize=7, ncol=2, loc="upper right")
    return TVOFPlot(ax_e.figure, np.array([[ax_e], [ax_s]], dtype=object), art,
                    {"sends": sends, "rule": rule})

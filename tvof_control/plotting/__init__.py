"""Plotting: the paper's figures and an animated formation (matplotlib only).

Imported on demand (``import tvof_control.plotting``); ``import tvof_control``
does not load it. Every function accepts ``ax=`` (``axes=`` for multi-panel
figures) or creates its own figure, never calls ``plt.show()``, and returns a
:class:`TVOFPlot` -- python-control's ``ControlPlot`` shape: ``figure``, a 2-D
array ``axes``, per-axes ``lines`` and ``legend`` -- with the artists grouped by
role. :meth:`Simulation.plot <tvof_control.simulation.Simulation.plot>` computes
and draws in one call. Figures name agents as the paper numbers them (followers
1..N, leaders N+1..N+M) or by their systems' names; the Python API stays 0-based.

Modules: :mod:`.figures` (time plots, snapshots, spectra, ``save_all_figures``),
:mod:`.communication` (the send instants of a networked simulation),
:mod:`.topology` (graphs with links routed around the nodes), :mod:`.animation`,
and :mod:`._common` (the result object and helpers they share).
"""

from ._common import TVOFPlot
from .animation import animate_formation, save_animation
from .communication import plot_send_instants
from .figures import (
    FigureFiles,
    default_snapshot_times,
    delay_study,
    plot_characteristic_roots,
    plot_delay_study,
    plot_network_roots,
    plot_observer_errors,
    plot_snapshots,
    plot_switching_signal,
    plot_tracking_errors,
    plot_trajectories,
    save_all_figures,
)
from .topology import PlotWarning, plot_topologies, topology_layout

__all__ = [
    "TVOFPlot", "plot_topologies", "plot_switching_signal", "plot_snapshots",
    "plot_trajectories", "plot_observer_errors", "plot_tracking_errors",
    "plot_characteristic_roots", "plot_network_roots", "plot_delay_study", "delay_study",
    "default_snapshot_times",
    "animate_formation", "save_animation", "save_all_figures", "FigureFiles",
    "topology_layout", "PlotWarning", "plot_send_instants",
]

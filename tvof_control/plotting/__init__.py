"""Plotting: the paper's figures and an animated formation (matplotlib only).

Imported on demand (``import tvof_control.plotting``); ``import tvof_control``
does not load it. Every function accepts ``ax=`` (``axes=`` for multi-panel
figures) or creates its own figure, never calls ``plt.show()``, and returns a
:class:`TVOFPlot` -- python-control's ``ControlPlot`` shape: ``figure``, a 2-D
array ``axes``, per-axes ``lines`` and ``legend`` -- with the artists grouped by
role. :meth:`Simulation.plot <tvof_control.simulation.Simulation.plot>` computes
and draws in one call. Figures name agents as the paper numbers them (followers
1..N, leaders N+1..N+M) or by their systems' names; the Python API stays 0-based.

Modules: :mod:`.figures` (time plots, snapshots), :mod:`.roots` and :mod:`.delays`
(the root sets and delay studies of :mod:`tvof_control.analysis`), :mod:`.figure_set`
(the paper's figure set: ``paper_figures``, ``save_all_figures``), :mod:`.communication`
(the send instants of a networked simulation), :mod:`.topology` (graphs with links routed
around the nodes), :mod:`.animation`, :mod:`.studies` (study
results) and :mod:`._common` (the result object and helpers they share). Plotting
computes nothing: it draws the result objects it is given.
"""

from ._common import TVOFPlot
from .animation import animate_formation, save_animation
from .communication import plot_send_instants
from .figure_set import FigureFiles, FigureSet, paper_figures, save_all_figures
from .figures import (
    default_snapshot_times,
    plot_characteristic_roots,
    plot_delay_study,
    plot_network_roots,
    plot_observer_errors,
    plot_snapshots,
    plot_switching_signal,
    plot_tracking_errors,
    plot_trajectories,
)
from .simulation_plot import PLOT_KINDS, plot_simulation
from .topology import PlotWarning, plot_topologies, topology_layout

__all__ = [
    "TVOFPlot", "plot_topologies", "plot_switching_signal", "plot_snapshots",
    "plot_trajectories", "plot_observer_errors", "plot_tracking_errors",
    "plot_characteristic_roots", "plot_network_roots", "plot_delay_study",
    "default_snapshot_times",
    "animate_formation", "save_animation", "save_all_figures", "FigureFiles", "FigureSet",
    "paper_figures",
    "topology_layout", "PlotWarning", "plot_simulation", "PLOT_KINDS",
    "plot_send_instants",
]

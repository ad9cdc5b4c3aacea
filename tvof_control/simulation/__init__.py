"""Simulation of the TVOF closed loop: assembly, delay buffer, integrators, results.

``simulate(design, t_final, x0, z0, zeta0)`` is the entry point; see
:mod:`.integrators` for the methods (the option objects :class:`RK4` and :class:`DP5`)
and the default step rule, :mod:`.driver` for the one driver loop and its stepper seam,
:mod:`.steppers` for the steppers, :mod:`.kernels` for the compiled (numba) backend and
``_packed`` for its data layout.
"""

from __future__ import annotations

from .closedloop import ClosedLoop, StateLayout, closed_loop
from .communication import Communication, EventTrigger, PacketCounts
from .history import HermiteHistory, hermite_weights
from .integrators import DP5, RK4, Adaptive, SolverStats, breakpoints, default_step
from .kernels import compile_kernels
from .output import ZarrOutput
from .results import Simulation, simulations_to_timeresponse
from .run import simulate

__all__ = ["simulate", "Simulation", "simulations_to_timeresponse", "closed_loop", "ClosedLoop",
           "StateLayout", "RK4", "DP5", "Adaptive", "SolverStats", "HermiteHistory",
           "hermite_weights", "breakpoints", "default_step", "compile_kernels", "ZarrOutput",
           "Communication", "EventTrigger", "PacketCounts"]

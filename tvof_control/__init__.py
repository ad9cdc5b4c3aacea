"""tvof_control: time-varying output formation tracking of heterogeneous multi-agent
systems with multiple leaders, a time-varying communication delay and switching
undirected topologies, on top of python-control.

The method is Algorithm 1 of the paper "Time-varying output formation tracking of
heterogeneous multi-agent systems with time-varying delays and switching
topologies"; followers and leaders are ``control.StateSpace`` objects.

Quick start
-----------
>>> import tvof_control as tv
>>> sc = tv.examples.example1()
>>> d = sc.design()                       # Algorithm 1 with the paper's K1, K2
>>> print(d.summary())                    # doctest: +SKIP

Indices of followers and leaders are 0-based throughout the API.
"""

from __future__ import annotations

from typing import Any

from . import errors
from ._version import __version__
from .errors import (
    DelayError,
    FormationInfeasibleError,
    GainError,
    LMIInfeasibleError,
    RegulatorError,
    SimulationError,
    SimulationInterrupted,
    TopologyError,
    TVOFError,
    TVOFWarning,
    UnusedOptionWarning,
)
from .io.scenario_type import Scenario
from .model import (
    Delay,
    DelayGroup,
    Formation,
    Link,
    LinkDelays,
    ProblemReport,
    SwitchingSignal,
    Topology,
    TVOFProblem,
)
from .synthesis import (
    Design,
    FeasibilityResult,
    RegulatorSolution,
    check_problem,
    compensation,
    design,
    formation_feasibility,
    input_decomposition,
    solve_regulator,
)

__all__ = [
    "Delay", "DelayGroup", "Link", "LinkDelays", "Design", "Formation", "ProblemReport",
    "SwitchingSignal", "Topology",
    "TVOFProblem", "Scenario", "check_problem", "FeasibilityResult", "RegulatorSolution",
    "compensation", "design",
    "formation_feasibility", "input_decomposition", "solve_regulator", "errors", "examples",
    "TVOFError", "DelayError", "FormationInfeasibleError", "GainError", "LMIInfeasibleError",
    "RegulatorError", "SimulationError", "SimulationInterrupted", "TVOFWarning",
    "UnusedOptionWarning", "TopologyError", "__version__", "reproduce", "Report",
]

# Heavier parts (cvxpy for LMIs, the simulator, plotting) load on first use.
_LAZY = {
    "examples": ("tvof_control.examples", None),
    "exercises": ("tvof_control.exercises", None),
    "lmi": ("tvof_control.lmi", None),
    "spectral": ("tvof_control.spectral", None),
    "analysis": ("tvof_control.analysis", None),
    "load_scenario": ("tvof_control.io.scenario", "load_scenario"),
    "simulate": ("tvof_control.simulation", "simulate"),
    "Simulation": ("tvof_control.simulation", "Simulation"),
    "ZarrOutput": ("tvof_control.simulation", "ZarrOutput"),
    "closed_loop": ("tvof_control.simulation", "closed_loop"),
    "Communication": ("tvof_control.simulation", "Communication"),
    "EventTrigger": ("tvof_control.simulation", "EventTrigger"),
    "PacketCounts": ("tvof_control.simulation", "PacketCounts"),
    "observer_gain": ("tvof_control.lmi", "observer_gain"),
    "LMIOptions": ("tvof_control.lmi", "LMIOptions"),
    "certify_observer_gain": ("tvof_control.lmi", "certify_observer_gain"),
    "certify_delay_system": ("tvof_control.lmi", "certify_delay_system"),
    "max_certified_delay": ("tvof_control.lmi", "max_certified_delay"),
    "max_certified_delay_system": ("tvof_control.lmi", "max_certified_delay_system"),
    # numpy-only: certificates load and verify where cvxpy is not installed
    "Certificate": ("tvof_control.certificate", "Certificate"),
    "verify_certificate": ("tvof_control.certificate", "verify_certificate"),
    "certificate": ("tvof_control.certificate", None),
    "bracket": ("tvof_control.bracket", None),
    "delay_bracket": ("tvof_control.bracket", "delay_bracket"),
    "delay_bracket_system": ("tvof_control.bracket", "delay_bracket_system"),
    "characteristic_roots": ("tvof_control.spectral", "characteristic_roots"),
    "spectral_abscissa": ("tvof_control.spectral", "spectral_abscissa"),
    "delay_margin": ("tvof_control.spectral", "delay_margin"),
    # design studies (dask, xarray and zarr load only when a study runs)
    "studies": ("tvof_control.studies", None),
    "Study": ("tvof_control.studies", "Study"),
    "load_study": ("tvof_control.studies", "load_study"),
    "open_study": ("tvof_control.studies", "open_study"),
    # the main job end to end: design, certificate, simulation, figures, summaries
    "reproduce": ("tvof_control.app", "reproduce"),
    "Report": ("tvof_control.app", "Report"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        mod_name, attr = _LAZY[name]
        mod = importlib.import_module(mod_name)
        value = mod if attr is None else getattr(mod, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tvof_control' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))

"""One exception hierarchy for the whole toolbox.

Every error the library raises on purpose derives from :class:`TVOFError`, so a
user can catch everything the toolbox says with one ``except`` clause. Where an
error is also a classic Python category (a bad value, a bad shape) it derives
from that built-in too, so generic code that catches ``ValueError`` still works.
Messages name the agent, matrix or topology at fault and what is wrong.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "TVOFError",
    "ResourceError",
    "ProblemClassError",
    "LMISizeError",
    "LMITimeLimitError",
    "ShapeError",
    "AgentError",
    "TopologyError",
    "DisconnectedFollowersError",
    "UnreachableFollowersError",
    "InformedFollowerError",
    "LeaderWeightError",
    "SwitchingError",
    "CommunicationError",
    "DelayError",
    "FormationError",
    "RegulatorError",
    "FormationInfeasibleError",
    "GainError",
    "LMIError",
    "LMIInfeasibleError",
    "LMIOptionError",
    "CertificateError",
    "SimulationError",
    "SimulationInterrupted",
    "ScenarioError",
    "StudyError",
    "PlotError",
    "TVOFWarning",
    "UnusedOptionWarning",
    "PlotDeprecationWarning",
]


class TVOFError(Exception):
    """Base class of every error raised by tvof_control."""


class ShapeError(TVOFError, ValueError):
    """An array or system has the wrong shape or size."""


class AgentError(TVOFError, ValueError):
    """A follower or leader violates a standing assumption (rank, stabilizability,
    detectability, common S and U)."""


class TopologyError(TVOFError, ValueError):
    """A communication topology is malformed or breaks an assumption."""


class DisconnectedFollowersError(TopologyError):
    """Assumption 1: the follower graph of a topology is not connected."""


class UnreachableFollowersError(DisconnectedFollowersError):
    """Assumption 1' (directed topologies): a follower is not reachable by a directed
    path from any follower that hears the leaders."""


class InformedFollowerError(TopologyError):
    """Assumption 3: a follower hears only some leaders, or no follower is informed."""


class LeaderWeightError(TopologyError):
    """Leader weights are not proportional to one common vector b (:doc:`/theory/model`),
    so the followers would estimate different convex combinations."""


class SwitchingError(TVOFError, ValueError):
    """A switching signal is malformed (times, dwell, topologies with different beta)."""


class DelayError(TVOFError, ValueError):
    """A delay violates 0 <= tau(t) <= sigma, |tau'(t)| <= delta, or delta >= 1."""


class FormationError(TVOFError, ValueError):
    """A formation h(t) is malformed (wrong shape, non-finite values)."""


class RegulatorError(TVOFError, ValueError):
    """The regulator equations E S = A E + B F, C E = U have no solution."""


class FormationInfeasibleError(TVOFError, ValueError):
    """The formation feasibility condition (21) fails for a follower."""


class GainError(TVOFError, ValueError):
    """A feedback gain is malformed or does not make A + B K2 Hurwitz."""


class LMIError(TVOFError):
    """A linear matrix inequality could not be built or solved."""


class LMIInfeasibleError(LMIError):
    """No certificate exists (or none was found) for the requested LMI."""


class SimulationError(TVOFError, RuntimeError):
    """The simulation failed: divergence, NaN, or inconsistent input.

    Parameters
    ----------
    *args
        The message (as for any exception).
    partial : Simulation, optional
        What was computed before the failure: a
        :class:`~tvof_control.simulation.Simulation` up to the last good time (None when
        nothing was, e.g. for bad input). Also the attribute ``partial``.

    Examples
    --------
    >>> err = SimulationError("state above 1e12 at t = 3.2")
    >>> str(err), err.partial is None
    ('state above 1e12 at t = 3.2', True)
    """

    def __init__(self, *args: object, partial: Any = None) -> None:
        super().__init__(*args)
        self.partial = partial


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during a simulation: a ``KeyboardInterrupt`` that keeps what was computed.

    A subclass of :class:`KeyboardInterrupt` (not of :class:`TVOFError`), so that code
    which stops on Ctrl-C still stops; code that wants the results so far reads
    ``partial``.

    Parameters
    ----------
    message : str, optional
        Default: "simulation interrupted" followed by the time reached when ``partial``
        is given.
    partial : Simulation, optional
        A :class:`~tvof_control.simulation.Simulation` up to the last completed output
        time (None when nothing was computed yet).

    Examples
    --------
    >>> str(SimulationInterrupted())
    'simulation interrupted (Ctrl-C) before any output was computed'
    """

    def __init__(self, message: str | None = None, *, partial: Any = None) -> None:
        if message is None:
            t = getattr(partial, "t", None)
            message = ("simulation interrupted (Ctrl-C) before any output was computed"
                       if t is None or len(t) == 0 else
                       f"simulation interrupted (Ctrl-C) at t = {float(t[-1]):g}")
        super().__init__(message)
        self.partial = partial


class ScenarioError(TVOFError, ValueError):
    """A scenario file is malformed; the message names the field and position."""


class StudyError(TVOFError, ValueError):
    """A study definition, study file or option is invalid (also raised by the study
    figures; :mod:`tvof_control.studies` re-exports it)."""


class PlotError(TVOFError, ValueError):
    """An argument of a figure function is invalid (a kind, an agent, axes, a time range,
    a result object of the wrong type); the message names the argument and what is
    accepted."""

class CommunicationError(TVOFError, ValueError):
    """A communication model (:class:`tvof_control.Communication`) is malformed: no or
    two sending rules, a non-positive period, a loss probability outside [0, 1), a bad
    seed, trigger or quantization step; the message names the field."""


class TVOFWarning(UserWarning):
    """Base class of the warnings tvof_control issues on purpose."""


class PlotDeprecationWarning(TVOFWarning, DeprecationWarning):
    """A call form of a figure function that is going away (e.g. a keyword that asked the
    figure to compute what it draws); the message names the replacement."""


class UnusedOptionWarning(TVOFWarning):
    """An option was given that has no effect with the other options chosen (e.g.
    ``observer_poles`` without ``G="place"``)."""


class UnusedDelayWarning(TVOFWarning):
    """A delay was given for a link that no topology uses (a follower link absent from every
    topology, or the leader links of a follower that no topology informs). The problem is
    accepted and the delay is ignored: it forms no delay group."""


class CertificateError(TVOFError, ValueError):
    """A certificate file or object is malformed, or does not fit the system given."""


class ProblemClassError(TVOFError, TypeError):
    """A quantity asked of a result that is not defined for its problem class (e.g. the
    scalar-lambda delay margin of a directed or per-link delay design); the message
    names the quantity to use instead."""


class ResourceError(TVOFError):
    """A computation was refused before it started: its estimated memory exceeds the
    ``max_memory`` budget (:func:`tvof_control.utils.resources.default_max_memory`). The
    message names the estimate, the sizes that drive it and what to try."""


class LMISizeError(ResourceError, LMIError):
    """An LMI too large for the memory budget (see :class:`ResourceError`)."""


class LMITimeLimitError(ResourceError, LMIError):
    """An LMI solve or search ran past its time limit (``max_seconds`` of ``design``'s
    ``lmi_options`` or :func:`tvof_control.lmi.time_limit`). The message says what was
    being solved, what had been tried and how long it ran; nothing partial is returned
    as a result."""


class LMIOptionError(LMIError, ValueError):
    """An option of an LMI function is invalid (unknown solver, non-finite tolerance,
    negative bound, unknown method or order); nothing was solved."""

"""A reproducible run: a problem with its gains, initial states and horizon.

:class:`Scenario` is what the built-in examples, the scenario files
(:func:`tvof_control.io.load_scenario`) and the study builders
(:class:`tvof_control.Study`) return, and what the CLI runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.problem import TVOFProblem
from ..simulation.communication import Communication
from ..synthesis.algorithm import Design, design

__all__ = ["Scenario"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """A problem with the gains and initial states of a reproducible run.

    Attributes
    ----------
    name : str
    problem : TVOFProblem
    K1 : ndarray, shape (q, q)
        The observer gain (the paper's, for the built-in examples).
    K2 : list of ndarray
        State-feedback gains, (m_i, n_i), paper sign (u = K2 x).
    x0 : list of ndarray
        Follower initial states, (n_i,).
    z0 : ndarray, shape (M, q)
        Leader initial states.
    zeta0 : ndarray, shape (N, q)
        Observer initial states.
    t_final : float
    description : str
    extras : dict
        Presentation data (e.g. the leaders' flight height in Example 2).
    design_options : dict
        Further keyword arguments of :func:`tvof_control.design` (e.g. the output
        feedback options ``G``, ``observer_poles``); :meth:`design` passes them on.
    communication : Communication or None
        How the links carry values in a simulation of the scenario (sampled or
        event-triggered sending, loss, quantization); None: continuous links, the
        paper's case. The CLI's ``reproduce`` passes it to ``simulate``.

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sc
    <Scenario 'example2': <TVOFProblem: N=4 followers (n=[2, 2, 2, 2], m=[2, 2, 2, 2]),
    M=2 leaders (q=4), p=2, 2 topologies, <Delay time-varying: 0 <= tau <= 0.06,
    |tau'| <= 0.01>>, t_final=50>
    >>> len(sc.x0), sc.z0.shape, sc.zeta0.shape, sc.K1.shape
    (4, (2, 4), (4, 4), (4, 4))
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> float(sim.t[-1]), sim.y.shape
    (5.0, (501, 4, 2))
    """

    name: str
    problem: TVOFProblem
    K1: np.ndarray
    K2: list[np.ndarray]
    x0: list[np.ndarray]
    z0: np.ndarray
    zeta0: np.ndarray
    t_final: float
    description: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    design_options: dict[str, Any] = field(default_factory=dict)
    communication: Communication | None = None

    def design(self, **overrides: Any) -> Design:
        """``design(problem, K2=self.K2, K1=self.K1)``; keyword arguments override.

        Parameters
        ----------
        **overrides
            Keyword arguments of :func:`tvof_control.design` (e.g. ``K1="lmi"``
            to synthesize the observer gain instead of using the scenario's).

        Returns
        -------
        Design

        Raises
        ------
        TVOFError
            What :func:`tvof_control.design` raises for these gains and options.

        Examples
        --------
        >>> import tvof_control as tv
        >>> sc = tv.examples.example1()
        >>> d = sc.design()
        >>> bool(np.array_equal(d.K1, sc.K1)), [K.shape for K in d.K2]
        (True, [(2, 3), (2, 3), (2, 3), (2, 3)])
        >>> [bool(poles.real.max() < 0) for poles in d.closed_loop_poles]  # A_i + B_i K2_i
        [True, True, True, True]
        """
        kw: dict[str, Any] = {"K2": self.K2, "K1": self.K1, **self.design_options}
        kw.update(overrides)
        return design(self.problem, **kw)

    def __repr__(self) -> str:
        net = "" if self.communication is None else f", {self.communication!r}"
        return f"<Scenario {self.name!r}: {self.problem!r}, t_final={self.t_final:g}{net}>"


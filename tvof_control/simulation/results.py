"""The result of :func:`~tvof_control.simulate`: states, outputs, errors, statistics."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from ..errors import ShapeError
from ..model.naming import ProblemInfo, default_agent_names
from ._archive import load_simulation, save_simulation
from ._exports import simulation_to_mat, simulation_to_xarray

__all__ = ["Simulation", "simulations_to_timeresponse"]


@dataclass
class Simulation:
    """A simulated TVOF closed loop sampled at ``t``.

    Attributes
    ----------
    t : ndarray, shape (T,)
    y : ndarray, shape (T, N, p)
        Follower outputs ``y_i = C_i x_i``.
    x : list of ndarray, shape (T, n_i)
        Follower states.
    u : list of ndarray, shape (T, m_i)
        Inputs (20), ``u_i = K2_i x_i + K3_i (zeta_i + h_i) + r_i`` (``K2_i xhat_i`` for
        an output-feedback follower).
    zeta : ndarray, shape (T, N, q)
        Observer states (5).
    z : ndarray, shape (T, M, q)
        Leader states.
    topology : ndarray of int, shape (T,)
        Active topology index.
    observer_error : ndarray, shape (T, N, q)
        ``zeta_i - sum_k beta_k z_k`` (the zeta_tilde of (10)).
    formation_error : list of ndarray, shape (T, n_i)
        ``V_i = x_i - E_i (zeta + h_i)`` with ``zeta = sum_k beta_k z_k`` (proof of
        Theorem 2, after the closed loop (23)).
    tracking_error : ndarray, shape (T, N, p)
        ``e_i = y_i - U h_i - sum_k beta_k U z_k`` (Theorem 2: -> 0).
    leader_outputs : ndarray, shape (T, M, p)
    stats : dict
        Solver statistics: ``method``, ``dt``, ``steps``, ``rejected``,
        ``rhs_evaluations``, ``blocks``, ``wall_time`` (s), ...; a partial result (the
        ``.partial`` of a failed or interrupted run) has ``partial=True``, ``t_last`` and
        ``reason``.
    communication : Communication or None
        The communication model of a networked run (``simulate(...,
        communication=...)``); None for continuous links.
    sends : ndarray of int, shape (N + M,), or None
        Packets sent per agent (followers ``0..N-1``, leaders ``N..N+M-1``), the one
        at t = 0 included.
    send_times : tuple of ndarray, or None
        The sending instants of every agent (N + M arrays, sorted).
    packets : PacketCounts or None
        Delivered and lost packets per link ``(receiver, sender)``.
    xhat : list of ndarray, shape (T, n_i)
        Local observer states of the output-feedback followers
        (``xhat_i' = A_i xhat_i + B_i u_i + G_i (y_i - C_i xhat_i)``, see
        :doc:`/theory/generalized`); for a state-feedback follower the state itself
        (the same array as ``x[i]``; a None entry, or ``xhat=None``, means that).

    Examples
    --------
    Made by :func:`tvof_control.simulate`; 20 s of Example 2 (the topology switches
    at t = 10 s), the tracking error ``max_i ||e_i(t)||`` decaying (Theorem 2):

    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 20.0, sc.x0, sc.z0, sc.zeta0)
    >>> sim
    <Simulation N=4 M=2 T=2001 t=[0, 20] method=rk4 |e(end)|=0.103>
    >>> sim.t.shape, sim.y.shape, sim.zeta.shape, sim.x[0].shape, sim.topology[[0, 1001]]
    ((2001,), (2001, 4, 2), (2001, 4, 4), (2001, 2), array([0, 1]))
    >>> e = np.linalg.norm(sim.tracking_error, axis=-1).max(axis=-1)
    >>> e[[0, 1000, 2000]].round(2)                  # t = 0, 10, 20 s
    array([11.72,  ...,  0.06])
    >>> sorted(sim.error_norms())
    ['formation', 'observer', 'tracking']
    """

    t: np.ndarray
    y: np.ndarray
    x: list[np.ndarray]
    u: list[np.ndarray]
    zeta: np.ndarray
    z: np.ndarray
    topology: np.ndarray
    observer_error: np.ndarray
    formation_error: list[np.ndarray]
    tracking_error: np.ndarray
    leader_outputs: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    #: Names, signal labels, beta, S, U of the problem (optional; see ``plot``).
    problem_info: Any = field(default=None, repr=False)
    xhat: list[np.ndarray] | None = field(default=None, repr=False)
    #: The communication model of a networked run (None: continuous links).
    communication: Any = field(default=None, repr=False)
    #: Packets sent per agent, int (N + M,) (followers then leaders; None: continuous).
    sends: np.ndarray | None = field(default=None, repr=False)
    #: The sending instants of every agent, N + M float arrays (None: continuous).
    send_times: tuple[np.ndarray, ...] | None = field(default=None, repr=False)
    #: Delivered and lost packets per link (a PacketCounts; None: continuous).
    packets: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.send_times is not None:
            self.send_times = tuple(np.asarray(v, dtype=float) for v in self.send_times)
        if self.sends is not None:
            self.sends = np.asarray(self.sends, dtype=np.int64)
        if self.xhat is None:
            self.xhat = list(self.x)
            return
        if len(self.xhat) != len(self.x):
            raise ValueError(f"xhat has {len(self.xhat)} entries, x has {len(self.x)}")
        self.xhat = [x if e is None else e for x, e in zip(self.x, self.xhat, strict=True)]

    @property
    def estimation_error(self) -> list[np.ndarray]:
        """``x_i - xhat_i`` per follower, shape (T, n_i) (zeros for state feedback)."""
        assert self.xhat is not None
        return [x - e for x, e in zip(self.x, self.xhat, strict=True)]

    # -- shapes -------------------------------------------------------------------------
    @property
    def N(self) -> int:
        return self.y.shape[1]

    @property
    def M(self) -> int:
        return self.z.shape[1]

    def error_norms(self) -> dict[str, np.ndarray]:
        """Euclidean norms over all agents of the stacked errors, each shape (T,)."""
        T = self.t.size
        return {
            "tracking": np.linalg.norm(self.tracking_error.reshape(T, -1), axis=1),
            "observer": np.linalg.norm(self.observer_error.reshape(T, -1), axis=1),
            "formation": np.linalg.norm(np.concatenate(
                [v.reshape(T, -1) for v in self.formation_error], axis=1), axis=1),
        }

    # -- views (plot12: to_timeresponse and plot) -----------------------------------------
    def _info(self, problem: Any) -> Any:
        if problem is not None:
            return ProblemInfo.from_problem(problem)
        return self.problem_info

    def to_timeresponse(self, problem: Any = None) -> ct.TimeResponseData:
        """The simulation as python-control ``TimeResponseData``, with signal names.

        Outputs ``[y_1; ...; y_N]``, states ``[x_1; ...; x_N; zeta_1; ...; zeta_N; z_1;
        ...; z_M]``, inputs ``[u_1; ...; u_N]``, each of shape (channels, T). Every
        signal is named ``"<agent>.<signal>"``: the agent's name (its system's
        ``name``, else the paper's numbering "follower 1" ..., see
        :func:`tvof_control.model.naming.agent_names`) and the signal's name in that
        system's ``StateSpace`` (``y[0]``, ``x[1]`` ... unless the user named them);
        observer states are ``"<follower>.zeta[j]"``.

        Parameters
        ----------
        problem : TVOFProblem, Design or Scenario, optional
            Where the names come from; default :attr:`problem_info`, else the paper's
            numbering and python-control's default signal names.

        Returns
        -------
        control.TimeResponseData
            ``sysname`` ``"tvof_closed_loop"``; ``.plot()`` draws it with
            python-control's ``time_response_plot``.

        Examples
        --------
        >>> import tvof_control as tv
        >>> sc = tv.examples.example1()
        >>> sim = tv.simulate(sc.design(), 1.0, sc.x0, sc.z0, sc.zeta0)
        >>> tr = sim.to_timeresponse(sc)
        >>> tr.output_labels[:2], tr.state_labels[-1]
        (['follower1.y[0]', 'follower1.y[1]'], 'leader7.x[2]')
        """
        T = self.t.size
        N, M, q = self.N, self.M, self.zeta.shape[2]
        info = self._info(problem)
        if info is not None:
            fn, ln = info.follower_names, info.leader_names
            outs, sts, ins = info.output_labels, info.state_labels, info.input_labels
            lsl = info.leader_state_labels
        else:
            fn, ln = default_agent_names(N, M)
            outs = [[f"y[{j}]" for j in range(self.y.shape[2])]] * N
            sts = [[f"x[{j}]" for j in range(v.shape[1])] for v in self.x]
            ins = [[f"u[{j}]" for j in range(v.shape[1])] for v in self.u]
            lsl = [f"x[{j}]" for j in range(q)]
        states = np.concatenate([*self.x, self.zeta.reshape(T, -1), self.z.reshape(T, -1)],
                                axis=1).T
        return ct.TimeResponseData(
            self.t, self.y.reshape(T, -1).T, states, np.concatenate(self.u, axis=1).T,
            output_labels=[f"{fn[i]}.{lab}" for i in range(N) for lab in outs[i]],
            state_labels=([f"{fn[i]}.{lab}" for i in range(N) for lab in sts[i]]
                          + [f"{fn[i]}.zeta[{j}]" for i in range(N) for j in range(q)]
                          + [f"{ln[k]}.{lab}" for k in range(M) for lab in lsl]),
            input_labels=[f"{fn[i]}.{lab}" for i in range(N) for lab in ins[i]],
            sysname="tvof_closed_loop", title="TVOF simulation",
        )

    def to_xarray(self, problem: Any = None, *, units: dict[str, str] | None = None) -> Any:
        """The simulation as an ``xarray.Dataset`` with named coordinates and units.

        Dimensions ``time`` (seconds), ``follower`` and ``leader`` (the agents' names, as
        in :meth:`to_timeresponse`), ``output`` (the outputs' names), ``leader_state``
        (the leaders' state names; also the components of ``zeta``), ``state`` and
        ``input`` (follower state and input indices, with the names in the 2-D
        coordinates ``state_label``, ``input_label``). Variables: ``y``, ``x``, ``u``,
        ``zeta``, ``z``, ``leader_outputs``, ``observer_error``, ``formation_error``,
        ``tracking_error``, ``topology`` (and ``xhat`` with output-feedback followers).
        Followers of different orders share the ``state`` dimension: ``x``,
        ``formation_error`` and ``xhat`` hold NaN beyond follower i's ``n_states`` (the
        variable's ``padding`` attribute says so; likewise ``u`` and ``n_inputs``).
        xarray is imported only here.

        Parameters
        ----------
        problem : TVOFProblem, Design or Scenario, optional
            Where the names come from; default :attr:`problem_info`, else the paper's
            numbering.
        units : dict of str, optional
            Units of the signals, e.g. ``{"y": "m", "tracking_error": "m"}`` (keys:
            ``"time"`` and the variable names). Time defaults to ``"s"``; the model
            carries no units, so the others default to ``""`` (unknown).

        Returns
        -------
        xarray.Dataset
            Every variable has the attributes ``units`` and ``long_name``.

        Raises
        ------
        TVOFError
            xarray is not installed, or ``units`` names an unknown variable or gives a
            unit that is not a string.

        Examples
        --------
        >>> import tvof_control as tv
        >>> sc = tv.examples.example1()
        >>> sim = tv.simulate(sc.design(), 1.0, sc.x0, sc.z0, sc.zeta0)
        >>> ds = sim.to_xarray(sc, units={"y": "m"})
        >>> ds["y"].dims, ds["y"].attrs["units"], ds["time"].attrs["units"]
        (('time', 'follower', 'output'), 'm', 's')
        >>> list(ds["follower"].values), list(ds["leader"].values)
        (['follower1', 'follower2', 'follower3', 'follower4'], ['leader5', 'leader6', 'leader7'])
        >>> bool(ds["y"].sel(follower="follower2", output="y[1]")[-1] == sim.y[-1, 1, 1])
        True
        """
        return simulation_to_xarray(self, problem, units=units)

    def to_mat(self, path: str | Path, problem: Any = None) -> Path:
        """Write a MATLAB ``.mat`` file (``scipy.io.savemat``, format 5, compressed).

        Fields: ``t`` (T x 1, s), ``y`` (T x N x p), ``zeta`` (T x N x q), ``z``
        (T x M x q), ``observer_error``, ``tracking_error``, ``leader_outputs``; the
        per-follower ``x``, ``u``, ``xhat`` and ``formation_error`` as 1 x N cell arrays
        of T x n_i (m_i) matrices; ``sigma`` (T x 1), the active topology **1-based**
        (an index into the cell arrays ``L_F``, ``W_FE``); ``follower_names``,
        ``leader_names``. With the problem (or :attr:`problem_info`): ``S``, ``U``,
        ``beta`` (M x 1), ``topology_names``; with a problem, Design or Scenario also
        the followers' ``A``, ``B``, ``C`` (cells) and each topology's ``L_F`` and
        ``W_FE``; with a Design its ``E``, ``F``, ``K2``, ``K3`` (cells) and ``K1``.

        Parameters
        ----------
        path : str or pathlib.Path
            ``".mat"`` is appended when the name has another suffix. Written to a
            temporary file in the same folder and moved over ``path``.
        problem : TVOFProblem, Design or Scenario, optional
            Where the matrices and names come from.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        SimulationError
            ``path`` is a folder, its folder does not exist or is not writable, or an
            array holds NaN or inf (the message names it).

        Examples
        --------
        >>> import tempfile, pathlib, scipy.io
        >>> import tvof_control as tv
        >>> sc = tv.examples.example1()
        >>> d = sc.design()
        >>> sim = tv.simulate(d, 1.0, sc.x0, sc.z0, sc.zeta0)
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     m = scipy.io.loadmat(sim.to_mat(pathlib.Path(tmp) / "run", d))
        >>> m["t"].shape, m["y"].shape, m["x"].shape, m["K1"].shape
        ((101, 1), (101, 4, 3), (1, 4), (3, 3))
        >>> bool(np.array_equal(m["x"][0, 2], sim.x[2]))
        True
        """
        return simulation_to_mat(self, path, problem)

    def plot(self, kind: str = "tracking", problem: Any = None, **kwargs: Any) -> Any:
        """Draw the simulation (compute, then plot, as ``TimeResponseData.plot()``).

        Parameters
        ----------
        kind : str, default "tracking"
            ``"tracking"`` / ``"formation"`` (error norms per follower,
            :func:`~tvof_control.plotting.plot_tracking_errors`), ``"observer"``
            (:func:`~tvof_control.plotting.plot_observer_errors`), ``"trajectories"``
            (outputs over time, :func:`~tvof_control.plotting.plot_trajectories`),
            ``"snapshots"`` (small multiples of the formation,
            :func:`~tvof_control.plotting.plot_snapshots`) or ``"response"``
            (python-control's ``time_response_plot`` of :meth:`to_timeresponse`).
        problem : TVOFProblem, Design or Scenario, optional
            For the agents' names, beta and U; default :attr:`problem_info`.
            ``"snapshots"`` and the leaders' combination in ``"trajectories"`` need
            one of the two.
        **kwargs
            Passed to the plotting function (``ax=``, ``log=``, ``times=`` ...).

        Returns
        -------
        TVOFPlot or control.ControlPlot

        Raises
        ------
        PlotError
            An unknown ``kind``, a keyword the kind does not take, a kind that needs the
            problem without one, or an invalid argument (axes, flags, instants,
            components, problem): the message names it and what is accepted
            (:func:`tvof_control.plotting.plot_simulation`).

        Examples
        --------
        >>> import matplotlib; matplotlib.use("Agg")
        >>> import tvof_control as tv
        >>> sc = tv.examples.example1()
        >>> sim = tv.simulate(sc.design(), 12.0, sc.x0, sc.z0, sc.zeta0)
        >>> out = sim.plot("tracking", problem=sc, log=True)
        >>> out.axes.shape, [t.get_text() for t in out.legend.get_texts()][-1]
        ((1, 1), 'topology switch')
        >>> sim.plot("snapshots", problem=sc).data["snapshot_times"].tolist()  # not settled
        [0.0, 4.0, 8.0, 12.0]
        """
        # python-control style convenience: plotting sits above simulation, so the
        # method imports it at call time (matplotlib loads only when a figure is drawn)
        from .. import plotting as tp

        return tp.plot_simulation(self, kind, problem, **kwargs)

    def summary(self) -> str:
        """Horizon, solver statistics and final error norms, as text."""
        nrm = self.error_norms()
        st = self.stats
        lines = [
            f"TVOF simulation: N={self.N} followers, M={self.M} leaders, "
            f"t in [{self.t[0]:g}, {self.t[-1]:g}] ({self.t.size} samples)",
            f"  solver: {st.get('method', '?')}, dt={st.get('dt', float('nan')):.4g}, "
            f"steps={st.get('steps', 0)}, rejected={st.get('rejected', 0)}, "
            f"rhs evaluations={st.get('rhs_evaluations', 0)}, "
            f"wall time={st.get('wall_time', float('nan')):.3g} s",
            f"  |e(t_end)| = {nrm['tracking'][-1]:.3e}   |zeta_tilde(t_end)| = "
            f"{nrm['observer'][-1]:.3e}   |V(t_end)| = {nrm['formation'][-1]:.3e}",
        ]
        if self.sends is not None:
            line = (f"  links: {self.communication!r}, {int(self.sends.sum())} packets sent "
                    f"(per agent {self.sends.min()}..{self.sends.max()})")
            if self.packets is not None:
                line += f", loss fraction {self.packets.loss_fraction:.3g}"
            lines.append(line)
        return "\n".join(lines)

    def __repr__(self) -> str:
        nrm = self.error_norms()
        return (f"<Simulation N={self.N} M={self.M} T={self.t.size} "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}] method={self.stats.get('method', '?')} "
                f"|e(end)|={nrm['tracking'][-1]:.3g}>")

    # -- persistence --------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (no pickles): every array exactly, ``stats`` as JSON.

        ``".npz"`` is appended when ``path`` has another suffix (``save("run")`` writes
        ``run.npz``; :meth:`load` finds it under either name). The file is written to a
        temporary file in the same folder and moved over ``path`` with ``os.replace``, so
        an interrupted save leaves the previous file intact. numpy scalars and arrays in
        ``stats`` become JSON numbers and lists, tuples become lists.

        Parameters
        ----------
        path : str or pathlib.Path

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        SimulationError
            ``path`` is a folder or not writable, its folder does not exist, or ``stats``
            holds a value JSON cannot represent (the message names the key).
        """
        return save_simulation(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Simulation:
        """Read a file written by :meth:`save` (no pickles are ever loaded).

        Parameters
        ----------
        path : str or pathlib.Path
            The file (``.npz`` is tried as well when ``path`` has no such suffix).

        Returns
        -------
        Simulation

        Raises
        ------
        SimulationError
            The file is missing, not a regular file, empty, truncated, not an ``.npz``
            archive, holds pickles, or its arrays are missing, of the wrong dtype or of
            inconsistent shapes; the message names the file and what is wrong.
        """
        return load_simulation(cls, path)


def _trace_label(params: Any, k: int) -> str:
    """``"seed=3, x0.scale=0.5"`` from a dict of parameters; a string as it is."""
    if params is None:
        return f"simulations[{k}]"
    if isinstance(params, str):
        return params
    if isinstance(params, dict):
        def text(v: Any) -> str:
            v = v.item() if isinstance(v, np.generic) else v
            return f"{v:g}" if isinstance(v, float) else str(v)

        return ", ".join(f"{key}={text(v)}" for key, v in params.items())
    raise ShapeError(f"params[{k}] must be a dict of parameters or a label (str), got "
                     f"{type(params).__name__}")


def simulations_to_timeresponse(simulations: Any, params: Any = None, *, problem: Any = None,
                                t: Any = None, as_list: bool = False) -> Any:
    """Several simulations (a Monte Carlo, a sweep) as one multi-trace ``TimeResponseData``.

    Trace ``k`` is ``simulations[k]``; its signals are those of
    :meth:`Simulation.to_timeresponse` (outputs, states and inputs named
    ``"<agent>.<signal>"``), which must be the same in every simulation.

    Parameters
    ----------
    simulations : sequence of Simulation, length K >= 1
    params : sequence of (dict or str), length K, optional
        What distinguishes the traces: ``{"seed": 3}`` becomes the trace label
        ``"seed=3"`` (floats as ``%g``), a string is the label itself. Default
        ``"simulations[k]"``.
    problem : TVOFProblem, Design or Scenario, optional
        Where the signal names come from (as in :meth:`Simulation.to_timeresponse`).
    t : array_like, shape (T,), optional
        A common time grid to interpolate every simulation onto (linearly), for
        simulations sampled at different times; it must lie within every
        simulation's horizon. Default: the simulations' own (identical) grids.
    as_list : bool, default False
        Return python-control's ``TimeResponseList`` instead: one ``TimeResponseData``
        per simulation (:meth:`Simulation.to_timeresponse`), each on its own time grid
        and with its own signals, so simulations of other horizons, step sizes or
        problems (other topologies, other followers) go together; each one's
        ``sysname`` is its label from ``params``. Its ``.plot()`` overlays them
        (python-control draws each into the same axes when their signals agree).
        ``t`` is not accepted with it.

    Returns
    -------
    control.TimeResponseData or control.TimeResponseList
        ``ntraces == K``; ``outputs`` of shape (n_outputs, K, T), ``states``
        (n_states, K, T), ``inputs`` (n_inputs, K, T); ``trace_labels`` from
        ``params``; ``.plot()`` draws every trace (python-control's
        ``time_response_plot``). With ``as_list=True`` a list of K responses.

    Raises
    ------
    ShapeError
        No simulation, ``params`` of another length or type, simulations with other
        signals, time grids that differ (without ``t``), or ``t`` outside a
        simulation's horizon or not increasing.

    Examples
    --------
    A Monte Carlo over the leaders' initial states of Example 2, one trace per seed:

    >>> import numpy as np
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> design = sc.design()
    >>> sims = [tv.simulate(design, 0.5, sc.x0, sc.z0 * s, sc.zeta0) for s in (0.5, 1.0)]
    >>> tr = simulations_to_timeresponse(sims, [{"scale": 0.5}, {"scale": 1.0}], problem=sc)
    >>> tr.ntraces, tr.trace_labels, tr.outputs.shape[1:] == (2, sims[0].t.size)
    (2, ['scale=0.5', 'scale=1'], True)
    >>> tr.output_labels[0], bool(np.all(tr.outputs[0, 1] == sims[1].y[:, 0, 0]))
    ('ugv1.y[0]', True)

    Simulations of other horizons as a ``TimeResponseList``:

    >>> runs = [tv.simulate(design, T, sc.x0, sc.z0, sc.zeta0) for T in (0.5, 1.0)]
    >>> trl = simulations_to_timeresponse(runs, ["0.5 s", "1 s"], problem=sc, as_list=True)
    >>> type(trl).__name__, [r.sysname for r in trl], [float(r.time[-1]) for r in trl]
    ('TimeResponseList', ['0.5 s', '1 s'], [0.5, 1.0])
    """
    sims = list(simulations) if not isinstance(simulations, Simulation) else [simulations]
    if not sims:
        raise ShapeError("simulations is empty: one TimeResponseData needs at least one trace")
    for k, s in enumerate(sims):
        if not isinstance(s, Simulation):
            raise ShapeError(f"simulations[{k}] is a {type(s).__name__}, not a Simulation")
    plist = [None] * len(sims) if params is None else list(params)
    if len(plist) != len(sims):
        raise ShapeError(f"params has {len(plist)} entries for {len(sims)} simulations")
    labels = [_trace_label(p, k) for k, p in enumerate(plist)]
    if as_list:
        if t is not None:
            raise ShapeError("t= interpolates onto one grid for the multi-trace form; "
                             "as_list=True keeps each simulation's own grid (drop t or "
                             "as_list)")
        out = ct.TimeResponseList()
        for s, label in zip(sims, labels, strict=True):
            tr = s.to_timeresponse(problem)
            tr.sysname = label
            out.append(tr)
        return out
    trs = [s.to_timeresponse(problem) for s in sims]
    first = trs[0]
    for k, tr in enumerate(trs[1:], start=1):
        for what in ("output_labels", "state_labels", "input_labels"):
            if list(getattr(tr, what)) != list(getattr(first, what)):
                raise ShapeError(f"simulations[{k}] has other signals ({what[:-7]}s) than "
                                 "simulations[0]: one TimeResponseData needs the same signals "
                                 "in every trace")
    if t is None:
        time = np.asarray(first.time, dtype=float)
        for k, tr in enumerate(trs[1:], start=1):
            if tr.time.shape != time.shape or not np.array_equal(tr.time, time):
                raise ShapeError(
                    f"simulations[{k}] is sampled at {tr.time.size} times on [{tr.time[0]:g}, "
                    f"{tr.time[-1]:g}] s, simulations[0] at {time.size} on [{time[0]:g}, "
                    f"{time[-1]:g}] s; pass t= (a common grid within every horizon) to "
                    "interpolate")

        def on_grid(a: np.ndarray, tr: Any) -> np.ndarray:
            return np.asarray(a, dtype=float)
    else:
        time = np.asarray(t, dtype=float)
        if time.ndim != 1 or time.size < 2 or not np.all(np.isfinite(time)) \
                or np.any(np.diff(time) <= 0):
            raise ShapeError("t must be a 1-D increasing array of at least 2 finite times")
        for k, tr in enumerate(trs):
            if time[0] < tr.time[0] or time[-1] > tr.time[-1]:
                raise ShapeError(f"t spans [{time[0]:g}, {time[-1]:g}] s, beyond "
                                 f"simulations[{k}]'s horizon [{tr.time[0]:g}, "
                                 f"{tr.time[-1]:g}] s (no extrapolation)")

        def on_grid(a: np.ndarray, tr: Any) -> np.ndarray:
            return np.array([np.interp(time, tr.time, row) for row in np.asarray(a, float)])

    def stack(what: str) -> np.ndarray:
        return np.stack([on_grid(getattr(tr, what), tr) for tr in trs], axis=1)

    return ct.TimeResponseData(
        time, stack("outputs"), stack("states"), stack("inputs"),
        output_labels=list(first.output_labels), state_labels=list(first.state_labels),
        input_labels=list(first.input_labels), multi_trace=True, trace_labels=labels,
        # without trace types python-control's plot fails on multi-trace inputs (0.10.2)
        trace_types=["simulation"] * len(sims), issiso=False, sysname="tvof_closed_loop",
        title=f"TVOF simulations ({len(sims)} traces)")

"""Results out of Python: :meth:`Simulation.to_xarray` and :meth:`Simulation.to_mat`.

Both read the arrays of a :class:`~tvof_control.simulation.Simulation` as they are and
the names (agents, signals) of the problem behind it (its ``problem_info``, or the
problem, design or scenario passed in). xarray is imported only when a Dataset is made.

Ragged per-follower signals (``x``, ``u``, ``formation_error``, ``xhat``: follower ``i``
has ``n_i`` states and ``m_i`` inputs) become one array padded with NaN beyond ``n_i``
(``m_i``) in the Dataset, which says so in its attributes (``padding``) and carries the
counts (``n_states``, ``n_inputs``); the ``.mat`` file keeps them unpadded, as cell
arrays.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SimulationError, TVOFError
from ..model.naming import default_agent_names

__all__ = ["simulation_to_xarray", "simulation_to_mat"]

#: Time is in seconds throughout the toolbox; other signals carry the problem's units.
TIME_UNITS = "s"

#: The Dataset's variables (and the .mat file's fields) whose units ``units=`` may give.
SIGNALS = ("y", "x", "u", "zeta", "z", "xhat", "observer_error", "formation_error",
           "tracking_error", "estimation_error", "leader_outputs")


def _names(sim: Any, problem: Any) -> dict[str, Any]:
    """Agent names and signal labels, from the problem (or ``sim.problem_info``)."""
    _problem_of(problem)                      # a TVOFError for anything else
    info = sim._info(problem)
    N, M = sim.N, sim.M
    p, q = sim.y.shape[2], sim.zeta.shape[2]
    if info is not None:
        fn, ln = list(info.follower_names), list(info.leader_names)
        outs = [list(v) for v in info.output_labels]
        sts = [list(v) for v in info.state_labels]
        ins = [list(v) for v in info.input_labels]
        lsl = list(info.leader_state_labels)
    else:
        fn, ln = (list(v) for v in default_agent_names(N, M))
        outs = [[f"y[{j}]" for j in range(p)] for _ in range(N)]
        sts = [[f"x[{j}]" for j in range(v.shape[1])] for v in sim.x]
        ins = [[f"u[{j}]" for j in range(v.shape[1])] for v in sim.u]
        lsl = [f"x[{j}]" for j in range(q)]
    return {"followers": fn, "leaders": ln, "outputs": outs, "states": sts, "inputs": ins,
            "leader_states": lsl, "info": info}


def _padded(arrays: list[np.ndarray], width: int) -> np.ndarray:
    """Stack (T, n_i) arrays into (T, N, width), NaN beyond n_i."""
    T = arrays[0].shape[0] if arrays else 0
    out = np.full((T, len(arrays), width), np.nan)
    for i, a in enumerate(arrays):
        out[:, i, :a.shape[1]] = a
    return out


def _label_grid(labels: list[list[str]], width: int) -> np.ndarray:
    """Per-follower labels as an (N, width) array of str, "" beyond each follower's count."""
    return np.array([list(v) + [""] * (width - len(v)) for v in labels], dtype=object)


def _check_units(units: Any) -> dict[str, str]:
    if units is None:
        return {}
    if not isinstance(units, dict):
        raise TVOFError(f"units must be a dict such as {{'y': 'm'}}, got {type(units).__name__}")
    bad = sorted(set(units) - set(SIGNALS) - {"t", "time"})
    if bad:
        raise TVOFError(f"units: unknown signal(s) {bad}; accepted: 'time', "
                        + ", ".join(repr(s) for s in SIGNALS))
    for k, v in units.items():
        if not isinstance(v, str):
            raise TVOFError(f"units[{k!r}] must be a str such as 'm', got {type(v).__name__}")
    return dict(units)



def network_variables(sim: Any, nm: dict[str, Any], data_vars: dict[str, Any],
                      coords: dict[str, Any], ds_attrs: dict[str, Any]) -> None:
    """The packet logs of a networked run as Dataset variables: ``sends`` (agent),
    ``send_times`` (agent, send; NaN-padded), ``packets_delivered`` / ``packets_lost``
    (link, with the coordinates ``link_receiver`` / ``link_sender``, 0-based agents) and
    the attribute ``communication`` (the model as JSON, or its repr with a callable loss)."""
    names = list(nm["followers"]) + list(nm["leaders"])
    times = sim.send_times or ()
    width = max((len(v) for v in times), default=0)
    grid = np.full((len(times), width), np.nan)
    for j, v in enumerate(times):
        grid[j, :len(v)] = v
    coords["agent"] = ("agent", np.array(names, dtype=object),
                       {"long_name": "sending agent (followers 0..N-1, leaders N..N+M-1)"})
    data_vars["sends"] = ("agent", np.asarray(sim.sends, dtype=np.int64),
                          {"long_name": "packets sent per agent (the one at t = 0 included)",
                           "units": ""})
    data_vars["send_times"] = (("agent", "send"), grid,
                               {"long_name": "sending instants per agent", "units": "s",
                                "padding": "NaN beyond the agent's sends"})
    pk = sim.packets
    if pk is not None:
        links = np.array(pk.links, dtype=np.int64).reshape(-1, 2)
        coords["link_receiver"] = ("link", links[:, 0], {"long_name": "receiver (0-based)"})
        coords["link_sender"] = ("link", links[:, 1], {"long_name": "sender (0-based)"})
        data_vars["packets_delivered"] = ("link", pk.delivered,
                                          {"long_name": "packets delivered per link",
                                           "units": ""})
        data_vars["packets_lost"] = ("link", pk.lost, {"long_name": "packets lost per link",
                                                       "units": ""})
        ds_attrs["loss_fraction"] = float(pk.loss_fraction)
    comm = sim.communication
    if comm is not None:
        try:
            ds_attrs["communication"] = json.dumps(comm.to_dict())
        except TVOFError:
            ds_attrs["communication"] = repr(comm)


def simulation_to_xarray(sim: Any, problem: Any = None, *, units: Any = None) -> Any:
    """The Dataset of :meth:`Simulation.to_xarray` (see there)."""
    try:
        import xarray as xr
    except ImportError as exc:
        raise TVOFError("Simulation.to_xarray needs xarray: pip install xarray (or "
                        '"tvof_control[studies]")') from exc
    u_of = _check_units(units)
    nm = _names(sim, problem)
    T, N, p = sim.y.shape
    M = sim.M
    n_i = np.array([v.shape[1] for v in sim.x], dtype=int)
    m_i = np.array([v.shape[1] for v in sim.u], dtype=int)
    n_max = int(n_i.max(initial=0))
    m_max = int(m_i.max(initial=0))
    ragged_x = bool(np.any(n_i != n_max))
    ragged_u = bool(np.any(m_i != m_max))
    outs = nm["outputs"]
    common_out = all(v == outs[0] for v in outs) if outs else True
    out_names = outs[0] if (outs and common_out) else [f"y[{j}]" for j in range(p)]

    coords: dict[str, Any] = {
        "time": ("time", np.asarray(sim.t, dtype=float),
                 {"units": u_of.get("time", u_of.get("t", TIME_UNITS)),
                  "long_name": "time"}),
        "follower": ("follower", np.array(nm["followers"], dtype=object),
                     {"long_name": "follower (index i = 0..N-1 of the API)"}),
        "leader": ("leader", np.array(nm["leaders"], dtype=object),
                   {"long_name": "leader (index k = 0..M-1 of the API)"}),
        "output": ("output", np.array(out_names, dtype=object),
                   {"long_name": "output component"}),
        "leader_state": ("leader_state", np.array(nm["leader_states"], dtype=object),
                         {"long_name": "component of the leaders' state (and of zeta)"}),
        "state": ("state", np.arange(n_max), {"long_name": "follower state index"}),
        "input": ("input", np.arange(m_max), {"long_name": "follower input index"}),
        "state_label": (("follower", "state"), _label_grid(nm["states"], n_max)),
        "input_label": (("follower", "input"), _label_grid(nm["inputs"], m_max)),
        "n_states": ("follower", n_i, {"long_name": "n_i, states of follower i"}),
        "n_inputs": ("follower", m_i, {"long_name": "m_i, inputs of follower i"}),
    }
    if not common_out:
        coords["output_label"] = (("follower", "output"), _label_grid(outs, p))

    def attrs(name: str, long_name: str, padded: str | None = None) -> dict[str, str]:
        a = {"units": u_of.get(name, ""), "long_name": long_name}
        if padded:
            a["padding"] = padded
        return a

    pad_x = "NaN beyond follower i's n_i states (n_states)" if ragged_x else None
    pad_u = "NaN beyond follower i's m_i inputs (n_inputs)" if ragged_u else None
    F, L = ("time", "follower"), ("time", "leader")
    data_vars: dict[str, Any] = {
        "y": ((*F, "output"), sim.y, attrs("y", "follower outputs y_i = C_i x_i")),
        "x": ((*F, "state"), _padded(sim.x, n_max), attrs("x", "follower states x_i", pad_x)),
        "u": ((*F, "input"), _padded(sim.u, m_max), attrs("u", "follower inputs u_i", pad_u)),
        "zeta": ((*F, "leader_state"), sim.zeta, attrs("zeta", "observer states zeta_i")),
        "z": ((*L, "leader_state"), sim.z, attrs("z", "leader states z_k")),
        "leader_outputs": ((*L, "output"), sim.leader_outputs,
                           attrs("leader_outputs", "leader outputs U z_k")),
        "observer_error": ((*F, "leader_state"), sim.observer_error,
                           attrs("observer_error", "zeta_i - sum_k beta_k z_k")),
        "formation_error": ((*F, "state"), _padded(sim.formation_error, n_max),
                            attrs("formation_error", "V_i = x_i - E_i (zeta + h_i)", pad_x)),
        "tracking_error": ((*F, "output"), sim.tracking_error,
                           attrs("tracking_error", "e_i = y_i - U h_i - sum_k beta_k U z_k")),
        "topology": ("time", np.asarray(sim.topology, dtype=int),
                     {"long_name": "active topology index sigma(t) (0-based)"}),
    }
    assert sim.xhat is not None
    if any(e is not x for e, x in zip(sim.xhat, sim.x, strict=True)):
        data_vars["xhat"] = ((*F, "state"), _padded(sim.xhat, n_max),
                             attrs("xhat", "local observer states xhat_i", pad_x))
    info = nm["info"]
    ds_attrs: dict[str, Any] = {
        "title": "TVOF simulation",
        "source": "tvof_control",
        "method": str(sim.stats.get("method", "")),
        "N": N, "M": M,
    }
    if info is not None:
        ds_attrs["topology_names"] = list(info.topology_names)
        ds_attrs["beta"] = np.asarray(info.beta, dtype=float)
    if sim.stats.get("partial"):
        ds_attrs["partial"] = 1
        ds_attrs["reason"] = str(sim.stats.get("reason", ""))
    if sim.sends is not None:
        network_variables(sim, nm, data_vars, coords, ds_attrs)
    return xr.Dataset(data_vars, coords=coords, attrs=ds_attrs)


def _cell(arrays: list[Any]) -> np.ndarray:
    """A list of arrays as a MATLAB cell array (1 x K)."""
    out = np.empty((1, len(arrays)), dtype=object)
    for k, a in enumerate(arrays):
        out[0, k] = np.asarray(a, dtype=float)
    return out


def _str_cell(names: Any) -> np.ndarray:
    out = np.empty((1, len(names)), dtype=object)
    for k, s in enumerate(names):
        out[0, k] = str(s)
    return out


def _problem_of(obj: Any) -> Any:
    """The TVOFProblem behind a problem, a Design or a Scenario (None for None)."""
    if obj is None:
        return None
    for _ in range(3):
        if hasattr(obj, "follower_data") and hasattr(obj, "switching"):
            return obj
        obj = getattr(obj, "problem", None)
    raise TVOFError("problem must be a TVOFProblem, a Design or a Scenario")


def simulation_to_mat(sim: Any, path: str | Path, problem: Any = None) -> Path:
    """Write :meth:`Simulation.to_mat` (see there)."""
    import scipy.io

    path = Path(path)
    if path.suffix != ".mat":
        path = path.with_name(path.name + ".mat")
    if path.is_dir():
        raise SimulationError(f"to_mat: {path} is a folder; give a file name ending in .mat")
    if not path.parent.is_dir():
        raise SimulationError(f"to_mat: the folder {path.parent} does not exist")
    nm = _names(sim, problem)
    T = sim.t.size
    d: dict[str, Any] = {
        "t": np.asarray(sim.t, dtype=float).reshape(T, 1),
        "y": sim.y, "zeta": sim.zeta, "z": sim.z,
        "x": _cell(sim.x), "u": _cell(sim.u), "xhat": _cell(sim.xhat or sim.x),
        "observer_error": sim.observer_error,
        "formation_error": _cell(sim.formation_error),
        "tracking_error": sim.tracking_error,
        "leader_outputs": sim.leader_outputs,
        # 1-based, as MATLAB indexes the cell arrays of the topologies below
        "sigma": (np.asarray(sim.topology, dtype=float) + 1.0).reshape(T, 1),
        "follower_names": _str_cell(nm["followers"]),
        "leader_names": _str_cell(nm["leaders"]),
    }
    info = nm["info"]
    if info is not None:
        d["S"], d["U"], d["beta"] = (np.asarray(info.S, float), np.asarray(info.U, float),
                                     np.asarray(info.beta, float).reshape(-1, 1))
        d["topology_names"] = _str_cell(info.topology_names)
    pr = _problem_of(problem)
    if pr is not None:
        fd = pr.follower_data
        d["A"] = _cell([f.A for f in fd])
        d["B"] = _cell([f.B for f in fd])
        d["C"] = _cell([f.C for f in fd])
        d["S"], d["U"] = np.asarray(pr.S, float), np.asarray(pr.U, float)
        d["beta"] = np.asarray(pr.beta, float).reshape(-1, 1)
        tops = pr.topologies
        d["L_F"] = _cell([np.asarray(G.L_F, float) for G in tops])
        d["W_FE"] = _cell([np.asarray(G.W_FE, float) for G in tops])
    dsg = problem if hasattr(problem, "K3") else None   # a Design: its gains too
    if dsg is not None:
        d["E"], d["F"] = _cell(dsg.E), _cell(dsg.F)
        d["K2"], d["K3"] = _cell(dsg.K2), _cell(dsg.K3)
        if dsg.K1 is not None:
            d["K1"] = np.asarray(dsg.K1, dtype=float)
    bad = [k for k, v in d.items() if isinstance(v, np.ndarray) and v.dtype != object
           and not np.all(np.isfinite(v))]
    if bad:
        raise SimulationError(f"to_mat: {', '.join(bad)} hold NaN or inf (a partial run?); "
                              "MATLAB would read them, but nothing leaves unannounced: "
                              "export sim.partial's finite samples instead")
    tmp = path.with_name(path.name + ".part")
    try:
        scipy.io.savemat(tmp, d, do_compression=True, oned_as="column")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise SimulationError(f"to_mat: cannot write {path}: {exc}") from exc
    return path

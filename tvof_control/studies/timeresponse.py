"""Study results as python-control's multi-trace ``TimeResponseData``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model.naming import ProblemInfo
from .errors import StudyError

__all__ = ["to_timeresponse"]


def _label(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):g}"
    return str(v.item() if isinstance(v, np.generic) else v)


def _channels(ds: Any, name: str, problem: Any) -> list[str]:
    """Output labels of one history variable: its name, or one per output channel."""
    extra = [d for d in ds[name].dims if d not in ds["status"].dims and d != "time"]
    if not extra:
        return [name]
    if extra != ["output"]:
        raise StudyError(f"{name!r} has the dimensions {extra} besides the study's and "
                         "'time'; to_timeresponse takes variables over 'time' (and 'output')")
    n = ds.sizes["output"]
    if problem is not None:
        info = ProblemInfo.from_problem(problem)
        labels = [f"{info.follower_names[i]}.{lab}"
                  for i in range(len(info.follower_names)) for lab in info.output_labels[i]]
        if len(labels) != n:
            raise StudyError(f"the problem has {len(labels)} output channels, {name!r} has "
                             f"{n}: pass the problem of the study's points")
        return labels
    return [f"{name}[{j}]" for j in range(n)]


def to_timeresponse(ds: Any, variables: str | Sequence[str] | None = None, *,
                    include_failed: bool = False, problem: Any = None) -> Any:
    """History metrics of a study as one multi-trace ``control.TimeResponseData``.

    Every point of the study (all dimensions but ``time``, stacked) is a trace;
    every history variable over ``time`` (``tracking_error_history``,
    ``observer_error_history``) is an output signal, and a trajectory over
    ``time`` and ``output`` (``output_history``: the followers' outputs) gives one
    output signal per channel. For a plain list of simulations (e.g. a Monte Carlo
    run by hand) see :func:`tvof_control.simulation.simulations_to_timeresponse`.

    Parameters
    ----------
    ds : xarray.Dataset
        A study result with at least one variable over ``time``.
    variables : str or sequence of str, optional
        The history variables (default: every variable with a ``time`` dimension).
    include_failed : bool, default False
        Keep the traces of points whose status is not ``"ok"`` (NaN-filled).
    problem : TVOFProblem, Design or Scenario, optional
        Names the channels of ``output_history`` as
        :meth:`~tvof_control.simulation.Simulation.to_timeresponse` does
        (``"ugv1.y[0]"``, ...; default ``"output_history[j]"``).

    Returns
    -------
    control.TimeResponseData
        ``outputs`` of shape (n_signals, ntraces, T), ``output_labels`` the
        variable names (or channel names), ``trace_labels`` such as
        ``"delay.tau=0.2, seed=0"``, ``time`` the study's time grid.

    Raises
    ------
    StudyError
        No history variable, no trace left, a variable over other dimensions, or a
        ``problem`` with another number of output channels.

    Examples
    --------
    A dataset shaped like a study's (two delays, one seed, a history metric over
    ``time``; :meth:`Study.run` with ``metrics=["tracking_error_history"]`` and
    ``simulate={"t_final": T}`` makes such a one):

    >>> import xarray as xr
    >>> from tvof_control.studies import to_timeresponse
    >>> t = np.linspace(0.0, 2.0, 5); tau = [0.1, 0.3]
    >>> hist = np.exp(-np.outer([1.0, 0.5], t))[:, None, :]
    >>> ds = xr.Dataset({"tracking_error_history": (("delay.tau", "seed", "time"), hist),
    ...                  "status": (("delay.tau", "seed"), np.array([["ok"], ["ok"]], object))},
    ...                 coords={"delay.tau": tau, "seed": [0], "time": t})
    >>> resp = to_timeresponse(ds)
    >>> resp.ntraces, resp.output_labels, resp.trace_labels
    (2, ['tracking_error_history'], ['delay.tau=0.1, seed=0', 'delay.tau=0.3, seed=0'])
    >>> resp.outputs.shape, resp.outputs[0, 1, -1].round(4)       # (signals, traces, times)
    ((1, 2, 5), np.float64(0.3679))
    >>> to_timeresponse(ds.drop_dims("time"))
    Traceback (most recent call last):
    ...
    tvof_control.errors.StudyError: the dataset has no 'time' dimension: ...
    """
    import control as ct

    if "time" not in ds.dims:
        raise StudyError("the dataset has no 'time' dimension: request a history metric "
                         "(e.g. 'tracking_error_history') with simulate={'t_final': T}")
    history = [x for x in ds.data_vars if "time" in ds[x].dims]
    names = history if variables is None else (
        [variables] if isinstance(variables, str) else list(variables))
    for v in names:
        if v not in history:
            raise StudyError(f"{v!r} is not a history variable of the dataset (history "
                             f"variables: {history})")
    if not names:
        raise StudyError("no history variable in the dataset")
    labels_out = [lab for v in names for lab in _channels(ds, v, problem)]
    point_dims = [d for d in ds["status"].dims]
    stacked = ds[[*names, "status"]].stack(trace=point_dims) if point_dims else ds
    keep = np.ones(stacked.sizes["trace"], dtype=bool)
    if not include_failed:
        keep = np.asarray(stacked["status"].values == "ok")
    if not keep.any():
        raise StudyError("no trace left: no point has status 'ok' (include_failed=True keeps "
                         "the others)")
    stacked = stacked.isel(trace=np.flatnonzero(keep))
    blocks = []
    for v in names:
        da = stacked[v]
        if "output" in da.dims:
            blocks.append(da.transpose("output", "trace", "time").values)
        else:
            blocks.append(da.transpose("trace", "time").values[None])
    outputs = np.concatenate(blocks, axis=0)
    labels = []
    for j in range(stacked.sizes["trace"]):
        parts = [f"{d}={_label(stacked[d].values[j])}" for d in point_dims]
        labels.append(", ".join(parts))
    return ct.TimeResponseData(
        np.asarray(ds["time"].values, dtype=float), outputs, output_labels=labels_out,
        trace_labels=labels, trace_types=["study point"] * len(labels), multi_trace=True,
        issiso=False,
        title=ds.attrs.get("title", "tvof_control study"), sysname="study")

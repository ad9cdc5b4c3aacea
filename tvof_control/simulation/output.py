"""Where the saved samples of a simulation go: memory (default), a callback or a zarr store.

The integrators hand the states at the output times over chunk by chunk
(``write(t, xb, zeta, z)``), so a run whose trajectories do not fit in memory
can stream them out (``simulate(..., output=...)``) with a peak memory
independent of the horizon.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SimulationError
from ._archive import jsonable
from .results import Simulation

__all__ = ["ZarrOutput"]


class MemorySink:
    """Keeps every sample: arrays of shape (T, ...) allocated once."""

    def __init__(self, t_eval: np.ndarray, nbs: int, N: int, M: int, q: int) -> None:
        T = t_eval.size
        self.t = t_eval
        self.xb = np.empty((T, nbs))
        self.zeta = np.empty((T, N, q))
        self.z = np.empty((T, M, q))
        self.pos = 0
        self.stats: Any = None        # the running solver's statistics (for partial results)

    def write(self, t: np.ndarray, xb: np.ndarray, zeta: np.ndarray, z: np.ndarray) -> None:
        a, b = self.pos, self.pos + t.size
        self.xb[a:b], self.zeta[a:b], self.z[a:b] = xb, zeta, z
        self.pos = b

    def close(self, stats: dict[str, Any]) -> None:
        if self.pos != self.t.size:
            raise SimulationError(f"internal: {self.pos} of {self.t.size} output times written")


class StreamSink:
    """Turns each chunk of raw states into a :class:`~.results.Simulation` of those samples
    (outputs, inputs and errors) and hands it to ``target`` (callable or ZarrOutput)."""

    def __init__(self, target: Any, assemble: Callable[..., Any], t_eval: np.ndarray) -> None:
        self.target, self.assemble, self.t_eval = target, assemble, t_eval
        self.pos = 0
        self.last: Any = None
        self.stats: Any = None
        if isinstance(target, ZarrOutput):
            target._begin(t_eval.size)

    def write(self, t: np.ndarray, xb: np.ndarray, zeta: np.ndarray, z: np.ndarray) -> None:
        if t.size == 0:
            return
        chunk = self.assemble(t, xb, zeta, z)
        if isinstance(self.target, ZarrOutput):
            self.target._write(self.pos, chunk)
        else:
            self.target(t, chunk)
        self.pos += t.size
        self.last = last_sample(chunk)        # not the chunk: the peak memory stays one chunk

    def close(self, stats: dict[str, Any]) -> None:
        if self.pos != self.t_eval.size:
            raise SimulationError(f"internal: {self.pos} of {self.t_eval.size} output times "
                                  "written")
        if isinstance(self.target, ZarrOutput):
            self.target._close(stats)

    def abort(self, stats: dict[str, Any]) -> None:
        """A failed run: a zarr store records how many samples it holds (``partial``)."""
        if isinstance(self.target, ZarrOutput) and self.target._group is not None:
            self.target._close(dict(stats, samples=self.pos))


def last_sample(sim: Any) -> Any:
    """The last sample of a Simulation, copied, as a Simulation of one sample."""
    sl = slice(-1, None)
    cp = lambda v: np.array(v[sl])  # noqa: E731
    return Simulation(
        t=cp(sim.t), y=cp(sim.y), x=[cp(v) for v in sim.x], u=[cp(v) for v in sim.u],
        zeta=cp(sim.zeta), z=cp(sim.z), topology=cp(sim.topology),
        observer_error=cp(sim.observer_error), formation_error=[cp(v) for v in
                                                                sim.formation_error],
        tracking_error=cp(sim.tracking_error), leader_outputs=cp(sim.leader_outputs),
        stats=sim.stats, problem_info=sim.problem_info,
        xhat=[cp(e) if e is not x else None for x, e in zip(sim.x, sim.xhat, strict=True)]
        if any(e is not x for x, e in zip(sim.x, sim.xhat, strict=True)) else None)


_FIELDS = ("y", "zeta", "z", "topology", "observer_error", "tracking_error", "leader_outputs")
_FLAT = ("x", "u", "formation_error")


class ZarrOutput:
    """Stream the samples of :func:`~tvof_control.simulate` to a zarr (v3) store on disk.

    Arrays (first axis time, T samples), chunked along time: ``t`` (T,), ``y``
    (T, N, p), ``zeta`` (T, N, q), ``z`` (T, M, q), ``topology`` (T,),
    ``observer_error`` (T, N, q), ``tracking_error`` (T, N, p), ``leader_outputs``
    (T, M, p), and the per-follower quantities stacked along their second axis:
    ``x`` and ``formation_error`` (T, sum n_i), ``u`` (T, sum m_i), with the sizes
    in the attributes ``n`` and ``m``, and, when some follower uses output feedback,
    ``xhat`` (T, sum n_i); solver statistics in the attribute ``stats`` (a failed run:
    ``partial`` and ``samples``, the number of samples written).
    Read lazily with ``zarr.open_group(path)``, or whole with :meth:`read`.

    Parameters
    ----------
    path : str or Path
        Directory of the store (overwritten).
    chunk_samples : int, optional
        Samples per zarr chunk (default: about 8 MB per chunk of the largest array).

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> out = tv.ZarrOutput("run.zarr")                              # doctest: +SKIP
    >>> tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, output=out)      # doctest: +SKIP
    >>> tv.ZarrOutput.read("run.zarr").y.shape                       # doctest: +SKIP
    (501, 4, 3)
    """

    def __init__(self, path: str | Path, *, chunk_samples: int | None = None) -> None:
        self.path = Path(path)
        self.chunk_samples = chunk_samples
        self._group: Any = None
        self._T = 0

    def __repr__(self) -> str:
        return f"ZarrOutput({str(self.path)!r})"

    def _begin(self, T: int) -> None:
        import zarr

        self._group = zarr.open_group(str(self.path), mode="w")
        self._T = T

    def _create(self, name: str, shape: tuple[int, ...], dtype: Any) -> None:
        row = int(np.prod(shape[1:])) if len(shape) > 1 else 1
        cs = self.chunk_samples or max(1, min(self._T, (1 << 20) // max(1, row)))
        self._group.create_array(name, shape=shape, chunks=(cs,) + shape[1:], dtype=dtype)

    def _write(self, pos: int, chunk: Any) -> None:
        g, T = self._group, self._T
        arrays = {"t": chunk.t}
        arrays.update({k: getattr(chunk, k) for k in _FIELDS})
        for k in _FLAT:
            arrays[k] = np.concatenate(getattr(chunk, k), axis=1)
        if any(e is not x for x, e in zip(chunk.x, chunk.xhat, strict=True)):
            arrays["xhat"] = np.concatenate(chunk.xhat, axis=1)
        if pos == 0:
            for k, v in arrays.items():
                self._create(k, (T,) + v.shape[1:], v.dtype)
            g.attrs["n"] = [int(v.shape[1]) for v in chunk.x]
            g.attrs["m"] = [int(v.shape[1]) for v in chunk.u]
        n = chunk.t.size
        for k, v in arrays.items():
            g[k][pos:pos + n] = v

    def _close(self, stats: dict[str, Any]) -> None:
        self._group.attrs["stats"] = jsonable(stats, "stats")

    @staticmethod
    def read(path: str | Path) -> Any:
        """Read a store written by a simulation back as a :class:`~.results.Simulation`."""
        import zarr

        g = zarr.open_group(str(path), mode="r")
        n, m = list(g.attrs["n"]), list(g.attrs["m"])

        def split(a: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
            return np.split(a, np.cumsum(sizes)[:-1], axis=1)

        return Simulation(
            t=g["t"][:], y=g["y"][:], x=split(g["x"][:], n), u=split(g["u"][:], m),
            zeta=g["zeta"][:], z=g["z"][:], topology=g["topology"][:],
            observer_error=g["observer_error"][:],
            formation_error=split(g["formation_error"][:], n),
            tracking_error=g["tracking_error"][:], leader_outputs=g["leader_outputs"][:],
            stats=dict(g.attrs.get("stats", {})),
            xhat=split(g["xhat"][:], n) if "xhat" in g else None)

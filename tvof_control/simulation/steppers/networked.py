r"""The stepper of networked runs (sampled, lossy, event-triggered, quantized links).

With a :class:`~tvof_control.simulation.communication.Communication` model the
observers read no delayed continuous values: between two events
(:mod:`tvof_control.simulation.network_links`) the coupling held by every follower
is a constant vector ``c`` (N, q), and the whole closed loop is the ordinary
differential equation

.. math::

    \dot y = A y + F_h h(t) + F_{\dot h} \dot h(t) + K_c c,
    \qquad y = [x_{b,1}; \dots; x_{b,N}; \zeta_1; \dots; \zeta_N],

with the follower blocks ``xb_i' = Ab_i xb_i + Bz_i zeta_i + F1_i h_i + F2_i h_i'``
(:meth:`~tvof_control.simulation.ClosedLoop.follower_blocks`; output feedback keeps
its local observer in ``xb_i``), ``zeta_i' = S zeta_i - K1 c_i`` and exact leaders.
A piece is the interval between two consecutive events; it is integrated by

* classical RK4 (:class:`~tvof_control.simulation.RK4`) in equal steps no longer
  than ``dt`` between the piece's ends and the output times inside it, or
* Dormand-Prince 5(4) (:class:`~tvof_control.simulation.Adaptive`) with the per-step
  test of :func:`~tvof_control.simulation.dp5.local_tolerance`, its steps ending at
  the piece's ends and the output times,

so that every event and every output time is a step end (no interpolation). Both
run in numpy (the compiled kernels do not take networked links); ``stats["backend"]``
is ``"numpy"``. After each piece the network applies the events at its end
(arrivals, then sends with the state there) and the next piece reads the new plan.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import scipy.sparse as sp

from ...errors import SimulationError
from ...model.agents import agent_label
from ..communication import Communication
from ..dp5 import local_tolerance
from ..driver import Run, drive
from ..integrators import (
    RK4,
    Adaptive,
    SolverStats,
    _rk4_polys,
    default_step,
    nonfinite_formation,
)
from ..network_links import PacketNetwork
from ..tableau import BLOWUP, DP5_A, DP5_C, DP5_E

__all__ = ["NetworkedStepper", "integrate_networked"]

#: Output samples handed to the sink at a time.
CHUNK = 256
#: From this many equal RK4 steps on (small dense loops) a step is one affine map; the
#: map costs four matrix products to form, so shorter runs of steps use the stages.
POLY_STEPS = 8


class NetworkedStepper:
    """RK4 or DP5 on the piecewise-constant coupling of a networked run (a
    :class:`~tvof_control.simulation.driver.Stepper`; see the module docstring).

    A piece is ``(a, b)``, two consecutive events; ``prepare`` forms the coupling held
    on it, ``advance`` integrates, writes the output times in ``(a, b]`` and applies the
    events at ``b``.

    Examples
    --------
    >>> import numpy as np
    >>> import tvof_control as tv
    >>> from tvof_control.simulation.driver import Run, drive
    >>> from tvof_control.simulation.output import MemorySink
    >>> from tvof_control.simulation.steppers.networked import NetworkedStepper
    >>> sc = tv.examples.example1(); cl = tv.simulation.closed_loop(sc.design())
    >>> te = np.linspace(0.0, 1.0, 11)
    >>> sink = MemorySink(te, sum(cl.nb), cl.N, cl.M, cl.q)
    >>> run = Run(cl, 1.0, list(sc.x0), np.asarray(sc.z0), np.asarray(sc.zeta0), te, sink=sink)
    >>> s = NetworkedStepper(tv.simulation.RK4(dt=0.01), tv.Communication(period=0.1))
    >>> st = drive(s, run)
    >>> st.steps, s.network.sends.tolist()
    (109, [10, 10, 10, 10, 10, 10, 10])
    """

    def __init__(self, opts: RK4 | Adaptive, comm: Communication,
                 max_steps: float | None = None) -> None:
        self.opts, self.comm = opts, comm
        self.limit = float("inf") if max_steps is None else float(max_steps)

    # -- plan -----------------------------------------------------------------------
    def start(self, run: Run) -> SolverStats:
        self.run = run
        cl = run.cl
        N, q = cl.N, cl.q
        self.rk4 = isinstance(self.opts, RK4)
        stats = SolverStats(method="rk4" if self.rk4 else "adaptive")
        if self.rk4:
            stats.dt = (float(self.opts.dt) if self.opts.dt is not None
                        else default_step(cl, run.t_final, self.opts.rtol))
            self.dt = stats.dt
        else:
            self.rtol_l, self.atol_l = local_tolerance(self.opts.rtol, self.opts.atol)
            self.max_step = (math.inf if self.opts.max_step is None
                             else float(self.opts.max_step))
            self.h = (float(self.opts.first_step) if self.opts.first_step is not None
                      else None)
        self.stats = stats
        blocks = cl.follower_blocks()
        self.xoff = xoff = np.concatenate([[0], np.cumsum(cl.nb)]).astype(int)
        nx = int(xoff[-1])
        self.nx, self.d = nx, nx + N * q
        rows, cols, vals = [], [], []

        def put(r0: int, c0: int, M: np.ndarray) -> None:
            r, c = np.nonzero(M)
            rows.append(r + r0)
            cols.append(c + c0)
            vals.append(M[r, c])

        fr, fc, fv, gr, gc, gv = [], [], [], [], [], []
        for i in range(N):
            Ab, Bz, F1, F2 = blocks[i]
            put(int(xoff[i]), int(xoff[i]), Ab)
            put(int(xoff[i]), nx + i * q, Bz)
            for M, (R, C, V) in ((F1, (fr, fc, fv)), (F2, (gr, gc, gv))):
                r, c = np.nonzero(M)
                R.append(r + xoff[i])
                C.append(c + i * q)
                V.append(M[r, c])
        for i in range(N):
            put(nx + i * q, nx + i * q, cl.S)
        cat = lambda a: np.concatenate(a) if a else np.zeros(0)  # noqa: E731
        A = sp.csr_array((cat(vals), (cat(rows).astype(int), cat(cols).astype(int))),
                         shape=(self.d, self.d))
        Fh = sp.csr_array((cat(fv), (cat(fr).astype(int), cat(fc).astype(int))),
                          shape=(self.d, N * q))
        Fhd = sp.csr_array((cat(gv), (cat(gr).astype(int), cat(gc).astype(int))),
                           shape=(self.d, N * q))
        if not cl.sparse:
            A, Fh, Fhd = A.toarray(), Fh.toarray(), Fhd.toarray()
        self.A, self.Fh, self.Fhd = A, Fh, Fhd
        self.K1T = np.ascontiguousarray(cl.K1.T)
        self.y = np.concatenate([np.concatenate([np.asarray(v, dtype=float).reshape(-1)
                                                 for v in run.x0]),
                                 np.asarray(run.zeta0, dtype=float).reshape(-1)])
        self.t = 0.0
        self.network = PacketNetwork(cl, self.comm, run.z0, run.zeta0, run.t_final)
        if run.sink is not None:
            run.sink.network = self.network      # the packet logs, also for a partial result
        self.te_pos = 0
        self._poly_cache: dict[float, tuple[np.ndarray, ...]] = {}
        self._buf: list[tuple[float, np.ndarray]] = []
        self._write_upto(0.0, self.y)          # an output time at 0
        return stats

    def pieces(self) -> Iterator[Any]:
        t_final = self.run.t_final
        while self.t < t_final:
            b = self.network.next_event(self.t)
            yield (self.t, b)

    def split(self, piece: Any) -> list[Any] | None:
        return None

    def prepare(self, piece: Any) -> Any:
        a, b = piece
        top = int(self.run.cl.problem.switching.index_at(a))
        c = self.network.coupling(top)                          # (N, q)
        bc = np.zeros(self.d)
        bc[self.nx:] = -(c @ self.K1T).reshape(-1)
        return a, b, bc

    # -- the right-hand side ------------------------------------------------------------
    def _forcing(self, t: np.ndarray) -> np.ndarray:
        """``F_h h(t) + F_h' h'(t)`` at times t (P,), shape (P, d); checked finite."""
        fm = self.run.cl.problem.formation
        N, q = self.run.cl.N, self.run.cl.q
        h = np.asarray(fm.h(t), dtype=float).reshape(t.size, N * q)
        hd = np.asarray(fm.hdot(t), dtype=float).reshape(t.size, N * q)
        g = (self.Fh @ h.T + self.Fhd @ hd.T).T
        if not np.all(np.isfinite(g)):
            k = int(np.argmax(~np.isfinite(g).all(axis=1)))
            raise nonfinite_formation(fm, float(t[k]), h[k].reshape(N, q),
                                      hd[k].reshape(N, q), "while simulating")
        return g

    def _f(self, y: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self.A @ y + g

    # -- advance --------------------------------------------------------------------
    def advance(self, prepared: Any) -> float:
        a, b, bc = prepared
        te = self.run.t_eval
        stop = int(np.searchsorted(te, b, side="left"))
        ends = [float(v) for v in te[self.te_pos:stop] if v > a] + [b]
        t0 = a
        plan = self._rk4_plan(a, ends, bc) if self.rk4 else None
        for t1 in ends:
            if t1 > t0:
                if plan is not None:
                    self._rk4(*plan.pop(0))
                else:
                    self._dp5(t0, t1, bc)
            self._check(t1)
            self._write_upto(t1, self.y)
            t0 = t1
        self.t = b
        self.network.at_event(b, self.y[self.nx:].reshape(self.run.cl.N, self.run.cl.q))
        return float(b - a)

    def _rk4_plan(self, a: float, ends: list[float], bc: np.ndarray
                  ) -> list[tuple[int, float, np.ndarray]]:
        """Per sub-interval of a piece (between its start, the output times in it and its
        end): equal steps ``h <= dt`` and the forcing at their stage times, evaluated for
        the whole piece at once."""
        spans, pts = [], []
        t0 = a
        for t1 in ends:
            if t1 > t0:
                n = max(1, math.ceil((t1 - t0) / self.dt - 1e-9))
                h = (t1 - t0) / n
                p = np.empty(2 * n + 1)
                ts = t0 + h * np.arange(n)
                p[0:2 * n:2] = ts
                p[1:2 * n:2] = ts + h / 2
                p[2 * n] = t1
                spans.append((n, h))
                pts.append(p)
            t0 = t1
        if not spans:
            return []
        g = self._forcing(np.concatenate(pts)) + bc
        out, k = [], 0
        for (n, h) in spans:
            out.append((n, h, g[k:k + 2 * n + 1]))
            k += 2 * n + 1
        return out

    def _rk4(self, n: int, h: float, g: np.ndarray) -> None:
        """n RK4 steps of length h; ``g`` the forcing at the 2 n + 1 stage times."""
        y, A = self.y, self.A
        if n >= POLY_STEPS and not self.run.cl.sparse:   # one affine map per step
            P, R1T, R2T = self._polys(h)
            G = (h / 6) * (g[0:2 * n:2] @ R1T + g[1:2 * n:2] @ R2T + g[2:2 * n + 1:2])
            for k in range(n):
                y = P @ y + G[k]
            self.y = y
            self.stats.steps += n
            self.stats.rhs_evaluations += 4 * n
            self._count(n)
            return
        for k in range(n):
            g0, gm, g1 = g[2 * k], g[2 * k + 1], g[2 * k + 2]
            k1 = A @ y + g0
            k2 = A @ (y + (h / 2) * k1) + gm
            k3 = A @ (y + (h / 2) * k2) + gm
            k4 = A @ (y + h * k3) + g1
            y = y + (h / 6) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.y = y
        self.stats.steps += n
        self.stats.rhs_evaluations += 4 * n
        self._count(n)

    def _polys(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RK4 of ``y' = A y + g(t)`` as ``y+ = P y + h/6 (R1 g0 + R2 g_mid + g1)`` for
        step h (:func:`~tvof_control.simulation.integrators._rk4_polys`), cached."""
        got = self._poly_cache.get(h)
        if got is None:
            P, R1, R2 = _rk4_polys(h * self.A)
            got = (P, np.ascontiguousarray(R1.T), np.ascontiguousarray(R2.T))
            if len(self._poly_cache) > 64:
                self._poly_cache.clear()
            self._poly_cache[h] = got
        return got

    def _dp5(self, t0: float, t1: float, bc: np.ndarray) -> None:
        y, A, st = self.y, self.A, self.stats
        t = t0
        if self.h is None:
            f0 = A @ y + self._forcing(np.array([t0]))[0] + bc
            sc = self.atol_l + self.rtol_l * np.abs(y)
            d0, d1 = np.sqrt(np.mean((y / sc) ** 2)), np.sqrt(np.mean((f0 / sc) ** 2))
            self.h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        while t < t1:
            h = min(self.h, self.max_step)
            last = t + h >= t1 - 1e-12 * max(1.0, abs(t1))
            if last:
                h = t1 - t
            ts = t + h * DP5_C
            g = self._forcing(ts) + bc
            K = np.empty((7, y.size))
            K[0] = A @ y + g[0]
            for s in range(1, 7):
                ys = y + h * (DP5_A[s, :s] @ K[:s])
                K[s] = A @ ys + g[s]
            y_new = y + h * (DP5_A[6, :6] @ K[:6])
            err = h * (DP5_E @ K)
            sc = self.atol_l + self.rtol_l * np.maximum(np.abs(y), np.abs(y_new))
            en = float(np.max(np.abs(err) / sc)) if y.size else 0.0
            st.rhs_evaluations += 7
            if not np.isfinite(en):
                en = math.inf
            fac = 5.0 if en == 0 else min(5.0, max(0.2, 0.9 * en ** -0.2))
            if en <= 1.0:
                t = t1 if last else t + h
                y = y_new
                st.steps += 1
                if not last or fac < 1.0:
                    self.h = h * fac
                else:
                    self.h = max(self.h, h * fac)
            else:
                st.rejected += 1
                self.h = h * max(0.2, fac)
                if self.h < 1e-14 * max(1.0, abs(t)):
                    raise SimulationError(f"the adaptive step underflowed at t = {t:.6g}: the "
                                          "solution is not smooth enough for the tolerances")
            self._count(1)
        self.y = y

    def _count(self, n: int) -> None:
        if self.stats.steps + self.stats.rejected > self.limit:
            raise SimulationError(f"more than max_steps = {self.limit:g} integration steps "
                                  "(a networked run); raise max_steps or shorten t_final")

    def _check(self, t: float) -> None:
        y = self.y
        bad = ~np.isfinite(y) | (np.abs(y) > BLOWUP)
        if bad.any():
            k = int(np.argmax(bad))
            cl = self.run.cl
            if k < self.nx:
                who = agent_label("follower", int(np.searchsorted(self.xoff, k, side="right"))
                                  - 1)
            else:
                who = agent_label("observer", (k - self.nx) // cl.q)
            raise SimulationError(f"the simulation diverged: {who} is "
                                  f"{'NaN/inf' if not np.isfinite(y[k]) else 'above 1e12'} "
                                  f"at t = {t:.6g}")

    def _write_upto(self, t: float, y: np.ndarray) -> None:
        """Buffer the sample at the output time t (each output time is a step end); the
        buffer goes to the sink in chunks of :data:`CHUNK` samples."""
        te = self.run.t_eval
        if self.te_pos < te.size and te[self.te_pos] <= t:
            self._buf.append((t, y.copy()))
            self.te_pos += 1
            if len(self._buf) >= CHUNK:
                self.flush()

    def flush(self) -> None:
        if not self._buf:
            return
        cl = self.run.cl
        t = np.array([b[0] for b in self._buf])
        Y = np.stack([b[1] for b in self._buf])
        self._buf = []
        self.run.write(t, Y[:, :self.nx], Y[:, self.nx:].reshape(t.size, cl.N, cl.q))

    def finish(self) -> None:
        self.flush()


def integrate_networked(cl: Any, t_final: float, x0: list[np.ndarray], z0: np.ndarray,
                        zeta0: np.ndarray, t_eval: np.ndarray, opts: RK4 | Adaptive,
                        prehistory: Any = (None, None), progress: Any = None, sink: Any = None,
                        *, comm: Communication, max_steps: float | None = None
                        ) -> SolverStats:
    """Integrate a networked run (the signature of
    :func:`~tvof_control.simulation.steppers.integrate` plus ``comm``); the packet
    bookkeeping is left on ``sink.network`` (also when the run fails).

    Examples
    --------
    >>> import numpy as np
    >>> import tvof_control as tv
    >>> from tvof_control.simulation.output import MemorySink
    >>> from tvof_control.simulation.steppers.networked import integrate_networked
    >>> sc = tv.examples.example1(); cl = tv.simulation.closed_loop(sc.design())
    >>> te = np.array([0.0, 0.5, 1.0])
    >>> sink = MemorySink(te, sum(cl.nb), cl.N, cl.M, cl.q)
    >>> st = integrate_networked(cl, 1.0, list(sc.x0), np.asarray(sc.z0),
    ...                          np.asarray(sc.zeta0), te, tv.simulation.Adaptive(),
    ...                          sink=sink, comm=tv.Communication(period=0.25))
    >>> st.method, sink.network.sends.tolist()
    ('adaptive', [4, 4, 4, 4, 4, 4, 4])
    """
    run = Run(cl, t_final, x0, z0, zeta0, t_eval, prehistory, progress, sink)
    return drive(NetworkedStepper(opts, comm, max_steps), run)

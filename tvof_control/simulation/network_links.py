r"""Packet bookkeeping of a networked run
(:class:`~tvof_control.simulation.communication.Communication`).

:class:`~tvof_control.simulation.network_links.PacketNetwork` holds, per link
``(receiver i, sender j, delay group l)`` of any topology of the run, the packet the
receiver currently uses (its stamp, the sender's quantized value and the receiver's
own exact estimate at that stamp) and the packets in flight (FIFO: ``t - tau_l(t)``
is increasing, so packets arrive in the order they were sent). Between two events the
coupling of follower i,

.. math::

    c_i = \sum_j w_{ij}(\sigma)\big(\zeta_i(s_{ij}) - q(\zeta_j(s_{ij}))\big)
        + \sum_k w_{ik}(\sigma)\big(\zeta_i(s_{ik}) - q(z_k(s_{ik}))\big),

is a constant vector
(:meth:`~tvof_control.simulation.network_links.PacketNetwork.coupling`), and the
observer is ``zeta_i' = S zeta_i - K1 c_i``.

The events of a networked run, all of them step ends of every stepper:

* the sending instants ``m T`` (sampled) or the check instants ``l h``
  (event-triggered) in ``(0, t_final)`` -- a send at ``t_final`` itself could not
  change the run and is not made;
* the arrival instants: a packet stamped ``t_s`` on a link with delay ``tau_l`` is
  usable from the root of ``t - tau_l(t) = t_s`` (at ``t_s`` itself when
  ``tau_l(t_s) = 0``); the packets stamped 0 are usable from ``t = 0``;
* the switching instants (the weights ``w(sigma)`` change).

Which of these come next is known only after the previous piece is integrated (a
trigger decision reads the state), so the stepper asks
:meth:`~tvof_control.simulation.network_links.PacketNetwork.next_event` after each
piece and calls :meth:`~tvof_control.simulation.network_links.PacketNetwork.at_event`
with the state there.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..utils.resources import check_memory
from .closedloop import ClosedLoop
from .communication import Communication, PacketCounts
from .integrators import _lag_root, delay_guards, leaders_out

__all__ = ["PacketNetwork", "network_memory"]

#: Relative distance to t_final below which a sending instant counts as t_final (not made).
END_TOL = 1e-12


def _links(cl: ClosedLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Receivers, senders (0-based, leaders N..N+M-1), delay groups of the links of every
    topology, and their weights ``W`` (topologies, links)."""
    N = cl.N
    keys: dict[tuple[int, int, int], int] = {}
    entries: list[tuple[int, int, int, float]] = []
    for l, (_, Ls, LEs) in enumerate(cl.delay_groups):
        for k, (L, LE) in enumerate(zip(Ls, LEs, strict=True)):
            for mat, shift in ((L, 0), (LE, N)):
                A = sp.coo_array(sp.csr_array(mat))
                for r, c, v in zip(A.row.tolist(), A.col.tolist(), A.data.tolist(),
                                   strict=True):
                    if (shift == 0 and r == c) or v == 0.0:
                        continue
                    key = (int(r), int(c) + shift, l)
                    keys.setdefault(key, len(keys))
                    entries.append((k, keys[key], l, -float(v)))
    order = sorted(keys, key=lambda t: (t[0], t[1], t[2]))
    remap = {keys[key]: n for n, key in enumerate(order)}
    W = np.zeros((len(cl.L_F), len(order)))
    for k, e, _, w in entries:
        W[k, remap[e]] += w
    recv = np.array([key[0] for key in order], dtype=np.intp)
    send = np.array([key[1] for key in order], dtype=np.intp)
    grp = np.array([key[2] for key in order], dtype=np.intp)
    return recv, send, grp, W


def network_memory(cl: ClosedLoop, comm: Communication, t_final: float,
                   max_memory: Any = None) -> int:
    """Refuse (ResourceError) a networked run whose packet logs exceed the memory budget.

    The estimate: the send times of every agent at every sending instant
    (``(N + M) (t_final / T + 1)`` floats, 32 bytes each in the run's lists and 8 in the
    result's arrays) and the packets in flight
    (``links (sigma / T + 2)`` packets of ``2 q + 2`` floats plus ~200 bytes of Python
    overhead each). Returns the estimate in bytes.

    Examples
    --------
    >>> import tvof_control as tv
    >>> from tvof_control.simulation.network_links import network_memory
    >>> cl = tv.simulation.closed_loop(tv.examples.example1().design())
    >>> network_memory(cl, tv.Communication(period=0.1), 50.0) < 10**6
    True
    >>> network_memory(cl, tv.Communication(period=1e-9), 50.0, max_memory="1MB")
    Traceback (most recent call last):
    ...
    tvof_control.errors.ResourceError: keeping the packet logs of this networked simulation ...
    """
    recv, _, _, _ = _links(cl)
    n_send = t_final / comm.interval + 1.0
    sigma = max(float(d.bound) for d, _, _ in cl.delay_groups)
    flight = recv.size * (sigma / comm.interval + 2.0) * (8.0 * (2 * cl.q + 2) + 200.0)
    est = 40.0 * (cl.N + cl.M) * n_send + flight + 8.0 * recv.size * (2 * cl.q + 4)
    check_memory(est, "keeping the packet logs of this networked simulation",
                 {"agents": cl.N + cl.M, "links": int(recv.size),
                  "sending instants": int(math.ceil(n_send)),
                  "packets in flight per link": int(math.ceil(sigma / comm.interval + 2))},
                 ["a longer period or check period", "a shorter t_final",
                  "a larger max_memory"], max_memory=max_memory)
    return int(est)


class PacketNetwork:
    """The packets of one networked run (see the module docstring).

    Parameters
    ----------
    cl : ClosedLoop
    comm : Communication
    z0 : ndarray, shape (M, q)
        Leader initial states (the leaders are exact: ``z_k(t) = e^{S t} z_k(0)``).
    zeta0 : ndarray, shape (N, q)
    t_final : float

    Examples
    --------
    >>> import numpy as np
    >>> import tvof_control as tv
    >>> from tvof_control.simulation.network_links import PacketNetwork
    >>> sc = tv.examples.example1(); cl = tv.simulation.closed_loop(sc.design())
    >>> net = PacketNetwork(cl, tv.Communication(period=0.1), np.asarray(sc.z0),
    ...                     np.asarray(sc.zeta0), 1.0)
    >>> net.sends.tolist(), net.next_event(0.0)
    ([1, 1, 1, 1, 1, 1, 1], 0.1)
    """

    def __init__(self, cl: ClosedLoop, comm: Communication, z0: np.ndarray,
                 zeta0: np.ndarray, t_final: float) -> None:
        self.cl, self.comm, self.t_final = cl, comm, float(t_final)
        self.z0 = np.asarray(z0, dtype=float)
        N, M, q = cl.N, cl.M, cl.q
        self.recv, self.send, self.grp, self.W = _links(cl)
        nl = self.recv.size
        self.out_links = [np.flatnonzero(self.send == j) for j in range(N + M)]
        self.delays = [d for d, _, _ in cl.delay_groups]
        self.guards = delay_guards(cl)
        pairs = sorted({(int(i), int(j)) for i, j in zip(self.recv, self.send, strict=True)})
        self.pairs = tuple(pairs)
        index = {p: n for n, p in enumerate(pairs)}
        self.pair_of = np.array([index[(int(i), int(j))] for i, j in
                                 zip(self.recv, self.send, strict=True)], dtype=np.intp)
        self.held_val = np.zeros((nl, q))
        self.held_own = np.zeros((nl, q))
        self.held_stamp = np.zeros(nl)
        self.flight: list[deque[tuple[float, float, np.ndarray, np.ndarray]]] = [
            deque() for _ in range(nl)]
        self.delivered = np.zeros(nl, dtype=np.int64)
        self.lost = np.zeros(nl, dtype=np.int64)
        self.sends = np.zeros(N + M, dtype=np.int64)
        self.times: list[list[float]] = [[] for _ in range(N + M)]
        self.last = np.zeros((N + M, q))
        self.check = 1                       # index of the next sending / check instant
        self.end = self.t_final * (1.0 - END_TOL)
        sw = [a for a, _, _ in cl.problem.switching.intervals(self.t_final)[1:]]
        self.switches = sorted(float(a) for a in sw if 0.0 < a < self.t_final)
        self.sw_pos = 0
        self.arrivals: dict[tuple[int, float], float] = {}
        zeta0 = np.asarray(zeta0, dtype=float)
        self._send_all(0.0, zeta0, self.z0, first=True)

    # -- events ---------------------------------------------------------------------
    def next_event(self, t: float) -> float:
        """The first event after ``t`` (a sending/check instant, an arrival, a switch, or
        ``t_final``)."""
        nxt = self.t_final
        ts = self.comm.send_instant(self.check)
        if ts < self.end:
            nxt = min(nxt, ts)
        while self.sw_pos < len(self.switches) and self.switches[self.sw_pos] <= t:
            self.sw_pos += 1
        if self.sw_pos < len(self.switches):
            nxt = min(nxt, self.switches[self.sw_pos])
        for fl in self.flight:
            if fl:
                nxt = min(nxt, fl[0][0])
        return nxt

    def at_event(self, t: float, zeta: np.ndarray) -> None:
        """Apply the events at ``t`` with the estimates ``zeta`` (N, q) there: deliver the
        packets arriving at ``t``, then (at a sending/check instant) send."""
        for e, fl in enumerate(self.flight):
            while fl and fl[0][0] <= t:
                _, stamp, val, own = fl.popleft()
                self.held_stamp[e], self.held_val[e], self.held_own[e] = stamp, val, own
        ts = self.comm.send_instant(self.check)
        if ts <= t and ts < self.end:
            self.check += 1
            z = leaders_out(self.cl, self.z0, np.array([ts]))[0]
            self._send_all(ts, zeta, z, first=False)

    def _arrival(self, l: int, ts: float) -> float:
        """Arrival of a packet stamped ts on a link of delay group l."""
        key = (l, ts)
        t = self.arrivals.get(key)
        if t is None:
            d = self.delays[l]
            r = _lag_root(d.tau, ts, float(d.bound))
            t = ts if r is None else float(r)
            self.guards[l].lags(np.array([ts, t]))        # Assumption 4 at the values used
            if len(self.arrivals) > 64:
                self.arrivals.clear()
            self.arrivals[key] = t
        return t

    def _send_all(self, t: float, zeta: np.ndarray, z: np.ndarray, first: bool) -> None:
        N, comm = self.cl.N, self.comm
        V = np.concatenate([zeta, z])                           # (N + M, q) values now
        who = np.ones(N + self.cl.M, dtype=bool)
        if not first and comm.trigger is not None:              # one threshold per check
            d = V - self.last
            who = np.sqrt(np.einsum("jq,jq->j", d, d)) >= comm.trigger.threshold(t)
        for j in np.flatnonzero(who).tolist():
            v = V[j]
            m = int(self.sends[j])
            self.sends[j] += 1
            self.times[j].append(t)
            self.last[j] = v
            qv = np.asarray(comm.quantize(v), dtype=float)
            for e in self.out_links[j].tolist():
                i = int(self.recv[e])
                if comm.is_lost(i, j, m):
                    self.lost[e] += 1
                    continue
                self.delivered[e] += 1
                own = np.array(zeta[i], dtype=float)
                ta = 0.0 if first else self._arrival(int(self.grp[e]), t)
                if ta <= t:
                    self.held_stamp[e], self.held_val[e], self.held_own[e] = t, qv, own
                else:
                    self.flight[e].append((ta, t, qv, own))

    # -- coupling and results -------------------------------------------------------
    def coupling(self, topology: int) -> np.ndarray:
        """The constant coupling ``c`` (N, q) under ``topology`` with the held packets."""
        c = np.zeros((self.cl.N, self.cl.q))
        w = self.W[topology]
        np.add.at(c, self.recv, w[:, None] * (self.held_own - self.held_val))
        return c

    def send_times(self) -> tuple[np.ndarray, ...]:
        """The sending instants of every agent (N + M float arrays)."""
        return tuple(np.array(v, dtype=float) for v in self.times)

    def packets(self) -> PacketCounts:
        """Delivered and lost packets per (receiver, sender) pair."""
        d = np.zeros(len(self.pairs), dtype=np.int64)
        lo = np.zeros(len(self.pairs), dtype=np.int64)
        np.add.at(d, self.pair_of, self.delivered)
        np.add.at(lo, self.pair_of, self.lost)
        return PacketCounts(self.pairs, d, lo)

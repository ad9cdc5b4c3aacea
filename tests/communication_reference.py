"""Independent piecewise reference for the simulator with real communication (issue 26).

Written from the model of issue 26, not from ``tvof_control.simulation``: it reads only the
public fields of a ``Communication`` (``period``, ``check_period``, ``trigger.c0/c1/alpha``,
``loss``, ``seed``, ``quantization``) or of a plain dict with those keys, and implements the
sending rules, the Bernoulli loss stream and the quantizer itself.

The model
---------
Senders are the followers 0..N-1 (they send their estimate zeta_j) and the leaders
N..N+M-1 (they send their state z_k). Packet m of a sender is its m-th send; m = 0 is the
send at t = 0, which every agent makes and which is never lost.

* sampled links (``period`` T): every agent sends at t = m T in [0, t_final) (a send at
  t_final itself could not act in the run);
* periodic event triggering (``check_period`` h, ``trigger``): sender j checks at t_l = l h
  (t_l < t_final) and sends when ``|v_j(t_l) - v_j(last send)| >= c0 + c1 exp(-alpha t_l)``
  (Euclidean norm, unquantized values);
* loss: packet m of sender j on the link (receiver i <- sender j) is lost iff m > 0 and
  ``np.random.default_rng([seed, i, j, m]).random() < p``; or ``loss(i, j, m)`` is True
  (never asked for m = 0);
* quantization Delta: the sent value is ``Delta * np.round(v / Delta)``; the receiver's
  own term is exact.

A packet sent at t_s on (i <- j) is usable from its arrival a, the root of
``a - tau_ij(a) = t_s`` (brentq; ``tau_ij`` is ``delay.for_link(i, j)`` for a follower
sender and ``delay.for_leader(i)`` for a leader sender when the problem has per-link
delays, else the one delay). At time t the link uses the latest delivered packet that has
arrived (its stamp s_ij(t) is the latest stamp <= max(t - tau_ij(t), 0)), and follower i's
observer reads

    zeta_i' = S zeta_i - K1 [ sum_j w_ij (zeta_i(s_ij) - Q zeta_j(s_ij))
                              + sum_k w_ik (zeta_i(s_ik) - Q z_k(s_ik)) ]

with the weights of the active topology; the controllers use their own current zeta_i:
``x_i' = A_i x_i + B_i (K2_i x_i + K3_i (zeta_i + h_i(t)) + r_i(t))``; leaders are exact
(eigen-decomposition of S).

The numerics
------------
The horizon is cut at every event: send instants / trigger checks, packet arrivals and
switching instants. Between two events every coupling term is a constant (a stamp never
changes except at an arrival), so each piece is an ODE with a constant input, integrated by
scipy's DOP853 at rtol = atol = 1e-12. The state of every agent is kept at every send
instant (the receiver's own past at a stamp is its state at that send instant, which is an
event). Trigger decisions are taken on the state at the check instant, so the pieces are
integrated in order. A log of packets (sent, delivered, lost per link) is kept beside.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import block_diag, expm
from scipy.optimize import brentq


def _field(comm, name, default=None):
    if comm is None:
        return default
    if isinstance(comm, dict):
        return comm.get(name, default)
    return getattr(comm, name, default)


def _trigger(comm):
    trig = _field(comm, "trigger")
    if trig is None:
        return 0.0, 0.0, 0.0
    if isinstance(trig, dict):
        return (float(trig.get("c0", 0.0)), float(trig.get("c1", 0.0)),
                float(trig.get("alpha", 0.0)))
    return float(trig.c0), float(trig.c1), float(trig.alpha)


def bernoulli_lost(seed, p, receiver, sender, m):
    """The documented loss stream: packet m of ``sender`` to ``receiver`` is lost iff
    m > 0 and ``default_rng([seed, receiver, sender, m]).random() < p``."""
    if m == 0 or p <= 0:
        return False
    return bool(np.random.default_rng([int(seed), int(receiver), int(sender), int(m)]).random()
                < p)


def _arrival(delay, ts):
    """First t with t - tau(t) >= ts (t - tau(t) is increasing)."""
    g = lambda t: t - float(delay.tau(t)) - ts  # noqa: E731
    if g(ts) >= 0:                              # zero delay
        return ts
    hi = ts + float(delay.bound) + 1e-9
    while g(hi) < 0:                            # pragma: no cover - bound is an upper bound
        hi += float(delay.bound) + 1e-9
    return brentq(g, ts, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)


def reference_run(design, communication, x0, z0, zeta0, t_final, t_eval, rtol=1e-12,
                  atol=1e-12):
    """Piecewise-exact closed loop with sampled / event-triggered, lossy, quantized links.

    Parameters
    ----------
    design : Design (state feedback)
    communication : Communication or dict with the keys period, check_period, trigger
        (c0, c1, alpha), loss (float or callable), seed, quantization.
    x0, z0, zeta0 : initial states as for ``simulate``.
    t_final : float
    t_eval : array of output times in [0, t_final].

    Returns
    -------
    dict with ``t``, ``y`` (T, N, p), ``zeta`` (T, N, q), ``z`` (T, M, q), ``sends``
    (int array (N+M,)), ``send_times`` (tuple of N+M arrays), ``delivered`` and ``lost``
    (dicts {(receiver, sender): count} over the links of the union of the topologies,
    counting every packet sent in [0, t_final)), ``intervals`` (number of pieces).
    """
    pb = design.problem
    N, M, q = pb.N, pb.M, pb.q
    if design.G is not None and any(g is not None for g in design.G):
        raise NotImplementedError("reference_run: state feedback only")
    S, K1 = np.asarray(pb.S, float), np.asarray(design.K1, float)
    A = [np.asarray(f.A, float) for f in pb.followers]
    B = [np.asarray(f.B, float) for f in pb.followers]
    C = [np.asarray(f.C, float) for f in pb.followers]
    K2 = [np.asarray(k, float) for k in design.K2]
    K3 = [np.asarray(k, float) for k in design.K3]
    n = [a.shape[0] for a in A]
    off = np.concatenate([[0], np.cumsum(n)]).astype(int)
    nx = int(off[-1])
    Acl = block_diag(*[A[i] + B[i] @ K2[i] for i in range(N)])
    BK3 = block_diag(*[B[i] @ K3[i] for i in range(N)])
    Bb = block_diag(*B)
    z0 = np.atleast_2d(np.asarray(z0, float))
    zeta0 = np.zeros((N, q)) if zeta0 is None else np.asarray(zeta0, float).reshape(N, q)
    t_final = float(t_final)
    t_eval = np.asarray(t_eval, float)

    # -- communication fields (read only)
    period = _field(communication, "period")
    check = _field(communication, "check_period")
    c0, c1, alpha = _trigger(communication)
    triggered = check is not None
    step = float(check if triggered else period)
    loss = _field(communication, "loss")
    seed = _field(communication, "seed")
    dq = _field(communication, "quantization")
    if callable(loss):
        is_lost = lambda i, j, m: m > 0 and bool(loss(i, j, m))  # noqa: E731
    elif loss is None or float(loss) == 0.0:
        is_lost = lambda i, j, m: False  # noqa: E731
    else:
        p = float(loss)
        is_lost = lambda i, j, m: bernoulli_lost(seed, p, i, j, m)  # noqa: E731

    def quant(v):
        return v if dq is None else float(dq) * np.round(v / float(dq))

    # -- exact leaders
    lam, V = np.linalg.eig(S)
    assert np.linalg.cond(V) < 1e8
    cz = np.linalg.solve(V, z0.T.astype(complex))
    assert np.allclose((V @ (np.exp(lam * 1.1)[:, None] * cz)).real.T, z0 @ expm(S * 1.1).T,
                       rtol=1e-12, atol=1e-12)

    def leaders(t):
        return z0.copy() if t <= 0 else (V @ (np.exp(lam * t)[:, None] * cz)).real.T

    # -- links: receiver i <- sender j (follower j < N, leader N + k), union of topologies
    delay = pb.delay
    per_link = hasattr(delay, "for_link")
    tops = pb.switching.topologies
    links = set()
    for G in tops:
        WF, WE = np.asarray(G.W_F), np.asarray(G.W_FE)
        links |= {(i, j) for i in range(N) for j in range(N) if WF[i, j] != 0}
        links |= {(i, N + k) for i in range(N) for k in range(M) if WE[i, k] != 0}
    links = sorted(links)

    def link_delay(i, j):
        if not per_link:
            return delay
        return delay.for_link(i, j) if j < N else delay.for_leader(i)

    # -- event queue: (time, kind, payload); kinds: 0 arrival, 1 switch, 2 send/check
    ev = []
    sw = [a for a, _, _ in pb.switching.intervals(t_final)[1:]]
    for a in sw:
        if 0 < a < t_final:
            heapq.heappush(ev, (float(a), 1, None))
    # sends / checks at m * step in (0, t_final): a send at t_final could not act in the run
    m = 1
    while m * step < t_final * (1 - 1e-12):
        heapq.heappush(ev, (m * step, 2, m))
        m += 1

    delivered = {lk: 0 for lk in links}
    lost = {lk: 0 for lk in links}
    send_times = [[0.0] for _ in range(N + M)]
    count = np.ones(N + M, dtype=int)                  # packet 0 sent by everyone
    last_sent = [zeta0[j].copy() for j in range(N)] + [z0[k].copy() for k in range(M)]
    # link state: (stamp, own zeta_i at the stamp, quantized sender value)
    cur = {}
    for (i, j) in links:
        val = zeta0[j] if j < N else z0[j - N]
        cur[(i, j)] = (0.0, zeta0[i].copy(), quant(val.copy()))
        delivered[(i, j)] += 1

    def send(t, Y, who):
        """Agents ``who`` send at t: log, loss draws, arrivals."""
        zeta = Y[nx:].reshape(N, q)
        zl = leaders(t)
        snap_own = zeta.copy()
        for j in who:
            v = zeta[j] if j < N else zl[j - N]
            m = int(count[j])
            count[j] += 1
            send_times[j].append(t)
            last_sent[j] = v.copy()
            qv = quant(v.copy())
            for (i, jj) in links:
                if jj != j:
                    continue
                if is_lost(i, j, m):
                    lost[(i, j)] += 1
                    continue
                delivered[(i, j)] += 1
                a = _arrival(link_delay(i, j), t)
                heapq.heappush(ev, (a, 0, ((i, j), t, snap_own[i].copy(), qv)))

    def coupling(top):
        G = tops[top]
        WF, WE = np.asarray(G.W_F), np.asarray(G.W_FE)
        c = np.zeros((N, q))
        for i in range(N):
            for j in range(N):
                if WF[i, j] != 0:
                    _, own, val = cur[(i, j)]
                    c[i] += WF[i, j] * (own - val)
            for k in range(M):
                if WE[i, k] != 0:
                    _, own, val = cur[(i, N + k)]
                    c[i] += WE[i, k] * (own - val)
        return c

    def rhs(t, Y, cK):
        x, zeta = Y[:nx], Y[nx:].reshape(N, q)
        h = np.asarray(pb.formation.h(t), float).reshape(N, q)
        r = design.r(t)
        out = np.empty_like(Y)
        out[:nx] = Acl @ x + BK3 @ (zeta + h).reshape(-1) + Bb @ np.concatenate(
            [np.asarray(ri, float).reshape(-1) for ri in r])
        out[nx:] = (zeta @ S.T - cK).reshape(-1)
        return out

    Y = np.concatenate([*[np.asarray(v, float).reshape(-1) for v in x0], zeta0.reshape(-1)])
    T = len(t_eval)
    out = np.full((T, Y.size), np.nan)
    out[t_eval <= 0] = Y
    ta = 0.0
    pieces = 0
    top = int(pb.switching.index_at(0.0))
    while True:
        tb = ev[0][0] if ev and ev[0][0] <= t_final else t_final
        if tb > ta:
            cK = coupling(top) @ K1.T
            sel = np.nonzero((t_eval > ta) & (t_eval <= tb))[0]
            sol = solve_ivp(rhs, (ta, tb), Y, method="DOP853", rtol=rtol, atol=atol,
                            dense_output=bool(sel.size), args=(cK,))
            assert sol.success, sol.message
            if sel.size:
                out[sel] = sol.sol(t_eval[sel]).T
            Y = sol.y[:, -1]
            pieces += 1
            ta = tb
        if not ev or ev[0][0] > t_final:
            break
        # every event at this instant: arrivals, then switches, then sends
        now = ev[0][0]
        batch = []
        while ev and ev[0][0] == now:
            batch.append(heapq.heappop(ev))
        for _, kind, pay in batch:
            if kind == 0:
                lk, ts, own, val = pay
                if ts > cur[lk][0]:
                    cur[lk] = (ts, own, val)
            elif kind == 1:
                top = int(pb.switching.index_at(now))
        checks = [pay for _, kind, pay in batch if kind == 2]
        if checks:
            zeta = Y[nx:].reshape(N, q)
            zl = leaders(now)
            if triggered:
                thr = c0 + c1 * math.exp(-alpha * now)
                who = []
                for j in range(N + M):
                    v = zeta[j] if j < N else zl[j - N]
                    if np.linalg.norm(v - last_sent[j]) >= thr:
                        who.append(j)
            else:
                who = list(range(N + M))
            send(now, Y, who)
        if now >= t_final:
            break

    x = [out[:, off[i]:off[i + 1]] for i in range(N)]
    y = np.stack([x[i] @ C[i].T for i in range(N)], axis=1)
    zeta = out[:, nx:].reshape(T, N, q)
    z = np.stack([np.atleast_2d(leaders(t)) for t in t_eval])
    return {"t": t_eval, "y": y, "zeta": zeta, "z": z, "x": x, "sends": count.copy(),
            "send_times": tuple(np.asarray(s) for s in send_times),
            "delivered": delivered, "lost": lost, "links": links, "intervals": pieces}

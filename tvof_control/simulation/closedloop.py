"""Closed-loop assembly: the TVOF interconnection as one linear delayed system.

With the protocol (20) ``u_i = K2_i x_i + K3_i (zeta_i + h_i(t)) + r_i(t)``, the
observers (5) and the leaders ``z_k' = S z_k``, the stacked state

    X = [x_1; ...; x_N; zeta_1; ...; zeta_N; z_1; ...; z_M]      (size d = sum n_i + (N + M) q)

obeys, on an interval where topology sigma is active,

    X'(t) = A0 X(t) + A1_sigma X(t - tau(t)) + f(t)

with (block rows)

    x_i'    = (A_i + B_i K2_i) x_i + B_i K3_i zeta_i + B_i (K3_i h_i(t) + r_i(t))          (23)
    zeta'   = (I_N (x) S) zeta - (L^F_sigma (x) K1) zeta(t - tau) - (L^FE_sigma (x) K1) z(t - tau)
    z'      = (I_M (x) S) z

The observer rows are (5) stacked agent-major: S acts on the current estimate,
only the coupling is delayed (:doc:`/theory/typos`). Under Lemma 1 the leader terms
cancel in the observer error ``zeta_tilde = zeta - 1_N (x) sum_k beta_k z_k``, which
obeys (10), ``zeta_tilde' = (I_N (x) S) zeta_tilde - (L^F_sigma (x) K1) zeta_tilde(t - tau)``.

A0 does not depend on the topology; only A1 does. ``f(t)`` carries h (directly
and, through r of (22), together with h'). Only the observer and leader blocks
are delayed, and the system is block triangular (leaders -> observers ->
followers); the fast integrator exploits this (see :mod:`.integrators`).

The generalized problem (:doc:`/theory/generalized`):

* **Delay groups** (per-link delays, ``problem.delay_groups``): the coupling is a sum
  over groups l with their own delay tau_l(t),
  ``- sum_l [(L_l (x) K1) zeta(t - tau_l) + (L_E_l (x) K1) z(t - tau_l)]``, with
  ``sum_l L_l = L^F_sigma`` and ``sum_l L_E_l = L^FE_sigma``; directed topologies only
  change the matrices.
* **Output feedback** (``design.G[i]`` not None): follower i runs a local observer
  ``xhat_i' = A_i xhat_i + B_i u_i + G_i (y_i - C_i xhat_i)`` and applies
  ``u_i = K2_i xhat_i + K3_i (zeta_i + h_i) + r_i``; its states ``xhat_i`` are appended
  to X after the leaders, and the pair ``xb_i = [x_i; xhat_i]`` obeys the linear block
  of :meth:`ClosedLoop.follower_blocks`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
import scipy.sparse as sp

from ..errors import ShapeError
from ..model.agents import agent_label
from . import _packed

__all__ = ["StateLayout", "ClosedLoop", "closed_loop"]

# Above this many stacked states the A0/A1 matrices are scipy.sparse (CSR).
SPARSE_THRESHOLD = 200


@dataclass(frozen=True)
class StateLayout:
    """Where each agent's state sits in the stacked vector X.

    Attributes
    ----------
    followers : tuple of slice
        ``X[followers[i]]`` is x_i, shape (n_i,).
    observers : slice
        ``X[observers]`` is zeta stacked agent-major, shape (N q,);
        ``X[observer(i)]`` is zeta_i.
    leaders : slice
        ``X[leaders]`` is z stacked, shape (M q,).
    size : int
        ``sum(n_i) + (N + M) q + sum of n_i over the output-feedback followers``.
    estimators : tuple of (slice or None)
        ``X[estimators[i]]`` is the local observer state xhat_i (n_i,) of an
        output-feedback follower (after the leaders); None for state feedback.
    q : int
        Size of a leader state (and of each observer state zeta_i).

    Examples
    --------
    Example 2 (four followers with n_i = 2, two leaders, q = 4):

    >>> import tvof_control as tv
    >>> from tvof_control.simulation import closed_loop
    >>> lay = closed_loop(tv.examples.example2().design()).layout
    >>> lay.size, lay.N, lay.M, lay.followers[1], lay.observer(1), lay.leaders
    (32, 4, 2, slice(2, 4, None), slice(12, 16, None), slice(24, 32, None))
    >>> lay.agent_of(3), lay.agent_of(13), lay.agent_of(30)
    ('follower 2', 'observer 2', 'leader 6')
    """

    followers: tuple[slice, ...]
    observers: slice
    leaders: slice
    q: int
    size: int
    estimators: tuple[slice | None, ...] = ()

    @property
    def N(self) -> int:
        return len(self.followers)

    @property
    def M(self) -> int:
        return (self.leaders.stop - self.leaders.start) // self.q

    def observer(self, i: int) -> slice:
        """Slice of zeta_i in X."""
        a = self.observers.start + i * self.q
        return slice(a, a + self.q)

    def leader(self, k: int) -> slice:
        """Slice of z_k in X."""
        a = self.leaders.start + k * self.q
        return slice(a, a + self.q)

    def agent_of(self, index: int) -> str:
        """Name of the agent owning component ``index`` of X, numbered as in every message
        (1-based: followers and their observers 1..N, leaders N+1..N+M), e.g.
        ``"follower 2"``."""
        for i, s in enumerate(self.followers):
            if s.start <= index < s.stop:
                return agent_label("follower", i)
        if self.observers.start <= index < self.observers.stop:
            return agent_label("observer", (index - self.observers.start) // self.q)
        for i, s in enumerate(self.estimators):
            if s is not None and s.start <= index < s.stop:
                return "local observer of " + agent_label("follower", i)
        return agent_label("leader", (index - self.leaders.start) // self.q, offset=self.N)


class ClosedLoop:
    """The closed loop of a :class:`~tvof_control.Design` as ``X' = A0 X + A1 X(t - tau) + f``.

    Built once per design by :func:`closed_loop`; every per-topology matrix is
    assembled at construction (the stacked ``A0``/``A1`` on first use).

    Parameters
    ----------
    design : Design
        With an observer gain K1.

    Raises
    ------
    ShapeError
        The design has no K1, or a K1 or G of the wrong shape.

    Attributes
    ----------
    design : Design
    problem : TVOFProblem
    layout : StateLayout
    A0 : ndarray or scipy.sparse.csr_array, shape (d, d)
        Non-delayed part (topology independent).
    A1 : tuple of (ndarray or csr_array), shape (d, d)
        Delayed part, one per topology of ``problem.switching.topologies``. With
        several delay groups it is the sum of the groups' parts (each delayed by its
        own tau_l; see :attr:`delay_groups`), i.e. the delayed part when all delays are
        equal (exact at tau = 0, as in :meth:`to_statespace`).
    Acl : list of ndarray, shape (n_i, n_i)
        ``A_i + B_i K2_i`` (Hurwitz by step 5 of Algorithm 1).
    BK3 : list of ndarray, shape (n_i, q)
        ``B_i K3_i``, the gain from ``zeta_i + h_i`` to ``x_i'``.
    B : list of ndarray, shape (n_i, m_i)
    C : list of ndarray, shape (p, n_i)
    G : list of (ndarray (n_i, p) or None)
        Local observer gains (None: state feedback), from ``design.G``.
    output_feedback : tuple of bool
    nb : tuple of int
        Size of follower i's block ``xb_i``: n_i, or 2 n_i with a local observer.
    S, U, K1 : ndarray
    L_F, L_FE : tuple of (ndarray or csr_array), shapes (N, N) and (N, M), one per topology.
    delay_groups : list of (Delay, tuple of L_l, tuple of L_E_l)
        The delay groups of the problem (CSR, original follower order): one group
        ``(problem.delay, L^F, L^FE)`` for a uniform delay.

    Examples
    --------
    At tau = 0 the observer rows are ``(I_N (x) S - L^F (x) K1) zeta``, whose
    eigenvalues are those of ``S - lambda K1`` over the eigenvalues lambda of L^F
    (the decoupling of :doc:`/theory/observer`):

    >>> import tvof_control as tv
    >>> d = tv.examples.example2().design()
    >>> cl = closed_loop(d)
    >>> cl
    <ClosedLoop N=4 M=2 q=4 states=32 topologies=2 (dense)>
    >>> o = cl.layout.observers
    >>> stacked = np.linalg.eigvals((cl.A0 + cl.A1[0])[o, o]).real.max()
    >>> lams = np.linalg.eigvalsh(cl.L_F[0])
    >>> decoupled = max(np.linalg.eigvals(d.problem.S - lam * d.K1).real.max() for lam in lams)
    >>> round(float(stacked), 6), round(float(decoupled), 6)
    (-0.221427, -0.221427)
    >>> sys = cl.to_statespace(0)                  # python-control view (tau = 0)
    >>> sys.nstates, sys.ninputs, sys.noutputs, sys.input_labels[:2]
    (32, 24, 8, ['h0[0]', 'h0[1]'])
    """

    def __init__(self, design: Any) -> None:
        pb = design.problem
        self.design, self.problem = design, pb
        N, M, q = pb.N, pb.M, pb.q
        self.N, self.M, self.q, self.p = N, M, q, pb.p
        self.S = np.asarray(pb.S, dtype=float)
        self.U = np.asarray(pb.U, dtype=float)
        if design.K1 is None:
            raise ShapeError("the design has no observer gain K1: use design(problem, K2=..., "
                             "K1=matrix or K1='lmi') before simulating")
        self.K1 = np.asarray(design.K1, dtype=float)
        self.beta = np.asarray(design.beta, dtype=float)
        if self.K1.shape != (q, q):
            raise ShapeError(f"K1 has shape {self.K1.shape}; expected (q, q) = ({q}, {q})")
        # the problem's validated read-only copies, the same matrices design() used
        fd = pb.follower_data
        self.A = [d.A for d in fd]
        self.B = [d.B for d in fd]
        self.C = [d.C for d in fd]
        self.K2 = [np.asarray(k, dtype=float) for k in design.K2]
        self.K3 = [np.asarray(k, dtype=float) for k in design.K3]
        self.E = [np.asarray(e, dtype=float) for e in design.E]
        Gs = list(getattr(design, "G", None) or [None] * N)
        if len(Gs) != N:
            raise ShapeError(f"design.G has {len(Gs)} entries; expected one per follower ({N})")
        self.G = [None if g is None else np.asarray(g, dtype=float) for g in Gs]
        for i, g in enumerate(self.G):
            if g is not None and g.shape != (self.A[i].shape[0], pb.p):
                raise ShapeError(f"design.G[{i}] ({pb.follower_data[i].label}) has shape "
                                 f"{g.shape}; expected "
                                 f"(n_i, p) = ({self.A[i].shape[0]}, {pb.p})")
        self.output_feedback = tuple(g is not None for g in self.G)
        # per type: followers of one type share their matrices (the same array objects), so
        # each product is formed once per distinct (A, B, K2) / (B, K3) and shared read-only
        acl: dict[tuple[int, ...], np.ndarray] = {}
        bk3: dict[tuple[int, ...], np.ndarray] = {}
        keep = (self.A, self.B, self.K2, self.K3)      # the ids stay valid: all referenced
        self.Acl, self.BK3 = [], []
        for a, b, k2, k3 in zip(*keep, strict=True):
            key = (id(a), id(b), id(k2))
            v = acl.get(key)
            if v is None:
                v = acl[key] = a + b @ k2
                v.setflags(write=False)
            self.Acl.append(v)
            key = (id(b), id(k3))
            v = bk3.get(key)
            if v is None:
                v = bk3[key] = b @ k3
                v.setflags(write=False)
            self.BK3.append(v)
        n = [a.shape[0] for a in self.A]
        self.n, self.m = tuple(n), tuple(b.shape[1] for b in self.B)
        self.nb = tuple(2 * n[i] if self.output_feedback[i] else n[i] for i in range(N))
        off = np.concatenate([[0], np.cumsum(n)]).astype(int)
        nx = int(off[-1])
        offl = off.tolist()
        fol = tuple(map(slice, offl[:-1], offl[1:]))
        obs = slice(nx, nx + N * q)
        lead = slice(nx + N * q, nx + (N + M) * q)
        est: list[slice | None] = []
        e0 = lead.stop
        for i in range(N):
            if self.output_feedback[i]:
                est.append(slice(e0, e0 + n[i]))
                e0 += n[i]
            else:
                est.append(None)
        self.layout = StateLayout(fol, obs, lead, q, e0, tuple(est))
        self.sparse = self.layout.size > SPARSE_THRESHOLD
        tops = pb.switching.topologies
        self.L_F = tuple(_packed.topology_csr(G, "L_F") for G in tops)     # never dense for large N
        self.L_FE = tuple(_packed.topology_csr(G, "L_FE") for G in tops)
        self.delay_groups = _packed.delay_groups(pb)
        if not self.sparse:
            self.L_F = tuple(L.toarray() for L in self.L_F)
            self.L_FE = tuple(L.toarray() for L in self.L_FE)
        self._A0: Any = None
        self._A1: Any = None
        self._blocks: list[tuple[np.ndarray, ...]] | None = None
        # followers of equal (n_i, m_i, output feedback), batched in f(t):
        # (indices, rows of X (G, nb) -- x_i then xhat_i --, BK3, B)
        kinds: dict[tuple[int, int, bool], list[int]] = {}
        for i in range(N):
            kinds.setdefault((self.n[i], self.m[i], self.output_feedback[i]), []).append(i)
        e_start = np.array([-1 if e is None else e.start for e in est], dtype=np.intp)
        self._groups = []
        for (ni, _mi, of), idx in kinds.items():
            ix = np.array(idx)
            rows = off[ix][:, None] + np.arange(ni)                   # block_rows, batched
            if of:
                rows = np.hstack([rows, e_start[ix][:, None] + np.arange(ni)])
            self._groups.append((ix, rows, np.stack([self.BK3[i] for i in idx]),
                                 np.stack([self.B[i] for i in idx])))

    def block_rows(self, i: int) -> np.ndarray:
        """Indices in X of follower i's block ``xb_i = [x_i; xhat_i]`` (just x_i for state
        feedback), shape (nb_i,)."""
        lay = self.layout
        r = np.arange(lay.followers[i].start, lay.followers[i].stop)
        e = lay.estimators[i] if lay.estimators else None
        return r if e is None else np.concatenate([r, np.arange(e.start, e.stop)])

    def follower_blocks(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per follower, the linear block ``xb' = Ab xb + Bz zeta_i + F1 h_i + F2 h_i'``.

        With the compensation (22), ``r_i = Gr_i (S h_i - h_i')``, ``BG = B_i Gr_i``:

        * state feedback (``xb = x_i``): ``Ab = A_i + B_i K2_i``, ``Bz = B_i K3_i``,
          ``F1 = B_i K3_i + BG S``, ``F2 = -BG``;
        * output feedback (``xb = [x_i; xhat_i]``, :doc:`/theory/generalized`)::

              Ab = [[A_i,      B_i K2_i               ],
                    [G_i C_i,  A_i + B_i K2_i - G_i C_i]],

          and Bz, F1, F2 the state-feedback ones stacked twice (u_i drives both x_i and
          the copy of the plant in the local observer).

        Followers with equal matrices share the arrays (computed once per type).

        Returns
        -------
        list of (Ab (nb, nb), Bz (nb, q), F1 (nb, q), F2 (nb, q)), C-contiguous.
        """
        if self._blocks is not None:
            return self._blocks
        Gr = _packed.compensation_gains(self.design)
        S = self.S
        seen: dict[bytes, tuple[np.ndarray, ...]] = {}
        out = []
        for i in range(self.N):
            mats = [self.A[i], self.B[i], self.K2[i], self.K3[i], Gr[i]]
            if self.G[i] is not None:
                mats += [self.C[i], self.G[i]]
            key = b"|".join(np.ascontiguousarray(m).tobytes() + str(m.shape).encode()
                            for m in mats)
            blk = seen.get(key)
            if blk is None:
                BG = self.B[i] @ Gr[i]                                   # (n_i, q)
                Ab, Bz = self.Acl[i], self.BK3[i]
                F1, F2 = Bz + BG @ S, -BG
                if self.G[i] is not None:
                    GC = self.G[i] @ self.C[i]
                    Ab = np.block([[self.A[i], self.B[i] @ self.K2[i]], [GC, Ab - GC]])
                    Bz, F1, F2 = (np.vstack([v, v]) for v in (Bz, F1, F2))
                blk = tuple(np.ascontiguousarray(v, dtype=float) for v in (Ab, Bz, F1, F2))
                seen[key] = blk
            out.append(blk)
        self._blocks = out
        return out

    # -- assembly (on first use: the simulator's kernels do not need the stacked form) ----
    @property
    def A0(self) -> Any:
        """Non-delayed part of the stacked system, (d, d) (CSR above 200 states)."""
        if self._A0 is None:
            self._A0 = self._assemble_A0()
        return self._A0

    @property
    def A1(self) -> tuple[Any, ...]:
        """Delayed part, one (d, d) matrix per topology (CSR above 200 states)."""
        if self._A1 is None:
            self._A1 = tuple(self._assemble_A1(k) for k in range(len(self.L_F)))
        return self._A1

    def _assemble_A0(self) -> Any:
        N, M, lay = self.N, self.M, self.layout
        rows, cols, vals = [], [], []
        blocks = self.follower_blocks()
        for i in range(N):
            # xb_i' = Ab xb_i + Bz zeta_i: two small blocks, in COO (no dense row blocks)
            ri = self.block_rows(i)
            zc = np.arange(lay.observer(i).start, lay.observer(i).stop)
            for blk, cidx in ((blocks[i][0], ri), (blocks[i][1], zc)):
                r, c = np.nonzero(blk)
                rows.append(ri[r])
                cols.append(cidx[c])
                vals.append(blk[r, c])
        A0 = sp.coo_array((np.concatenate(vals) if vals else np.zeros(0),
                           (np.concatenate(rows) if rows else np.zeros(0, int),
                            np.concatenate(cols) if cols else np.zeros(0, int))),
                          shape=(lay.size, lay.size)).tocsr()
        IS = sp.kron(sp.eye_array(N + M), self.S, format="csr")        # observers, leaders
        nx = lay.observers.start
        ne = lay.size - lay.leaders.stop
        A0 = A0 + sp.block_diag([sp.csr_array((nx, nx)), IS, sp.csr_array((ne, ne))],
                                format="csr")
        assert A0.shape == (lay.size, lay.size)
        return A0 if self.sparse else A0.toarray()

    def _assemble_A1(self, k: int) -> Any:
        lay, d = self.layout, self.layout.size
        top = sp.kron(sp.csr_array(self.L_F[k]), self.K1, format="csr")
        lead = sp.kron(sp.csr_array(self.L_FE[k]), self.K1, format="csr")
        nx = lay.observers.start
        ne = d - lay.leaders.stop
        rows = sp.hstack([sp.csr_array((top.shape[0], nx)), -top, -lead,
                          sp.csr_array((top.shape[0], ne))], format="csr")
        A1 = sp.vstack([sp.csr_array((nx, d)), rows, sp.csr_array((lay.M * self.q + ne, d))],
                       format="csr")
        return A1 if self.sparse else A1.toarray()

    # -- forcing -------------------------------------------------------------------------
    def follower_forcing(self, t: Any) -> list[np.ndarray]:
        """``B_i (K3_i h_i(t) + r_i(t))`` for each follower.

        Parameters
        ----------
        t : float or array_like, shape (T,)

        Returns
        -------
        list of ndarray, shape (n_i,) for scalar t, (T, n_i) for an array
        """
        t = np.asarray(t, dtype=float)
        h = np.asarray(self.problem.formation.h(t), dtype=float)
        r = self.design.r(t)
        if t.ndim == 0:
            return [self.BK3[i] @ h[i] + self.B[i] @ np.asarray(r[i], dtype=float)
                    for i in range(self.N)]
        return [h[:, i, :] @ self.BK3[i].T + np.asarray(r[i], dtype=float).reshape(
            t.size, -1) @ self.B[i].T for i in range(self.N)]

    def f(self, t: Any) -> np.ndarray:
        """The forcing f(t) of ``X' = A0 X + A1 X(t - tau) + f(t)``.

        Rows of follower i: ``B_i (K3_i h_i(t) + r_i(t))`` (the last two terms of
        (23)), on x_i and, with output feedback, on xhat_i too; zero elsewhere.
        Followers of equal size are batched.

        Parameters
        ----------
        t : float or array_like, shape (T,)

        Returns
        -------
        ndarray, shape (d,) or (T, d)
        """
        t = np.asarray(t, dtype=float)
        h = np.asarray(self.problem.formation.h(t), dtype=float)      # (..., N, q)
        r = self.design.r(t)                                           # N x (..., m_i)
        out = np.zeros(t.shape + (self.layout.size,))
        for idx, rows, BK3, B in self._groups:
            rg = np.stack([np.asarray(r[i], dtype=float).reshape(t.shape + (-1,))
                           for i in idx], axis=-2)                     # (..., G, m)
            v = (BK3 @ h[..., idx, :, None] + B @ rg[..., None])[..., 0]   # (..., G, n)
            reps = rows.shape[1] // v.shape[-1]
            out[..., rows] = np.concatenate([v] * reps, axis=-1) if reps > 1 else v
        return out

    # -- python-control view ---------------------------------------------------------------
    def to_statespace(self, topology_index: int = 0) -> ct.StateSpace:
        """The delay-free (tau = 0) closed loop for one topology as a ``StateSpace``.

        ``X' = (A0 + A1_k) X + B_h h + B_r r``, with inputs ``[h_1; ...; h_N; r_1; ...; r_N]``
        (N q + sum m_i inputs), outputs ``[y_1; ...; y_N]`` (N p) and the states of X.

        Parameters
        ----------
        topology_index : int
            Index into ``problem.switching.topologies``.

        Returns
        -------
        control.StateSpace
            States named ``x{i}[j]``, ``zeta{i}[j]``, ``z{k}[j]`` and, for
            output-feedback followers, ``xhat{i}[j]``; inputs ``h{i}[j]``, ``r{i}[j]``;
            outputs ``y{i}[j]`` (0-based agent indices).
        """
        lay, N, q = self.layout, self.N, self.q
        A = self.A0 + self.A1[topology_index]
        A = A.toarray() if sp.issparse(A) else np.asarray(A)
        nr = sum(self.m)
        Bm = np.zeros((lay.size, N * q + nr))
        Cm = np.zeros((N * self.p, lay.size))
        c = N * q
        for i, s in enumerate(lay.followers):
            rows = self.block_rows(i)
            Bm[rows, i * q:(i + 1) * q] = np.vstack([self.BK3[i]] * (rows.size // self.n[i]))
            Bm[rows, c:c + self.m[i]] = np.vstack([self.B[i]] * (rows.size // self.n[i]))
            c += self.m[i]
            Cm[i * self.p:(i + 1) * self.p, s] = self.C[i]
        states = ([f"x{i}[{j}]" for i in range(N) for j in range(self.n[i])]
                  + [f"zeta{i}[{j}]" for i in range(N) for j in range(q)]
                  + [f"z{k}[{j}]" for k in range(self.M) for j in range(q)]
                  + [f"xhat{i}[{j}]" for i in range(N) if self.output_feedback[i]
                     for j in range(self.n[i])])
        inputs = ([f"h{i}[{j}]" for i in range(N) for j in range(q)]
                  + [f"r{i}[{j}]" for i in range(N) for j in range(self.m[i])])
        outputs = [f"y{i}[{j}]" for i in range(N) for j in range(self.p)]
        return ct.ss(A, Bm, Cm, np.zeros((Cm.shape[0], Bm.shape[1])), states=states,
                     inputs=inputs, outputs=outputs, name=f"tvof_closed_loop_G{topology_index}")

    def __repr__(self) -> str:
        kind = "sparse" if self.sparse else "dense"
        extra = ""
        if len(self.delay_groups) > 1:
            extra += f" delay_groups={len(self.delay_groups)}"
        if any(self.output_feedback):
            extra += f" output_feedback={sum(self.output_feedback)}"
        return (f"<ClosedLoop N={self.N} M={self.M} q={self.q} states={self.layout.size} "
                f"topologies={len(self.L_F)}{extra} ({kind})>")


def closed_loop(design: Any) -> ClosedLoop:
    """Assemble the closed loop of a design once (see :class:`ClosedLoop`).

    Parameters
    ----------
    design : Design
        Output of :func:`tvof_control.design`.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    ShapeError
        The design has no observer gain K1, or a K1 or G of the wrong shape.

    Examples
    --------
    >>> import tvof_control as tv
    >>> cl = closed_loop(tv.examples.example1().design())
    >>> cl, cl.A0.shape, len(cl.A1), [a.shape for a in cl.Acl]
    (<ClosedLoop N=4 M=3 q=3 states=33 topologies=3 (dense)>, (33, 33), 3,
     [(3, 3), (3, 3), (3, 3), (3, 3)])
    """
    return ClosedLoop(design)

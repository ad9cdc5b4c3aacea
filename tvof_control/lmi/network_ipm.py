r"""Sparse assembly and the structured interior point of the network LMIs (internal).

The network LMI blocks are affine in the scalar unknowns,
:math:`M_k(x) = B_k + \sum_i x_i C_{k,i}`, with blocks of :math:`r = (1 + kG)Nq` rows
and coefficient matrices :math:`C_{k,i}` that are extremely sparse: an entry of
:math:`M_0` in :math:`I_N\otimes M_0` meets the Laplacian pieces :math:`L_{l,p}` and
:math:`S, K_1` in a few dozen entries of the :math:`r\times r` block (e.g. 12 to 180
nonzeros out of :math:`840^2` for the 17-group problem of issue 20, on 12 to 44 rows).

**Assembly.** ``sparse_affine_blocks`` evaluates the numpy block builder at the
unit vectors one at a time and keeps only the nonzeros, as one CSR matrix of shape
``(m, r*r)`` per block: the coefficients never exist as a dense ``(m, r, r)`` tensor
(that tensor was 4.2 GiB per topology for the 17-group problem); the transient dense
memory is one set of blocks.

**Schur complement.** CVXOPT's cone LP (Nesterov--Todd scaling, ``conelp``) asks for the
solution of its KKT system; with the scaling :math:`W_k = R_kR_k^T` of block k the
reduced system is

.. math:: H_{ij} = \sum_k \operatorname{tr}(C_{k,i}W_kC_{k,j}W_k).

With :math:`X_{k,i} = C_{k,i}W_k`, whose nonzero rows are the row support
:math:`\rho_{k,i}` of :math:`C_{k,i}` (symmetric, so its column support too),

.. math:: H_{ij} = \sum_k\sum_{a\in\rho_{k,i}}\sum_{b\in\rho_{k,j}}
          X_{k,i}[a, b]\,X_{k,j}[b, a].

an elementwise product of a gathered matrix with its transpose over the stacked row
supports, summed by owner: :math:`(\sum_i|\rho_{k,i}|)^2` products per block instead of
the :math:`m\,r^2` memory and :math:`m^2r^2` flops of forming every
:math:`R_k^TC_{k,i}R_k` densely and their Gram matrix (for the 17-group problem
:math:`6\cdot10^8` instead of :math:`4\cdot10^{11}` per block and iteration). The
products are formed in row chunks of bounded size (``CHUNK_ENTRIES``), so the
memory of one iteration is the sparse coefficients, the stacked rows
:math:`X_{k,i}[\rho_{k,i}, :]` (:math:`\sum_i|\rho_{k,i}| \times r` doubles) and one
chunk. Small blocks use the Gram form instead (``_StackedRows``), which is faster
there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from ..utils.time_limit import check_time

# The helpers below are internal to this package (used by network.py and
# network_synthesis.py, documented here), not part of the user API.
__all__: list[str] = []

def sparse_affine_blocks(build: Any, unknowns: Any) -> list[tuple[np.ndarray, Any, float]]:
    """Coefficients of the affine blocks ``build(parts) -> [(M, d), ...]`` in sparse form.

    Returns ``[(B, F, d)]`` with ``M(x) = B + sum_i x_i F[i].reshape(r, r)``, ``F`` a CSR
    matrix of shape ``(m, r*r)`` (row i: the nonzeros of the coefficient of unknown i).
    Only one evaluation of the blocks is dense at a time.
    """
    base = build(unknowns.zeros())
    rows: list[list[np.ndarray]] = [[] for _ in base]
    cols: list[list[np.ndarray]] = [[] for _ in base]
    vals: list[list[np.ndarray]] = [[] for _ in base]
    for i, parts in unknowns.basis():
        for k, (M, _) in enumerate(build(parts)):
            D = (M - base[k][0]).reshape(-1)
            nz = np.flatnonzero(D)
            rows[k].append(np.full(nz.size, i, dtype=np.int64))
            cols[k].append(nz)
            vals[k].append(D[nz])
    out = []
    m = unknowns.size
    for k, (B, d) in enumerate(base):
        n2 = B.size
        F = sps.csr_array((np.concatenate(vals[k]) if vals[k] else np.zeros(0),
                           (np.concatenate(rows[k]) if rows[k] else np.zeros(0, np.int64),
                            np.concatenate(cols[k]) if cols[k] else np.zeros(0, np.int64))),
                          shape=(m, n2))
        out.append((np.asarray(B, dtype=float), F, d))
    return out


def dense_coefficients(blocks) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The dense ``(m, r, r)`` form of :func:`sparse_affine_blocks` (tests, small only)."""
    return [(B, F.toarray().reshape((F.shape[0],) + B.shape), d) for B, F, d in blocks]


#: Largest number of entries of one chunk of the pairwise Schur-complement products.
CHUNK_ENTRIES = 4_000_000
#: Seconds per pair of stacked rows of the pairwise Schur complement (numpy, measured).
PAIR_SECONDS = 5e-8
#: Largest dense (unknowns, r * r) matrix of the Gram form of the Schur complement.
GRAM_BYTES = 1024**3


class _StackedRows:
    """The row supports of the coefficients of one block, stacked by owner.

    ``C`` : CSR (m1, n*n), row i the (symmetric) coefficient of unknown i (the last one
    is t). Stacked row s = (owner i, row a of C_i); ``rows`` is the CSR (S, n) of those
    rows, ``a`` their row indices, ``starts`` the first stacked row of each owner in
    ``owners`` (the unknowns with a nonzero coefficient in this block).

    Two ways to form the Schur complement, the cheaper one chosen by size:

    * ``"gram"``: every :math:`V_i = R^TC_iR` dense (from the sparse rows,
      :math:`2r^2|\rho_i|` flops each) and :math:`H = VV^T` by one symmetric rank-k update;
      memory :math:`m r^2` doubles (at most ``GRAM_BYTES``), flops :math:`m^2r^2`
      (fast while m is small);
    * ``"pairs"``: the elementwise sum of the module docstring over the stacked rows,
      :math:`S^2` products, in chunks of ``CHUNK_ENTRIES`` (bounded memory; the
      large blocks).
    """

    def __init__(self, C: Any, n: int) -> None:
        Cc = C.tocoo()
        own, a, b = Cc.row.astype(np.int64), Cc.col // n, Cc.col % n
        key = own * n + a
        uniq, inv = np.unique(key, return_inverse=True)
        self.n = n
        self.rows = sps.csr_array((Cc.data, (inv, b)), shape=(uniq.size, n))
        self.a = (uniq % n).astype(np.int64)
        self.owners, self.starts = np.unique(uniq // n, return_index=True)
        self.size = int(uniq.size)
        self.ends = np.append(self.starts[1:], self.size)
        m1 = self.owners.size
        # seconds (BLAS at ~5e9 flops/s; the pairwise products are numpy elementwise
        # gathers, ~5e-8 s per pair measured on the 2-core machine)
        gram = (float(m1) ** 2 * n * n + 2.0 * n * n * self.size) / 5e9
        pairs = PAIR_SECONDS * float(self.size) ** 2
        self.mode = "gram" if m1 * n * n * 8.0 <= GRAM_BYTES and gram <= pairs else "pairs"
        self.seconds = min(gram, pairs)
        per = max(1, CHUNK_ENTRIES // max(self.size, 1))
        self.chunks = []
        lo = 0
        while lo < m1:
            hi = lo + 1
            while hi < m1 and self.ends[hi] - self.starts[lo] <= per:
                hi += 1
            self.chunks.append((lo, hi))
            lo = hi

    def schur(self, R: np.ndarray, H: np.ndarray) -> None:
        """Add ``tr(C_i W C_j W)``, ``W = R R^T``, over this block's unknowns to ``H``."""
        if self.size == 0:
            return
        n = self.n
        if self.mode == "gram":
            Y = np.asarray(self.rows @ R)                 # rows C_i[rho_i, :] R
            V = np.empty((self.owners.size, n * n))
            for k in range(self.owners.size):
                s0, s1 = self.starts[k], self.ends[k]
                V[k] = (Y[s0:s1].T @ R[self.a[s0:s1]]).reshape(-1)   # R^T C_i R
            Hs = sla.blas.dsyrk(1.0, V.T, trans=1)
            Hs = np.triu(Hs) + np.triu(Hs, 1).T
            H[np.ix_(self.owners, self.owners)] += Hs
            return
        X = np.asarray(self.rows @ (R @ R.T))           # (S, n): the rows rho_i of C_i W
        for lo, hi in self.chunks:
            s0, s1 = self.starts[lo], self.ends[hi - 1]
            # T[s, t] = X_i[a_s, a_t] * X_j[a_t, a_s] for the chunk's rows s
            T = X[s0:s1][:, self.a] * X[:, self.a[s0:s1]].T
            Tc = np.add.reduceat(T, self.starts, axis=1)               # over t by owner j
            Hc = np.add.reduceat(Tc, self.starts[lo:hi] - s0, axis=0)  # over s by owner i
            H[np.ix_(self.owners[lo:hi], self.owners)] += Hc


def ipm_max_t_sparse(blocks, *, options: dict | None = None):
    r"""Maximize t subject to :math:`B_k + \sum_i x_iC_{k,i} - t d_k I \succeq 0` (every k).

    ``blocks``: ``[(B, F, d)]`` as returned by :func:`sparse_affine_blocks`. CVXOPT's
    ``conelp`` with the structured KKT solver of the module docstring. Returns
    ``(x, t, status, iterations)`` as :func:`tvof_control.lmi.network_blocks._ipm_max_t`.
    """
    from cvxopt import matrix, solvers, spmatrix

    m = blocks[0][1].shape[0]
    dims = {"l": 0, "q": [], "s": [B.shape[0] for B, _, _ in blocks]}
    # G z + s = h with s = M(z): columns -C_i and, for t, +d I (CSR (m + 1, n^2))
    flat = []
    for B, F, d in blocks:
        n = B.shape[0]
        tcol = (sps.csr_array((np.full(n, float(d)), (np.zeros(n, np.int64),
                                                       np.arange(n) * (n + 1))),
                              shape=(1, n * n)) if d else sps.csr_array((1, n * n)))
        flat.append(sps.vstack([-F, tcol]).tocsr())
    Gsp = sps.vstack([Fl.T for Fl in flat]).tocoo()
    Gcvx = spmatrix(Gsp.data.tolist(), Gsp.row.tolist(), Gsp.col.tolist(), size=Gsp.shape)
    h = np.concatenate([B.reshape(-1) for B, _, _ in blocks])
    stacked = [_StackedRows(Fl, B.shape[0]) for Fl, (B, _, _) in zip(flat, blocks, strict=True)]
    flatT = [Fl.T.tocsr() for Fl in flat]
    c = np.zeros(m + 1)
    c[-1] = -1.0

    def kktsolver(W):
        check_time("the interior point (network LMI)")  # once per iteration
        rti = [np.array(r) for r in W["rti"]]
        H = np.zeros((m + 1, m + 1))
        for st, R in zip(stacked, rti, strict=True):
            st.schur(R, H)
        H = 0.5 * (H + H.T)
        factor = sla.cho_factor(H, check_finite=False)

        def solve(x, y, z):
            zs = np.array(z).ravel()
            rhs = np.array(x).ravel()
            bzs, off = [], 0
            for F, R in zip(flat, rti, strict=True):
                n = R.shape[0]
                Zm = zs[off:off + n * n].reshape(n, n, order="F")
                Zm = np.tril(Zm) + np.tril(Zm, -1).T
                Bz = R.T @ Zm @ R
                bzs.append(Bz)
                rhs += F @ (R @ Bz @ R.T).reshape(-1)
                off += n * n
            ux = sla.cho_solve(factor, rhs, check_finite=False)
            out = []
            for FT, R, Bz in zip(flatT, rti, bzs, strict=True):
                n = Bz.shape[0]
                out.append(R.T @ (FT @ ux).reshape(n, n) @ R - Bz)
            x[:] = matrix(ux)
            z[:] = matrix(np.concatenate([M.reshape(-1, order="F") for M in out]))

        return solve

    opts = {"show_progress": False, "maxiters": 100, **(options or {})}
    try:
        sol = solvers.conelp(matrix(c), Gcvx, matrix(h), dims, kktsolver=kktsolver,
                             options=opts)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:  # singular Schur
        return None, float("nan"), f"ipm failed: {exc}", 0
    if sol["x"] is None:
        return None, float("nan"), str(sol["status"]), int(sol.get("iterations", 0))
    z = np.array(sol["x"]).ravel()
    return z[:m], float(z[m]), str(sol["status"]), int(sol["iterations"])

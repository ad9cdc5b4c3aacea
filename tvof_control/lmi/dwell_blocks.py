r"""Dwell-time certificates for switching topologies: the LMI blocks (numpy and cvxpy).

numpy-only (never imports cvxpy), like :mod:`tvof_control.lmi.blocks`: the blocks are
written once with ``@``, ``+``, ``*``, ``.T`` and a block constructor passed in by the
caller, so :func:`~tvof_control.lmi.verify_certificate` rebuilds, term by term, what the
solver saw.

The functional (:doc:`/theory/lmi`, section 6b) is *mode dependent* (one set of
quadratic-term matrices per topology and per distinct eigenvalue of its :math:`L^F`)
and *clock dependent* (the matrices move linearly in the time since the last switch,
for the first :math:`T_d` seconds, and stay put afterwards), with the integral terms
common to every mode. Between switches it decreases; at a switch it does not increase
(:math:`\mu = 1`), which is a stacked (network-size) LMI because the eigenvectors of two
topologies differ. The result holds for every switching signal among the given
topologies whose switch instants are at least :math:`T_d` apart.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from ..errors import CertificateError
from .blocks import _selectors, delay_model, phi_lk, rcc_matrix, structure, sym

__all__: list[str] = []

#: LMI methods the dwell-time functional is written for (the Bessel-Legendre family).
DWELL_METHODS = ("jensen", "wirtinger", "bessel-legendre")

#: Linear pieces of the clock-dependent matrices on [0, T_d] (default).
DEFAULT_PIECES = 2

#: Largest number of pieces accepted.
MAX_PIECES = 16

#: Eigenvalues of one L^F closer than this (relative to the largest) are one group.
EIG_GROUP_RTOL = 1e-9

#: Largest stacked jump block accepted (rows = number of zeta blocks x N x q).
MAX_JUMP_ROWS = 1200


class DwellMode(NamedTuple):
    """One topology as the dwell-time functional sees it.

    Attributes
    ----------
    label : str
    eigenvalues : tuple of float
        The distinct eigenvalues of its :math:`L^F`, increasing.
    projectors : tuple of ndarray, shape (N, N)
        The orthogonal projector onto each eigenspace (they sum to the identity).
    """

    label: str
    eigenvalues: tuple[float, ...]
    projectors: tuple[np.ndarray, ...]


def dwell_modes(laplacians: Any, labels: Sequence[str] | None = None,
                error: type[Exception] = CertificateError) -> list[DwellMode]:
    """The modes (distinct eigenvalues and eigenprojectors) of the follower Laplacians.

    Parameters
    ----------
    laplacians : sequence of array_like, shape (N, N)
        :math:`L^F` of every topology: real, finite, symmetric, positive definite,
        all of one size. At least two (one topology needs no dwell time).
    labels : sequence of str, optional
        Names of the topologies (default ``G1``, ``G2``, ...).
    error : exception class
        Raised on bad input (the solver side passes ``TopologyError``).

    Returns
    -------
    list of DwellMode
    """
    try:
        Ls = [np.asarray(L, dtype=float) for L in laplacians]
    except (TypeError, ValueError) as exc:
        raise error(f"laplacians must be a list of real N x N matrices ({exc})") from None
    if len(Ls) < 2:
        raise error(f"a dwell-time certificate needs at least two topologies, got {len(Ls)} "
                    "(one topology never switches: certify it with lyapunov="
                    "'parameter-dependent')")
    if labels is None:
        labels = [f"G{j + 1}" for j in range(len(Ls))]
    labels = [str(s) for s in labels]
    if len(labels) != len(Ls):
        raise error(f"{len(labels)} labels for {len(Ls)} Laplacians")
    n = Ls[0].shape[0] if Ls[0].ndim == 2 else -1
    out = []
    for j, (L, name) in enumerate(zip(Ls, labels, strict=True)):
        where = f"topology {j + 1} ({name})"
        if L.ndim != 2 or L.shape != (n, n) or n < 1:
            raise error(f"{where}: L^F must be square and of one size for all topologies "
                        f"(the first is {n} x {n}), got shape {L.shape}")
        if not np.all(np.isfinite(L)):
            raise error(f"{where}: L^F has non-finite entries")
        scale = max(1.0, float(np.abs(L).max()))
        if np.abs(L - L.T).max() > 1e-12 * scale:
            raise error(f"{where}: L^F is not symmetric (a directed topology); the "
                        "dwell-time functional needs the orthogonal eigen-decomposition of "
                        "every L^F: analyse directed problems at network level "
                        "(tvof_control.lmi.certify_network)")
        w, V = np.linalg.eigh(0.5 * (L + L.T))
        if not w[0] > 0:
            raise error(f"{where}: L^F is not positive definite (smallest eigenvalue "
                        f"{w[0]:.3g}); Assumption 1 (connected, informed) fails")
        tol = EIG_GROUP_RTOL * max(1.0, float(w[-1]))
        starts = [0] + [i for i in range(1, n) if w[i] - w[i - 1] > tol]
        ends = starts[1:] + [n]
        eig = tuple(float(np.mean(w[a:b])) for a, b in zip(starts, ends, strict=True))
        proj = tuple(V[:, a:b] @ V[:, a:b].T for a, b in zip(starts, ends, strict=True))
        out.append(DwellMode(name, eig, proj))
    return out


def mode_eigenvalues(modes: Sequence[DwellMode]) -> list[list[float]]:
    """The distinct eigenvalues of every mode (what a certificate records)."""
    return [list(m.eigenvalues) for m in modes]


def _names(p: int, g: int, k: int | None = None) -> str:
    return f"{p}.{g}" if k is None else f"{p}.{g}.{k}"


def dwell_variable_shapes(modes: Sequence[DwellMode], order: int, q: int,
                          delta: float | None, pieces: int
                          ) -> dict[str, tuple[tuple[int, int], bool]]:
    """Every matrix of a dwell-time certificate: name -> ((rows, cols), symmetric).

    ``P@p.g.k``: quadratic term of mode p, eigenvalue group g, clock node k (k = 0 at
    the switch, k = pieces from T_d on); ``S``, ``R`` (and ``Q``) common; for a
    time-varying delay the reciprocally convex slack ``R12@p.g`` per mode and group.
    """
    model = delay_model(delta)
    aug = model == "constant" and order >= 1
    npz = (order + 1) * q if aug else q
    out: dict[str, tuple[tuple[int, int], bool]] = {}
    for p, m in enumerate(modes):
        for g in range(len(m.eigenvalues)):
            for k in range(pieces + 1):
                out[f"P@{_names(p, g, k)}"] = ((npz, npz), True)
    out["S"] = ((q, q), True)
    out["R"] = ((q, q), True)
    if model == "varying":
        if delta is not None:
            out["Q"] = ((q, q), True)
        r = (order + 1) * q
        for p, m in enumerate(modes):
            for g in range(len(m.eigenvalues)):
                out[f"R12@{_names(p, g)}"] = ((r, r), False)
    return out


def _clock_term(model: str, order: int, q: int, D: Any, coef: dict[str, Any]) -> Any:
    r""":math:`\zeta^T\dot P\zeta` in the coordinates :math:`\xi` of :func:`phi_lk`.

    Constant delay, order >= 1: :math:`\zeta = [x; hW]` (W the scaled projections of
    :func:`phi_lk`), so the term is :math:`x^T\dot P_{00}x + h\,\mathrm{He}(x^T\dot
    P_{01}W) + h^2 W^T\dot P_{11}W`, with the corner's ``h`` and ``h2``. Otherwise
    :math:`\zeta = x`.
    """
    names = structure(model, order, False)
    E = _selectors(names, q)
    ex = E["x"]
    if model != "constant" or order < 1:
        return ex.T @ D @ ex
    W = np.vstack([E[f"w{k}"] / (2.0 * (2 * k + 1)) for k in range(order)])
    T = ex.T @ D[:q, q:] @ W
    return ex.T @ D[:q, :q] @ ex + coef["h"] * (T + T.T) + coef["h2"] * (W.T @ D[q:, q:] @ W)


def _corners(model: str, order: int, h: Any, h2: Any, transition: bool
             ) -> list[tuple[str, dict[str, Any]]]:
    """(label, coefficients) of the delay corners of one flow condition.

    Constant delay, order >= 1: h = 0 and h = sigma (convex in h), and on a clock
    piece also the tangent block (the clock term makes the h^2 coefficient of either
    sign: quadratic negative-determination lemma). Jensen (order 0, constant): h =
    sigma only (a smaller delay is covered by scaling R, section 2). Time-varying:
    one block (the plain functional; the RCC bound covers every tau in [0, h]).
    """
    if model == "constant" and order >= 1:
        out = [("h=0", {"h": 0.0, "h2": 0.0}), ("h=sigma", {"h": h, "h2": h2})]
        if transition:
            out.append(("tangent", {"h": 0.0, "h2": -1.0 * h2}))
        return out
    return [("h=sigma", {"h": h, "h2": h2})]


def dwell_blocks(S: np.ndarray, K1: np.ndarray, modes: Sequence[DwellMode], order: int,
                 delta: float | None, pieces: int, dwell: float, mats: dict[str, Any],
                 bmat: Callable, h: Any, h2: Any, hinv: Any, kron: Callable = np.kron
                 ) -> list[tuple[str, str, Any]]:
    r"""Every block (name, kind, matrix) of the dwell-time LMI.

    ``kind`` is ``"negative"`` (flow and jump conditions) or ``"positive"``. ``h``,
    ``h2``, ``hinv`` are the delay bound, its square and inverse (floats, or cvxpy
    Parameters that only multiply matrices); ``kron`` is :func:`numpy.kron` or
    ``cvxpy.kron`` (an LK matrix times a constant projector).

    - flow, clock piece k of mode p, eigenvalue lambda (group g), at both ends
      e = k, k + 1 of the piece: :math:`\Phi(S, -\lambda K_1; P_e, S, R, \dots) +
      \zeta^T(P_{k+1} - P_k)\zeta / (T_d/K) \prec 0` at every delay corner;
    - steady flow (from T_d on): :math:`\Phi(S, -\lambda K_1; P_K, \dots) \prec 0`;
    - jump p -> q (every ordered pair): :math:`\mathcal P_q(0) - \mathcal P_p(T_d)
      \prec 0`, :math:`\mathcal P_p(\theta) = \sum_g P_{p,g}(\theta)\otimes\Pi_{p,g}`
      (size: zeta blocks x q x N);
    - positivity: ``P+S/h`` (or ``P``) at every node, ``S``, ``R``, [``Q``], and the
      reciprocally convex matrix per mode and group.
    """
    q = S.shape[0]
    model = delay_model(delta)
    aug = model == "constant" and order >= 1
    step = float(dwell) / pieces
    common = {k: mats[k] for k in ("S", "R", "Q") if k in mats}
    out: list[tuple[str, str, Any]] = []
    for p, m in enumerate(modes):
        for g, lam in enumerate(m.eigenvalues):
            Ad = -lam * K1
            base = dict(common)
            if model == "varying":
                base["R12"] = mats[f"R12@{_names(p, g)}"]
            node = [mats[f"P@{_names(p, g, k)}"] for k in range(pieces + 1)]
            where = f"{m.label}, lambda={lam:.6g}"

            def phi(P, coef, base=base, Ad=Ad):
                mm = dict(base, P=P)
                c = {"h": coef["h"], "h2": coef["h2"], "tau": 0.0, "htau": coef["h"]}
                return phi_lk(model, order, q, mm, c, None, delta, bmat=bmat, A=S, Ad=Ad,
                              augmented=aug)

            for k in range(pieces):
                D = (1.0 / step) * (node[k + 1] - node[k])
                for tag, coef in _corners(model, order, h, h2, True):
                    clock = _clock_term(model, order, q, D, coef)
                    for e in (k, k + 1):
                        out.append((f"LMI[{where}, theta={e * step:g}-, piece {k + 1}, {tag}]",
                                    "negative", sym(phi(node[e], coef) + clock)))
            for tag, coef in _corners(model, order, h, h2, False):
                out.append((f"LMI[{where}, steady, {tag}]", "negative",
                            phi(node[pieces], coef)))
    # jumps: the stacked quadratic terms at the switch (S, R, Q are common and cancel)
    for p, mp in enumerate(modes):
        for r, mr in enumerate(modes):
            if p == r:
                continue
            J = _stacked(mr, r, 0, mats, kron) - _stacked(mp, p, pieces, mats, kron)
            out.append((f"jump[{mp.label}->{mr.label}]", "negative", sym(J)))
    # positivity
    for p, m in enumerate(modes):
        for g in range(len(m.eigenvalues)):
            for k in range(pieces + 1):
                P = mats[f"P@{_names(p, g, k)}"]
                out.append(_positive_p(model, order, q, P, mats, delta, bmat, hinv, aug,
                                       f"@{_names(p, g, k)}"))
    out.append(("S", "positive", sym(mats["S"])))
    out.append(("R", "positive", sym(mats["R"])))
    if "Q" in mats:
        out.append(("Q", "positive", sym(mats["Q"])))
    if model == "varying":
        for p, m in enumerate(modes):
            for g in range(len(m.eigenvalues)):
                X = mats[f"R12@{_names(p, g)}"]
                out.append((f"RCC@{_names(p, g)}", "positive",
                            sym(rcc_matrix(mats["R"], X, order, bmat))))
    return out


def _positive_p(model, order, q, P, mats, delta, bmat, hinv, aug, tag):
    r"""``P+S/h``: :math:`P + \frac1h\mathrm{diag}(0, S, 3S, \dots)` (Bessel on the
    S-integral, as in ``blocks.positivity``), or ``P``."""
    if not aug:
        return (f"P{tag}", "positive", sym(P))
    Z = np.zeros((q, q))
    k = order + 1
    D = bmat([[hinv * ((2 * i - 1) * mats["S"]) if i == j and i > 0 else Z for j in range(k)]
              for i in range(k)])
    return (f"P+S/h{tag}", "positive", sym(P + D))


def _stacked(mode: DwellMode, p: int, k: int, mats: dict[str, Any], kron: Callable) -> Any:
    r""":math:`\sum_g P_{p,g,k} \otimes \Pi_g`.

    The stacked quadratic term :math:`\zeta^T\mathcal P\zeta` of the network error,
    :math:`\mathcal P = \sum_g \Pi_g \otimes P_{p,g,k}` zeta block by zeta block, up to
    the permutation of the coordinates (zeta block, follower, component) to (zeta block,
    component, follower), which is the same for every mode: a jump LMI between two modes
    is negative definite in one ordering iff in the other.
    """
    out = None
    for g, Pi in enumerate(mode.projectors):
        term = kron(mats[f"P@{_names(p, g, k)}"], Pi)
        out = term if out is None else out + term
    return out


def jump_rows(order: int, q: int, n_followers: int, delta: float | None) -> int:
    """Rows of one stacked jump block."""
    aug = delay_model(delta) == "constant" and order >= 1
    return ((order + 1) if aug else 1) * q * n_followers


def check_dwell_claims(cert: Any) -> tuple[list[DwellMode], float, int]:
    """The modes, dwell time and number of pieces a dwell-time certificate claims.

    The Laplacians are the certificate's own (``system["L"]``); their eigenvalue
    groups must be the recorded ones (``switching["eigenvalues"]``), so an edited
    topology or eigenvalue list is caught.

    Raises
    ------
    CertificateError
        A claim that does not fit (names it and what is accepted).
    """
    sw = cert.switching
    if cert.method not in DWELL_METHODS:
        raise CertificateError(f"a dwell-time certificate has method one of {DWELL_METHODS}, "
                               f"got {cert.method!r}")
    dwell = sw.get("dwell")
    if isinstance(dwell, bool) or not isinstance(dwell, (int, float)) or not (
            np.isfinite(dwell) and dwell > 0):
        raise CertificateError(f"certificate claim dwell must be a finite number > 0, got "
                               f"{dwell!r}")
    pieces = sw.get("pieces")
    if isinstance(pieces, bool) or not isinstance(pieces, (int, np.integer)) or not (
            1 <= pieces <= MAX_PIECES):
        raise CertificateError(f"certificate claim pieces must be an integer in 1 ... "
                               f"{MAX_PIECES}, got {pieces!r}")
    if float(cert.alpha) != 0.0 or float(sw.get("mu", 1.0)) != 1.0:
        raise CertificateError("a dwell-time certificate claims alpha = 0 and mu = 1 (the "
                               "clock-dependent functional never increases at a switch)")
    if "L" not in cert.system:
        raise CertificateError("a dwell-time certificate carries its Laplacians "
                               "(system['L']); this one does not")
    modes = dwell_modes(list(np.asarray(cert.system["L"], dtype=float)),
                        sw.get("labels"), CertificateError)
    claimed = sw.get("eigenvalues")
    ok = isinstance(claimed, (list, tuple)) and len(claimed) == len(modes) and all(
        isinstance(c, (list, tuple)) and len(c) == len(m.eigenvalues)
        and np.allclose(np.asarray(c, dtype=float), m.eigenvalues, rtol=1e-9, atol=0.0)
        for c, m in zip(claimed, modes, strict=False))
    if not ok:
        raise CertificateError("the recorded eigenvalue groups "
                               f"{claimed!r} are not those of the certificate's Laplacians "
                               f"{mode_eigenvalues(modes)}")
    lo, hi = (float(v) for v in cert.system["lambda_range"])
    allw = [w for m in modes for w in m.eigenvalues]
    if min(allw) < lo * (1 - 1e-12) or max(allw) > hi * (1 + 1e-12):
        raise CertificateError(f"the Laplacians' eigenvalues [{min(allw):g}, {max(allw):g}] are "
                               f"not inside the certificate's lambda_range [{lo:g}, {hi:g}]")
    return modes, float(dwell), int(pieces)


def rebuild_dwell_blocks(cert: Any, S: Any, K1: Any, checked_matrices: Callable
                         ) -> tuple[list[tuple[str, str, np.ndarray]], dict[str, np.ndarray]]:
    """Every numeric block of a dwell-time certificate for ``(S, K1)``, and its matrices.

    ``S``, ``K1``: finite real square arrays of one size (checked by the caller);
    ``checked_matrices(matrices, shapes)`` validates the LK matrices (the caller's
    :func:`~tvof_control.lmi.certificate_checks.check_lk_matrices`).
    """
    modes, dwell, pieces = check_dwell_claims(cert)
    shapes = dwell_variable_shapes(modes, cert.order, S.shape[0], cert.delta, pieces)
    mats = checked_matrices(cert.matrices, shapes)
    h = float(cert.sigma)
    hinv = 1.0 / h if h > 0 else 0.0
    blocks = dwell_blocks(S, K1, modes, cert.order, cert.delta, pieces, dwell, mats, np.block,
                          h, h * h, hinv)
    return blocks, mats

r"""Files and numpy verification of network certificates (:class:`NetworkCertificate`).

A network certificate file is a numpy ``.npz`` archive without pickles, like the
paper-class :class:`~tvof_control.lmi.Certificate`: every LK matrix
(``matrix/<name>``), the data the LMI was built from (``system/S``, ``system/K1`` and
``system/groups``, the group Laplacian parts :math:`L_{l,p}` of shape (P, G, N, N)) and
the metadata as UTF-8 JSON (``metadata``: method, structure, delay bounds, topology
labels, margins, the delay grouping certified).

:func:`verify_network` rebuilds every topology block and positivity block of the network
LMI in numpy from those matrices (the algebra of
:func:`tvof_control.lmi.certify_network`) and checks their extreme eigenvalues with
:func:`numpy.linalg.eigvalsh`; no solver is involved.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CertificateError
from ..utils.jsonio import to_json
from .certificate import (
    Verification,
    _npz_path,
    finite_square,
    verification_of,
    write_certificate_archive,
)
from .certificate_checks import read_certificate_archive
from .network_blocks import _active_groups, _phi, _positivity
from .network_grouping import GroupMerge, merged_phi

# The validation helpers below are internal to this package (used by its modules,
# documented in their docstrings, not part of the user API).
__all__ = []

_FORMAT = "tvof_control.network_certificate"
_FORMAT_VERSION = 1


def network_blocks_numpy(method: str, S: np.ndarray, K1: np.ndarray, Ls: np.ndarray,
                         sigmas: np.ndarray, deltas, labels, mats: dict[str, np.ndarray],
                         grouping: GroupMerge | None = None):
    """Every block of the network LMI, rebuilt in numpy: [(name, kind, M)]; with a
    ``grouping`` the merged LMI (:mod:`tvof_control.lmi.network_grouping`)."""
    P_, G, N, _ = Ls.shape
    n = N * S.shape[0]
    act = _active_groups(sigmas)
    sig_a = sigmas[act]
    dl_a = tuple(deltas[l] for l in act)
    A = np.kron(np.eye(N), S)
    out = []
    for p in range(P_):
        Ap = A - sum((np.kron(Ls[p, l], K1) for l in range(G) if sigmas[l] == 0),
                     np.zeros((n, n)))
        xdot = {"x": Ap}
        for j, l in enumerate(act):
            xdot[f"t{j}"] = -np.kron(Ls[p, l], K1)
        if grouping is None:
            M = _phi(method, n, mats, sig_a, dl_a, xdot)
        else:
            of = grouping.cluster_of()
            M = merged_phi(method, n, mats, grouping, act,
                           np.array([grouping.sigmas[of[l]] for l in act]),
                           tuple(grouping.deltas[of[l]] for l in act), xdot)
        out.append((f"LMI[{labels[p]}]", "negative", M))
    if grouping is not None:
        dl_a = tuple(grouping.deltas)
    out += [(name, "positive", M) for name, M in _positivity(method, n, mats, dl_a)]
    return out


def verify_network(cert: Any, S: Any = None, K1: Any = None,
                   topologies_groups: Any = None) -> Verification:
    """Check a network certificate with numpy only.

    Parameters
    ----------
    cert : NetworkCertificate
    S, K1 : array_like, optional
        The leader matrix and the observer gain (default: those stored in ``cert``).
    topologies_groups : array_like (P, G, N, N), optional
        The group Laplacian parts (default: those stored in ``cert``).

    Returns
    -------
    Verification

    Raises
    ------
    CertificateError
        The certificate holds no system data and none is given, or shapes do not fit.
    """
    S = cert.S if S is None else np.asarray(S, dtype=float)
    K1 = cert.K1 if K1 is None else np.asarray(K1, dtype=float)
    Ls = cert.groups if topologies_groups is None else np.asarray(topologies_groups, dtype=float)
    if S is None or K1 is None or Ls is None:
        raise CertificateError("this network certificate holds no S, K1 or group Laplacians; "
                               "give them: verify_certificate(cert, S, K1, "
                               "topologies_groups=...)")
    q = cert.q
    S = finite_square(S, "S", q)
    K1 = finite_square(K1, "K1", q)
    Ls = np.asarray(Ls)
    if np.iscomplexobj(Ls) or not np.issubdtype(Ls.dtype, np.number):
        raise CertificateError("topologies_groups must hold real numbers")
    Ls = Ls.astype(float)
    if not np.all(np.isfinite(Ls)):
        raise CertificateError("topologies_groups has non-finite entries")
    if S.shape != (q, q) or K1.shape != (q, q):
        raise CertificateError(f"S and K1 must be {q} x {q} for this certificate, got "
                               f"{S.shape} and {K1.shape}")
    if Ls.ndim != 4 or Ls.shape[0] != len(cert.topologies) or Ls.shape[1] != len(cert.sigmas) \
            or Ls.shape[2:] != (cert.n_followers,) * 2:
        raise CertificateError(
            f"topologies_groups must have shape ({len(cert.topologies)}, {len(cert.sigmas)}, "
            f"{cert.n_followers}, {cert.n_followers}), got {Ls.shape}")
    mats = {k: finite_square(v, f"the certificate's matrix {k}")
            for k, v in cert.matrices.items()}
    if "P" not in mats:
        raise CertificateError("network certificate lacks the LK matrix P")
    try:
        blocks = network_blocks_numpy(cert.method, S, K1, Ls, np.asarray(cert.sigmas, float),
                                      cert.deltas, list(cert.topologies), mats,
                                      getattr(cert, "grouping", None))
    except (KeyError, ValueError, np.linalg.LinAlgError) as exc:
        raise CertificateError(f"network certificate matrices do not fit its LMI: {exc}") from exc
    return verification_of(blocks, mats, f"network {cert.method} LMI ({len(cert.topologies)} "
                                         f"topologies, {len(cert.sigmas)} delay groups)")


def network_metadata(cert: Any) -> dict[str, Any]:
    return {
        "format": _FORMAT, "version": _FORMAT_VERSION,
        "feasible": bool(cert.feasible), "method": cert.method, "solver": cert.solver,
        "status": cert.status, "structure": cert.structure,
        "topologies": list(cert.topologies),
        "sigmas": [float(s) for s in cert.sigmas],
        "deltas": [None if d is None else float(d) for d in cert.deltas],
        "n_followers": int(cert.n_followers), "q": int(cert.q),
        "margin": {k: float(v) for k, v in cert.margin.items()},
        "exact_abscissa": {k: float(v) for k, v in cert.exact_abscissa.items()},
        "solve_time": float(cert.solve_time),
        "details": to_json(cert.details, complex_as="repr"),
        "matrices": sorted(cert.matrices),
        "system": sorted(k for k in ("S", "K1", "groups") if getattr(cert, k) is not None),
        "grouping": (None if getattr(cert, "grouping", None) is None
                     else cert.grouping.to_json()),
    }


def save_network_certificate(cert: Any, path: str | os.PathLike) -> Path:
    """Write ``cert`` to ``path`` (``.npz`` appended if missing), atomically, no pickles."""
    arrays = {f"matrix/{k}": np.asarray(v, dtype=float) for k, v in cert.matrices.items()}
    for k in ("S", "K1", "groups"):
        if getattr(cert, k) is not None:
            arrays[f"system/{k}"] = np.asarray(getattr(cert, k), dtype=float)
    if cert.exact_points is not None and np.size(cert.exact_points):
        arrays["exact_points"] = np.asarray(cert.exact_points, dtype=float)
    return write_certificate_archive(path, arrays, network_metadata(cert))


def _real_member(data: Any, key: str, p: Path, *, ndim: int, square: bool = False
                 ) -> np.ndarray:
    """A stored array as a finite real float array of ``ndim`` dimensions (complex values
    are refused, not cast: a cast would verify another certificate than the file's)."""
    a = np.asarray(data[key])
    if np.iscomplexobj(a):
        raise CertificateError(f"{p}: {key} holds complex values; a certificate's arrays are "
                               "real (the file is damaged or was altered)")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise CertificateError(f"{p}: {key} has dtype {a.dtype}, not real numbers")
    a = a.astype(float)
    if a.ndim != ndim or (square and a.shape[-1] != a.shape[-2]):
        want = "a square matrix" if square and ndim == 2 else f"{ndim} dimensions"
        raise CertificateError(f"{p}: {key} must be {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise CertificateError(f"{p}: {key} has non-finite entries (NaN or inf)")
    return a


def load_network_certificate(cls: type, path: str | os.PathLike) -> Any:
    """Read a file written by :func:`save_network_certificate` into ``cls``."""
    p = Path(path)
    if not p.exists() and p.suffix != ".npz":
        p = _npz_path(path)
    if not p.is_file():
        raise CertificateError(f"no network certificate file at {p}")
    # the bounded reader of the paper-class certificate: file and member sizes, dtypes
    # (no pickles) and the metadata's depth are checked before anything is allocated
    data, meta = read_certificate_archive(
        p, what="network certificate file (.npz written by NetworkCertificate.save)")
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        raise CertificateError(f"{p}: not a {_FORMAT} file")
    if meta.get("version") != _FORMAT_VERSION:
        raise CertificateError(f"{p}: unsupported version {meta.get('version')!r}")
    try:
        mats = {k: _real_member(data, f"matrix/{k}", p, ndim=2, square=True)
                for k in meta["matrices"]}
        sysd = {k: _real_member(data, f"system/{k}", p, ndim=4 if k == "groups" else 2,
                                square=k != "groups") for k in meta["system"]}
        points = (_real_member(data, "exact_points", p, ndim=2) if "exact_points" in data
                  else np.zeros((0, len(meta["sigmas"]))))
        if points.shape[1:] != (len(meta["sigmas"]),):
            raise CertificateError(f"{p}: exact_points must have one column per delay group "
                                   f"({len(meta['sigmas'])}), got shape {points.shape}")
        return cls(
            feasible=bool(meta["feasible"]), method=str(meta["method"]),
            solver=str(meta["solver"]), matrices=mats,
            margin={k: float(v) for k, v in meta["margin"].items()},
            topologies=tuple(meta["topologies"]),
            sigmas=np.asarray(meta["sigmas"], dtype=float),
            deltas=tuple(None if d is None else float(d) for d in meta["deltas"]),
            n_followers=int(meta["n_followers"]), q=int(meta["q"]),
            exact_abscissa={k: float(v) for k, v in meta["exact_abscissa"].items()},
            exact_points=points,
            solve_time=float(meta["solve_time"]), status=str(meta["status"]),
            details=dict(meta["details"]), structure=str(meta["structure"]),
            S=sysd.get("S"), K1=sysd.get("K1"), groups=sysd.get("groups"),
            grouping=(None if meta.get("grouping") is None
                      else GroupMerge.from_json(meta["grouping"])),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise CertificateError(f"{p}: inconsistent network certificate: {exc!r}") from exc

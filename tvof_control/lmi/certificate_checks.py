"""What :func:`~tvof_control.lmi.certificate.verify_certificate` checks before it rebuilds.

numpy-only. A certificate is untrusted data: it may come from a file someone else
wrote or from a :class:`~tvof_control.lmi.certificate.Certificate` built by hand.
A sound checker therefore validates every *claim* it will rebuild blocks from
before it rebuilds them (:func:`check_claims`), and reads a certificate file with
every size limit checked before anything is allocated (:func:`read_certificate_archive`):

- the claimed delay bound ``sigma`` is a finite real number >= 0; the rate bound
  ``delta`` is None (unknown derivative) or a finite real number in ``[0, 1)``:
  every functional with a known rate carries the term :math:`(1-\\dot\\tau)Q`, whose
  sign the proof needs (``method="paper"`` needs a numeric ``delta``);
- the decay rate ``alpha`` is finite and >= 0, the order is an integer that fits the
  method (jensen 0, wirtinger 1, bessel-legendre 1 ... ``MAX_ORDER``, paper -1);
- an observer certificate's ``lambda_range`` is a pair of finite real numbers
  ``0 < lo <= hi``; a system certificate's labels are strings;
- every LK matrix is a real (not complex), finite, 2-D numeric array, and symmetric
  where the LMI needs it symmetric (``P``, ``S``, ``Q``, ``R``; ``R12``, ``P2``,
  ``P3`` are general);
- a file is a regular file of at most :data:`MAX_FILE_BYTES`; each ``.npy`` member's
  shape and dtype are read from its header (``numpy.lib.format``) and refused when
  the array would hold more than :data:`MAX_MATRIX_ENTRIES` entries or is not real
  numeric; the metadata is at most :data:`MAX_METADATA_BYTES`, nested at most
  :data:`MAX_JSON_DEPTH` deep, with strings of at most :data:`MAX_STRING_CHARS`;
  nothing is unpickled.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import zipfile
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import CertificateError
from ..io.files import describe_path, open_regular_file
from .blocks import MAX_ORDER, METHOD_ORDER

# The validation helpers below are internal to this package (used by its modules,
# documented in their docstrings, not part of the user API).
__all__ = ["MAX_FILE_BYTES", "MAX_MATRIX_ENTRIES", "MAX_METADATA_BYTES", "MAX_JSON_DEPTH",
           "MAX_STRING_CHARS"]

#: Largest certificate file read (bytes).
MAX_FILE_BYTES = 1 << 30
#: Largest number of entries of one array of a certificate (a 4096 x 4096 matrix).
MAX_MATRIX_ENTRIES = 4096 * 4096
#: Largest metadata member (bytes of UTF-8 JSON).
MAX_METADATA_BYTES = 16 << 20
#: Deepest nesting of lists and objects in the metadata.
MAX_JSON_DEPTH = 32
#: Longest string in the metadata (characters).
MAX_STRING_CHARS = 1 << 20

_REAL_KINDS = "fiub"  # float, signed/unsigned integer, boolean


def _real(value: Any, name: str, *, nonneg: bool = False, allow_none: bool = False,
          below: float | None = None, why: str = "") -> float | None:
    """``value`` as a finite real float (CertificateError naming ``name`` otherwise)."""
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        kind = "complex" if isinstance(value, numbers.Complex) else type(value).__name__
        raise CertificateError(f"certificate claim {name} must be a finite real number"
                               f"{' or None' if allow_none else ''}, got {kind} "
                               f"{describe_path(repr(value), 80)}")
    x = float(value)
    if not math.isfinite(x):
        raise CertificateError(f"certificate claim {name} must be finite, got {x!r}")
    if nonneg and x < 0:
        raise CertificateError(f"certificate claim {name} must be >= 0, got {x:g}")
    if below is not None and not x < below:
        raise CertificateError(f"certificate claim {name}={x:g} is outside the functional's "
                               f"domain: it must be < {below:g}{why}")
    return x


def check_pair(value: Any, name: str) -> tuple[float, float]:
    """A pair of finite real numbers ``0 < lo <= hi`` (a lambda range)."""
    accepted = f"{name} must be a pair (lo, hi) of finite real numbers with 0 < lo <= hi"
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise CertificateError(f"{accepted}, got {describe_path(repr(value), 80)}")
    vals = list(value)
    if len(vals) != 2:
        raise CertificateError(f"{accepted}, got {len(vals)} values")
    lo, hi = (_real(v, f"{name}[{k}]") for k, v in enumerate(vals))
    assert lo is not None and hi is not None
    if not 0 < lo <= hi:
        raise CertificateError(f"{accepted}, got ({lo:g}, {hi:g})"
                               + (" (reversed)" if lo > hi else ""))
    return lo, hi


def check_claims(cert: Any) -> None:
    """Refuse a certificate whose metadata the LMI blocks cannot soundly be rebuilt from.

    Raises
    ------
    CertificateError
        Naming the claim (``sigma``, ``delta``, ``alpha``, ``order``, ``augmented``,
        ``lambda_range``, ``labels``) and what is accepted.
    """
    _real(cert.sigma, "sigma", nonneg=True)
    _real(cert.alpha, "alpha", nonneg=True)
    if cert.method == "paper" and cert.delta is None:
        raise CertificateError("certificate claim delta=None: method='paper' needs a numeric "
                               "delta in [0, 1) (LMI (7) contains 1 - delta)")
    _real(cert.delta, "delta", nonneg=True, allow_none=True, below=1.0,
          why=" (a known rate bound enters the functional as (1 - delta) Q, which the proof "
              "needs positive; for |tau'| unbounded claim delta=None)")
    order = cert.order
    if isinstance(order, (bool, np.bool_)) or not isinstance(order, numbers.Integral):
        raise CertificateError(f"certificate claim order must be an integer, got "
                               f"{type(order).__name__} {describe_path(repr(order), 80)}")
    order = int(order)
    if cert.method in METHOD_ORDER:
        want = METHOD_ORDER[cert.method]
        if order != want:
            raise CertificateError(f"certificate claim order={order} does not fit method "
                                   f"{cert.method!r} (its order is {want})")
    elif cert.method == "bessel-legendre":
        if not 1 <= order <= MAX_ORDER:
            raise CertificateError(f"certificate claim order={order}: a bessel-legendre "
                                   f"certificate has order 1 ... {MAX_ORDER}")
    elif cert.method == "paper" and order != -1:
        raise CertificateError(f"certificate claim order={order} does not fit method 'paper' "
                               "(order -1)")
    if not isinstance(cert.augmented, (bool, np.bool_)):
        raise CertificateError(f"certificate claim augmented must be True or False, got "
                               f"{describe_path(repr(cert.augmented), 80)}")
    system = cert.system
    if not isinstance(system, Mapping):
        raise CertificateError(f"certificate claim system must be a dict, got "
                               f"{type(system).__name__}")
    kind = system.get("kind")
    if kind == "observer":
        if "lambda_range" not in system:
            raise CertificateError("observer certificate without a claimed lambda_range")
        check_pair(system["lambda_range"], "certificate claim lambda_range")
    elif kind == "system":
        labels = system.get("labels")
        if (isinstance(labels, (str, bytes)) or not isinstance(labels, (Sequence, np.ndarray))
                or not all(isinstance(s, str) for s in labels)):
            raise CertificateError(f"certificate claim labels must be a list of strings (one "
                                   f"per Ad vertex), got {describe_path(repr(labels), 80)}")
    else:
        raise CertificateError(f"certificate system kind {describe_path(repr(kind), 80)} is "
                               "not 'observer' or 'system'")
    if not isinstance(cert.matrices, Mapping):
        raise CertificateError(f"certificate matrices must be a dict of name to matrix, got "
                               f"{type(cert.matrices).__name__}")


def _symmetric_name(name: str) -> bool:
    base = name.partition("@")[0]
    return base not in ("R12", "P2", "P3")


def check_lk_matrices(matrices: Mapping[str, Any],
                      shapes: Mapping[str, tuple[tuple[int, int], bool]]) -> dict[str, np.ndarray]:
    """The LK matrices as real float arrays of the needed shapes, symmetric where needed.

    Raises
    ------
    CertificateError
        A missing matrix, a complex, non-numeric, non-finite, mis-shaped or (where
        the LMI needs it) non-symmetric one (names the matrix).
    """
    missing = sorted(set(shapes) - set(matrices))
    if missing:
        raise CertificateError(f"certificate lacks LK matrices {missing}")
    out: dict[str, np.ndarray] = {}
    for k, M in matrices.items():
        try:
            a = np.asarray(M)
        except (TypeError, ValueError) as exc:
            raise CertificateError(f"LK matrix {k} is not an array: {exc}") from None
        if a.dtype.kind == "c":
            raise CertificateError(f"LK matrix {k} is complex (dtype {a.dtype}); an LK "
                                   "matrix must be real (complex values are refused, not cast)")
        if a.dtype.kind not in _REAL_KINDS:
            raise CertificateError(f"LK matrix {k} has dtype {a.dtype}; it must be a real "
                                   "numeric array")
        a = a.astype(float)
        if a.ndim != 2 or not np.all(np.isfinite(a)):
            raise CertificateError(f"LK matrix {k} must be a finite 2-D array, got shape "
                                   f"{a.shape}{'' if a.ndim != 2 else ' with non-finite entries'}")
        if k in shapes:
            shape, sym = shapes[k]
            if a.shape != tuple(shape):
                raise CertificateError(f"LK matrix {k} has shape {a.shape}, the LMI needs "
                                       f"{tuple(shape)}")
            if sym and _symmetric_name(k):
                asym = float(np.max(np.abs(a - a.T), initial=0.0))
                scale = float(np.max(np.abs(a), initial=0.0))
                if asym > 1e-10 * max(scale, 1e-300):
                    raise CertificateError(
                        f"LK matrix {k} is not symmetric (max |{k} - {k}^T| = {asym:.3e}, "
                        f"max |{k}| = {scale:.3e}); the functional needs it symmetric")
        out[k] = a
    return out


# --------------------------------------------------------------------------- files


def _json_bounds(obj: Any, where: str) -> None:
    """Depth and string length of parsed JSON, iteratively (no recursion)."""
    stack = [(obj, 1)]
    while stack:
        x, depth = stack.pop()
        if isinstance(x, str):
            if len(x) > MAX_STRING_CHARS:
                raise CertificateError(f"{where}: a metadata string of {len(x)} characters; at "
                                       f"most {MAX_STRING_CHARS} are accepted")
            continue
        if isinstance(x, (dict, list)):
            if depth > MAX_JSON_DEPTH:
                raise CertificateError(f"{where}: metadata nested deeper than "
                                       f"{MAX_JSON_DEPTH} levels; refused")
            items = list(x.items()) if isinstance(x, dict) else list(enumerate(x))
            for key, v in items:
                if isinstance(key, str):
                    stack.append((key, depth))
                stack.append((v, depth + 1))


def parse_metadata(raw: bytes, where: str) -> dict[str, Any]:
    """The metadata JSON object, bounded in size, depth and string length."""
    if len(raw) > MAX_METADATA_BYTES:
        raise CertificateError(f"{where}: metadata of {len(raw)} bytes; at most "
                               f"{MAX_METADATA_BYTES} are accepted")
    try:
        meta = json.loads(raw.decode("utf-8"))
    except RecursionError:
        raise CertificateError(f"{where}: metadata nested deeper than {MAX_JSON_DEPTH} levels; "
                               "refused") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise CertificateError(f"{where}: metadata is not valid JSON: {exc}") from None
    _json_bounds(meta, where)
    if not isinstance(meta, dict):
        raise CertificateError(f"{where}: metadata is not a JSON object")
    return meta


def read_certificate_archive(path: Any, what: str = "certificate file (.npz written by "
                             "Certificate.save)") -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the metadata of a certificate ``.npz``, every limit checked first.

    ``what`` names the kind of file in the messages (the network certificate's reader
    passes its own).

    Returns
    -------
    arrays : dict of str to ndarray
        Every member but ``metadata`` (real numeric arrays).
    meta : dict
        The parsed metadata.

    Raises
    ------
    CertificateError
        Not a regular file, larger than :data:`MAX_FILE_BYTES`, not a zip of ``.npy``
        members, a member whose header declares an array too large, of object
        (pickled), string or complex dtype, a damaged member, or bad metadata.
    """
    where = describe_path(path)
    with open_regular_file(path, error=CertificateError, what=what) as f:
        size = os.fstat(f.fileno()).st_size
        if size > MAX_FILE_BYTES:
            raise CertificateError(f"{where}: {size} bytes; a {what} is at most "
                                   f"{MAX_FILE_BYTES} bytes")
        if f.read(2) != b"PK":
            raise CertificateError(f"{where} is not a certificate archive (not a zip / .npz "
                                   "file)")
        f.seek(0)
        try:
            return _read_members(f, where, what)
        except CertificateError:
            raise
        except Exception as exc:  # noqa: BLE001 - an untrusted file: any failure is reported
            raise CertificateError(f"{where} is not a certificate archive: damaged or "
                                   f"truncated ({type(exc).__name__}: "
                                   f"{describe_path(str(exc), 200)})") from None


def _read_members(f: Any, where: str, what: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    arrays: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(f) as zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        if len(set(names)) != len(names):
            raise CertificateError(f"{where}: the archive holds a member twice; a damaged or "
                                   "hostile file")
        total = 0
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise CertificateError(f"{where}: unexpected member {info.filename!r} (a "
                                       f"{what} holds .npy members only)")
            key = info.filename[:-4]
            with zf.open(info) as member:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
                else:
                    raise CertificateError(f"{where}: member {key!r} has .npy version "
                                           f"{version}; not written by Certificate.save")
                count = math.prod(int(s) for s in shape)
                limit = MAX_METADATA_BYTES if key == "metadata" else MAX_MATRIX_ENTRIES
                if dtype.hasobject:
                    raise CertificateError(f"{where} is not a certificate archive: member "
                                           f"{key!r} holds Python objects (pickled data); "
                                           "refused, nothing is unpickled")
                if dtype.kind == "c":
                    raise CertificateError(f"{where}: member {key!r} is complex (dtype "
                                           f"{dtype}); certificate matrices are real")
                if dtype.kind not in _REAL_KINDS:
                    raise CertificateError(f"{where}: member {key!r} has dtype {dtype}; a "
                                           f"{what} holds real numeric arrays only")
                if count > limit:
                    raise CertificateError(
                        f"{where}: member {key!r} declares shape {tuple(shape)} ({count} "
                        f"entries); at most {limit} are accepted (refused before reading)")
                total += count * dtype.itemsize
                if total > MAX_FILE_BYTES:
                    raise CertificateError(f"{where}: the arrays would take more than "
                                           f"{MAX_FILE_BYTES} bytes; refused before reading")
            with zf.open(info) as member:
                arrays[key] = np.lib.format.read_array(member, allow_pickle=False)
    if "metadata" not in arrays:
        raise CertificateError(f"{where} has no 'metadata' entry; not a certificate archive")
    raw = arrays.pop("metadata")
    if raw.ndim != 1 or raw.dtype != np.uint8:
        raise CertificateError(f"{where}: member 'metadata' is not a byte string (dtype "
                               f"{raw.dtype}, shape {raw.shape})")
    return arrays, parse_metadata(raw.tobytes(), where)

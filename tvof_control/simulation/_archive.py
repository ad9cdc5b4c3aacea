"""The ``.npz`` archive of a :class:`~tvof_control.simulation.results.Simulation`.

Written by :meth:`Simulation.save`, read by :meth:`Simulation.load`. The archive is a
plain ``numpy.savez`` zip without pickles: one member per array (``t``, ``y``, ``zeta``,
``z``, ``topology``, ``observer_error``, ``tracking_error``, ``leader_outputs``; lists of
per-follower arrays as ``x_i``, ``u_i``, ``V_i`` (formation error) and ``<field>_i`` for
fields added later) and a JSON member ``meta`` (format tag, N, the ``stats`` dict, the
field layout and scalar fields).

Saving is atomic (a temporary file beside the target, then ``os.replace``): an
interrupted save leaves the previous file intact. Loading treats the file as untrusted:
it must be a regular file, a zip of ``.npy`` members with no pickles, no member may
decompress to far more than the file holds, and every array must have the dtype and the
shape the others imply; anything else is a :class:`~tvof_control.errors.SimulationError`
naming the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import zipfile
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import SimulationError, TVOFError
from ..io.files import atomic_write, describe_path, open_regular_file
from ..model.naming import ProblemInfo
from ..utils.jsonio import MAX_DEPTH, refusal
from ..utils.jsonio import jsonable as json_data
from .communication import Communication, PacketCounts

__all__ = ["save_simulation", "load_simulation", "FORMAT", "jsonable"]

FORMAT = "tvof_control.Simulation/1"
# Member-name prefix of the per-follower lists (version 1 names).
_LIST_PREFIX = {"x": "x", "u": "u", "formation_error": "V"}
# Shapes of the known fields in terms of T, N, M, p, q (None: a per-follower list).
_SHAPES: dict[str, tuple[str, ...] | None] = {
    "t": ("T",), "y": ("T", "N", "p"), "zeta": ("T", "N", "q"), "z": ("T", "M", "q"),
    "topology": ("T",), "observer_error": ("T", "N", "q"), "tracking_error": ("T", "N", "p"),
    "leader_outputs": ("T", "M", "p"), "x": None, "u": None, "formation_error": None,
}
# A member may decompress to at most this many times the archive's size (zip bombs) ...
_MAX_RATIO = 200
# ... unless it is smaller than this (a legitimately well-compressed small array).
_SMALL = 1 << 24
_META_CHARS = 10_000_000


# The archive's wording of the refusals of tvof_control.utils.jsonio.jsonable.
_refuse = refusal(SimulationError, {
    "big integer": "{where} is an integer of more than 4200 digits, which cannot be saved",
    "complex": "{where} is the complex number {value!r}, which cannot be saved; store its "
               "real and imaginary parts",
    "circular": "{where} contains itself (a circular reference), which cannot be saved",
    "deep": lambda where, value: (f"{describe_path(where)} is nested more than {MAX_DEPTH} "
                                  "lists or dicts deep, which cannot be saved"),
    "dtype": "{where} is an array of dtype {value.dtype}, which cannot be saved as JSON "
             "(numbers only)",
    "key": "{where} has the key {value!r} of type {kind}; only string keys can be saved",
    "other": lambda where, value: (
        f"{where} is a {type(value).__name__} ({describe_path(repr(value), 60)}), which "
        "cannot be saved: only numbers, strings, booleans, None, numpy scalars and arrays, "
        "and lists and dicts of them can"),
})


def jsonable(value: Any, where: str) -> Any:
    """``value`` as JSON data: numbers, strings, booleans, None, lists and str-keyed dicts.

    numpy scalars become Python numbers, numpy arrays and tuples become lists and
    ``os.PathLike`` objects strings; anything else (a complex number, an object, a list
    or dict that contains itself or is nested more than 100 deep) is a SimulationError
    naming ``where`` (:func:`tvof_control.utils.jsonio.jsonable` with the archive's
    wording; non-finite floats stay floats).
    """
    return json_data(value, where, _refuse)


def _target(path: Any, what: str) -> Path:
    """The ``.npz`` path a save or load of ``path`` means (numpy's rule: add ``.npz``)."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, (str, os.PathLike)):
        raise SimulationError(f"{what}: expected a path (str or os.PathLike), got "
                              f"{type(path).__name__}")
    text = os.fspath(path)
    text = os.fsdecode(text) if isinstance(text, bytes) else text
    p = Path(path)
    if not str(p) or str(p) == ".":
        raise SimulationError(f"{what}: empty path")
    if "\0" in text:
        raise SimulationError(f"{what}: {describe_path(text)}: a path cannot contain a NUL "
                              "character")
    if what == "Simulation.save" and text.endswith(("/", os.sep)):
        raise SimulationError(f"{what}: {describe_path(text)} ends with a path separator, so it "
                              "names a folder; Simulation.save needs a file name, e.g. "
                              f"{describe_path(p / 'simulation.npz')}")
    return p


# --------------------------------------------------------------------------- saving


def save_simulation(sim: Any, path: Any) -> Path:
    """Write ``sim`` to ``path`` (``.npz`` appended when missing), atomically."""
    p = _target(path, "Simulation.save")
    try:
        p = _checked_save_target(p)
    except OSError as exc:  # e.g. a file name too long for the file system
        raise SimulationError(f"{describe_path(p)}: cannot write the simulation file: "
                              f"{exc.strerror or exc}") from None
    arrays, meta = _pack(sim)
    _validate(arrays, meta, describe_path(p))
    arrays["meta"] = np.array(json.dumps(meta, allow_nan=True))

    def write(f: IO[bytes]) -> None:
        np.savez(f, **arrays)

    atomic_write(p, write, error=SimulationError, what="the simulation file")
    return p


def _checked_save_target(p: Path) -> Path:
    """The ``.npz`` file a save of ``p`` writes, refused when it cannot be a regular file."""
    if p.is_dir():
        raise SimulationError(f"{describe_path(p)}: is a folder; Simulation.save needs a file "
                              f"name, e.g. {describe_path(p / 'simulation.npz')}")
    if p.suffix != ".npz":
        p = p.with_name(p.name + ".npz")
    if p.is_dir():
        raise SimulationError(f"{describe_path(p)}: is a folder, cannot be replaced by a "
                              "simulation file")
    if p.exists() and not p.is_file():
        raise SimulationError(f"{describe_path(p)}: exists and is not a regular file; "
                              "Simulation.save replaces only regular files")
    if not p.parent.is_dir():
        raise SimulationError(f"{describe_path(p)}: the folder {describe_path(p.parent)} does "
                              "not exist")
    return p


def _pack(sim: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    arrays: dict[str, np.ndarray] = {}
    layout: dict[str, Any] = {}
    values: dict[str, Any] = {}
    stats: Any = {}
    for f in dataclasses.fields(sim):
        v = getattr(sim, f.name)
        if f.name == "problem_info":  # names for plots: a JSON record, or None
            values[f.name] = None if v is None else v.to_json()
            layout[f.name] = "problem_info"
        elif f.name == "stats":
            if not isinstance(v, dict):
                raise SimulationError(f"Simulation.save: stats must be a dict, got "
                                      f"{type(v).__name__}")
            stats = jsonable(v, "Simulation.stats")
        elif f.name == "problem_info" and v is not None:
            values[f.name] = _info_json(v)
            layout[f.name] = "json"
        elif f.name == "communication":
            values[f.name] = None if v is None else _comm_json(v)
            layout[f.name] = "communication"
        elif f.name == "packets" and v is not None:
            arrays["packets_links"] = np.array(v.links, dtype=np.int64).reshape(-1, 2)
            arrays["packets_delivered"] = np.asarray(v.delivered, dtype=np.int64)
            arrays["packets_lost"] = np.asarray(v.lost, dtype=np.int64)
            layout[f.name] = "packets"
        elif f.name == "xhat" and v is not None and all(
                e is x for e, x in zip(v, sim.x, strict=False)):
            values[f.name] = None          # state feedback: xhat is x (not stored twice)
            layout[f.name] = "json"
        elif isinstance(v, np.ndarray):
            arrays[f.name] = _array(v, f.name)
            layout[f.name] = "array"
        elif isinstance(v, (list, tuple)) and v and all(isinstance(a, np.ndarray) for a in v):
            prefix = _LIST_PREFIX.get(f.name, f.name)
            for i, a in enumerate(v):
                arrays[f"{prefix}_{i}"] = _array(a, f"{f.name}[{i}]")
            layout[f.name] = ["list", len(v)]
        else:
            values[f.name] = jsonable(v, f"Simulation.{f.name}")
            layout[f.name] = "json"
    N = len(sim.x)
    meta = {"format": FORMAT, "N": N, "stats": stats, "fields": layout, "values": values}
    return arrays, meta


def _comm_json(comm: Any) -> dict[str, Any]:
    """The communication model as JSON; a callable loss cannot be written."""
    try:
        return comm.to_dict()
    except TVOFError as exc:
        raise SimulationError(f"Simulation.save: {exc}; to save the run anyway set "
                              "sim.communication = None (the sends, send times and packet "
                              "counts are kept)") from exc


def _array(a: np.ndarray, name: str) -> np.ndarray:
    if a.dtype.kind not in "biuf":
        raise SimulationError(f"Simulation.save: {name} has dtype {a.dtype}; only real "
                              "numeric arrays can be saved")
    return a


# --------------------------------------------------------------------------- loading


def load_simulation(cls: type, path: Any) -> Any:
    """Read a file written by :func:`save_simulation` into a ``cls`` (a Simulation)."""
    p = _target(path, "Simulation.load")
    with contextlib.suppress(OSError):  # (a name too long: open_regular_file reports it)
        if not p.exists() and p.suffix != ".npz" and p.with_name(p.name + ".npz").exists():
            p = p.with_name(p.name + ".npz")
    name = describe_path(p)
    what = "tvof_control simulation file (.npz)"
    with open_regular_file(p, error=SimulationError, what=what) as fobj:
        size = os.fstat(fobj.fileno()).st_size
        if size == 0:
            raise SimulationError(f"{name}: the file is empty; not a {what}")
        try:
            arrays, meta = _read(fobj, size, name)
        except SimulationError:
            raise
        except zipfile.BadZipFile as exc:
            raise SimulationError(f"{name}: a damaged or truncated archive (BadZipFile: "
                                  f"{describe_path(str(exc), 300)}); not a readable {what}"
                                  ) from exc
        except Exception as exc:  # noqa: BLE001 - an untrusted file: any failure is reported
            raise SimulationError(f"{name}: not a valid {what}: {type(exc).__name__}: "
                                  f"{describe_path(str(exc), 300)}") from exc
    _validate(arrays, meta, name)
    return _unpack(cls, arrays, meta, name)


def _read(fobj: IO[bytes], size: int, name: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    head = fobj.read(6)
    fobj.seek(0)
    if head.startswith(b"\x93NUMPY"):
        raise SimulationError(f"{name}: is a single .npy array, not a simulation archive "
                              "(.npz written by Simulation.save)")
    if not head.startswith(b"PK"):
        raise SimulationError(f"{name}: not a zip (.npz) archive; not a simulation file")
    with zipfile.ZipFile(fobj) as zf:
        infos = zf.infolist()
        total = 0
        for info in infos:
            total += info.file_size
            if info.file_size > max(_SMALL, _MAX_RATIO * size) or total > max(
                    _SMALL, _MAX_RATIO * size):
                raise SimulationError(f"{name}: member {info.filename!r} would decompress to "
                                      f"{info.file_size} bytes from a {size}-byte file; "
                                      "refused (a damaged or hostile archive)")
        members = {i.filename[:-4] if i.filename.endswith(".npy") else i.filename: i
                   for i in infos}
        if len(members) != len(infos):
            names = [i.filename for i in infos]
            twice = sorted({n for n in names if names.count(n) > 1})
            raise SimulationError(f"{name}: the archive holds the member(s) "
                                  f"{', '.join(map(repr, twice))} more than once (which one "
                                  "is meant is ambiguous); a damaged or hostile file")
        if "meta" not in members:
            raise SimulationError(f"{name}: no 'meta' member; not a tvof_control simulation "
                                  "file")
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise SimulationError(f"{name}: unexpected member {info.filename!r} (a .npz "
                                      "holds .npy members only)")
        arrays: dict[str, np.ndarray] = {}
        for key, info in members.items():
            with zf.open(info) as member:
                arrays[key] = np.lib.format.read_array(member, allow_pickle=False)
    meta_arr = arrays.pop("meta")
    if meta_arr.shape != () or meta_arr.dtype.kind != "U":
        raise SimulationError(f"{name}: member 'meta' is not a JSON string (dtype "
                              f"{meta_arr.dtype}, shape {meta_arr.shape})")
    text = str(meta_arr)
    if len(text) > _META_CHARS:
        raise SimulationError(f"{name}: member 'meta' is too long ({len(text)} characters)")
    try:
        meta = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise SimulationError(f"{name}: member 'meta' is not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise SimulationError(f"{name}: member 'meta' is not a JSON object")
    return arrays, meta


def _layout(meta: dict[str, Any], name: str) -> dict[str, Any]:
    """The field layout; files of tvof_control 0.1.0 have none (the 11 fields + stats)."""
    layout = meta.get("fields")
    if layout is None:
        N = meta.get("N")
        return {k: (["list", N] if v is None else "array") for k, v in _SHAPES.items()}
    if not isinstance(layout, dict):
        raise SimulationError(f"{name}: meta 'fields' is not a JSON object")
    return layout


def _validate(arrays: dict[str, np.ndarray], meta: dict[str, Any], name: str) -> None:
    """Format, N, members and the shape relations between the arrays (the same rules for
    what is written and what is read)."""
    bad = SimulationError
    fmt = meta.get("format")
    if fmt != FORMAT:
        raise bad(f"{name}: format {describe_path(repr(fmt), 60)} is not {FORMAT!r}; not a "
                  "tvof_control simulation file (or one of another version)")
    N = meta.get("N")
    if isinstance(N, bool) or not isinstance(N, int) or not 1 <= N <= 10**7:
        raise bad(f"{name}: meta 'N' must be a positive integer, got "
                  f"{describe_path(repr(N), 60)}")
    if not isinstance(meta.get("stats", {}), dict):
        raise bad(f"{name}: meta 'stats' is not a JSON object")
    layout = _layout(meta, name)
    expected: set[str] = set()
    for field_name, kind in layout.items():
        if kind == "array":
            expected.add(field_name)
        elif isinstance(kind, list) and len(kind) == 2 and kind[0] == "list" and isinstance(
                kind[1], int) and not isinstance(kind[1], bool) and 0 <= kind[1] <= 10**7:
            prefix = _LIST_PREFIX.get(field_name, field_name)
            expected.update(f"{prefix}_{i}" for i in range(kind[1]))
        elif kind == "packets":
            expected.update(f"packets_{k}" for k in ("links", "delivered", "lost"))
        elif kind not in ("json", "problem_info", "communication"):
            raise bad(f"{name}: meta 'fields' has the unknown layout "
                      f"{describe_path(repr(kind), 60)} for {field_name!r}")
    missing = sorted(expected - set(arrays), key=_natural)
    if missing:
        raise bad(f"{name}: missing array(s) {', '.join(missing[:5])}"
                  + (" ..." if len(missing) > 5 else "") + "; the file is incomplete")
    extra = sorted(set(arrays) - expected, key=_natural)
    if extra:
        raise bad(f"{name}: unexpected array(s) {', '.join(extra[:5])}; not a file written by "
                  "Simulation.save")
    for key, a in arrays.items():
        if a.dtype.kind not in "biuf":
            raise bad(f"{name}: array {key!r} has dtype {a.dtype}; expected real numbers")
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise bad(f"{name}: array {key!r} contains NaN or infinite values")
    for field_name, kind in _SHAPES.items():
        if field_name not in layout:
            raise bad(f"{name}: the field {field_name!r} is missing from the file")
        want = "array" if kind is not None else "list"
        got = layout[field_name]
        if (got if isinstance(got, str) else got[0]) != want:
            raise bad(f"{name}: the field {field_name!r} is stored as {got!r}, expected {want}")
    t = arrays["t"]
    if t.ndim != 1 or t.size == 0:
        raise bad(f"{name}: t must be a non-empty 1-D array of times, got shape {t.shape}")
    if np.any(np.diff(t) < 0):
        raise bad(f"{name}: the times t are not sorted")
    T = t.size
    y, z = arrays["y"], arrays["z"]
    if y.ndim != 3 or z.ndim != 3:
        raise bad(f"{name}: y must be (T, N, p) and z (T, M, q); got shapes {y.shape} and "
                  f"{z.shape}")
    dims = {"T": T, "N": N, "p": y.shape[2], "M": z.shape[1], "q": z.shape[2]}
    for field_name, spec in _SHAPES.items():
        if spec is None:
            continue
        want_shape = tuple(dims[d] for d in spec)
        if arrays[field_name].shape != want_shape:
            raise bad(f"{name}: array {field_name!r} has shape {arrays[field_name].shape}, "
                      f"expected {want_shape} = ({', '.join(spec)}) from t, y and z")
    if arrays["topology"].dtype.kind not in "iu" or np.any(arrays["topology"] < 0):
        raise bad(f"{name}: array 'topology' must hold topology indices (integers >= 0), "
                  f"got dtype {arrays['topology'].dtype}")
    for field_name in ("x", "u", "formation_error"):
        count = layout[field_name][1]
        if count != N:
            raise bad(f"{name}: {count} arrays of {field_name!r} for N = {N} followers")
        prefix = _LIST_PREFIX[field_name]
        for i in range(N):
            a = arrays[f"{prefix}_{i}"]
            if a.ndim != 2 or a.shape[0] != T:
                raise bad(f"{name}: array '{prefix}_{i}' has shape {a.shape}, expected "
                          f"(T = {T}, n)")
            if field_name == "formation_error" and a.shape != arrays[f"x_{i}"].shape:
                raise bad(f"{name}: array 'V_{i}' has shape {a.shape} but x_{i} has "
                          f"{arrays[f'x_{i}'].shape}")
    if isinstance(layout.get("xhat"), list):          # local observer states (issue 9)
        if layout["xhat"][1] != N:
            raise bad(f"{name}: {layout['xhat'][1]} arrays of 'xhat' for N = {N} followers")
        for i in range(N):
            if arrays[f"xhat_{i}"].shape != arrays[f"x_{i}"].shape:
                raise bad(f"{name}: array 'xhat_{i}' has shape {arrays[f'xhat_{i}'].shape} but "
                          f"x_{i} has {arrays[f'x_{i}'].shape}")


def _info_json(info: Any) -> Any:
    """A :class:`~tvof_control.model.naming.ProblemInfo` as JSON (names, labels, beta, S, U)."""
    if not dataclasses.is_dataclass(info):
        return jsonable(info, "Simulation.problem_info")
    return {"ProblemInfo": {f.name: jsonable(getattr(info, f.name), f"problem_info.{f.name}")
                            for f in dataclasses.fields(info)}}


def _info_back(value: Any, name: str) -> Any:
    """Inverse of :func:`_info_json` (tuples of names, arrays of numbers)."""
    if not (isinstance(value, dict) and set(value) == {"ProblemInfo"}):
        return value
    d = value["ProblemInfo"]

    def tup(v: Any) -> Any:
        return tuple(tup(x) for x in v) if isinstance(v, list) else v

    try:
        kw = {k: (np.asarray(v, dtype=float) if k in ("beta", "S", "U") else tup(v))
              for k, v in d.items()}
        return ProblemInfo(**kw)
    except Exception as exc:  # noqa: BLE001 - a malformed file
        raise SimulationError(f"{name}: meta 'values' has a malformed problem_info: "
                              f"{exc}") from exc


def _natural(key: str) -> tuple[Any, ...]:
    head, _, tail = key.rpartition("_")
    return (head, int(tail)) if tail.isdigit() else (key, -1)


def _unpack(cls: type, arrays: dict[str, np.ndarray], meta: dict[str, Any], name: str) -> Any:
    layout = _layout(meta, name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(layout) - set(fields))
    if unknown:
        raise SimulationError(f"{name}: field(s) {', '.join(unknown)} are unknown to this "
                              "version of tvof_control (written by a newer version?)")
    values = meta.get("values", {})
    if not isinstance(values, dict):
        raise SimulationError(f"{name}: meta 'values' is not a JSON object")
    kwargs: dict[str, Any] = {"stats": meta.get("stats", {})}
    for field_name, kind in layout.items():
        if kind == "array":
            kwargs[field_name] = arrays[field_name]
        elif kind == "problem_info":
            rec = values.get(field_name)
            if rec is None:
                kwargs[field_name] = None
            else:
                try:
                    kwargs[field_name] = ProblemInfo.from_json(rec)
                except (ValueError, TypeError, KeyError) as exc:
                    raise SimulationError(f"{name}: meta 'values' has a malformed "
                                          f"problem_info record ({exc})") from exc
        elif kind == "communication":
            rec = values.get(field_name)
            try:
                kwargs[field_name] = None if rec is None else Communication.from_dict(rec)
            except TVOFError as exc:
                raise SimulationError(f"{name}: meta 'values' has a malformed communication "
                                      f"record ({exc})") from exc
        elif kind == "packets":
            lk = arrays["packets_links"]
            try:
                kwargs[field_name] = PacketCounts(tuple(map(tuple, lk.reshape(-1, 2).tolist())),
                                                  arrays["packets_delivered"],
                                                  arrays["packets_lost"])
            except (TVOFError, ValueError) as exc:
                raise SimulationError(f"{name}: malformed packet counts ({exc})") from exc
        elif kind == "json":
            if field_name not in values:
                raise SimulationError(f"{name}: meta 'values' has no entry for "
                                      f"{field_name!r}")
            kwargs[field_name] = values[field_name]
            if field_name == "problem_info":
                kwargs[field_name] = _info_back(values[field_name], name)
        else:
            prefix = _LIST_PREFIX.get(field_name, field_name)
            kwargs[field_name] = [arrays[f"{prefix}_{i}"] for i in range(kind[1])]
    required = [f for f, spec in fields.items() if spec.default is dataclasses.MISSING
                and spec.default_factory is dataclasses.MISSING and f not in kwargs]
    if required:
        raise SimulationError(f"{name}: the file has no {', '.join(required)}")
    try:
        return cls(**kwargs)
    except Exception as exc:  # noqa: BLE001 - a __post_init__ check of a later version
        raise SimulationError(f"{name}: the stored simulation is inconsistent: {exc}") from exc


"""The zarr store of a study: written point by point, safe against kill -9, resumable.

Layout (zarr format 3, one group; ``n`` points in C order of the study's
dimensions; ``C`` points per chunk)::

    zarr.json         group attributes: format, definition (canonical JSON text),
                      definition_hash, layout (dims, coordinates, metrics),
                      toolbox_version, created
    values            float64 (n, n_columns): one column per metric + wall_time;
                      NaN where not computed
    array_<metric>    float64 (n, *shape): array-valued metrics (created when the
                      first value arrives)
    error, warning    str (n,): messages ('' when none)
    status            int8 (n,): 0 pending, 1 ok, 2 failed, 3 skipped -- the commit flag

Commit protocol: the results of a batch are written to ``values``, the
``array_*`` arrays, ``error`` and ``warning`` first and to ``status`` last. A
point counts as finished only when its status is non-zero, so a process killed
between the two writes leaves the point pending and it is recomputed. Every
chunk is replaced atomically (zarr's ``LocalStore`` writes a temporary file and
renames it over the old one), so a kill -9 during a write leaves either the old
or the new chunk, never a torn one, and the finished points sharing a chunk
with the points being written are never damaged. Leftover temporary files
(``*.partial``) are removed when the store is opened again. For other zarr
stores the atomicity of a chunk write is the store's; see :doc:`/studies`.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._worker import PENDING, PointResult
from .errors import StudyError, StudyStoreError, StudyWarning
from .store_safety import (
    CREATING,
    FORMAT,
    StoreLock,
    check_store_argument,
    foreign_zarr_node,
    store_errors,
)

__all__ = ["FORMAT"]

_CHUNK = 256


def _zarr() -> Any:
    try:
        import zarr
    except ImportError as exc:  # pragma: no cover - the studies extra is missing
        raise StudyError("a study store needs zarr: pip install 'tvof_control[studies]'") from exc
    return zarr


def _local_path(store: Any) -> Path | None:
    if isinstance(store, (str, os.PathLike)):
        return Path(store)
    root = getattr(store, "root", None)
    return Path(root) if isinstance(root, (str, os.PathLike)) else None


def _definition_diff(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    keys = sorted(set(old) | set(new))
    return [k for k in keys if json.dumps(old.get(k), sort_keys=True)
            != json.dumps(new.get(k), sort_keys=True)]



def _few(idx: np.ndarray, k: int = 5) -> str:
    """The first ``k`` indices, then how many more."""
    shown = ", ".join(str(int(i)) for i in idx[:k])
    return shown + (f" and {idx.size - k} more" if idx.size > k else "")

class StudyStore:
    """An open study store (see the module docstring for the layout)."""

    def __init__(self, group: Any, columns: Sequence[str], n_points: int) -> None:
        self.group = group
        self.columns = list(columns)
        self.col = {c: j for j, c in enumerate(self.columns)}
        self.n = int(n_points)
        self._arrays: dict[str, Any] = {}
        for name in group.array_keys():
            if name.startswith("array_"):
                self._arrays[name[6:]] = group[name]
        self._has_error = np.zeros(self.n, dtype=bool)
        self._has_warning = np.zeros(self.n, dtype=bool)
        self._lock: StoreLock | None = None
        self.where: Any = None

    def close(self) -> None:
        """Release the store's lock (the data is already on disk)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # -- opening -------------------------------------------------------------------------
    @classmethod
    def open(cls, store: Any, *, definition_json: str, definition_hash: str,
             layout: dict[str, Any], columns: Sequence[str], version: str,
             overwrite: bool = False) -> StudyStore:
        """Open ``store`` for this study, creating it if needed.

        Raises
        ------
        StudyStoreError
            The store was written by another study definition (unless
            ``overwrite``), or the path exists and is not a zarr store.
        """
        zarr = _zarr()
        check_store_argument(store)
        path = _local_path(store)
        n = int(np.prod(layout["shape"], dtype=np.int64))
        lock = None
        if path is not None:
            if path.is_dir():
                reason = foreign_zarr_node(path)
                if reason is not None:
                    raise StudyStoreError(
                        f"{path}: holds {reason}; a study run never replaces it (overwrite=True "
                        "discards only another tvof_control study store); choose another path")
            lock = StoreLock(path)
            lock.acquire()  # a second writer is refused with the holder's pid
        try:
            with store_errors(path or store, "open"):
                st = cls._open(zarr, store, path, n, definition_json=definition_json,
                               definition_hash=definition_hash, layout=layout, columns=columns,
                               version=version, overwrite=overwrite)
        except BaseException:
            if lock is not None:
                lock.release()
            raise
        st._lock = lock
        st.where = path or store
        return st

    @classmethod
    def _open(cls, zarr: Any, store: Any, path: Path | None, n: int, *, definition_json: str,
              definition_hash: str, layout: dict[str, Any], columns: Sequence[str],
              version: str, overwrite: bool) -> StudyStore:
        if path is not None:
            if path.exists() and not path.is_dir():
                raise StudyStoreError(f"{path}: exists and is not a directory (a study store is "
                                      "a zarr directory)")
            if path.is_dir() and any(path.iterdir()):
                if not (path / "zarr.json").exists() and not (path / ".zgroup").exists():
                    raise StudyStoreError(f"{path}: exists, is not empty and is not a zarr store; "
                                          "refusing to write into it (choose another path)")
                for junk in path.rglob("*.partial"):   # temporaries of a killed writer
                    junk.unlink(missing_ok=True)
            target: Any = str(path)
        else:
            target = store
        existing = None
        try:
            existing = zarr.open_group(target, mode="r")
        except Exception:  # noqa: BLE001 - nothing there yet
            existing = None
        if existing is not None and len(list(existing.keys())) + len(existing.attrs) > 0:
            attrs = dict(existing.attrs)
            # a creation killed before its attributes (marked first): start afresh
            interrupted = bool(attrs.get(CREATING)) and "definition_hash" not in attrs
            if interrupted:
                pass
            elif attrs.get("format") != FORMAT:
                raise StudyStoreError(
                    f"{path or store}: is a zarr store but not a tvof_control study store "
                    f"(format {str(attrs.get('format'))[:60]!r}); it is never replaced, not "
                    "even with overwrite=True (which discards only another study's store)")
            elif attrs.get("definition_hash") != definition_hash:
                if not overwrite:
                    try:
                        diff = _definition_diff(json.loads(attrs.get("definition", "{}")),
                                                json.loads(definition_json))
                    except (TypeError, ValueError):
                        diff = []
                    what = f" (they differ in: {', '.join(diff)})" if diff else ""
                    raise StudyStoreError(
                        f"{path or store}: written by a different study definition{what}: "
                        f"stored hash {str(attrs.get('definition_hash'))[:12]}..., this study "
                        f"{definition_hash[:12]}...; use another store, or overwrite=True to "
                        "discard the stored results")
            else:
                if attrs.get("toolbox_version") != version:
                    warnings.warn(f"{path or store}: written by tvof_control "
                                  f"{attrs.get('toolbox_version')}, resumed with {version}",
                                  StudyWarning, stacklevel=3)
                group = zarr.open_group(target, mode="r+")
                st = cls(group, columns, n)
                if list(attrs.get("columns", [])) != list(columns):  # pragma: no cover
                    raise StudyStoreError(f"{path or store}: column layout differs")
                return st
            if path is not None and path.is_dir():
                shutil.rmtree(path)
        group = zarr.open_group(target, mode="w")
        group.attrs.update({CREATING: True})  # first: marks the store as this package's
        chunk = min(max(n, 1), _CHUNK)
        kw = {"chunks": (chunk,), "dimension_names": ("point",)}
        group.create_array("values", shape=(n, len(columns)), chunks=(chunk, len(columns)),
                           dtype="float64", fill_value=np.nan,
                           dimension_names=("point", "column"))
        group.create_array("error", shape=(n,), dtype=str, fill_value="", **kw)
        group.create_array("warning", shape=(n,), dtype=str, fill_value="", **kw)
        group.create_array("status", shape=(n,), dtype="int8", fill_value=PENDING, **kw)
        # attributes last: a store without them is an interrupted creation and is recreated
        group.attrs.update({
            "format": FORMAT, "definition": definition_json, "definition_hash": definition_hash,
            "layout": layout, "columns": list(columns), "toolbox_version": version,
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), CREATING: False,
        })
        return cls(group, columns, n)

    # -- reading -------------------------------------------------------------------------
    def load(self) -> dict[str, Any]:
        """Everything stored: ``status``, ``values``, ``error``, ``warning``, ``arrays``."""
        try:
            with store_errors(self.where, "read"):
                return self._load()
        except BaseException:
            self.close()
            raise

    def _load(self) -> dict[str, Any]:
        g = self.group
        out = {"status": np.asarray(g["status"][:]), "values": np.asarray(g["values"][:]),
               "error": np.asarray(g["error"][:], dtype=object),
               "warning": np.asarray(g["warning"][:], dtype=object),
               "arrays": {k: np.asarray(a[:]) for k, a in self._arrays.items()}}
        # every finished point wrote its row of values with a finite wall time before its
        # status: a finished point whose row reads as the fill value lost its data (a
        # deleted or never-flushed chunk); it is computed again, not reported with NaNs
        lost = (out["status"] != PENDING) & ~np.isfinite(out["values"][:, self.col["wall_time"]])
        if lost.any():
            warnings.warn(f"{self.where}: {int(lost.sum())} finished point(s) have no stored "
                          f"values (a damaged store: points {_few(np.flatnonzero(lost))}); "
                          "they are computed again", StudyWarning, stacklevel=4)
            out["status"] = out["status"].copy()
            out["status"][lost] = PENDING
        self._has_error = out["error"] != ""
        self._has_warning = out["warning"] != ""
        return out

    @property
    def array_shapes(self) -> dict[str, tuple[int, ...]]:
        return {k: tuple(a.shape[1:]) for k, a in self._arrays.items()}

    # -- writing -------------------------------------------------------------------------
    def _array(self, name: str, shape: tuple[int, ...], dims: Sequence[str]) -> Any:
        if name not in self._arrays:
            chunk = min(max(self.n, 1), max(1, 2**16 // max(1, int(np.prod(shape)))), _CHUNK)
            self._arrays[name] = self.group.create_array(
                f"array_{name}", shape=(self.n, *shape), chunks=(chunk, *shape),
                dtype="float64", fill_value=np.nan, dimension_names=("point", *dims),
                overwrite=True)
        return self._arrays[name]

    def write(self, results: Sequence[PointResult], array_dims: dict[str, Sequence[str]]) -> None:
        """Commit finished points: data first, status last (see the module docstring)."""
        if not results:
            return
        with store_errors(self.where, "write"):
            self._write(results, array_dims)

    def _write(self, results: Sequence[PointResult], array_dims: dict[str, Sequence[str]]
               ) -> None:
        results = sorted(results, key=lambda r: r.index)
        idx = np.array([r.index for r in results], dtype=np.int64)
        sel: Any = slice(int(idx[0]), int(idx[-1]) + 1) if np.all(np.diff(idx) == 1) else idx
        block = np.full((idx.size, len(self.columns)), np.nan)
        arrays: dict[str, np.ndarray] = {}
        for r_i, r in enumerate(results):
            for name, v in r.values.items():
                if np.ndim(v) == 0:
                    block[r_i, self.col[name]] = v
                else:
                    if name not in arrays:
                        arrays[name] = np.full((idx.size, *np.shape(v)), np.nan)
                    arrays[name][r_i] = v
            block[r_i, self.col["wall_time"]] = r.wall_time
        g = self.group
        self._set(g["values"], sel, idx, block)
        for name, a in arrays.items():
            self._array(name, a.shape[1:], array_dims.get(name, ()))
        for name, arr in self._arrays.items():
            data = arrays.get(name, np.full((idx.size, *arr.shape[1:]), np.nan))
            self._set(arr, sel, idx, data)
        for key, flags in (("error", self._has_error), ("warning", self._has_warning)):
            msgs = np.array([getattr(r, key) for r in results], dtype=object)
            if (msgs != "").any() or flags[idx].any():
                self._set(g[key], sel, idx, msgs)
                flags[idx] = msgs != ""
        self._set(g["status"], sel, idx, np.array([r.status for r in results], dtype=np.int8))

    @staticmethod
    def _set(arr: Any, sel: Any, idx: np.ndarray, data: np.ndarray) -> None:
        if isinstance(sel, slice):
            arr[sel] = data
        else:
            arr.set_orthogonal_selection((idx,) + (slice(None),) * (arr.ndim - 1), data)

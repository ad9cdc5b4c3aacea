"""What a study store may overwrite, who may write it, and how its errors are reported.

- :func:`check_store_argument`: a store is a path (``str`` or ``os.PathLike``, no NUL
  character) or a zarr store object; anything else (an int, bytes) is a
  :class:`~tvof_control.studies.errors.StudyStoreError`;
- :func:`foreign_zarr_node`: a local path holding a zarr *array*, or a zarr group
  that this package did not write, is never replaced (not even with
  ``overwrite=True``: that flag discards only another study's store);
- :class:`StoreLock`: while a run writes to a local store, the file
  ``<store>.lock`` beside it holds the writer's pid; a second writer is refused with
  that pid (a lock left by a process that no longer exists, or by this process, is
  taken over);
- :func:`store_errors`: any OS or zarr error of a store (a read-only folder, a
  tampered or truncated chunk) becomes a ``StudyStoreError`` naming the store.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..errors import TVOFError
from .errors import StudyStoreError

# The validation helpers below are internal to this package (used by its modules,
# documented in their docstrings, not part of the user API).
__all__ = ["CREATING", "StudyStoreIOError"]

#: The format attribute of a store written by this package (re-exported by ``store``).
FORMAT = "tvof_control.study-store/1"
#: Attribute written first when a store is created (an interrupted creation keeps it).
CREATING = "tvof_control.study-store/creating"


class StudyStoreIOError(StudyStoreError, OSError):
    """A store's file system refused a read or a write (also an :class:`OSError`)."""


def check_store_argument(store: Any) -> None:
    """Refuse a store argument that is neither a path nor a zarr store object."""
    if isinstance(store, (bool, int, float, complex, bytes)) or store is None:
        raise StudyStoreError(f"store must be a folder path (str or os.PathLike) or a zarr "
                              f"store, got {type(store).__name__} {store!r:.60}")
    if isinstance(store, (str, os.PathLike)):
        text = os.fspath(store)
        if isinstance(text, bytes) or "\0" in text or not str(text).strip():
            raise StudyStoreError(f"store path {text!r:.80} is not a usable path (empty or "
                                  "holding a NUL character)")


def foreign_zarr_node(path: Path) -> str | None:
    """Why the zarr node at ``path`` is not this package's to replace (None: it may be)."""
    meta = path / "zarr.json"
    if (path / ".zarray").exists():
        return "a zarr (v2) array"
    if (path / ".zgroup").exists() and not meta.exists():
        attrs = path / ".zattrs"
        fmt = None
        with contextlib.suppress(OSError, ValueError):
            fmt = json.loads(attrs.read_text()).get("format") if attrs.exists() else None
        return None if fmt == FORMAT else "a zarr (v2) group not written by tvof_control"
    if not meta.exists():
        return None
    try:
        doc = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return f"a folder whose zarr.json is unreadable ({exc})"
    if not isinstance(doc, dict):
        return "a folder whose zarr.json is not a zarr document"
    if doc.get("node_type") == "array":
        return "a zarr array"
    attrs = doc.get("attributes") or {}
    if attrs.get("format") == FORMAT or attrs.get(CREATING):
        return None
    return "a zarr group not written by tvof_control (no study-store format attribute)"


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


class StoreLock:
    """``<store>.lock`` holding the writer's pid, created exclusively (see module doc)."""

    def __init__(self, path: Path) -> None:
        self.path = path.with_name(path.name + ".lock")
        self.held = False

    def acquire(self) -> None:
        for _attempt in range(2):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid and _alive(pid) and pid != os.getpid():
                    raise StudyStoreError(
                        f"{self.path.with_suffix('')}: the store is being written by process "
                        f"{pid} (lock file {self.path}); wait for it to finish, or remove "
                        "the lock file if that process is not a study run") from None
                # stale (its writer is gone) or this process's own (a store reopened after
                # an error in the same process): taken over
                with contextlib.suppress(OSError):
                    self.path.unlink()
                continue
            except OSError as exc:
                raise StudyStoreError(f"{self.path.parent}: cannot create the lock file of the "
                                      f"store ({exc.strerror or exc})") from None
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            self.held = True
            return
        raise StudyStoreError(f"{self.path}: could not take the store's lock")

    def release(self) -> None:
        if self.held:
            with contextlib.suppress(OSError):
                self.path.unlink()
            self.held = False


@contextlib.contextmanager
def store_errors(where: Any, action: str) -> Iterator[None]:
    """Re-raise any non-TVOF error of ``action`` on the store as a StudyStoreError."""
    try:
        yield
    except TVOFError:
        raise
    except (OSError, RuntimeError, KeyError, IndexError, ValueError, TypeError) as exc:
        cls = StudyStoreIOError if isinstance(exc, OSError) else StudyStoreError
        raise cls(f"{where}: cannot {action} the study store "
                              f"({type(exc).__name__}: {str(exc)[:200]}); a damaged, truncated "
                              "or unwritable store") from exc

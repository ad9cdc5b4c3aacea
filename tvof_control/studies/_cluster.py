"""How the LocalClusters of ``Study.run(executor=n)`` start their worker processes warm.

dask starts worker processes with ``multiprocessing``'s ``spawn`` method by default: a
new interpreter that imports dask, the toolbox, python-control, SciPy and the compiled
kernels before its first point (about 3 CPU seconds per worker on a quiet machine).
Where the platform has it (Linux, macOS), the clusters a study starts use the
``forkserver`` method instead, with the forkserver preloading ``_warm``: the imports
happen once, in the forkserver, and each worker is a fork of it that starts with all of
that in memory. The forkserver is started on the first such run and serves every
later cluster of this Python process (a second ``Study.run(2)`` in a notebook starts its
workers in well under a second); it stays alive, idle, until the process exits.

If the process already runs a forkserver started by someone else, its workers are
forked from that one (without the preload) and warm up on their own, as with ``spawn``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from typing import Any

__all__ = ["START_METHOD_KEY", "WARM_MODULE", "start_method_config"]

START_METHOD_KEY = "distributed.worker.multiprocessing-method"
#: The module the forkserver imports (its import warms the process).
WARM_MODULE = "tvof_control.studies._warm"
_PREPARED: list[bool] = []


def _start_forkserver() -> None:
    """Start the forkserver with this process's ``sys.path`` and SIGINT ignored.

    - ``sys.path``: the forkserver imports the preload before it is told the parent's
      path (Python 3.11 passes it and does not apply it), so a toolbox found through a
      path the parent added at run time (a notebook's ``sys.path.insert``) would be
      another copy than the parent's, or none; given as ``PYTHONPATH`` while it starts,
      it imports the same files as this process.
    - SIGINT: ignored from its first instruction (a disposition kept across exec, and by
      Python's start-up): a Ctrl-C while it imports would otherwise end it with a
      traceback on the shared terminal (it ignores SIGINT itself only once its imports
      are done). The workers ignore SIGINT anyway (``_preload``).
    """
    import multiprocessing.forkserver as forkserver

    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    saved = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if isinstance(p, str) and p)
    try:
        forkserver.ensure_running()
    finally:
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved
        if old is not None:
            signal.signal(signal.SIGINT, old)


def _prepare_forkserver() -> bool:
    """Set the forkserver's preload (once per process) and start it, so that it imports
    while the cluster's scheduler starts. Returns whether forkserver can be used."""
    if _PREPARED:
        return _PREPARED[0]
    ok = False
    try:
        import dask
        import distributed.utils as dutils

        get_context = getattr(dutils, "get_mp_context", None)
        if get_context is not None:
            # distributed sets its own preload list on its first forkserver context; take
            # that turn first, then give ours (distributed itself, then the warm-up)
            with dask.config.set({START_METHOD_KEY: "forkserver"}):
                ctx = get_context()
            ctx.set_forkserver_preload(["distributed", WARM_MODULE])
            _start_forkserver()
            ok = True
    except Exception:  # noqa: BLE001 - fall back to dask's default start method
        ok = False
    _PREPARED.append(ok)
    return ok


def start_method_config() -> dict[str, Any]:
    """dask configuration entries for the worker start method of a study's LocalCluster:
    ``forkserver`` with the warm preload where available, else nothing (dask's default)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return {}
    return {START_METHOD_KEY: "forkserver"} if _prepare_forkserver() else {}

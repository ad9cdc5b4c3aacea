"""Imported once by the forkserver of the LocalClusters a study starts (see ``_cluster``).

Importing this module loads what every point needs -- the toolbox, python-control,
SciPy, and the compiled kernels when they are cached -- and pins BLAS to one thread,
in the forkserver process; every worker process is then forked from it with all of
that already in memory, instead of importing it again (about 3 CPU seconds per worker
on a quiet machine, several times that on a busy one). It never raises: a failure here
only means the workers warm themselves up as before (``_worker.warm_worker``).
"""

from __future__ import annotations

import warnings

try:
    import tvof_control.io  # noqa: F401 - the scenario files of the points

    from ._worker import warm_worker

    with warnings.catch_warnings():     # nothing on the terminal from a helper process
        warnings.simplefilter("ignore")
        warm_worker(False)
except Exception:  # noqa: BLE001, S110 - warming is an optimization, never a failure
    pass

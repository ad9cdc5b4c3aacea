"""Errors and signals of the study runner (part of the :class:`~tvof_control.TVOFError` tree)."""

from __future__ import annotations

from typing import Any

from ..errors import StudyError, TVOFWarning

__all__ = ["SkipPoint", "StudyError", "StudyStoreError", "StudyWarning", "StudyInterrupted"]


class StudyStoreError(StudyError):
    """A study store cannot be used: written by another study, or not a study store."""


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during :meth:`Study.run <tvof_control.studies.Study.run>`, with what was
    committed.

    Like :class:`~tvof_control.errors.SimulationInterrupted` a subclass of
    :class:`KeyboardInterrupt`, not of :class:`~tvof_control.TVOFError`: code that stops
    on Ctrl-C still stops, and a build function's ``except Exception`` (or the study's own
    per-point error handling) cannot swallow it as a failed point. The cluster the run
    started is closed first, quietly; the exception carries no dask traceback.

    Parameters
    ----------
    message : str
    dataset : xarray.Dataset, optional
        The results so far (the dataset :meth:`Study.run` returns, with status
        ``"pending"`` and NaN metrics for the points not finished).
    computed : int
        Points this run finished (and wrote to the store, if any) before the interrupt.
    finished : int
        Points finished in total, earlier runs of the store included.
    store : str, optional
        The store's path; None without a store, or when the store was removed because it
        held no finished point.

    Examples
    --------
    >>> from tvof_control.studies import StudyInterrupted
    >>> exc = StudyInterrupted("interrupted", computed=3, finished=5)
    >>> isinstance(exc, KeyboardInterrupt), exc.computed, exc.finished, exc.store
    (True, 3, 5, None)
    """

    def __init__(self, message: str, *, dataset: Any = None, computed: int = 0,
                 finished: int = 0, store: str | None = None) -> None:
        super().__init__(message)
        self.dataset = dataset
        self.computed = int(computed)
        self.finished = int(finished)
        self.store = store


class StudyWarning(TVOFWarning):
    """Something about a study that the user should know (e.g. a store written by another
    toolbox version)."""


class SkipPoint(Exception):  # noqa: N818 - a signal, not an error
    """Raise from a ``build`` function to skip a point; its message is kept.

    The point gets status ``"skipped"`` (not ``"failed"``): use it for parameter
    combinations that make no sense rather than for ones that fail.
    """

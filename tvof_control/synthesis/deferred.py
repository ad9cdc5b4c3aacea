"""The certification stages Algorithm 1 calls, loaded when it first calls them.

Algorithm 1 uses the LMIs of :mod:`tvof_control.lmi` (which import cvxpy), the exact
delay margins of :mod:`tvof_control.spectral` and, in
:meth:`~tvof_control.synthesis.algorithm.Design.delay_report`, the delay bracket of
:mod:`tvof_control.analysis.bracket`. Importing them costs more than ``import
tvof_control`` itself (cvxpy alone about a second), and a design with a given K1 needs
no LMI, so they load on first use, here and nowhere else in the package's lower stages:
the modules of :mod:`tvof_control.synthesis` (and the studies' metrics) import at module
top and reach the three stages through these functions.

This is an internal module (not user API): each function returns the loaded module.
"""

from __future__ import annotations

from types import ModuleType

# Internal to the package (used by synthesis and studies, not user API).
__all__: list[str] = []


def load_lmi() -> ModuleType:
    """:mod:`tvof_control.lmi` (the solver front-ends, the options, the certificates);
    imports cvxpy on first use."""
    from .. import lmi as module

    return module


def load_spectral() -> ModuleType:
    """:mod:`tvof_control.spectral` (characteristic roots and exact delay margins)."""
    from .. import spectral as module

    return module


def load_bracket() -> ModuleType:
    """:mod:`tvof_control.analysis.bracket` (the delay bracket); loads :func:`load_lmi` and
    :func:`load_spectral` too."""
    from ..analysis import bracket as module

    return module

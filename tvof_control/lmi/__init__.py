r"""Delay-dependent LMI certificates and observer-gain synthesis (Algorithm 1, step 4).

The observer error splits into N decoupled systems (see :doc:`/theory/observer`)

.. math::

    \dot\eta(t) = S\,\eta(t) - \lambda K_1\,\eta(t-\tau(t)), \qquad
    \lambda\in[\lambda_{\min},\lambda_{\max}],\quad 0\le\tau(t)\le\sigma,\quad
    |\dot\tau(t)|\le\delta<1,

a special case (:math:`A = S`, :math:`A_d = -\lambda K_1`) of

.. math::  \dot x(t) = A\,x(t) + A_d\,x(t-\tau(t)).                      \tag{D}

Every LMI below is convex in :math:`A_d`, and one set of Lyapunov–Krasovskii (LK)
matrices is shared by all vertices, so feasibility at :math:`\lambda_{\min}` and
:math:`\lambda_{\max}` certifies every :math:`\lambda` in between (the paper's
Lemma 3) and, because the LK functional is block diagonal, arbitrary switching
among topologies whose Laplacian spectra lie in the range.

Methods (:math:`h=\sigma`, :math:`d=\delta`; the LMIs and their derivation are in
:doc:`/theory/lmi`):

``"bessel-legendre"`` with ``order=N``
    The hierarchy of Seuret & Gouaisbaut, "Hierarchy of LMI conditions for the
    stability analysis of time-delay systems", Systems & Control Letters 81
    (2015) for a constant delay, and its time-varying extension (Seuret &
    Gouaisbaut, "Stability of linear systems with time-varying delays using
    Bessel–Legendre inequalities", IEEE TAC 63(1), 2018): the functional holds the
    first N Legendre projections of :math:`x` on the delay interval(s) and
    :math:`h\int\dot x^TR\dot x` is bounded by the Bessel–Legendre inequality of
    order N (on each of the two pieces :math:`[t-h, t-\tau]`, :math:`[t-\tau, t]`
    combined with the reciprocally convex lemma when the delay varies). Order
    N + 1 certifies everything order N does.
``"wirtinger"``
    The order N = 1: Seuret & Gouaisbaut, "Wirtinger-based integral inequality:
    application to time-delay systems", Automatica 49 (2013), Theorem 5 and its
    time-varying form.
``"jensen"``
    The order N = 0: the descriptor/Jensen LMI (Fridman 2014, *Introduction to
    Time-Delay Systems*, sections 3.6 and 3.8) with the reciprocally convex lemma
    (Park, Ko & Jeong, Automatica 2011) for a time-varying delay.
``"generalized-rcc"``, ``"delay-product"`` and ``"extended-product"`` with ``order=N``
    Stronger time-varying conditions (:mod:`tvof_control.lmi.timevarying`): the
    order-N functional with the reciprocally convex inequality with slack
    matrices (Zhang, Han, Seuret & Gouaisbaut, Automatica 84, 2017; Seuret, Liu &
    Gouaisbaut, Automatica 95, 2018), and in addition the delay-product term
    :math:`\tau(t)\zeta^TP_1\zeta`, the delayed states in :math:`\zeta` and
    :math:`\dot x`-integrals on both delay pieces, whose :math:`\tau^2`
    dependence is handled by the quadratic negative-determination lemma;
    ``"extended-product"`` also lets the slack matrices depend (polytopically) on
    the delay rate. Each certifies at least what the previous one does; for a
    constant delay all are the ``"bessel-legendre"`` LMI.
``"paper"``
    The printed LMI (7) of the seed paper, EXPERIMENTAL (soundness unknown).

Every solution is re-checked in numpy (:mod:`tvof_control.certificate`, which
needs no cvxpy): a certificate is feasible only if the largest eigenvalue of
every LMI block is below ``-RTOL * scale`` and the smallest eigenvalue of every
positivity block is above ``RTOL * scale`` (``scale`` = the larger of the block's
spectral norm and the largest spectral norm of the LK matrices), ``RTOL = 1e-9``.
The largest certified delay is found on ONE compiled cvxpy problem whose delay
enters as DPP parameters (:func:`max_certified_delay`).

Layout of the package: :mod:`~tvof_control.lmi.core` (tolerances, checks, symmetrization and
the solve loop), :mod:`~tvof_control.lmi.blocks` (the Lyapunov--Krasovskii /
Bessel--Legendre blocks, numpy-only), :mod:`~tvof_control.lmi.timevarying` (the
``"generalized-rcc"`` / ``"delay-product"`` / ``"extended-product"`` blocks, numpy-only),
:mod:`~tvof_control.lmi.certificate` (the numpy-only
certificate and its check), :mod:`~tvof_control.lmi.problem` (one compiled LMI problem),
:mod:`~tvof_control.lmi.search` (the delay bisection), the dwell-time certificates for
switching topologies :mod:`~tvof_control.lmi.dwell` (blocks in
:mod:`~tvof_control.lmi.dwell_blocks`, numpy-only), the front-ends
:mod:`~tvof_control.lmi.system`, :mod:`~tvof_control.lmi.observer` and
:mod:`~tvof_control.lmi.network` / :mod:`~tvof_control.lmi.network_synthesis`. The
numpy-only parts load without cvxpy; the solver front-ends need it."""

from __future__ import annotations

from typing import Any

from ..errors import LMIError, LMIInfeasibleError, LMIOptionError, ShapeError  # noqa: F401
from ..model.delay import check_delay_bounds  # noqa: F401 - the old module's names
from ..utils.time_limit import SolveProgress, time_limit
from .blocks import (  # noqa: F401 - the old module's names
    LYAPUNOV,
    MAX_ORDER,
    RTOL,
    Vertex,
    all_variable_shapes,
    corner_coefficients,
    delay_corners,
    delay_model,
    legendre_coefficients,
    method_order,
    n_groups,
    numeric_blocks,
    numpy_margins,
    observer_vertices,
    phi_lk,
    phi_paper,
    positivity,
    positivity_blocks,
    system_vertices,
    vertex_phi,
)
from .certificate import Certificate, Verification, finite_square, verify_certificate  # noqa: F401

__all__ = [
    "RTOL",
    "Certificate",
    "DelaySearch",
    "LMIBlock",
    "LMIOptionError",
    "LMIOptions",
    "LMIProblem",
    "build_analysis_lmi",
    "certify_delay_system",
    "certify_observer_gain",
    "observer_gain",
    "max_certified_delay",
    "max_certified_delay_system",
    # dwell-time certificates for switching topologies (tvof_control.lmi.dwell)
    "certify_observer_dwell",
    "max_certified_delay_dwell",
    # the numpy-only certificate (tvof_control.lmi.certificate; old path tvof_control.certificate)
    "Verification",
    "verify_certificate",
    "legendre_coefficients",
    # the network LMI (tvof_control.lmi.network; old path tvof_control.network_lmi)
    "NetworkCertificate",
    "NetworkLMIProblem",
    "certify_network",
    "network_observer_gain",
    "exact_box_check",
    "NetworkData",
    "network_data",
    "NetworkStability",
    "NetworkMargin",
    "network_stability",
    "STRUCTURES",
    # time limits and progress reports of every solve (tvof_control.lmi.time_limit)
    "SolveProgress",
    "time_limit",
]

try:
    import cvxpy  # noqa: F401  (the solver front-ends below need it)
except ImportError as _missing:  # numpy-only use: certificates load and verify
    _CVXPY_MISSING: ImportError | None = _missing
else:
    _CVXPY_MISSING = None
    from .dwell import certify_observer_dwell, max_certified_delay_dwell
    from .network import (
        STRUCTURES,
        NetworkCertificate,
        NetworkData,
        NetworkLMIProblem,
        NetworkMargin,
        NetworkStability,
        certify_network,
        exact_box_check,
        network_data,
        network_stability,
    )
    from .network_synthesis import network_observer_gain
    from .observer import certify_observer_gain, max_certified_delay, observer_gain
    from .options import LMIOptions
    from .problem import DelaySearch, LMIBlock, LMIProblem, build_analysis_lmi
    from .system import certify_delay_system, max_certified_delay_system


def __getattr__(name: str) -> Any:
    if _CVXPY_MISSING is not None and not name.startswith("__"):
        raise ImportError(f"tvof_control.lmi.{name} needs cvxpy, which cannot be imported "
                          f"({_CVXPY_MISSING}); only Certificate and verify_certificate "
                          "work without it") from _CVXPY_MISSING
    raise AttributeError(f"module 'tvof_control.lmi' has no attribute {name!r}")

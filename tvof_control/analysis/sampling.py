r"""The largest sampling period a design's observer gain is certified for (sampled links).

With sampled links every agent sends its estimate at :math:`t = mT`, and a receiver uses the
latest packet stamped :math:`s(t) \le t - \tau(t)` together with its own estimate at the same
stamp. When all links share one delay (a common :math:`\tau(t)`, the paper's problem class)
and no packet is lost, all followers use the same stamp, and the observer error decouples
over the Laplacian eigenvalues as for continuous links, with the delay replaced by

.. math::

    \tau_s(t) = t - s(t) \in [0,\ \sigma + T], \qquad \dot\tau_s = 1 \text{ between samples},

a sawtooth (the *input-delay approach* to sampled-data systems: Fridman, Seuret and
Richard, Automatica 2004; Fridman, Automatica 2010). Its rate is 1, outside the
:math:`\delta < 1` of the delay-derivative-dependent LMIs, so those certificates do not
cover sampled links. The delay-derivative-*independent* functional (no term in
:math:`x(t-\tau(t))` whose derivative would need :math:`\dot\tau`, see
:doc:`/theory/lmi`) holds for every piecewise-continuous delay in :math:`[0, h]`, the
sawtooth included. :func:`max_sampling_period` therefore certifies

.. math::

    T^* = h^*_{\mathrm{rate\,free}}(S, K_1, [\lambda_{\min}, \lambda_{\max}]) - \sigma,

the largest delay bound that the rate-independent LMI certifies, less the communication
delay bound. Every sampling period :math:`T \le T^*` is then certified, with any admissible
common delay and for arbitrary switching among the topologies.

An upper bound on the truth comes from an exact computation: with a constant communication
delay the sampled observer error of one eigenvalue is a linear recursion (with zero delay
the map :math:`e_{k+1} = \Phi(T, \lambda) e_k`,
:math:`\Phi(T, \lambda) = e^{ST} - (\int_0^T e^{Ss}\,ds)\lambda K_1`; see
:func:`sampled_spectral_radius`), and the smallest T at which its spectral radius reaches 1
for some :math:`\lambda` of the range, at the constant delay 0 or :math:`\sigma`, is a
period that destabilizes an admissible case. The result
brackets the largest stable sampling period between the certified and this exact bound.

Not covered (the certificate says so): per-link delays or directed problems (the stamps
differ between links), packet loss, event-triggered sending (the senders' stamps differ)
and quantization (a bounded disturbance, not a delay).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..errors import ProblemClassError, ShapeError
from ..lmi import Certificate, max_certified_delay
from ..lmi.certificate import finite_square
from ..lmi.core import check_lambda_range
from ..model.delay_bounds import check_delay_bounds
from ..utils.validate import real_number

__all__ = ["SampledMargin", "max_sampling_period", "sampled_spectral_radius"]

#: lambda grid of the exact upper bound (the endpoints are always in it)
N_LAMBDA = 65
#: periods scanned by the first-instability search before the bisection
_SCAN = 200
#: longest constant delay of the exact map, in periods (its companion matrix has this
#: many blocks)
_MAX_DELAY_PERIODS = 1000
#: Longest period the exact bound scans (seconds)
_MAX_PERIOD = 1e6


@dataclass(frozen=True)
class SampledMargin:
    r"""The certified sampling period of an observer gain, with an exact upper bound.

    Attributes
    ----------
    period : float
        :math:`T^*`, seconds: every sampling period :math:`T \le T^*` is certified (0.0
        when the rate-independent LMI certifies no delay bound above ``sigma``).
    delay_bound : float
        :math:`h^*`, the largest delay bound the delay-derivative-independent LMI
        certifies, seconds.
    sigma : float
        The communication delay bound, seconds.
    exact_upper : float
        The smallest period at which the exact sampled map of some :math:`\lambda` of the
        range, at the constant delay 0 or ``sigma``, stops being Schur (``inf`` if none up
        to ``period_max``): no certificate can exceed it.
    method : str
        The LMI of the certificate.
    certificate : Certificate or None
        The certificate at ``delay_bound`` (verifiable with ``verify_certificate``).
    lambda_range : (float, float)

    Examples
    --------
    >>> import numpy as np
    >>> from tvof_control.analysis import max_sampling_period
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> m = max_sampling_period(S, 0.5 * np.eye(2), (0.5, 2.0), sigma=0.1, tol=1e-3)
    >>> 0 < m.period < m.exact_upper, m.certificate.feasible
    (True, True)
    """

    period: float
    delay_bound: float
    sigma: float
    exact_upper: float
    method: str
    certificate: Certificate | None
    lambda_range: tuple[float, float]

    @property
    def ratio(self) -> float:
        """``period / exact_upper``: how much of the bracket the certificate covers."""
        return self.period / self.exact_upper if math.isfinite(self.exact_upper) else math.nan

    def summary(self) -> str:
        """A few lines: the certified period, the exact bound and what is covered."""
        lo, hi = self.lambda_range
        cert = (f"sampled links certified for every period T <= {self.period:.4g} s"
                if self.period > 0 else "no sampling period certified")
        return "\n".join([
            f"{cert} ({self.method}, rate-independent delay bound {self.delay_bound:.4g} s "
            f"minus the communication delay bound {self.sigma:.4g} s)",
            f"exact: the sampled error is unstable from T = {self.exact_upper:.4g} s for some "
            f"lambda in [{lo:.4g}, {hi:.4g}] at the constant delay 0 or {self.sigma:.4g} s",
            "covers: synchronized sampling, one common delay, no loss, arbitrary switching; "
            "not: per-link delays, loss, event triggering, quantization",
        ])

    def __repr__(self) -> str:
        return (f"SampledMargin(period={self.period:.6g}, delay_bound={self.delay_bound:.6g}, "
                f"sigma={self.sigma:.6g}, exact_upper={self.exact_upper:.6g}, "
                f"method={self.method!r})")


def sampled_spectral_radius(S: Any, K1: Any, lam: float, period: float,
                            delay: float = 0.0) -> float:
    r"""Spectral radius of the sampled observer error map of one eigenvalue, exactly.

    With sampling period T and a constant communication delay
    :math:`	au = dT + r` (:math:`0 \le r < T`), the stamp in use on
    :math:`[kT, kT + r)` is :math:`(k-d-1)T` and on :math:`[kT + r, (k+1)T)` it is
    :math:`(k-d)T`, so that with :math:`\Gamma(x) = \int_0^x e^{Su}\,du`

    .. math::

        e_{k+1} = e^{ST} e_k - ig(\Gamma(T) - \Gamma(T-r)ig)\lambda K_1 e_{k-d-1}
                  - \Gamma(T-r)\lambda K_1 e_{k-d},

    a linear recursion whose companion matrix (size :math:`q(d+2)`) is formed here; for
    :math:`	au = 0` it is :math:`\Phi(T,\lambda) = e^{ST} - \Gamma(T)\lambda K_1`. The
    exponentials come from the block matrix :math:`egin{bmatrix} S & I \ 0 & 0
    \end{bmatrix} x` (Van Loan).

    Parameters
    ----------
    S, K1 : array_like, (q, q)
    lam : float
        A Laplacian eigenvalue, >= 0.
    period : float
        The sampling period T > 0, seconds.
    delay : float
        The constant communication delay, seconds, >= 0 (at most 1000 periods).

    Returns
    -------
    float
        The spectral radius; the sampled error converges iff it is < 1.

    Examples
    --------
    >>> import numpy as np
    >>> from tvof_control.analysis.sampling import sampled_spectral_radius
    >>> round(sampled_spectral_radius([[0.0]], [[1.0]], 1.0, 0.5), 12)   # 1 - 0.5
    0.5
    >>> r = sampled_spectral_radius([[0.0]], [[1.0]], 1.0, 0.5, delay=1.0)  # e+ = e - e_k-2 / 2
    >>> round(r, 6), round(float(max(abs(np.roots([1, -1, 0, 0.5])))), 6)
    (0.940556, 0.940556)
    """
    S = finite_square(S, "S", error=ShapeError)
    K1 = finite_square(K1, "K1", S.shape[0], error=ShapeError)
    T = real_number(period, "period", error=ShapeError, positive=True)
    lam = real_number(lam, "lam", error=ShapeError, nonnegative=True)
    tau = real_number(delay, "delay", error=ShapeError, nonnegative=True)
    if tau > _MAX_DELAY_PERIODS * T:
        raise ShapeError(f"delay = {tau:g} s is more than {_MAX_DELAY_PERIODS} periods of "
                         f"{T:g} s: the exact map would have {_MAX_DELAY_PERIODS} blocks")
    return _radius(S, K1, lam, T, tau)


def _gamma(S: np.ndarray, x: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Sx}, Gamma(x) = int_0^x e^{Su} du) from one exponential."""
    q = S.shape[0]
    M = np.zeros((2 * q, 2 * q))
    M[:q, :q] = S * x
    M[:q, q:] = np.eye(q) * x
    with np.errstate(over="ignore", invalid="ignore"):
        E = sla.expm(M)
    if not np.all(np.isfinite(E)):
        raise ShapeError(f"the sampled error map overflows at the period {x:g} s "
                         "(exp(S T) is not finite in floating point): give shorter periods")
    return E[:q, :q], E[:q, q:]


def _radius(S: np.ndarray, K1: np.ndarray, lam: float, T: float, tau: float) -> float:
    q = S.shape[0]
    d = int(math.floor(tau / T + 1e-12))
    r = max(tau - d * T, 0.0)
    A, G_T = _gamma(S, T)
    G_r = _gamma(S, T - r)[1] if r > 0 else G_T
    B_old = (G_T - G_r) @ (lam * K1)          # on e_{k-d-1}
    B_new = G_r @ (lam * K1)                  # on e_{k-d}
    if d == 0 and r == 0:
        return float(np.max(np.abs(np.linalg.eigvals(A - B_new))))
    blocks = d + 2                            # e_k, e_{k-1}, ..., e_{k-d-1}
    C = np.zeros((blocks * q, blocks * q))
    C[:q, :q] = A
    C[:q, d * q:(d + 1) * q] -= B_new
    C[:q, (d + 1) * q:(d + 2) * q] -= B_old
    C[q:, :-q] = np.eye((blocks - 1) * q)
    return float(np.max(np.abs(np.linalg.eigvals(C))))


def _first_instability(S, K1, lams: np.ndarray, period_max: float,
                       delays: Sequence[float]) -> float:
    """Smallest T in (0, period_max] with a spectral radius >= 1 for some lambda and
    delay (inf: none)."""
    def worst(T: float) -> float:
        return max(_radius(S, K1, lam, T, tau) for lam in lams for tau in delays
                   if tau <= _MAX_DELAY_PERIODS * T)

    grid = np.linspace(period_max / _SCAN, period_max, _SCAN)
    prev = 0.0
    for T in grid:
        if worst(T) >= 1.0:
            lo, hi = prev, float(T)
            while hi - lo > 1e-9 * max(1.0, hi):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if worst(mid) >= 1.0 else (mid, hi)
            return hi
        prev = float(T)
    return math.inf


def max_sampling_period(S: Any, K1: Any = None, lambda_range: Sequence[float] | None = None,
                        sigma: float | None = None, *, method: str = "wirtinger",
                        order: int | None = None, tol: float = 1e-4,
                        period_max: float | None = None,
                        max_seconds: float | None = 600.0) -> SampledMargin:
    r"""The largest sampling period certified for an observer gain (input-delay approach).

    Certifies :math:`T^* = h^* - \sigma` with :math:`h^*` the largest delay bound of the
    delay-derivative-independent LMI ``method`` (valid for the sawtooth delay
    :math:`t - s(t) \in [0, \sigma + T]` of sampled links), and computes the exact
    first-instability period of the zero-delay sampled map as an upper bound (module
    docstring, :doc:`/theory/communication`).

    Parameters
    ----------
    S : array_like or Design
        The exosystem matrix, or a :class:`~tvof_control.Design` of the paper's problem
        class (then K1, the lambda range and sigma are the design's).
    K1 : array_like, optional
        The observer gain (not with a Design).
    lambda_range : (float, float), optional
        The Laplacian eigenvalue range (not with a Design).
    sigma : float, optional
        The communication delay bound, seconds, >= 0 (not with a Design).
    method : {"jensen", "wirtinger", "bessel-legendre"}
        The rate-independent LMI.
    order : int, optional
        Bessel-Legendre order.
    tol : float
        Bisection tolerance of the delay search, seconds.
    period_max : float, optional
        Longest period scanned for the exact bound (default: 20 times the certified
        delay bound, at least 1 s).
    max_seconds : float or None
        Time budget of the LMI search (see :func:`tvof_control.lmi.max_certified_delay`).

    Returns
    -------
    SampledMargin

    Raises
    ------
    ProblemClassError
        A Design of a directed or per-link delay problem (the stamps of different links
        differ: the decoupling over eigenvalues does not hold).
    ShapeError, DelayError, LMIOptionError
        Invalid matrices, delay bound or options.

    Examples
    --------
    >>> import tvof_control as tv
    >>> from tvof_control.analysis import max_sampling_period
    >>> sc = tv.examples.example1()
    >>> d = tv.design(sc.problem, K2=sc.K2, K1=sc.K1)
    >>> m = max_sampling_period(d, tol=1e-3)
    >>> round(m.period, 2), m.period < m.exact_upper
    (0.45, True)
    """
    if hasattr(S, "problem") and hasattr(S, "K1"):
        d = S
        if K1 is not None or lambda_range is not None or sigma is not None:
            raise ShapeError("give a Design alone, or S, K1, lambda_range and sigma")
        if getattr(d, "is_network", False):
            raise ProblemClassError(
                "max_sampling_period covers the paper's problem class (one common delay, "
                "undirected topologies): on a directed or per-link delay problem the links' "
                "stamps differ and the error does not decouple over the eigenvalues")
        if d.K1 is None:
            raise ShapeError("the design has no observer gain K1 (design(..., K1=...))")
        S, K1, lambda_range, sigma = d.problem.S, d.K1, d.lambda_range, d.problem.delay.sigma
    if K1 is None or lambda_range is None or sigma is None:
        raise ShapeError("give S, K1, lambda_range and sigma (or a Design)")
    S = finite_square(S, "S", error=ShapeError)
    K1 = finite_square(K1, "K1", S.shape[0], error=ShapeError)
    lo, hi = check_lambda_range(lambda_range)
    sigma, _ = check_delay_bounds(sigma, None, unknown_rate=True)
    if period_max is not None and (
            isinstance(period_max, bool) or not isinstance(period_max, (int, float))
            or not math.isfinite(period_max) or not 0 < period_max <= _MAX_PERIOD):
        raise ShapeError(f"period_max must be a number of seconds in (0, {_MAX_PERIOD:g}], "
                         f"got {period_max!r}")
    res = max_certified_delay(S, K1, (lo, hi), None, method=method, order=order, tol=tol,
                              full_output=True, max_seconds=max_seconds)
    h = float(res.sigma)
    if period_max is None:
        period_max = max(20.0 * h, 1.0)
    lams = np.unique(np.concatenate([[lo, hi], np.linspace(lo, hi, N_LAMBDA)]))
    upper = _first_instability(S, K1, lams, float(period_max), (0.0, float(sigma)))
    return SampledMargin(max(h - sigma, 0.0), h, float(sigma), upper, method,
                         res.certificate, (lo, hi))

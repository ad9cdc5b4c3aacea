"""Algorithm 1 end to end: ``design(problem, K2=..., K1=...) -> Design``.

Steps (paper, Algorithm 1; :doc:`/theory/algorithm`):

1. regulator equations (3): E_i, F_i for every follower;
2. input decomposition and formation feasibility (21);
3. compensation input (22): r_i(t) = -B_hat_i E_i (S h_i(t) - h_i'(t));
4. observer gain K1 (given, or ``K1="lmi"``: certified delay-dependent LMI);
5. K2_i with A_i + B_i K2_i Hurwitz (pole placement, LQR or given) and
   K3_i = F_i - K2_i E_i.

Beyond the paper (see :doc:`/theory/generalized`): a follower that measures only
y_i = C_i x_i gets a local observer gain G_i with A_i - G_i C_i Hurwitz (pole
placement on the dual pair, a Kalman gain, or given). On a directed or per-link
delay problem the observer error no longer decouples over real Laplacian
eigenvalues, so step 4 runs at network level: ``K1="lmi"`` synthesizes K1 with
:func:`tvof_control.network_lmi.network_observer_gain`, a given K1 is certified
with :func:`tvof_control.network_lmi.certify_network`, and the exact network
roots give the ray margin (:class:`tvof_control.network_lmi.NetworkStability`);
see :doc:`/theory/generalized`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import (
    GainError,
    LMIError,
    LMIOptionError,
    LMISizeError,
    ProblemClassError,
    ShapeError,
    TVOFWarning,
    UnusedOptionWarning,
)
from ..model.problem import TVOFProblem
from ..utils.time_limit import time_limit
from . import deferred
from . import options as _options
from .display import design_html, design_latex, design_summary
from .feasibility import (
    FeasibilityAccumulator,
    FeasibilityResult,
    drift_residuals,
    input_decomposition,
)
from .gains import (
    check_k2,
    check_observer_gain,
    k2_lqr,
    k2_place,
    k3_gain,
    observer_lqe,
    observer_place,
)
from .options import check_network_structure, network_only_message
from .regulator import RegulatorSolution, solve_regulator

if TYPE_CHECKING:  # the LMI options load with cvxpy, when an LMI is asked for
    from ..lmi.options import LMIOptions

__all__ = ["Design", "DelayReport", "NetworkCertificateWarning", "ObserverStability",
           "ObserverStabilityWarning", "design", "observer_stability"]


def _readonly(a: Any) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


class ObserverStabilityWarning(TVOFWarning):
    """A given K1 does not make the observer error converge for every admissible delay."""


class NetworkCertificateWarning(ObserverStabilityWarning):
    """A given K1 on a directed / per-link delay problem has no network-level certificate.

    The message gives the best exact margin (the ray margin theta* of
    :class:`tvof_control.network_lmi.NetworkStability`); the Design is flagged
    ``certified = False``.
    """


@dataclass(frozen=True)
class ObserverStability:
    """Exact stability of the observer error family eta' = S eta - lambda K1 eta(t - tau).

    Checked for every lambda in ``lambda_range`` (a grid of 41 values, then the
    exact crossing search of :func:`~tvof_control.spectral.observer_delay_margin`)
    and every constant delay in [0, sigma]: stable iff ``S - lambda K1`` is
    Hurwitz for all lambda and the delay margin exceeds sigma. This is the
    spectral cross-check of :doc:`/theory/observer`; it covers constant delays only (the
    LMI certificate covers time-varying ones).

    Attributes
    ----------
    stable : bool
    zero_delay_abscissa : float
        ``max_lambda max Re eig(S - lambda K1)``.
    lambda_worst : float
        Where that maximum is attained on the grid.
    margin : float
        Smallest constant delay at which a root reaches the imaginary axis
        (0 if unstable without delay, inf if never).
    lambda_at_margin : float
    sigma : float
        The declared delay bound.

    Examples
    --------
    See :func:`observer_stability`; a design holds one:

    >>> import tvof_control as tv
    >>> st = tv.examples.example1().design().observer_stability
    >>> st.stable, round(st.margin, 4), round(st.lambda_at_margin, 4), st.sigma
    (True, 0.605, 6.0, 0.06)
    """

    stable: bool
    zero_delay_abscissa: float
    lambda_worst: float
    margin: float
    lambda_at_margin: float
    sigma: float

    def summary(self) -> str:
        """One sentence: stable or not, and the exact margin against sigma."""
        if self.zero_delay_abscissa >= 0:
            return (f"K1 does NOT stabilize the observer even without delay: max Re eig(S - "
                    f"lambda K1) = {self.zero_delay_abscissa:.4g} at lambda = "
                    f"{self.lambda_worst:.6g}")
        head = (f"exact delay margin of K1 (constant delay): {self.margin:.6g} at lambda = "
                f"{self.lambda_at_margin:.6g}; declared sigma = {self.sigma:g}")
        if not np.isfinite(self.margin):
            return head + " (no delay destabilizes it)"
        if self.stable:
            return head + f" ({self.sigma / self.margin:.3f} of it)"
        return head + " -- K1 does NOT stabilize the observer for every delay in [0, sigma]"


def observer_stability(S: np.ndarray, K1: np.ndarray, lambda_range: tuple[float, float],
                       sigma: float) -> ObserverStability:
    """Exact stability of the observer error system for constant delays in [0, sigma].

    The family is ``eta' = S eta - lambda K1 eta(t - tau)`` for lambda in
    ``lambda_range`` (the spectrum of L^F over the topologies) and constant tau in
    [0, sigma]; see :class:`ObserverStability` and :doc:`/theory/observer`.

    Parameters
    ----------
    S : ndarray, shape (q, q)
        Leader dynamics.
    K1 : ndarray, shape (q, q)
        Observer gain.
    lambda_range : tuple of float
        ``(lambda_min, lambda_max)``, both > 0.
    sigma : float
        Delay bound.

    Returns
    -------
    ObserverStability

    Examples
    --------
    For ``S`` a rotation and ``K1 = I / 2`` the worst lambda is 2, where the roots
    ``s = +-i - exp(-s tau)`` cross the imaginary axis at ``s = 2i`` when
    ``exp(-2i tau) = -i``, i.e. at ``tau = pi/4``:

    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> st = observer_stability(S, 0.5 * np.eye(2), (0.5, 2.0), sigma=0.3)
    >>> st.stable, round(st.margin, 6), round(np.pi / 4, 6), st.lambda_at_margin
    (True, 0.785398, 0.785398, 2.0)
    >>> print(st.summary())
    exact delay margin of K1 (constant delay): 0.785398 at lambda = 2; declared sigma = 0.3 (0.382
    of it)
    >>> print(observer_stability(S, -0.5 * np.eye(2), (0.5, 2.0), 0.3).summary())
    K1 does NOT stabilize the observer even without delay: max Re eig(S - lambda K1) = 1 at lambda
    = 2
    """
    spec = deferred.load_spectral()
    S, K1 = np.asarray(S, float), np.asarray(K1, float)
    lo, hi = (float(v) for v in lambda_range)
    lams = np.linspace(lo, hi, 41)
    # one batched eigenvalue problem (LAPACK runs matrix by matrix: the same numbers)
    absc = np.linalg.eigvals(S[None] - lams[:, None, None] * K1[None]).real.max(axis=1)
    k = int(np.argmax(absc))
    worst, lam_w = float(absc[k]), float(lams[k])
    if worst >= 0:
        return ObserverStability(False, worst, lam_w, 0.0, lam_w, float(sigma))
    try:
        margin, lam = spec.observer_delay_margin(S, K1, (lo, hi))
    except spec.UnstableAtZeroDelayError:  # a lambda between grid points, unstable without delay
        return ObserverStability(False, 0.0, lam_w, 0.0, lam_w, float(sigma))
    return ObserverStability(bool(margin > sigma), worst, lam_w, float(margin), float(lam),
                             float(sigma))


@dataclass(frozen=True)
class DelayReport:
    """Exact delay margin of an observer gain beside the LMI-certified delay bounds.

    Attributes
    ----------
    margin : float
        Exact constant-delay margin over the lambda range.
    lambda_at_margin : float
        The lambda at which it is attained.
    certified : dict of str to float
        Largest certified sigma per LMI method (at the problem's delta).
    sigma, delta : float
        The problem's declared delay bounds.
    bracket : dict or None
        The delay bracket at the problem's delta (:mod:`tvof_control.bracket`):
        ``certified`` (the best certified sigma above and its ``method``),
        ``falsified`` (smallest sigma of a destabilizing admissible delay signal
        found; the exact margin for a constant delay), ``ratio`` (certified /
        falsified) and ``witness`` (the signal's description). The true largest
        stable delay bound lies in [certified, falsified].

    Examples
    --------
    ``Design.delay_report`` makes one (Example 1, Jensen's LMI, ``tol=1e-2``,
    ``bracket=False`` gave these numbers); the ratio is certified / exact:

    >>> rep = DelayReport(margin=0.604988, lambda_at_margin=6.0,
    ...                   certified={"jensen": 0.510459}, sigma=0.06, delta=0.01)
    >>> print(rep.summary())
    exact delay margin (constant delay): 0.604988 at lambda = 6; declared sigma = 0.06, delta = 0.01
          jensen: certified sigma 0.510459  (ratio 0.844)
    """

    margin: float
    lambda_at_margin: float
    certified: dict[str, float]
    sigma: float
    delta: float
    bracket: dict[str, Any] | None = None

    @property
    def ratios(self) -> dict[str, float]:
        """The certified/exact ratio per method: certified sigma / exact margin (higher is
        better; 1 is a lossless certificate)."""
        return {m: c / self.margin for m, c in self.certified.items()}

    def summary(self) -> str:
        """One line per method: certified sigma and its ratio to the exact margin."""
        lines = [f"exact delay margin (constant delay): {self.margin:.6g} at lambda = "
                 f"{self.lambda_at_margin:.6g}; declared sigma = {self.sigma:g}, "
                 f"delta = {self.delta:g}"]
        for m, c in self.certified.items():
            lines.append(f"  {m:>10}: certified sigma {c:.6g}  (ratio {c / self.margin:.3f})")
        b = self.bracket
        if b is not None:
            lines.append(f"  bracket at delta = {self.delta:g}: certified {b['certified']:.6g} "
                         f"({b['method']}) <= true bound <= falsified {b['falsified']:.6g}, "
                         f"ratio {b['ratio']:.3f}")
            lines.append(f"    witness: {b['witness']}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return self.summary()


@dataclass(frozen=True, eq=False)
class Design:
    """The gains of Algorithm 1 for one problem, with their diagnostics.

    Attributes
    ----------
    problem : TVOFProblem
    E, F : list of ndarray
        Regulator solutions, E_i (n_i, q), F_i (m_i, q).
    B_hat, B_tilde : list of ndarray
        Input decomposition, (m_i, n_i) and (n_i - m_i, n_i).
    K2 : list of ndarray
        State feedback, (m_i, n_i), ``A_i + B_i K2_i`` Hurwitz (paper sign: u = K2 x).
    K3 : list of ndarray
        Feedforward, ``K3_i = F_i - K2_i E_i``, (m_i, q).
    K1 : ndarray or None
        Observer gain, (q, q).
    beta : ndarray, shape (M,)
    lambda_range : tuple of float, or None
        spec(L^F) range over all topologies (None when a topology is directed).
    regulator : list of RegulatorSolution
        Residuals and uniqueness of step 1.
    feasibility : list of FeasibilityResult
        Condition (21) per follower.
    k2_method : str
        ``"place"``, ``"lqr"`` or ``"given"``.
    certificate : object or None
        The LMI certificate of K1 when it was synthesized or certified: a
        :class:`tvof_control.lmi.Certificate` (paper's case, ``K1="lmi"``) or, on a
        directed / per-link delay problem, the
        :class:`tvof_control.network_lmi.NetworkCertificate` (also when it failed,
        ``feasible=False``; see :attr:`certified`).
    G : list of (ndarray or None)
        Local observer gain of every follower, (n_i, p), with ``A_i - G_i C_i``
        Hurwitz; None for a state-feedback follower.
    G_method : tuple of (str or None)
        ``"place"``, ``"lqe"`` or ``"given"`` per follower (None: state feedback).
    observer_stability : ObserverStability or None
        The exact constant-delay check of K1 (None when K1 is not set).
    network : NetworkStability or None
        Directed / per-link delay problems with a K1: the exact network spectral
        abscissa of every topology (without delay and at tau = sigma) and the delay
        margin along the ray theta * sigmas (:attr:`network_margin`).

    Examples
    --------
    Made by :func:`design`; Example 2 of the paper with its own K1 and K2:

    >>> import tvof_control as tv
    >>> d = tv.examples.example2().design()
    >>> d
    <Design: N=4, K2 by given, K1 set, beta=[0.5, 0.5], lambda in [0.5858, 5.236]>
    >>> d.K2[0], np.sort(d.closed_loop_poles[0].real)
    (array([[-1.,  0.],
           [ 0., -2.]]), array([-2., -1.]))
    >>> np.round(d.delay_margin, 4)               # (tau*, lambda*) of the observer error
    array([0.5329, 5.2361])
    >>> [f.status for f in d.feasibility], d.output_feedback
    (['holds', 'holds', 'holds', 'holds'], (False, False, False, False))
    """

    problem: TVOFProblem
    E: list[np.ndarray]
    F: list[np.ndarray]
    B_hat: list[np.ndarray]
    B_tilde: list[np.ndarray]
    K2: list[np.ndarray]
    K3: list[np.ndarray]
    K1: np.ndarray | None
    beta: np.ndarray
    lambda_range: tuple[float, float] | None
    regulator: list[RegulatorSolution] = field(repr=False)
    feasibility: list[FeasibilityResult] = field(repr=False)
    k2_method: str = "given"
    certificate: Any = field(default=None, repr=False)
    observer_stability: ObserverStability | None = field(default=None, repr=False)
    G: list[np.ndarray | None] = field(default_factory=list, repr=False)
    G_method: tuple[str | None, ...] = field(default=(), repr=False)
    _Gr: list[np.ndarray] = field(default_factory=list, repr=False)
    network: Any = field(default=None, repr=False)

    @property
    def is_network(self) -> bool:
        """Whether K1 is analysed at network level (directed or several delay groups)."""
        return self.problem.directed or not self.problem.uniform_delay

    @property
    def certified(self) -> bool | None:
        """Whether K1 holds an LMI certificate (None: K1 given on the paper's problem class,
        where :attr:`observer_stability` is the exact check, or K1 not set)."""
        if self.certificate is None:
            return False if self.is_network and self.K1 is not None else None
        return bool(self.certificate.feasible)

    @property
    def network_margin(self) -> Any:
        """``(theta*, topology)``: the exact delay margin along the ray of the group delay
        bounds (constant delays theta * sigma_l are stable in every topology for
        theta < theta*), and the topology where it is smallest; a
        :class:`tvof_control.lmi.network.NetworkMargin`, whose ``seconds`` is the margin
        ``theta* sigma_l`` in seconds of every delay group.

        Raises
        ------
        GainError
            Not a directed / per-link delay design with a K1 (use :attr:`delay_margin`).
        """
        if self.network is None:
            raise GainError("network_margin is for directed or per-link delay designs with a "
                            "K1; use delay_margin on the paper's problem class")
        return self.network.margin

    @property
    def output_feedback(self) -> tuple[bool, ...]:
        """Per follower: whether it uses output feedback with a local observer."""
        G = self.G or [None] * self.problem.N
        return tuple(g is not None for g in G)

    @property
    def estimation_poles(self) -> list[np.ndarray | None]:
        """Eigenvalues of ``A_i - G_i C_i`` per follower (None for state feedback)."""
        G = self.G or [None] * self.problem.N
        return [None if g is None else np.linalg.eigvals(d.A - g @ d.C)
                for d, g in zip(self.problem.follower_data, G, strict=True)]

    def r(self, t: Any) -> list[np.ndarray]:
        """Compensation inputs (22) at time(s) t: ``r_i = -B_hat_i E_i (S h_i - h_i')``.

        Parameters
        ----------
        t : float or array_like, shape (T,)

        Returns
        -------
        list of ndarray
            One array per follower: shape (m_i,) for scalar t, (T, m_i) for a 1-D
            array of T times.
        """
        t = np.asarray(t, dtype=float)
        fm = self.problem.formation
        h, hd = fm.h(t), fm.hdot(t)
        drift = h @ self.problem.S.T - hd          # (..., N, q)
        return [drift[..., i, :] @ G.T for i, G in enumerate(self._Gr)]

    @property
    def delay_margin(self) -> tuple[float, float]:
        """Exact constant-delay margin of the observer error system and where it occurs.

        ``(tau_star, lambda_star)``: the smallest constant delay at which a
        characteristic root of ``eta' = S eta - lambda K1 eta(t - tau)`` reaches
        the imaginary axis, minimized over lambda in :attr:`lambda_range`
        (``(inf, nan)`` if no delay destabilizes it, ``(0, lambda)`` if the
        observer is unstable even without delay). See :attr:`observer_stability`.

        Raises
        ------
        ProblemClassError
            A directed or per-link delay design (use :attr:`network_margin`).
        GainError
            K1 is not set.
        """
        if self.network is not None:
            raise ProblemClassError(
                "delay_margin is the scalar-lambda margin of the paper's problem class; on a "
                "directed or per-link delay problem use network_margin (the ray margin theta* "
                "of the exact network roots, and theta* sigma_l in seconds per delay group)")
        if self.observer_stability is None:
            raise GainError("K1 is not set; the delay margin needs an observer gain")
        st = self.observer_stability
        return st.margin, st.lambda_at_margin

    def certified_delay(self, method: str = "wirtinger", *, tol: float = 1e-3,
                        order: int | None = None, switching: str = "arbitrary") -> float:
        """Largest sigma for which ``method``'s LMI certifies K1 at the problem's delta.

        The bisection is capped at the exact delay margin, which a sound LMI
        cannot exceed. ``order`` is the Bessel-Legendre order of
        ``method="bessel-legendre"``. See :func:`tvof_control.lmi.max_certified_delay`.

        Parameters
        ----------
        method : str, default "wirtinger"
            An LMI method of :mod:`tvof_control.lmi` (``"jensen"``, ``"wirtinger"``,
            ``"bessel-legendre"``, ``"paper"``).
        tol : float, default 1e-3
            Absolute tolerance of the bisection in sigma.
        order : int, optional
            Bessel-Legendre order N.
        switching : {"arbitrary", "dwell"}, default "arbitrary"
            ``"dwell"``: the dwell-time functional for the problem's topologies and
            dwell time (:func:`tvof_control.lmi.dwell.max_certified_delay_dwell`),
            valid for the switching the problem has rather than any switching.

        Returns
        -------
        float
            The certified sigma (0.0 when not even a tiny sigma is certified).

        Raises
        ------
        GainError
            K1 is not set.
        LMIOptionError
            ``tol`` not a finite number > 0 (e.g. NaN, 0 or negative), unknown
            method or order.
        """
        if self.K1 is None:
            raise GainError("K1 is not set; nothing to certify")
        if self.is_network:
            raise GainError("certified_delay bisects the eigenvalue-range LMI of the paper's "
                            "problem class; on a directed or per-link delay problem use "
                            "tvof_control.network_lmi.certify_network (design.certificate "
                            "holds the network certificate)")
        lmi = deferred.load_lmi()
        tol = lmi.core.check_tol(tol)
        margin = self.delay_margin[0]
        cap = margin if np.isfinite(margin) and margin > 0 else None
        extra: dict[str, Any] = {}
        if switching == "dwell":
            extra = {"switching": "dwell", "dwell": self.problem.switching.dwell_time,
                     "laplacians": [G.L_F for G in self.problem.topologies]}
        elif switching != "arbitrary":
            raise LMIOptionError(f"unknown switching={switching!r}; choose 'arbitrary' or "
                                 "'dwell'")
        return float(lmi.max_certified_delay(self.problem.S, self.K1, self.lambda_range,
                                             self.problem.delay.delta, method=method,
                                             order=order, tol=tol, sigma_max=cap, **extra))

    def delay_report(self, methods: Sequence[str] = ("jensen", "wirtinger"), *,
                     tol: float = 1e-3, bracket: bool = True) -> DelayReport:
        """The exact delay margin of K1 beside the sigma each LMI method certifies.

        The certified/exact ratio of a method (``DelayReport.ratios``) is certified
        sigma / exact margin, higher is better: 1 is a lossless certificate, and a ratio
        above 1 would mean an unsound LMI.
        With ``bracket=True`` the report also holds the delay bracket at the
        problem's delta (:func:`tvof_control.bracket.delay_bracket`): the best of
        the certified values above against the smallest destabilizing admissible
        delay signal found (no extra LMI is solved; the falsification search
        takes seconds). ``methods`` may name ``"bessel-legendre:N"`` for order N.

        Parameters
        ----------
        methods : sequence of str, default ("jensen", "wirtinger")
        tol : float, default 1e-3
            Tolerance of each bisection.
        bracket : bool, default True
            Also search for a destabilizing admissible delay signal.

        Returns
        -------
        DelayReport

        Raises
        ------
        GainError
            K1 is not set.
        LMIOptionError
            A bad ``tol``, an unknown method or order.
        """
        check_tol = deferred.load_lmi().core.check_tol
        if self.is_network:
            raise GainError("delay_report compares the eigenvalue-range LMIs of the paper's "
                            "problem class; on a directed or per-link delay problem see "
                            "design.certificate and design.network")
        tol = check_tol(tol)
        margin, lam = self.delay_margin
        cert = {}
        for m in methods:
            name, _, order = str(m).partition(":")
            cert[m] = self.certified_delay(name, tol=tol, order=int(order) if order else None)
        brk = None
        if bracket and cert and np.isfinite(margin) and margin > 0:
            delay_bracket = deferred.load_bracket().delay_bracket
            best = max(cert, key=lambda k: cert[k])
            # a quick search (two families, no reduced heights, no bang-bang refinement);
            # delay_bracket() does more
            b = delay_bracket(self.problem.S, self.K1, self.lambda_range,
                              self.problem.delay.delta, certified=cert[best], tol=tol,
                              families=("triangle", "trapezoid"), amplitudes=(1.0,),
                              refine=False)
            brk = {"certified": b.certified, "method": best, "falsified": b.falsified,
                   "ratio": b.ratio, "witness": b.witness.description if b.witness else "",
                   "seconds": b.seconds}
        return DelayReport(margin=margin, lambda_at_margin=lam, certified=cert,
                           sigma=self.problem.delay.sigma, delta=self.problem.delay.delta,
                           bracket=brk)

    @property
    def closed_loop_poles(self) -> list[np.ndarray]:
        """Eigenvalues of ``A_i + B_i K2_i`` per follower."""
        return [np.linalg.eigvals(d.A + d.B @ K2)
                for d, K2 in zip(self.problem.follower_data, self.K2, strict=True)]

    def summary(self) -> str:
        """A readable account of every step of Algorithm 1
        (:func:`~tvof_control.synthesis.display.design_summary`)."""
        return design_summary(self)

    def __repr__(self) -> str:
        k1 = "set" if self.K1 is not None else "not set"
        lam = ("directed" if self.lambda_range is None else
               f"lambda in [{self.lambda_range[0]:.4g}, {self.lambda_range[1]:.4g}]")
        of = [i for i, b in enumerate(self.output_feedback) if b]
        obs = f", output feedback for {len(of)} follower(s)" if of else ""
        return (f"<Design: N={self.problem.N}, K2 by {self.k2_method}, K1 {k1}{obs}, beta="
                f"{np.round(self.beta, 4).tolist()}, {lam}>")

    def __str__(self) -> str:
        return self.summary()

    def _repr_html_(self) -> str:
        """Notebook view: K1, per follower group E, F, K2, K3 (G), margins (capped size)."""
        return design_html(self)

    def _repr_latex_(self) -> str:
        """LaTeX view of :meth:`_repr_html_`."""
        return design_latex(self)


def _fingerprint(a: Any) -> tuple[Any, ...]:
    """Exact identity of an array-like option for memoization (None stays None)."""
    if a is None:
        return (None,)
    arr = np.asarray(a)
    return (arr.shape, arr.dtype.str, np.ascontiguousarray(arr).tobytes())


class _Fingerprints:
    """:func:`_fingerprint`, computed once per read-only array object.

    Followers of one type share their read-only matrices (the problem and the per-type
    memo hand out the same arrays), so N = 10,000 followers of three types cost a few
    fingerprints, not 10^5. The cache lives for one design() call, during which nothing
    changes a read-only array; it holds the arrays, so their ids are not reused
    meanwhile. Anything else is fingerprinted each time.
    """

    def __init__(self) -> None:
        self._seen: dict[int, tuple[np.ndarray, tuple[Any, ...]]] = {}

    def __call__(self, a: Any) -> tuple[Any, ...]:
        if not isinstance(a, np.ndarray) or a.flags.writeable:
            return _fingerprint(a)
        hit = self._seen.get(id(a))
        if hit is None or hit[0] is not a:
            hit = self._seen[id(a)] = (a, _fingerprint(a))
        return hit[1]


# Numbers per formation call (h and h' over a chunk of times): see _feasibility.
# Cache-sized (1 MB per array): the chunk's h, h' and products stay in L2 and the
# allocator reuses their memory; 8 MB chunks cost fresh pages and cache misses
# (N = 10,000 followers, 2001 samples: 1.02 -> 0.65 s).
_FEAS_CHUNK = 2**17


def _feasibility(pr: TVOFProblem, regs: list[RegulatorSolution],
                 decomp: list[tuple[np.ndarray, np.ndarray]],
                 times: np.ndarray) -> list[FeasibilityResult]:
    """Condition (21) for every follower, grouped by (E, B_tilde), in chunks of time.

    The formation is evaluated on at most ~2^17 numbers at a time (at least one
    sample), so memory does not grow with N x T and a chunk stays in cache; each chunk
    is worked through one (E, B_tilde) group at a time (the group's S h - h' gathered:
    the same products on the same rows whatever the chunking, so the residuals do not
    depend on it).
    """
    N, q, ST = pr.N, pr.q, np.asarray(pr.S, float).T
    groups = _groups_of(regs, decomp)
    idx = [np.asarray(v, dtype=np.intp) for v in groups]
    order = np.concatenate(idx)
    bounds = np.cumsum([0] + [v.size for v in idx])
    acc = FeasibilityAccumulator(N, (float(times[0]), float(times[-1])), followers=order,
                                 labels=[pr.follower_data[i].label for i in order])
    chunk = max(1, _FEAS_CHUNK // (N * q))      # samples per formation call
    res = np.empty((chunk, N))
    drift = np.empty((chunk, N))
    for a in range(0, times.size, chunk):
        tc = times[a:a + chunk]
        c = tc.size
        # S h - h' is shared by every follower: once per chunk, then one gather per group
        Dh = (np.asarray(pr.formation.h(tc), float) @ ST
              - np.asarray(pr.formation.hdot(tc), float))
        for g, ig in enumerate(idx):
            i0 = int(ig[0])
            blk = slice(bounds[g], bounds[g + 1])
            res[:c, blk], drift[:c, blk] = drift_residuals(
                regs[i0].E, decomp[i0][1], np.take(Dh, ig, axis=1))
        acc.add(tc, res[:c], drift[:c])
    out = acc.results(stacklevel=4)  # warnings at design()'s caller
    back = [None] * N
    for k, r in zip(order.tolist(), out, strict=True):
        back[k] = r
    return back


def _groups_of(regs: list[RegulatorSolution],
               decomp: list[tuple[np.ndarray, np.ndarray]]) -> list[list[int]]:
    """Followers with equal (E, B_tilde), in order of first appearance.

    Followers of one type share the very same arrays (design() memoizes per type), so
    the exact comparison of the bytes runs once per distinct pair of arrays, not once
    per follower.
    """
    by_id: dict[tuple[int, int], tuple[Any, ...]] = {}
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, (reg, (_, Bt)) in enumerate(zip(regs, decomp, strict=True)):
        ident = (id(reg.E), id(Bt))
        key = by_id.get(ident)
        if key is None:
            key = by_id[ident] = (_fingerprint(reg.E), _fingerprint(Bt))
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def design(problem: TVOFProblem, K2: str | Sequence[Any] | np.ndarray = "place", *,
           poles: Sequence[Any] | None = None, Q: Any = None, R: Any = None,
           K1: Any = None, lmi_options: LMIOptions | Mapping[str, Any] | None = None,
           feasibility_window: tuple[float, float] | None = None,
           G: Any = None, observer_poles: Sequence[Any] | None = None, QN: Any = None,
           RN: Any = None) -> Design:
    """Run Algorithm 1 on ``problem``.

    Parameters
    ----------
    problem : TVOFProblem
    K2 : {"place", "lqr"} or list of array_like
        How to choose the state feedback (paper sign, ``u_i = K2_i x_i + ...``):
        ``"place"`` with ``poles`` (``K2_i = -ct.place(A_i, B_i, poles_i)``),
        ``"lqr"`` with ``Q``, ``R`` (``K2_i = -ct.lqr(A_i, B_i, Q_i, R_i)[0]``),
        or the matrices themselves (one per follower; a single matrix is used
        for every follower when the sizes fit). Each is checked Hurwitz.
    poles : list of complex, or list of such lists
        One list for all followers (each must then have n_i = len(poles)) or
        one list per follower. Required with ``K2="place"``.
    Q, R : array_like or list of array_like, optional
        LQR weights with ``K2="lqr"``, one for all followers or one per
        follower (default I): Q (n_i, n_i) symmetric positive semidefinite, R
        (m_i, m_i) symmetric positive definite.
    K1 : array_like, shape (q, q), or "lmi", optional
        The observer gain: a given matrix, or ``"lmi"`` to synthesize a
        certified gain for the problem's lambda range, sigma and delta (see
        :func:`tvof_control.lmi.observer_gain`; ``lmi_options`` are
        passed on). None leaves K1 unset. On a directed problem or one with
        several delay groups (per-link delays) the decoupling over real
        Laplacian eigenvalues does not hold (see :doc:`/theory/generalized`):
        ``"lmi"`` then synthesizes K1 with the network LMI
        (:func:`tvof_control.network_lmi.network_observer_gain`, one
        Lyapunov-Krasovskii functional for the stacked error, one delay term per
        group, every topology) and a given K1 is certified at network level
        (:func:`tvof_control.network_lmi.certify_network`, Jensen then
        Wirtinger). Either way :attr:`Design.network` holds the exact network
        roots and the ray margin. A given K1 without a network certificate is
        kept, with a :class:`NetworkCertificateWarning` giving the best exact
        margin and ``Design.certified`` False.
    feasibility_window : (float, float), optional
        Window ``(t_start, t_end)``, ``0 <= t_start < t_end``, on which
        condition (21) is checked; default [0, T] with T the last switching
        time plus the dwell time (at least 10 s).
    lmi_options : LMIOptions or dict, optional
        A :class:`tvof_control.lmi.LMIOptions` or a dict of its fields (checked before
        any work), used with ``K1="lmi"``: the options of
        :func:`tvof_control.lmi.observer_gain`, or on a directed / per-link delay
        problem those of :func:`tvof_control.network_lmi.network_observer_gain`
        (``method`` ``"jensen"`` or ``"wirtinger"``, ``gain_bound``, ``eps_grid``,
        ``solver``, ``structure`` of the Lyapunov-Krasovskii matrices, ``merge_groups``),
        and ``max_seconds`` / ``progress`` for the whole step (a time limit and progress
        reports, :func:`tvof_control.lmi.time_limit`).
    G : None, "place", "lqe", array_like (n_i, p), or list of these, optional
        Output feedback: follower i measures only ``y_i = C_i x_i`` and runs
        the local observer ``xhat_i' = A_i xhat_i + B_i u_i + G_i (y_i - C_i
        xhat_i)``, with ``u_i = K2_i xhat_i + K3_i (zeta_i + h_i) + r_i``.
        None: state feedback (the paper's case); ``"place"``: ``G_i =
        place(A_i^T, C_i^T, observer_poles_i)^T``; ``"lqe"``: the steady-state
        Kalman gain for noise covariances ``QN``, ``RN``; a matrix: given (one
        for all followers when the sizes fit). A list of N entries mixes them
        per follower. Every G_i is checked: ``A_i - G_i C_i`` Hurwitz.
    observer_poles : list of complex, or list of such lists (None allowed)
        Poles of ``A_i - G_i C_i`` for the followers with ``G="place"``: one
        list for all, or one per follower. Required with ``"place"``.
    QN, RN : array_like or list of array_like, optional
        Process (n_i x n_i, symmetric positive semidefinite) and measurement
        (p x p, symmetric positive definite) noise covariances for ``G="lqe"``,
        one for all or one per follower (default I).

    Returns
    -------
    Design

    Raises
    ------
    RegulatorError
        Step 1 fails; names the follower and the eigenvalue of S.
    FormationInfeasibleError
        Condition (21) fails; names the follower and the residual.
    GainError, ShapeError
        An invalid option, found before any step runs and named with the
        follower where it is per follower: a wrong type (``K2=5.0`` or None,
        pole strings, ``Q`` a string), complex or non-finite entries (refused,
        never cast), ragged rows, a wrong shape or number of entries, ``Q`` or
        ``QN`` not symmetric positive semidefinite or ``R`` or ``RN`` not
        symmetric positive definite (with the smallest eigenvalue), a
        ``feasibility_window`` that is not a pair ``0 <= t_start < t_end``;
        and gains that are not stabilizing.
    AgentError
        ``G="place"`` for a follower with (C_i, A_i) not observable, or
        ``G="lqe"`` with (C_i, A_i) not detectable (names the follower).
    LMIError
        ``lmi_options`` not a mapping or with a key that is not an option of
        :func:`tvof_control.lmi.observer_gain`; on a directed / per-link delay
        problem (``LMIOptionError``) a key, a ``method`` or a ``structure`` the
        network LMI does not have (e.g. ``method="paper"``, ``order``), naming what
        to use.
    LMIInfeasibleError
        ``K1="lmi"`` and no certificate can be found (on a directed / per-link
        delay problem the message names the topologies at fault and the best
        exact margin theta* of the best candidate; the exception carries
        ``best_K1`` and ``exact_margin``).

    Warns
    -----
    UnusedOptionWarning
        Once per call, naming every option that is valid but has no effect:
        ``poles`` unless ``K2="place"``, ``Q``/``R`` unless ``K2="lqr"``,
        ``lmi_options`` unless ``K1="lmi"``, ``observer_poles`` without a
        ``"place"`` follower, ``QN``/``RN`` without an ``"lqe"`` follower (or
        per-follower entries for followers that do not use them).
    NetworkCertificateWarning
        A given K1 on a directed / per-link delay problem has no network-level
        certificate (names the best exact margin theta*).
    ObserverStabilityWarning
        A given K1 that the exact roots show unstable at some admissible constant
        delay (paper's case).

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> d = tv.design(sc.problem, K2=sc.K2, G=[None, "place", None, "lqe"],
    ...               observer_poles=[-4.0, -5.0, -6.0])
    >>> d.output_feedback
    (False, True, False, True)
    >>> f1 = d.problem.follower_data[1]
    >>> np.round(np.sort(np.linalg.eigvals(f1.A - d.G[1] @ f1.C).real), 8)
    array([-6., -5., -4.])
    """
    pr, opt, network, net_opts = _checked(problem, K2, poles, Q, R, K1, lmi_options,
                                          feasibility_window, G, observer_poles, QN, RN)
    if opt.unused:
        warnings.warn("; ".join(opt.unused), UnusedOptionWarning, stacklevel=2)
    once = _Once()
    regs, decomp = _regulators(pr, once)                         # steps 1-2
    feas = _feasibility(pr, regs, decomp, _window_times(pr, opt))  # step 3, condition (21)
    K2s, K3s = _state_feedback(pr, opt, regs, once)              # step 5
    Gs = _observer_gains(pr, opt, once)                          # local observers
    with time_limit(opt.lmi_options.get("max_seconds"),                # step 4
                    progress=opt.lmi_options.get("progress"),
                    stage="design(): the observer gain K1 (step 4)"):
        if network and opt.K1 is not None:
            K1m, certificate, net_stability = _network_K1(pr, opt.K1, net_opts)
        else:
            (K1m, certificate), net_stability = _observer_K1(pr, opt), None
    stability = _stability(pr, K1m, certificate, network)
    return _assemble(pr, opt, regs, decomp, once, feas, K2s, K3s, Gs, K1m, certificate,
                     stability, net_stability)


# ------------------------------------------------------------- design(), step by step


def _checked(problem, K2, poles, Q, R, K1, lmi_options, feasibility_window, G,
             observer_poles, QN, RN) -> tuple[TVOFProblem, _options.Options, bool, dict]:
    """Every option is checked before any work is done (types, shapes, definiteness)."""
    if not isinstance(problem, TVOFProblem):
        raise ShapeError(f"design() needs a TVOFProblem, got {type(problem).__name__}")
    pr = problem
    opt = _options.validate(pr, K2, poles, Q, R, K1, lmi_options, feasibility_window, G,
                            observer_poles, QN, RN)
    network = pr.directed or not pr.uniform_delay
    net_opts = _network_lmi_options(opt) if network and opt.K1 is not None else {}
    if not network and isinstance(opt.K1, str):
        only = [k for k in opt.lmi_options if k in _options.NETWORK_ONLY_LMI_OPTIONS]
        if only:
            raise LMIOptionError(network_only_message(only))
    return pr, opt, network, net_opts


class _Once:
    """Followers of one type (same A, B, C) share every per-type result: large swarms are
    drawn from few types, and place/lqr/regulator dominate design time otherwise."""

    def __init__(self) -> None:
        self.memo: dict[tuple[Any, ...], Any] = {}
        self.by_id: dict[tuple[Any, ...], tuple[tuple[Any, ...], Any]] = {}
        self.fingerprint = _Fingerprints()

    def __call__(self, tag: str, arrays: Sequence[Any], fn: Any) -> Any:
        # the very same argument objects as an earlier call: its result (nothing changes
        # an argument during one design() call; the entry holds them, so ids stay theirs)
        ik = (tag, *map(id, arrays))
        hit = self.by_id.get(ik)
        if hit is not None and all(a is b for a, b in zip(hit[0], arrays, strict=True)):
            return hit[1]
        key = (tag, *(self.fingerprint(a) for a in arrays))
        if key not in self.memo:
            self.memo[key] = fn()
        self.by_id[ik] = (tuple(arrays), self.memo[key])
        return self.memo[key]


def _regulators(pr: TVOFProblem, once: _Once) -> tuple[list[Any], list[Any]]:
    """Step 1: regulator equations; step 2: input decompositions."""
    S, U = pr.S, pr.U
    fdata = pr.follower_data
    regs = [once("reg", (d.A, d.B, d.C), lambda d=d: solve_regulator(
        d.A, d.B, d.C, S, U, who=d.label, full_output=True)) for d in fdata]
    decomp = [once("dec", (d.B,), lambda d=d: input_decomposition(d.B)) for d in fdata]
    return regs, decomp


def _window_times(pr: TVOFProblem, opt: _options.Options) -> np.ndarray:
    """The times at which condition (21) is checked."""
    window = opt.window
    if window is None:
        sw = pr.switching
        dwell = sw.dwell_time if np.isfinite(sw.dwell_time) else 10.0
        window = (0.0, max(10.0, float(sw.switch_times[-1]) + dwell))
    return np.linspace(window[0], window[1], 2001)


def _state_feedback(pr: TVOFProblem, opt: _options.Options, regs: list[Any],
                    once: _Once) -> tuple[list[Any], list[Any]]:
    """Step 5: K2 (place, lqr or given) and K3."""
    fdata = pr.follower_data
    method = opt.k2_method
    if method == "place":
        K2s = [once("place", (d.A, d.B, pl), lambda d=d, pl=pl: k2_place(d.A, d.B, pl,
                                                                          who=d.label))
               for d, pl in zip(fdata, opt.poles, strict=True)]
    elif method == "lqr":
        K2s = [once("lqr", (d.A, d.B, Qi, Ri),
                    lambda d=d, Qi=Qi, Ri=Ri: k2_lqr(d.A, d.B, Qi, Ri, who=d.label))
               for d, Qi, Ri in zip(fdata, opt.Q, opt.R, strict=True)]
    else:
        K2s = [once("given", (d.A, d.B, Ki), lambda d=d, Ki=Ki: check_k2(d.A, d.B, Ki,
                                                                           who=d.label))
               for d, Ki in zip(fdata, opt.K2, strict=True)]
    K3s = [once("K3", (reg.F, Ki, reg.E), lambda reg=reg, Ki=Ki: k3_gain(reg.F, Ki, reg.E))
           for reg, Ki in zip(regs, K2s, strict=True)]
    return K2s, K3s


def _observer_K1(pr: TVOFProblem, opt: _options.Options) -> tuple[Any, Any]:
    """Step 4 on the paper's problem class: (K1, certificate or None)."""
    if opt.K1 is None:
        return None, None
    if isinstance(opt.K1, str):
        lmi = deferred.load_lmi()  # cvxpy is imported only when an LMI is asked for
        options = {k: v for k, v in opt.lmi_options.items() if k not in _RUN_OPTIONS}
        given = [k for k in ("laplacians", "dwell") if k in options]
        if given:
            raise LMIOptionError(f"lmi_options {', '.join(map(repr, given))}: design() "
                                 "certifies the problem's own topologies and dwell time; "
                                 "leave them out (lmi_options={'switching': 'dwell'})")
        if options.get("switching") == "dwell":  # the problem's topologies and dwell time
            options.update(laplacians=[G.L_F for G in pr.topologies],
                           dwell=pr.switching.dwell_time)
        K1m, certificate = lmi.observer_gain(pr.S, pr.lambda_range, pr.delay.sigma,
                                             pr.delay.delta, **options)
        return _readonly(K1m), certificate
    return _readonly(opt.K1), None


def _stability(pr: TVOFProblem, K1m: Any, certificate: Any, network: bool) -> Any:
    """The exact spectral cross-check of K1 (paper's case): a certified K1 that fails it is a
    soundness bug; a given one warns at design()'s caller."""
    if K1m is None or network:
        return None
    stability = observer_stability(pr.S, K1m, pr.lambda_range, pr.delay.sigma)
    if not stability.stable:
        if certificate is not None:
            raise LMIError(
                "the LMI-certified K1 fails the exact spectral cross-check (" +
                stability.summary() + "); this is a soundness bug, please report it")
        warnings.warn("the given K1: " + stability.summary() + "; the observer error "
                      "(and with it the tracking error) will not converge",
                      ObserverStabilityWarning, stacklevel=3)
    return stability


def _assemble(pr, opt, regs, decomp, once, feas, K2s, K3s, Gs, K1m, certificate, stability,
              net_stability) -> Design:
    """The Design, with the compensation gains G_i = -B_hat_i E_i (step 3)."""
    Gr = [once("Gr", (Bh, reg.E), lambda Bh=Bh, reg=reg: _readonly(-Bh @ reg.E))
          for (Bh, _), reg in zip(decomp, regs, strict=True)]
    return Design(
        problem=pr,
        E=[reg.E for reg in regs],
        F=[reg.F for reg in regs],
        B_hat=[_readonly(b) for b, _ in decomp],
        B_tilde=[_readonly(b) for _, b in decomp],
        K2=K2s,
        K3=K3s,
        K1=K1m,
        beta=pr.beta,
        lambda_range=None if pr.directed else pr.lambda_range,
        regulator=regs,
        feasibility=feas,
        k2_method=opt.k2_method,
        certificate=certificate,
        observer_stability=stability,
        G=Gs,
        G_method=opt.G_method,
        _Gr=Gr,
        network=net_stability,
    )


#: lmi_options that the network LMI understands (see network_observer_gain)
_NETWORK_LMI_OPTIONS = ("method", "gain_bound", "eps_grid", "solver", "structure",
                        "max_memory", "merge_groups", "max_seconds", "progress")
#: lmi_options of the whole step 4 (utils.time_limit), not keywords of an LMI function;
#: max_seconds also goes to the network LMI (the time budget of merge_groups="auto")
_RUN_OPTIONS = ("max_seconds", "progress")
_NETWORK_METHODS = ("jensen", "wirtinger")


def _network_lmi_options(opt: _options.Options) -> dict[str, Any]:
    """Check ``lmi_options`` against the network LMI before any work (LMIOptionError)."""
    if not isinstance(opt.K1, str):
        return {}
    out = dict(opt.lmi_options)
    bad = [k for k in out if k not in _NETWORK_LMI_OPTIONS]
    if bad:
        raise LMIOptionError(
            f"lmi_options {', '.join(map(repr, bad))}: not available on a directed or per-link "
            "delay problem, where K1 is synthesized by the network LMI "
            "(tvof_control.network_lmi.network_observer_gain); its options are "
            f"{', '.join(_NETWORK_LMI_OPTIONS)}")
    method = out.get("method", "jensen")
    if method not in _NETWORK_METHODS:
        raise LMIOptionError(
            f"lmi_options method={method!r} is not available on a directed or per-link delay "
            f"problem: the network LMI has the methods {_NETWORK_METHODS} "
            "(the paper's and the Bessel-Legendre LMIs rely on the decoupling over real "
            "Laplacian eigenvalues, which does not hold there; see docs/theory/generalized)")
    if "structure" in out:
        out["structure"] = check_network_structure(out["structure"])
    return {k: v for k, v in out.items() if k != "progress"}


def _network_K1(pr: TVOFProblem, K1: Any, net_opts: dict[str, Any]) -> tuple[Any, Any, Any]:
    """Step 4 at network level: (K1, NetworkCertificate or None, NetworkStability)."""
    from threadpoolctl import threadpool_limits

    nl = deferred.load_lmi()  # the network LMI and roots (tvof_control.lmi.network)
    with threadpool_limits(1, user_api="blas"):  # small dense blocks: threads only contend
        return _network_K1_run(nl, pr, K1, net_opts)


def _network_K1_run(nl: Any, pr: TVOFProblem, K1: Any,
                    net_opts: dict[str, Any]) -> tuple[Any, Any, Any]:
    nd = nl.network_data(pr)
    args = (nd.topologies_groups, nd.sigmas, nd.deltas)

    def stability(K: Any) -> Any:
        return nl.network_stability(pr.S, K, nd.topologies_groups, nd.sigmas, labels=nd.labels)

    if isinstance(K1, str):  # "lmi": LMIInfeasibleError (with the best exact margin) propagates
        opts = {"merge_groups": "auto", **net_opts}  # merged when the exact one is too large
        method = opts.pop("method", "jensen")
        K1m, cert = nl.network_observer_gain(pr.S, *args, method, topology_labels=nd.labels,
                                             **opts)
        K1m = _readonly(K1m)
        stab = stability(K1m)
        if not stab.stable:
            raise LMIError("the network-certified K1 fails the exact spectral cross-check ("
                           + stab.summary() + "); this is a soundness bug, please report it")
        return K1m, cert, stab
    K1m = _readonly(K1)
    stab = stability(K1m)
    cert = None
    too_large = None
    if stab.stable:  # else an exact root at constant delays in the box: no sound certificate
        for method in _NETWORK_METHODS:  # the cheaper inequality first
            try:
                cert = nl.certify_network(
                    pr.S, K1m, *args, method, topology_labels=nd.labels,
                    max_memory=net_opts.get("max_memory"),
                    merge_groups=net_opts.get("merge_groups", "auto"),
                    **({"max_seconds": net_opts["max_seconds"]} if "max_seconds" in net_opts
                       else {}))
            except LMISizeError as exc:  # refused before allocating: the exact verdict stands
                too_large = str(exc)
                break
            if cert.feasible:
                return K1m, cert, stab
    theta, where = stab.margin
    if theta <= 0:
        verdict = f"K1 does not stabilize topology {where} even without delay"
    else:
        verdict = ("the exact roots show constant delays theta * sigma are stable in every "
                   f"topology only for theta < theta* = {theta:.6g} (smallest in {where})")
    tried = ("jensen and wirtinger LMIs infeasible: worst relative margin "
             f"{cert.worst_margin:.3g}" if cert is not None else
             "no LMI solved: an exact root at constant delays inside the delay box rules a "
             "certificate out")
    if too_large is not None:
        tried = f"no LMI solved: {too_large}"
    warnings.warn(
        f"the given K1 has no network-level LMI certificate for this directed / per-link delay "
        f"problem ({tried}); best exact margin: {verdict}. The Design is flagged "
        f"certified=False; K1=\"lmi\" synthesizes a certified gain",
        NetworkCertificateWarning, stacklevel=4)
    return K1m, cert, stab


def _observer_gains(pr: TVOFProblem, opt: _options.Options,
                    once: Any) -> list[np.ndarray | None]:
    """The local observer gain of every follower (None: state feedback)."""
    out: list[np.ndarray | None] = []
    for i, (d, m) in enumerate(zip(pr.follower_data, opt.G_method, strict=True)):
        who = f"{d.label}, observer gain G"
        if m is None:
            out.append(None)
        elif m == "place":
            pl = opt.observer_poles[i]
            out.append(once("Gplace", (d.A, d.C, pl), lambda d=d, pl=pl, who=who: observer_place(
                d.A, d.C, pl, who=who)))
        elif m == "lqe":
            QNi, RNi = opt.QN[i], opt.RN[i]
            out.append(once("Glqe", (d.A, d.C, QNi, RNi),
                            lambda d=d, QNi=QNi, RNi=RNi, who=who: observer_lqe(
                                d.A, d.C, QNi, RNi, who=who)))
        else:
            e = opt.G[i]
            out.append(once("Ggiven", (d.A, d.C, e), lambda d=d, e=e, who=who: check_observer_gain(
                d.A, d.C, e, who=who)))
    return out

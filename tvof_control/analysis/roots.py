r"""Characteristic roots for the figures, as result objects: computed here, drawn by plotting.

:func:`observer_roots` gives the rightmost roots of the decoupled observer error systems
:math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau)` for a set of Laplacian eigenvalues
(the paper's class) as a :class:`CharacteristicRoots`; :func:`network_roots` gives the
rightmost roots of the stacked network observer error of a directed or per-link delay
problem, one set per topology, as a :class:`TopologyRoots`.
:func:`tvof_control.plotting.plot_characteristic_roots` and
:func:`tvof_control.plotting.plot_network_roots` draw them and compute nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DelayError, GainError, ShapeError
from ..lmi import network_data, network_stability
from ..model.naming import problem_of
from ..spectral import group_characteristic_roots, observer_error_roots
from ..utils.validate import real_number

__all__ = ["CharacteristicRoots", "TopologyRoots", "observer_roots", "network_roots"]


@dataclass(frozen=True, eq=False)
class CharacteristicRoots:
    r"""Rightmost roots of :math:`\det(sI - S + \lambda K_1 e^{-s\tau}) = 0` per lambda.

    Made by :func:`observer_roots`.

    Attributes
    ----------
    lambdas : ndarray, shape (L,)
        The Laplacian eigenvalues.
    roots : tuple of ndarray of complex
        Per lambda, the rightmost roots (sorted by real part, descending).
    tau : float
        The constant delay.
    q : int
        Order of the leader (the q rightmost roots of each lambda are the dominant ones).

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> r = observer_roots(sc.problem.S, sc.K1, [0.697, 6.0], 0.06)
    >>> r, r.abscissa.round(3)
    (<CharacteristicRoots: 2 lambdas, tau = 0.06, abscissa -0.191>, array([-0.191, -0.751]))
    """

    lambdas: np.ndarray
    roots: tuple[np.ndarray, ...]
    tau: float
    q: int

    @property
    def abscissa(self) -> np.ndarray:
        """Per lambda, the rightmost real part (``-inf`` where no root was found)."""
        return np.array([float(r.real.max()) if r.size else -np.inf for r in self.roots])

    def __repr__(self) -> str:
        worst = float(self.abscissa.max()) if self.lambdas.size else -np.inf
        return (f"<CharacteristicRoots: {self.lambdas.size} lambdas, tau = {self.tau:g}, "
                f"abscissa {worst:.3g}>")

    def plot(self, ax: Any = None, *, zoom: bool = True) -> Any:
        """Draw these roots (:func:`tvof_control.plotting.plot_characteristic_roots`)."""
        # python-control style convenience: plotting sits above analysis, so the
        # method imports it at call time (matplotlib loads only when a figure is drawn)
        from ..plotting.roots import plot_characteristic_roots

        return plot_characteristic_roots(self, ax, zoom=zoom)


def observer_roots(S: Any, K1: Any, lambda_values: Any, tau: float, *,
                   n_roots: int = 12) -> CharacteristicRoots:
    r"""Rightmost characteristic roots of the observer error systems, one set per lambda.

    The observer error (the paper's (10)) decouples over the eigenvalues lambda of
    :math:`L^F` (:doc:`/theory/observer`); with a constant delay each piece
    :math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau)` has the roots of
    :math:`\det(sI - S + \lambda K_1 e^{-s\tau}) = 0`
    (:func:`tvof_control.spectral.observer_error_roots`: collocation + Newton on the exact
    characteristic equation). All of them in the open left half-plane for every lambda of
    the topologies means the observers converge at that delay.

    Parameters
    ----------
    S, K1 : array_like, shape (q, q)
        Leader matrix and observer gain.
    lambda_values : array_like, shape (L,)
        Laplacian eigenvalues (real, finite).
    tau : float
        Constant delay, finite and >= 0.
    n_roots : int, default 12
        Rightmost roots kept per lambda (a positive integer).

    Returns
    -------
    CharacteristicRoots

    Raises
    ------
    ShapeError
        ``lambda_values`` empty, complex or not finite; ``S`` not square.
    DelayError
        ``tau`` negative, not finite or not a real number.
    GainError
        ``n_roots`` not a positive integer.

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> r = observer_roots(S, 0.5 * np.eye(2), [0.5, 2.0], 0.5, n_roots=4)
    >>> [x.size for x in r.roots], bool(r.abscissa.max() < 0)
    ([4, 4], True)
    """
    lams = np.atleast_1d(np.asarray(lambda_values))
    if lams.size == 0 or np.iscomplexobj(lams) or not np.issubdtype(lams.dtype, np.number):
        raise ShapeError("lambda_values must be a non-empty array of real Laplacian "
                         f"eigenvalues, got {lambda_values!r}")
    lams = lams.astype(float).ravel()
    if not np.all(np.isfinite(lams)):
        raise ShapeError(f"lambda_values must be finite, got {lams.tolist()}")
    says = "tau must be a finite real delay >= 0, got {value!r}"
    tau = real_number(tau, "tau", error=DelayError, nonnegative=True,
                      messages=dict.fromkeys(("type", "finite", "nonnegative"), says))
    if isinstance(n_roots, (bool, np.bool_)) or not isinstance(n_roots, (int, np.integer)) \
            or n_roots < 1:
        raise GainError(f"n_roots must be a positive integer, got {n_roots!r}")
    shape = np.shape(S)
    if len(shape) != 2 or shape[0] != shape[1]:
        raise ShapeError(f"S must be a square matrix, got shape {shape}")
    roots = tuple(np.asarray(observer_error_roots(S, K1, float(lam), float(tau)))[:n_roots]
                  for lam in lams)
    return CharacteristicRoots(lams, roots, float(tau), int(shape[0]))


@dataclass(frozen=True, eq=False)
class TopologyRoots:
    r"""Rightmost roots of the network observer error, one set per topology.

    Made by :func:`network_roots`.

    Attributes
    ----------
    labels : tuple of str
        Topology names (``"topology p"``, 1-based, for an unnamed one).
    sigmas : ndarray, shape (G,)
        The constant delay of every delay group.
    roots, residuals : tuple of ndarray
        Per topology, the rightmost roots and their relative residuals
        (:class:`tvof_control.spectral.NetworkRoots`).
    theta_star : float
        The ray margin :math:`\theta^*` (NaN unless asked for with ``margin=True``).
    margin_topology : int or None
        0-based index of the topology attaining it.
    margin_roots : ndarray of complex
        The roots of that topology at the constant delays :math:`\theta^*\sigma_l`
        (empty when :math:`\theta^*` is 0, infinite or not asked for).
    margin : bool
        Whether the roots at the margin were asked for.

    Examples
    --------
    >>> import tvof_control as tv
    >>> r = network_roots(tv.examples.directed_example().design(), margin=True)
    >>> r
    <TopologyRoots: ring, reverse ring; abscissa -0.1741; theta* 6.0396>
    """

    labels: tuple[str, ...]
    sigmas: np.ndarray
    roots: tuple[np.ndarray, ...]
    residuals: tuple[np.ndarray, ...]
    theta_star: float
    margin_topology: int | None
    margin_roots: np.ndarray
    margin: bool

    @property
    def abscissa(self) -> np.ndarray:
        """Per topology, the rightmost real part (``-inf`` where no root was found)."""
        return np.array([float(r.real.max()) if r.size else -np.inf for r in self.roots])

    def __repr__(self) -> str:
        theta = f"; theta* {self.theta_star:.5g}" if self.margin else ""
        return (f"<TopologyRoots: {', '.join(self.labels)}; abscissa "
                f"{float(self.abscissa.max()):.4g}{theta}>")

    def plot(self, ax: Any = None, *, zoom: bool = True) -> Any:
        """Draw these roots (:func:`tvof_control.plotting.plot_network_roots`)."""
        # python-control style convenience: plotting sits above analysis, so the
        # method imports it at call time (matplotlib loads only when a figure is drawn)
        from ..plotting.roots import plot_network_roots

        return plot_network_roots(self, ax, zoom=zoom)


def _network_inputs(design_or_problem: Any, K1: Any) -> tuple[Any, np.ndarray, Any]:
    """(problem, K1, design or None) of :func:`network_roots`, checked."""
    try:
        problem = problem_of(design_or_problem)
    except TypeError:
        raise GainError("network_roots: design_or_problem must be a Design, a Scenario or a "
                        f"TVOFProblem, got {type(design_or_problem).__name__}") from None
    # a Design (its network_margin property raises on the paper's class: test the type)
    design = design_or_problem if hasattr(type(design_or_problem), "network_margin") else None
    if not (problem.directed or not problem.uniform_delay):
        raise GainError(
            "network_roots computes the network roots of directed or per-link delay "
            "problems; this problem is undirected with one delay on every link (the paper's "
            "class), whose roots split over the Laplacian eigenvalues: use "
            "observer_roots(S, K1, lambda_values, tau) and plot_characteristic_roots")
    if K1 is None:
        K1 = getattr(design_or_problem, "K1", None)
    if K1 is None:
        raise GainError("network_roots needs an observer gain: K1 is not set (pass K1=, "
                        "or a Design or Scenario with a K1)")
    q = problem.q
    K1 = np.asarray(K1)
    if K1.shape != (q, q):
        raise GainError(f"K1 must have shape ({q}, {q}) (q x q), got {K1.shape}")
    if design is not None and K1 is not design.K1 and not np.array_equal(K1, design.K1):
        design = None                  # design.network is the analysis of another K1
    return problem, K1, design


def _group_delays(sigmas: Any, bounds: np.ndarray) -> np.ndarray:
    """The constant delay of every group: ``sigmas`` (a float for all), default the bounds."""
    G = bounds.size
    if sigmas is None:
        return bounds.copy()
    taus = np.atleast_1d(np.asarray(sigmas))
    if np.iscomplexobj(taus) or not np.issubdtype(taus.dtype, np.number):
        raise DelayError(f"sigmas must be real delays, got {sigmas!r}")
    taus = taus.astype(float).ravel()
    if taus.size == 1:
        taus = np.full(G, taus[0])
    if taus.size != G:
        raise ShapeError(f"sigmas must hold one constant delay per delay group ({G}), "
                         f"got {taus.size}")
    if not np.all(np.isfinite(taus) & (taus >= 0)):
        raise DelayError(f"sigmas must be finite delays >= 0, got {taus.tolist()}")
    return taus


def network_roots(design_or_problem: Any, sigmas: Any = None, *, K1: Any = None,
                  n_roots: int | None = None, margin: bool = False) -> TopologyRoots:
    r"""Rightmost exact roots of the network observer error, one set per topology.

    For a directed graph or per-link delays the observer error does not decouple over
    real Laplacian eigenvalues (:doc:`/theory/generalized`); with constant group delays
    :math:`\tau_l` its characteristic equation in topology :math:`p` is

    .. math::

        \det\Bigl(sI - I_N\otimes S + \sum_l (L_{l,p}\otimes K_1)\,e^{-s\tau_l}\Bigr) = 0,

    whose rightmost roots :func:`tvof_control.spectral.group_characteristic_roots` computes
    (multi-delay collocation + Newton, every root with its residual). With
    ``margin=True`` also the roots at the exact ray margin, the constant delays
    :math:`\theta^*\sigma_l` (:attr:`Design.network_margin
    <tvof_control.synthesis.Design.network_margin>`), of the topology attaining it.

    Parameters
    ----------
    design_or_problem : Design, Scenario or TVOFProblem
        A directed or per-link delay problem (``Design.is_network``). K1 is taken from
        the Design or Scenario unless ``K1`` is given.
    sigmas : float or array_like, shape (G,), optional
        Constant delay of every delay group (``problem.delay_groups`` order); a float is
        used for every group. Default: the groups' bounds :math:`\sigma_l`.
    K1 : array_like, shape (q, q), optional
        Observer gain (required with a bare problem).
    n_roots : int, optional
        Rightmost roots per topology (default ``max(N q, 4)``).
    margin : bool, default False
        Also compute the roots at :math:`\theta^*\sigma` (:math:`\theta^*` taken from
        ``design.network`` when the Design's K1 is used, else computed by
        :func:`tvof_control.lmi.network_stability`); none when :math:`\theta^*` is 0
        (unstable without delay) or infinite (no crossing).

    Returns
    -------
    TopologyRoots

    Raises
    ------
    GainError
        A paper-class problem (undirected, one delay: use :func:`observer_roots`), or no
        K1 / a K1 of the wrong shape.
    ShapeError
        ``sigmas`` does not hold one delay per group.
    DelayError
        A negative, complex or non-finite delay.

    Examples
    --------
    >>> import tvof_control as tv
    >>> r = network_roots(tv.examples.directed_example().design(), margin=True)
    >>> r.labels, r.abscissa.round(4), round(r.theta_star, 4)
    (('ring', 'reverse ring'), array([-0.3627, -0.1741]), 6.0396)
    >>> bool(abs(r.margin_roots[0].real) < 1e-6)
    True
    """
    if not isinstance(margin, (bool, np.bool_)):
        raise GainError(f"margin must be True or False, got {margin!r}")
    problem, K1, design = _network_inputs(design_or_problem, K1)
    nd = network_data(problem)
    taus = _group_delays(sigmas, nd.sigmas)
    names = tuple(t.name or f"topology {p + 1}" for p, t in enumerate(problem.topologies))
    found = [group_characteristic_roots(problem.S, K1, nd.topologies_groups[p], taus,
                                        n_roots=n_roots) for p in range(len(names))]
    theta, where, at_margin = np.nan, None, np.zeros(0, dtype=complex)
    if margin:
        if design is not None and design.network is not None:
            theta, label = design.network.margin
            where = list(design.network.labels).index(label)
        else:
            st = network_stability(problem.S, K1, nd.topologies_groups, nd.sigmas,
                                   labels=nd.labels)
            theta, label = st.margin
            where = list(nd.labels).index(label)
        if np.isfinite(theta) and theta > 0:
            at_margin = group_characteristic_roots(
                problem.S, K1, nd.topologies_groups[where], theta * nd.sigmas,
                n_roots=n_roots).roots
    return TopologyRoots(names, taus, tuple(r.roots for r in found),
                         tuple(r.residuals for r in found), float(theta), where, at_margin,
                         bool(margin))

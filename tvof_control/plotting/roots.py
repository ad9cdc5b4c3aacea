"""Figures of characteristic roots: the observer error systems and the network.

They draw the root sets :mod:`tvof_control.analysis.roots` computes
(:class:`~tvof_control.analysis.CharacteristicRoots`,
:class:`~tvof_control.analysis.TopologyRoots`) and compute nothing.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..errors import PlotError
from ._common import (
    TVOFPlot,
    _new_axes,
)
from .topology import PlotWarning

__all__ = ["plot_characteristic_roots", "plot_network_roots", "NETWORK_MARKERS"]


def _root_set(obj: Any, fields: tuple[str, ...], func: str, cls: str, how: str) -> None:
    """Refuse anything but the result object ``cls`` (duck-typed: it has ``fields``)."""
    if not all(hasattr(obj, f) for f in fields):
        raise PlotError(
            f"{func} draws a {cls} result (tvof_control.analysis.{cls}), got "
            f"{type(obj).__name__}; compute it with {how} and pass it, or call its .plot()")


def _no_legacy(func: str, args: tuple[Any, ...], kwargs: dict[str, Any], maker: str) -> None:
    """Refuse the arguments of the old computing call form, naming where they go now."""
    if args or kwargs:
        what = ", ".join([f"{len(args)} more positional"] * bool(args) + sorted(kwargs))
        raise PlotError(f"{func} takes the roots, ax and zoom only, got {what}: the roots "
                        f"are computed (with n_roots, sigmas, K1, margin, ...) by "
                        f"tvof_control.analysis.{maker}")


def _check_zoom(zoom: Any) -> None:
    if not isinstance(zoom, (bool, np.bool_)):
        raise PlotError(f"zoom must be True or False, got {zoom!r}")


def _zoom_to(ax: Any, dom: np.ndarray) -> None:
    """Limit the view to the roots ``dom`` and the imaginary axis."""
    left, right = float(dom.real.min()), float(dom.real.max())
    span = max(right - left, abs(left), 1e-3)
    ax.set_xlim(left - 0.15 * span, max(0.0, right) + 0.25 * span)
    high = max(float(np.abs(dom.imag).max()), 0.2 * span)
    ax.set_ylim(-1.2 * high, 1.2 * high)


# ----------------------------------------------------------------------------- spectra
def plot_characteristic_roots(roots: Any, ax: Any = None, *legacy: Any, zoom: bool = True,
                              **legacy_kw: Any) -> TVOFPlot:
    r"""Rightmost characteristic roots of ``eta' = S eta - lambda K1 eta(t - tau)``.

    Draws a :class:`~tvof_control.analysis.CharacteristicRoots`
    (:func:`tvof_control.analysis.observer_roots`): the roots of
    :math:`\det(sI - S + \lambda K_1 e^{-s\tau}) = 0` per Laplacian eigenvalue lambda.
    The observer error (the paper's (10)) decouples over the eigenvalues lambda of
    :math:`L^F` (proof of Theorem 1; :doc:`/theory/observer`); all roots in the open left
    half-plane for every lambda of the topologies means the observers converge for that
    delay. One colour per lambda (viridis, from small to large lambda); the imaginary
    axis is drawn as a vertical line.

    Parameters
    ----------
    roots : CharacteristicRoots
        The roots to draw (the computing call form ``(S, K1, lambda_values, tau)`` of
        earlier versions is refused with the call to use instead).
    ax : matplotlib Axes, optional
    zoom : bool, default True
        Limit the view to the dominant roots (the q rightmost of every lambda)
        and the imaginary axis; the other roots are drawn but may lie outside.

    Returns
    -------
    TVOFPlot
        ``artists["roots"]``: one PathCollection per lambda;
        ``artists["imaginary_axis"]``; ``data["roots"]``: list of root arrays,
        ``data["abscissa"]``: rightmost real part per lambda, ``data["lambda"]``.

    Raises
    ------
    PlotError
        ``roots`` is not a CharacteristicRoots, ``ax`` is not a matplotlib Axes, or
        ``zoom`` is not a bool.

    Examples
    --------
    Example 1's observer gain at the paper's delay bound, at the smallest and the
    largest Laplacian eigenvalue:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> sc = tv.examples.example1()
    >>> r = tv.analysis.observer_roots(sc.problem.S, sc.K1, [0.697, 6.0], 0.06)
    >>> out = plot_characteristic_roots(r)
    >>> out, out.data["abscissa"].round(3), [r.size for r in out.data["roots"]]
    (<TVOFPlot axes 1x1; roots: 2, imaginary_axis: 1>, array([-0.191, -0.751]), [12, 12])
    """
    _root_set(roots, ("lambdas", "roots", "tau", "q"), "plot_characteristic_roots",
              "CharacteristicRoots", "tvof_control.analysis.observer_roots(S, K1, "
              "lambda_values, tau)")
    _no_legacy("plot_characteristic_roots", legacy, legacy_kw, "observer_roots")
    _check_zoom(zoom)
    import matplotlib as mpl

    lams, tau, roots_all = roots.lambdas, roots.tau, list(roots.roots)
    ax = _axes_or_new(ax)
    cmap = mpl.colormaps["viridis"]
    art: dict[str, list[Any]] = {"roots": [], "imaginary_axis": []}
    for n, (lam, r) in enumerate(zip(lams, roots_all, strict=True)):
        col = cmap(n / max(len(lams) - 1, 1) * 0.9)
        art["roots"].append(ax.scatter(r.real, r.imag, s=22, color=col, marker="x",
                                       label=fr"$\lambda$={lam:.3g}"))
    art["imaginary_axis"].append(ax.axvline(0.0, color="k", lw=1.0))
    ax.axhline(0.0, color="0.6", lw=0.6)
    dom = (np.concatenate([r[:roots.q] for r in roots_all]) if roots_all
           else np.zeros(0))
    if zoom and dom.size:
        left = float(dom.real.min())
        span = max(abs(left), abs(float(dom.real.max())), 1e-3)
        ax.set_xlim(left - 0.15 * span, max(0.0, float(dom.real.max())) + 0.25 * span)
        top = max(float(np.abs(dom.imag).max()), 0.2 * span)
        ax.set_ylim(-1.2 * top, 1.2 * top)
    ax.set_xlabel(r"Re $s$")
    ax.set_ylabel(r"Im $s$")
    ax.set_title(fr"rightmost roots, $\tau$ = {tau:g} s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="best")
    return TVOFPlot(ax.figure, ax, art, {"lambda": lams, "roots": roots_all,
                                         "abscissa": roots.abscissa})


def _axes_or_new(ax: Any) -> Any:
    """``ax`` (a matplotlib Axes, checked) or a new 6 x 4.2 in axes."""
    if ax is None:
        return _new_axes(figsize=(6.0, 4.2))
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise PlotError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


#: Markers of the topologies in :func:`plot_network_roots` (cycled).
NETWORK_MARKERS = ("o", "x", "s", "^", "D", "v", "P", "*")


def plot_network_roots(roots: Any, ax: Any = None, *legacy: Any, zoom: bool = True,
                       **legacy_kw: Any) -> TVOFPlot:
    r"""Rightmost exact roots of the network observer error, one marker per topology.

    Draws a :class:`~tvof_control.analysis.TopologyRoots`
    (:func:`tvof_control.analysis.network_roots`): for a directed graph or per-link
    delays, the rightmost roots of

    .. math::

        \det\Bigl(sI - I_N\otimes S + \sum_l (L_{l,p}\otimes K_1)\,e^{-s\tau_l}\Bigr) = 0

    in every topology :math:`p` (:doc:`/theory/generalized`). All of them in the open
    left half-plane, in every topology, means the observers converge at these constant
    delays. The imaginary axis is the black vertical line; the spectral abscissa (largest
    real part over the topologies) is the dotted line, annotated. When the roots at the
    exact ray margin :math:`\theta^*\sigma_l` were computed (``margin=True``) they are
    added as open circles for the topology attaining it: a root pair sits on the
    imaginary axis there.

    Parameters
    ----------
    roots : TopologyRoots
        The roots to draw (the computing call form ``(design_or_problem, sigmas, ...)``
        of earlier versions is refused with the call to use instead).
    ax : matplotlib Axes, optional
    zoom : bool, default True
        Limit the view to the roots drawn and the imaginary axis.

    Returns
    -------
    TVOFPlot
        ``artists["roots"]``: one PathCollection per topology; ``artists["margin_roots"]``
        (empty unless the margin roots were computed); ``artists["imaginary_axis"]``;
        ``artists["abscissa"]`` (the dotted line and its annotation). ``data``:
        ``"labels"`` (topology names, 1-based for unnamed ones, as
        :func:`plot_topologies`), ``"sigmas"``, ``"roots"`` and ``"residuals"`` (one array
        per topology), ``"abscissa"`` (per topology), ``"theta_star"``,
        ``"margin_topology"`` (0-based index or None) and ``"margin_roots"``.

    Warns
    -----
    PlotWarning
        The margin roots were asked for but :math:`\theta^*` is 0 (unstable without
        delay) or infinite (no crossing): none are drawn.

    Raises
    ------
    PlotError
        ``roots`` is not a TopologyRoots, ``ax`` is not a matplotlib Axes, or ``zoom`` is
        not a bool.

    Examples
    --------
    The bundled directed example (two directed rings, two delay groups) at the delay
    bounds, with the roots at the ray margin:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> d = tv.examples.directed_example().design()
    >>> out = plot_network_roots(tv.analysis.network_roots(d, margin=True))
    >>> out
    <TVOFPlot axes 1x1; roots: 2, margin_roots: 1, imaginary_axis: 1, abscissa: 2>
    >>> out.data["labels"], out.data["abscissa"].round(4), round(out.data["theta_star"], 4)
    (('ring', 'reverse ring'), array([-0.3627, -0.1741]), 6.0396)
    """
    _root_set(roots, ("labels", "sigmas", "roots", "residuals", "theta_star",
                      "margin_topology", "margin_roots", "margin"), "plot_network_roots",
              "TopologyRoots", "tvof_control.analysis.network_roots(design, margin=True)")
    _no_legacy("plot_network_roots", legacy, legacy_kw, "network_roots")
    _check_zoom(zoom)
    import matplotlib as mpl

    names, taus, where, theta = roots.labels, roots.sigmas, roots.margin_topology, \
        roots.theta_star
    ax = _axes_or_new(ax)
    art: dict[str, list[Any]] = {"roots": [], "margin_roots": [], "imaginary_axis": [],
                                 "abscissa": []}
    colors = [mpl.colormaps["tab10"](p % 10) for p in range(len(names))]
    absc_arr = roots.abscissa
    for p, name in enumerate(names):
        r = roots.roots[p]
        marker = NETWORK_MARKERS[p % len(NETWORK_MARKERS)]
        art["roots"].append(ax.scatter(r.real, r.imag, s=26, marker=marker,
                                       color=colors[p], label=fr"{name}: $\alpha$ = "
                                       f"{absc_arr[p]:.4g}"))
    at_margin = roots.margin_roots
    if at_margin.size:
        art["margin_roots"].append(ax.scatter(
            at_margin.real, at_margin.imag, s=70, facecolors="none",
            edgecolors=colors[where], linewidths=1.2,
            label=fr"{names[where]} at $\theta^*\sigma$, $\theta^*$ = {theta:.4g}"))
    elif roots.margin:
        warnings.warn(f"plot_network_roots: the ray margin is theta* = {theta:g} "
                      f"({names[where]}): "
                      + ("unstable without delay" if theta == 0 else "no crossing")
                      + ", so no roots at the margin are drawn", PlotWarning, stacklevel=2)
    art["imaginary_axis"].append(ax.axvline(0.0, color="k", lw=1.0))
    ax.axhline(0.0, color="0.6", lw=0.6)
    drawn = np.concatenate(list(roots.roots) + [at_margin])
    if drawn.size:
        worst = int(np.argmax(absc_arr))
        alpha = float(absc_arr[worst])
        art["abscissa"].append(ax.axvline(alpha, color=colors[worst], lw=0.9, ls=":"))
        art["abscissa"].append(ax.annotate(
            fr"$\alpha$ = {alpha:.4g} ({names[worst]})", xy=(alpha, 0.0),
            xycoords=ax.get_xaxis_transform(), xytext=(-4, 4), textcoords="offset points",
            ha="right", va="bottom", fontsize=8, color=colors[worst]))
        if zoom:
            _zoom_to(ax, drawn)
    ax.set_xlabel(r"Re $s$")
    ax.set_ylabel(r"Im $s$")
    delays = ", ".join(f"{t:g}" for t in taus)
    ax.set_title(fr"rightmost network roots, $\tau_l$ = ({delays}) s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return TVOFPlot(ax.figure, ax, art, {
        "labels": names, "sigmas": taus, "roots": list(roots.roots),
        "residuals": list(roots.residuals), "abscissa": absc_arr,
        "theta_star": float(theta), "margin_topology": where, "margin_roots": at_margin})

"""The delay-study figure: certified delay bounds per LMI method against the exact margin.

It draws a :class:`~tvof_control.analysis.DelayStudy` (computed by
:func:`tvof_control.analysis.delay_study`) and computes nothing.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import PlotDeprecationWarning, PlotError
from ..utils.validate import real_number
from ._common import (
    LEADER_COLOR,
    TVOFPlot,
    _new_axes,
)

__all__ = ["plot_delay_study", "DELAY_STUDY_SIZE", "BRACKET_TOL"]

#: The keys a delay study (a DelayStudy or a dict of its keys) must hold to be drawn.
STUDY_KEYS = ("certified", "margin", "lambda_at_margin", "deltas")


#: Size of the delay-study figure (inches): the legend sits below the axes.
DELAY_STUDY_SIZE = (6.4, 4.8)
#: Relative resolution of the falsified end in the delay-study figure's bracket search.
BRACKET_TOL = 1e-2


def _witness_label(witness: Any, margin: float) -> str:
    """The legend's name of a falsifying witness (a DelayWitness or its description)."""
    if witness is None or witness == "":
        return "no destabilizing signal found"
    if isinstance(witness, str):
        return witness
    if witness.kind == "constant" and np.isfinite(margin) and \
            abs(witness.tau_high - margin) <= 1e-6 * max(1.0, margin):
        text = "constant delay at the exact margin"
    else:
        text = witness.label
    if witness.lam is not None:
        text += fr", $\lambda$ = {witness.lam:.3g}"
    return text


def _study_of(study: Any, legacy: tuple[Any, ...], results: Any, bracket: Any,
              ax: Any) -> tuple[Mapping[str, Any], Any]:
    """(the study to draw, ax) of :func:`plot_delay_study`, from either call form."""
    if isinstance(study, Mapping) and len(legacy) <= 1 and results is None:
        res = study                          # plot_delay_study(study) or (study, ax)
        if legacy:
            if ax is not None:
                raise PlotError("plot_delay_study: ax given twice (positionally and as ax=)")
            ax = legacy[0]
    elif results is not None:
        # the call form of earlier versions, plot_delay_study(S, K1, lambda_range, ...,
        # results=...): S, K1 and lambda_range were used only to compute
        if len(legacy) > 5:
            raise PlotError(f"plot_delay_study takes at most 6 positional arguments in its "
                            f"old form (S, K1, lambda_range, deltas, methods, ax), got "
                            f"{1 + len(legacy)}")
        if len(legacy) == 5:
            ax = legacy[4] if ax is None else ax
        res = results
        why = ("plot_delay_study(S, K1, lambda_range, ..., results=study) is deprecated: "
               "pass the study, plot_delay_study(study) or study.plot()")
        if not isinstance(res, Mapping) or res.get("bracket") is None and bracket is not None:
            why += ("; the figure no longer searches the delay bracket: add it with "
                    "tvof_control.analysis.delays.with_bracket(results, S, K1, lambda_range)")
        warnings.warn(why, PlotDeprecationWarning, stacklevel=3)
    else:
        raise PlotError(
            "plot_delay_study draws a delay study (a tvof_control.analysis.DelayStudy or a "
            f"dict with the keys {', '.join(STUDY_KEYS)}), got {type(study).__name__}; "
            "compute it with tvof_control.analysis.delay_study(S, K1, lambda_range, deltas, "
            "methods) and pass it, or call its .plot()")
    if not isinstance(res, Mapping) or any(k not in res for k in STUDY_KEYS):
        have = sorted(res) if isinstance(res, Mapping) else type(res).__name__
        raise PlotError(f"plot_delay_study: the study must hold the keys "
                        f"{', '.join(STUDY_KEYS)}, got {have}")
    if ax is not None:
        from matplotlib.axes import Axes

        if not isinstance(ax, Axes):
            raise PlotError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return res, ax


def plot_delay_study(study: Any = None, *legacy: Any, ax: Any = None,
                     sigma: float | None = None, results: Any = None, deltas: Any = None,
                     methods: Any = None, tol: Any = None,
                     bracket: Any = "quick") -> TVOFPlot:
    r"""The design study: certified delay bounds, the delay bracket and the exact margin.

    Draws a delay study (:func:`tvof_control.analysis.delay_study`). For each ``delta``
    (bound on :math:`|\dot\tau|`), one bar per LMI method from 0 to the largest sigma
    for which it certifies ``K1``, and above them the **bracket** (when the study holds
    one): a hatched bar from the best certified sigma to the smallest sigma of an
    admissible delay signal found to destabilize the observer error systems
    (:func:`tvof_control.bracket.bracket_study`). The true largest stable delay bound
    lies inside the hatched bar; the legend names, per delta, the bracket, its ratio
    certified / falsified and the destabilizing signal (the witness). The exact
    constant-delay margin of :math:`\dot\eta = S\eta - \lambda K_1\eta(t-\tau)` over
    the lambda range is a horizontal line: a sound LMI stays below it, and a varying
    delay can only lower the truth. The legend's title says which falsification search
    was run (``"quick"``: triangle and trapezoidal waves only, so the falsified end may
    lie above the truth by more than for ``"full"``).

    Parameters
    ----------
    study : DelayStudy or dict
        The study (a :class:`~tvof_control.analysis.DelayStudy`, or a dict with its keys
        ``"certified"``, ``"margin"``, ``"lambda_at_margin"``, ``"deltas"`` and optionally
        ``"bracket"``).
    ax : matplotlib Axes, optional
    sigma : float, optional
        The delay bound the design needs, drawn as a dotted line.
    results, deltas, methods, tol, bracket
        The call form of earlier versions, ``plot_delay_study(S, K1, lambda_range,
        results=study)``, still draws ``results`` with a
        :class:`~tvof_control.errors.PlotDeprecationWarning` (``deltas``, ``methods``,
        ``tol`` and ``bracket`` have no effect: the figure computes nothing); without
        ``results`` it is refused.

    Returns
    -------
    TVOFPlot
        ``artists["bars"]``: one BarContainer per method; ``"bar_labels"``: their
        values, written inside the bars (the bracket starts at the top of the best
        one); ``"bracket"``: one
        BarContainer (one hatched bar per delta, from certified to falsified);
        ``"margin"``: the horizontal Line2D; ``"sigma"``; ``data``: the study, with
        ``data["bracket"]``.

    Raises
    ------
    PlotError
        ``study`` is not a delay study (the old computing call form included), a key is
        missing, ``ax`` is not a matplotlib Axes or ``sigma`` is not a finite number.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> res = {"certified": {"jensen": np.array([0.59]), "wirtinger": np.array([0.7])},
    ...        "margin": 0.785398, "lambda_at_margin": 2.0, "deltas": np.array([0.0])}
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]]); K1 = 0.5 * np.eye(2)
    >>> from tvof_control.analysis.delays import with_bracket
    >>> out = plot_delay_study(with_bracket(res, S, K1, (0.5, 2.0)), sigma=0.3)
    >>> (bar,) = out["bracket"][0]                # from 0.7 (wirtinger) to the exact margin
    >>> round(float(bar.get_y()), 4), round(float(bar.get_y() + bar.get_height()), 4)
    (0.7, 0.7854)
    >>> for text in out.legend.get_texts():
    ...     print(text.get_text())
    exact constant-delay margin 0.785 s
    required $\sigma$ = 0.3
    jensen LMI
    wirtinger LMI
    δ = 0: [0.7, 0.785], ratio 0.891; constant delay at the exact margin, $\lambda$ = 2
    """
    found, ax = _study_of(study, legacy, results, bracket, ax)
    if sigma is not None:
        says = "sigma must be a finite delay bound or None, got {value!r}"
        sigma = real_number(sigma, "sigma", error=PlotError,
                            messages={"type": says, "finite": says})
    res = dict(found)
    ds = np.atleast_1d(np.asarray(res["deltas"], dtype=float))
    meths = list(res["certified"])
    brk = res.get("bracket")
    ax = ax if ax is not None else _new_axes(figsize=DELAY_STUDY_SIZE)
    x = np.arange(ds.size)
    width = 0.8 / max(len(meths), 1)
    art: dict[str, list[Any]] = {"bars": [], "bar_labels": [], "bracket": [], "margin": [],
                                 "sigma": []}
    for n, m in enumerate(meths):
        vals = np.asarray(res["certified"][m], dtype=float)
        bc = ax.bar(x + (n - (len(meths) - 1) / 2) * width, vals, width * 0.95,
                    label=f"{m} LMI", color=f"C{n}")
        # the value inside its bar: above it sits the bracket, which starts at the best one
        art["bar_labels"] += ax.bar_label(bc, fmt="%.3f", fontsize=7, label_type="center",
                                          color="white", fontweight="bold")
        art["bars"].append(bc)
    tops = [np.max(v) for v in res["certified"].values()]
    margin = float(res["margin"])
    if brk is not None:
        lo = np.asarray(brk["certified"], dtype=float)
        hi = np.asarray(brk["falsified"], dtype=float)
        shown = np.where(np.isfinite(hi), hi, lo)
        exact = float(brk.get("exact_margin", margin))
        bc = ax.bar(x, shown - lo, 0.8, bottom=lo, fill=False, hatch="////",
                    edgecolor=LEADER_COLOR, lw=1.0)
        art["bracket"].append(bc)
        for k, patch in enumerate(bc.patches):
            wit = brk.get("witnesses", brk.get("witness"))[k]
            label = (f"δ = {ds[k]:g}: [{lo[k]:.3g}, {hi[k]:.3g}], ratio "
                     f"{brk['ratio'][k]:.3f}; {_witness_label(wit, exact)}")
            patch.set_label(label)
        tops += [float(v) for v in hi if np.isfinite(v)]
    art["margin"].append(ax.axhline(margin, color="k", lw=1.4,
                                    label=f"exact constant-delay margin {margin:.3f} s"))
    if sigma is not None:
        art["sigma"].append(ax.axhline(sigma, color="0.4", lw=1.0, ls=":",
                                       label=fr"required $\sigma$ = {sigma:g}"))
    ax.set_xticks(x, [f"{d:g}" for d in ds])
    ax.set_xlabel(r"$\delta$ (bound on $|\dot\tau|$)")
    ax.set_ylabel(r"delay bound $\sigma$ (s)")
    ax.set_ylim(0, 1.15 * max(margin if np.isfinite(margin) else 0.0, *tops, 1e-3))
    handles, labels = ax.get_legend_handles_labels()
    order = ([k for k, h in enumerate(handles) if h not in art["bracket"][0].patches]
             if art["bracket"] else list(range(len(handles))))
    order += [k for k in range(len(handles)) if k not in order]
    title = None
    if brk is not None:
        how = {"quick": "the quick search: triangle and trapezoidal waves only",
               "full": "the full search"}.get(brk.get("search", ""), "a search")
        title = ("hatched: certified (LMI) $\\leq$ true delay bound $\\leq$ falsified\n"
                 f"(the smallest destabilizing delay signal found by {how})")
    ax.legend([handles[k] for k in order], [labels[k] for k in order], fontsize=7,
              title=title, title_fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16),
              ncol=1, frameon=False, alignment="left")
    ax.grid(True, axis="y", alpha=0.3)
    return TVOFPlot(ax.figure, ax, art, res)

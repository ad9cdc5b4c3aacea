"""The paper's figure set of one run: drawn as matplotlib Figures, or written to files.

:func:`paper_figures` draws every figure of a scenario (a :class:`FigureSet`, name ->
Figure); :func:`save_all_figures` writes them to a folder, one figure at a time. The
design figures (characteristic or network roots, delay study) draw the results of
:func:`tvof_control.analysis.figure_results`, passed as ``results=``: nothing is computed
here.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlotDeprecationWarning, PlotError
from ._common import _Context, _problem_of
from .animation import animate_formation, save_animation
from .communication import plot_send_instants
from .delays import DELAY_STUDY_SIZE, plot_delay_study
from .figures import (
    _formation_equals_tracking,
    _grid_shape,
    _panel_legend,
    default_snapshot_times,
    plot_observer_errors,
    plot_snapshots,
    plot_switching_signal,
    plot_tracking_errors,
    plot_trajectories,
)
from .roots import plot_characteristic_roots, plot_network_roots
from .topology import plot_topologies

__all__ = ["FigureFiles", "FigureSet", "paper_figures", "save_all_figures"]

_RESULT_FIELDS = ("roots", "network_roots", "delay_study", "sigma", "notes")


class FigureFiles(list):
    """The files :func:`save_all_figures` wrote (a list of Path) and its ``notes``.

    ``notes`` maps a figure's stem to a sentence for the reader of a report, e.g.
    ``{"formation_errors": "every C_i = I, so V_i ... equals e_i ..."}``.

    Parameters
    ----------
    *args
        As for ``list``: an optional iterable of paths.

    Examples
    --------
    >>> from pathlib import Path
    >>> files = FigureFiles([Path("out/switching.png")])
    >>> files.notes["formation_errors"] = "skipped: it equals the tracking errors"
    >>> [f.name for f in files], files.notes
    (['switching.png'], {'formation_errors': 'skipped: it equals the tracking errors'})
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.notes: dict[str, str] = {}


class FigureSet(dict):
    """The figures of :func:`paper_figures`: figure stem -> matplotlib Figure, and ``notes``.

    ``notes`` maps a figure's stem to why it was drawn differently or not at all.

    Examples
    --------
    >>> figs = FigureSet()
    >>> figs.notes["snapshots"] = "not drawn: p = 1"
    >>> figs, figs.notes
    ({}, {'snapshots': 'not drawn: p = 1'})
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.notes: dict[str, str] = {}


def _agg_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Any:
    """A Figure on its own Agg canvas: no pyplot, no global backend change."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _check_results(results: Any) -> None:
    if results is not None and not all(hasattr(results, f) for f in _RESULT_FIELDS):
        raise PlotError("results must be the FigureResults of "
                        "tvof_control.analysis.figure_results(design) or None, got "
                        f"{type(results).__name__}")


def _legacy_keywords(delay_study_mode: Any, budget: Any, delay_study_results: Any,
                     bracket_search: Any) -> None:
    """Refuse the keywords that asked the figures to compute; warn about the inert ones."""
    if delay_study_results is not None or not (delay_study_mode is None
                                               or delay_study_mode is False):
        raise PlotError(
            "save_all_figures no longer computes the delay study (delay_study_mode="
            f"{delay_study_mode!r}, delay_study_results="
            f"{'given' if delay_study_results is not None else None}): compute it with "
            "tvof_control.analysis.figure_results(design, delay_study_mode=..., "
            "delay_study_results=...) and pass results=")
    given = [k for k, v in (("delay_study_mode", delay_study_mode), ("budget", budget),
                            ("bracket_search", bracket_search)) if v is not None]
    if given:
        warnings.warn(f"save_all_figures: {', '.join(given)} no longer has an effect (the "
                      "figures compute nothing); pass results=tvof_control.analysis."
                      "figure_results(design, ...) to draw the roots and the delay study",
                      PlotDeprecationWarning, stacklevel=3)


def _simulation_figures(problem: Any, simulation: Any, snapshot_times: Any,
                        height: Any, duplicate_errors: str,
                        notes: dict[str, str]) -> Iterator[tuple[str, Any]]:
    """(stem, Figure) of the topologies, the switching signal and the simulation."""
    t_final = float(np.asarray(simulation.t)[-1])
    n_top = len(problem.topologies)
    fig = _agg_figure((3.2 * n_top, 3.9))
    plot_topologies(problem, axes=[fig.add_subplot(1, n_top, j + 1) for j in range(n_top)])
    yield "topologies", fig

    fig = _agg_figure((6.4, 2.6))
    plot_switching_signal(problem.switching, t_final, ax=fig.add_subplot())
    yield "switching", fig

    p = np.asarray(simulation.y).shape[-1]
    three_d = p >= 3 or height is not None
    if p >= 2:                       # snapshots need a plane (p = 1: see "outputs")
        times = (default_snapshot_times(simulation) if snapshot_times is None
                 else np.atleast_1d(np.asarray(snapshot_times, dtype=float)))
        rows, cols = _grid_shape(times.size)
        fig = _agg_figure((3.6 * cols + 1.5, 3.4 * rows + 0.3))
        axs = [fig.add_subplot(rows, cols, k + 1, projection="3d" if three_d else None)
               for k in range(times.size)]
        plot_snapshots(simulation, problem, times, axes=axs, legend=False,
                       leader_height=height if p == 2 else None)
        _panel_legend(fig, *axs[0].get_legend_handles_labels())
        yield "snapshots", fig
    else:
        notes["snapshots"] = (
            "not drawn: the outputs are one-dimensional (p = 1), so a formation has no "
            "shape to show at an instant; outputs draws every agent's y(t) over time")

    fig = _agg_figure((6.4, 1.6 + 1.4 * p))
    plot_trajectories(simulation, ax=[fig.add_subplot(p, 1, c + 1) for c in range(p)],
                      design_or_problem=problem)
    yield "outputs", fig

    for stem, kw in (("observer_errors", None), ("tracking_errors", {"kind": "tracking"}),
                     ("formation_errors", {"kind": "formation"})):
        if stem == "formation_errors":
            same = _formation_equals_tracking(simulation, _Context(simulation, problem))
            if same is not None:
                notes[stem] = same
                if duplicate_errors == "skip":
                    continue
        fig = _agg_figure((6.4, 3.4))
        if kw is None:
            plot_observer_errors(simulation, fig.add_subplot(), log=True,
                                 design_or_problem=problem)
        else:
            plot_tracking_errors(simulation, fig.add_subplot(), log=True,
                                 design_or_problem=problem, **kw)
        yield stem, fig

    if getattr(simulation, "communication", None) is not None:     # sampled / triggered links
        n_agents = len(simulation.send_times)
        fig = _agg_figure((6.4, 3.2 + 0.28 * n_agents))
        ax_e = fig.add_subplot(2, 1, 1)
        plot_send_instants(simulation, axes=[ax_e, fig.add_subplot(2, 1, 2, sharex=ax_e)],
                           design_or_problem=problem)
        yield "send_instants", fig


def _design_figures(design: Any, problem: Any, results: Any,
                    notes: dict[str, str]) -> Iterator[tuple[str, Any]]:
    """(stem, Figure) of the roots and the delay study ``results`` holds."""
    if getattr(design, "K1", None) is None:
        return
    if results is None:
        network = problem.directed or not problem.uniform_delay
        for stem in (("network_roots",) if network else ("characteristic_roots",
                                                         "delay_study")):
            notes[stem] = ("not drawn: the figures compute nothing; pass results="
                           "tvof_control.analysis.figure_results(design) to draw it")
        return
    notes.update(results.notes)
    if results.network_roots is not None:
        fig = _agg_figure((6.0, 4.4))
        plot_network_roots(results.network_roots, fig.add_subplot())
        yield "network_roots", fig
    if results.roots is not None:
        fig = _agg_figure((6.0, 4.4))
        plot_characteristic_roots(results.roots, fig.add_subplot())
        yield "characteristic_roots", fig
    if results.delay_study is not None:
        fig = _agg_figure(DELAY_STUDY_SIZE)
        plot_delay_study(results.delay_study, ax=fig.add_subplot(), sigma=results.sigma)
        yield "delay_study", fig


def _figure_stream(scenario: Any, design: Any, simulation: Any, results: Any,
                   snapshot_times: Any, duplicate_errors: str,
                   notes: dict[str, str]) -> Iterator[tuple[str, Any]]:
    """Every figure of the set, in order, one at a time; ``notes`` fills as they come."""
    if duplicate_errors not in ("note", "skip"):
        raise PlotError(f'duplicate_errors must be "note" or "skip", got {duplicate_errors!r}')
    _check_results(results)
    problem = _problem_of(scenario) if scenario is not None else _problem_of(design)
    extras = dict(getattr(scenario, "extras", {}) or {})
    yield from _simulation_figures(problem, simulation, snapshot_times,
                                   extras.get("leader_height"), duplicate_errors, notes)
    yield from _design_figures(design, problem, results, notes)


def paper_figures(scenario: Any, design: Any, simulation: Any, *, results: Any = None,
                  snapshot_times: Any = None, duplicate_errors: str = "note") -> FigureSet:
    """Every paper figure of a scenario, as matplotlib Figures (name -> Figure).

    The figures :func:`save_all_figures` writes, in the same order and with the same
    notes, drawn on private Agg canvases (the global backend is left alone); the
    animation is not among them.

    Parameters
    ----------
    scenario, design, simulation, results, snapshot_times, duplicate_errors
        As for :func:`save_all_figures`.

    Returns
    -------
    FigureSet
        A dict of figure stem -> Figure, with ``notes``.

    Examples
    --------
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> d = sc.design()
    >>> sim = tv.simulate(d, 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> figs = paper_figures(None, d, sim, snapshot_times=[0.0, 5.0],
    ...                      results=tv.analysis.figure_results(d, delay_study_mode=False))
    >>> list(figs)
    ['topologies', 'switching', 'snapshots', 'outputs', 'observer_errors',
     'tracking_errors', 'formation_errors', 'characteristic_roots']
    >>> type(figs["outputs"]).__name__
    'Figure'
    """
    figs = FigureSet()
    for stem, fig in _figure_stream(scenario, design, simulation, results, snapshot_times,
                                    duplicate_errors, figs.notes):
        figs[stem] = fig
    return figs


def save_all_figures(scenario: Any, design: Any, simulation: Any, out_dir: str | Path,
                     formats: Sequence[str] = ("png", "pdf"), *, results: Any = None,
                     animation: bool = False, snapshot_times: Any = None, dpi: int = 150,
                     animation_frames: int = 30, duplicate_errors: str = "note",
                     delay_study_mode: Any = None, budget: Any = None,
                     delay_study_results: Any = None,
                     bracket_search: Any = None) -> FigureFiles:
    """Write every paper figure of a scenario to ``out_dir``.

    Files (each in every format of ``formats``): ``topologies``, ``switching``,
    ``snapshots`` (p >= 2; for p = 1 ``notes["snapshots"]`` says why not), ``outputs``,
    ``observer_errors``, ``tracking_errors``, ``formation_errors``, ``send_instants`` (a
    networked simulation only: :func:`~tvof_control.plotting.communication.plot_send_instants`),
    and the design figures of ``results`` (:func:`tvof_control.analysis.figure_results`):
    ``characteristic_roots`` and ``delay_study`` for the paper's class, ``network_roots``
    (at the delay bounds, with the roots at the ray margin) for a directed or per-link
    delay design; ``formation.gif`` when ``animation=True`` (p >= 2). Figures are drawn
    on private Agg canvases (the global backend is left alone) and released after saving.

    Parameters
    ----------
    scenario : Scenario or None
        Supplies the problem and presentation extras (``extras["leader_height"]``
        draws planar outputs in 3-D with the leaders at that height). None uses
        ``design.problem``.
    design : Design
    simulation : Simulation
    out_dir : str or Path
        Created if needed.
    formats : sequence of str, default ("png", "pdf")
    results : FigureResults, optional
        The roots and the delay study to draw (:func:`tvof_control.analysis.figure_results`);
        without them the design figures are not drawn and ``notes`` says so.
    animation : bool, default False
        Also write ``formation.gif`` (Pillow).
    snapshot_times : array_like, optional
        The instants of the snapshot panels (default :func:`default_snapshot_times`);
        the hook for a ``--snapshot-times`` command-line option.
    dpi : int, default 150
        Raster resolution (PNG, GIF).
    animation_frames : int, default 30
        Frames of ``formation.gif``.
    duplicate_errors : {"note", "skip"}, default "note"
        When the formation errors equal the tracking errors (every ``C_i = I``):
        "note" draws ``formation_errors`` with a note saying so, "skip" does not write
        it. Either way the reason is in ``notes["formation_errors"]`` of the result,
        for a report to print.
    delay_study_mode, budget, delay_study_results, bracket_search
        Keywords of earlier versions, when the figures computed the delay study: now
        :func:`tvof_control.analysis.figure_results` takes them. A request to compute
        (``delay_study_mode`` True or "auto", ``delay_study_results``) is refused; the
        others have no effect (a :class:`~tvof_control.errors.PlotDeprecationWarning`).

    Returns
    -------
    FigureFiles
        A list of every file written (Path, in order), with ``notes``: figure stem ->
        why it was drawn differently or skipped.

    Raises
    ------
    PlotError
        An unknown ``duplicate_errors``, ``results`` of the wrong type, or a keyword
        asking the figures to compute.
    ValueError
        Snapshot times / components the snapshot figure rejects.

    Examples
    --------
    Example 2 without its scenario's extras (planar snapshots, at 0 and 5 s), no delay
    study:

    >>> import tempfile
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> d = sc.design()
    >>> sim = tv.simulate(d, 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> res = tv.analysis.figure_results(d, delay_study_mode=False)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     files = save_all_figures(None, d, sim, tmp, formats=("png",), dpi=30,
    ...                              snapshot_times=[0.0, 5.0], results=res,
    ...                              duplicate_errors="skip")
    >>> [f.stem for f in files]
    ['topologies', 'switching', 'snapshots', 'outputs', 'observer_errors',
     'tracking_errors', 'characteristic_roots']
    >>> print(files.notes["formation_errors"])
    the formation errors equal the tracking errors: every C_i = I, so
    V_i = x_i - E_i (zeta + h_i) = e_i
    """
    _legacy_keywords(delay_study_mode, budget, delay_study_results, bracket_search)
    out = Path(out_dir)
    fmts = [f.lstrip(".").lower() for f in formats]
    written = FigureFiles()
    stream = _figure_stream(scenario, design, simulation, results, snapshot_times,
                            duplicate_errors, written.notes)
    first = next(stream, None)        # the arguments are checked before the folder is made
    out.mkdir(parents=True, exist_ok=True)
    for stem, fig in itertools.chain([] if first is None else [first], stream):
        for f in fmts:
            path = out / f"{stem}.{f}"
            fig.savefig(path, format=f, dpi=dpi)
            written.append(path)
        fig.clear()
    p = np.asarray(simulation.y).shape[-1]
    if animation and p >= 2:
        _save_animation(scenario, design, simulation, out / "formation.gif", dpi,
                        animation_frames)
        written.append(out / "formation.gif")
    return written


def _save_animation(scenario: Any, design: Any, simulation: Any, path: Path, dpi: int,
                    frames: int) -> None:
    problem = _problem_of(scenario) if scenario is not None else _problem_of(design)
    height = dict(getattr(scenario, "extras", {}) or {}).get("leader_height")
    p = np.asarray(simulation.y).shape[-1]
    fig = _agg_figure((5.6, 4.8), layout=None)    # a layout engine per frame is slow
    ax = fig.add_subplot(projection="3d" if (p >= 3 or height is not None) else None)
    anim = animate_formation(simulation, problem, ax=ax, frames=frames, interval=120,
                             leader_height=height if p == 2 else None)
    save_animation(anim, path, dpi=min(dpi, 80))
    fig.clear()

"""Writing a run to a folder, all at once: the output folder and the pipeline's order."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, SimulationError, TVOFError
from .run import (
    _EXAMPLES,
    _OUTPUTS,
    EXIT_STATUS,
    _certify,
    _CommandError,
    _dangling_link,
    _design,
    _figure_set,
    _figures,
    _horizon,
    _load,
    _one_line,
    _os_message,
    _Out,
    _partial_of,
    _Run,
    _simulate,
    _Stopped,
    _warnings_to,
)
from .summary import _listing, _umask, summary_json, summary_text

__all__ = ["Report", "reproduce"]


class _OutputFolder:
    """``--out DIR``, written all at once (a temporary folder beside DIR, moved at the end).

    Refuses, before any work, a file, a symbolic link to nothing (DIR or one of its
    parents), a non-empty folder without ``overwrite``, and (even with it) a folder
    holding anything but a previous run's outputs; a place where the temporary folder
    cannot be created is refused there too. ``commit()`` moves the files
    into place; leaving the ``with`` block without a commit deletes the temporary
    folder and leaves DIR as it was.
    """

    def __init__(self, target: str, overwrite: bool) -> None:
        self.target = target
        self.path = Path(os.path.abspath(Path(target).expanduser()))
        self.overwrite = overwrite
        self.staging: Path | None = None
        self.committed = False

    def __enter__(self) -> _OutputFolder:
        p, t = self.path, self.target
        link = _dangling_link(p)
        if link is not None:
            where = "" if link == p else f"{link} (on the way to it) "
            raise _CommandError(
                f"--out {t}: {where}is a symbolic link to {os.readlink(link)}, which does "
                "not exist; give a folder (a new or an empty one), create the link's target, "
                "or remove the link")
        if p.exists() and not p.is_dir():
            raise _CommandError(f"--out {t} is a file; give a folder (a new or an empty one)")
        if p.is_dir():
            try:
                entries = sorted(e.name for e in p.iterdir())
            except OSError as exc:
                raise _CommandError(f"--out {t}: cannot read the folder "
                                    f"({_os_message(exc)})", EXIT_STATUS["os"]) from None
            if entries and not self.overwrite:
                raise _CommandError(
                    f"--out {t} is not empty ({_listing(entries, 4)}); pass --overwrite to "
                    "replace a previous run's results, or choose a new folder")
            foreign = [e for e in entries if e not in _OUTPUTS]
            if foreign:
                raise _CommandError(
                    f"--out {t} holds files tvof-control did not write ({_listing(foreign, 4)})"
                    "; --overwrite only replaces a previous run's results: move them away or "
                    "choose another folder")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            self.staging = Path(tempfile.mkdtemp(prefix=f".{p.name}.tmp-", dir=p.parent))
        except OSError as exc:
            if not p.is_dir():
                raise _CommandError(f"--out {t}: cannot create the output folder "
                                    f"({_os_message(exc)})", EXIT_STATUS["os"]) from None
            try:   # the parent is not writable, the folder itself may be
                self.staging = Path(tempfile.mkdtemp(prefix=".tvof-control.tmp-", dir=p))
            except OSError as exc2:
                raise _CommandError(f"--out {t}: cannot write to the output folder "
                                    f"({_os_message(exc2)})", EXIT_STATUS["os"]) from None
        return self

    def commit(self) -> None:
        """Move the files into DIR, replacing a previous run's outputs (undone on failure)."""
        assert self.staging is not None
        p, staging = self.path, self.staging
        if not p.exists():
            # mkdtemp made the staging folder 0700; the results folder gets the mode any
            # folder of the user gets (0o777 less the umask)
            with contextlib.suppress(OSError):
                os.chmod(staging, 0o777 & ~_umask())
            os.rename(staging, p)
            self.committed = True
            return
        old = Path(tempfile.mkdtemp(prefix=".old-", dir=staging))
        moved_old: list[str] = []
        moved_new: list[str] = []
        try:
            for name in _OUTPUTS:
                if (p / name).exists():
                    os.replace(p / name, old / name)
                    moved_old.append(name)
            for entry in sorted(staging.iterdir()):
                if entry != old:
                    os.replace(entry, p / entry.name)
                    moved_new.append(entry.name)
        except BaseException:
            for name in moved_new:           # put everything back as it was
                with contextlib.suppress(OSError):
                    os.replace(p / name, staging / name)
            for name in moved_old:
                with contextlib.suppress(OSError):
                    os.replace(old / name, p / name)
            raise
        self.committed = True
        shutil.rmtree(staging, ignore_errors=True)

    def __exit__(self, *exc: Any) -> None:
        if not self.committed and self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)


# --------------------------------------------------------------------------- the run


def _run_to_folder(run: _Run, folder: _OutputFolder, *, certify: bool, bisection: bool,
                   margin_tol: float, figures: bool, snapshot_times: Sequence[float] | None,
                   out: _Out, bracket: bool = True) -> None:
    """Design, certificate, simulation, figures and summaries, written to ``folder``.

    Ctrl-C or a divergence during the simulation keeps the partial simulation the
    exception carries: it is saved with the summaries (marked partial), the folder is
    committed, and :class:`_Stopped` says so with the exit status.
    """
    report = _compute(run, certify=certify, bisection=bisection, margin_tol=margin_tol,
                      out=out, bracket=bracket)
    report._write(folder, figures=figures, snapshot_times=snapshot_times, out=out)
    out.print(report.text.rstrip("\n"))
    if report._stop is not None:
        raise _Stopped(report._stop.code,
                       f"{report._stop}; the results so far were saved to {folder.target} "
                       "(marked partial in summary.txt and summary.json)")


def _compute(run: _Run, *, certify: bool, bisection: bool, margin_tol: float, out: _Out,
             bracket: bool = True) -> Report:
    """The design, the certificate (``certify``) and the simulation of ``run``.

    Ctrl-C or a divergence during the simulation keeps the partial simulation the
    exception carries (``run.partial`` says why); without one it propagates.
    """
    t0 = time.perf_counter()
    with _warnings_to(run, out):
        _design(run)
        if certify or run.design.certificate is not None:
            _certify(run, bisection=bisection, margin_tol=margin_tol, out=out, bracket=bracket)
        stop: _Stopped | None = None
        try:
            run.simulation = _simulate(run, out)
        except KeyboardInterrupt as exc:
            run.simulation = _partial_of(exc)
            if run.simulation is None:
                raise
            t = float(run.simulation.t[-1])
            run.partial = {"reason": "interrupted", "t_reached": t,
                           "message": f"interrupted (Ctrl-C) at t = {t:g} s of "
                                      f"{run.t_final:g} s"}
            stop = _Stopped(EXIT_STATUS["interrupted"], run.partial["message"])
        except SimulationError as exc:
            run.simulation = _partial_of(exc)
            if run.simulation is None:
                raise
            t = float(run.simulation.t[-1])
            run.partial = {"reason": "simulation failed", "t_reached": t, "message": str(exc)}
            stop = _Stopped(EXIT_STATUS["error"], f"error: {exc}")
    return Report(run, stop, t0)


class Report:
    """The results of one reproduction: what ``tvof-control reproduce NAME --out DIR`` writes.

    Made by :func:`reproduce`. It holds the run (design, certificate, delay bracket,
    simulation); :meth:`save` draws the figures and writes the folder the command line
    writes (``simulation.npz``, ``summary.json``, ``summary.txt``, ``figures/``).

    Attributes
    ----------
    design : Design
        The result of Algorithm 1.
    simulation : Simulation
        The closed-loop simulation (partial when it was interrupted or diverged:
        :attr:`status` is then ``"partial"``).
    certification : dict or None
        The LMI certificate of K1, the largest certified delays and the delay bracket.
    warnings : list of dict
        The warnings raised during the run (``category``, ``message``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import tvof_control as tv
    >>> r = tv.reproduce("example1", t_final=1.0, certify=False, bisection=False)
    >>> r.status, r.json["simulation"]["t_reached"]
    ('complete', 1.0)
    >>> folder = r.save(pathlib.Path(tempfile.mkdtemp()) / "results", figures=False)
    >>> sorted(p.name for p in folder.iterdir())
    ['simulation.npz', 'summary.json', 'summary.txt']
    """

    def __init__(self, run: _Run, stop: _Stopped | None, t0: float) -> None:
        self._run = run
        self._stop = stop
        self._t0 = t0

    @property
    def design(self) -> Any:
        return self._run.design

    @property
    def simulation(self) -> Any:
        return self._run.simulation

    @property
    def certification(self) -> dict[str, Any] | None:
        return self._run.certification

    @property
    def warnings(self) -> list[dict[str, str]]:
        return self._run.warnings

    @property
    def status(self) -> str:
        """``"complete"``, or ``"partial"`` (the run stopped early; :attr:`message` says why)."""
        return "partial" if self._run.partial else "complete"

    @property
    def message(self) -> str | None:
        """Why the run is partial, or None."""
        return None if self._stop is None else str(self._stop)

    @property
    def text(self) -> str:
        """The text summary (``summary.txt``): the check, the design, the certificate, the
        errors beside the reference solution and, after :meth:`save`, the files."""
        return summary_text(self._run)

    @property
    def json(self) -> dict[str, Any]:
        """The machine-readable summary (``summary.json``), plain JSON values."""
        return summary_json(self._run)

    def summary(self) -> str:
        """The text summary (same as :attr:`text`)."""
        return self.text

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        sim = self._run.simulation
        t = "" if sim is None else f", t = [0, {float(sim.t[-1]):g}] s"
        where = "" if self._run.out is None else f", saved to {self._run.out}"
        return f"<Report {self._run.scenario.name}: {self.status}{t}{where}>"

    def figures(self, *, snapshot_times: Sequence[float] | None = None) -> dict[str, Any]:
        """The figures :meth:`save` writes, as matplotlib Figures: figure name -> Figure.

        Drawn on private Agg canvases (no pyplot), in the order of the files of
        ``figures/``; the dict's ``notes`` (figure name -> why it is drawn differently or
        not at all) are the notes of ``summary.txt``. The roots and the delay study are
        computed once per report (:func:`tvof_control.analysis.figure_results`) and
        shared with :meth:`save`.

        Parameters
        ----------
        snapshot_times : sequence of float, optional
            Instants of the snapshot figure (default: start, formation, settled, end).

        Returns
        -------
        FigureSet
            A dict of name -> :class:`matplotlib.figure.Figure`, with ``notes``.

        Raises
        ------
        TVOFError
            The run stopped early (no figures of partial results), or the snapshot
            times lie beyond the horizon.

        Examples
        --------
        >>> import tvof_control as tv
        >>> r = tv.reproduce("example1", t_final=2.0, certify=False, bisection=False)
        >>> figs = r.figures()
        >>> list(figs)[:3], type(figs["outputs"]).__name__
        (['topologies', 'switching', 'snapshots'], 'Figure')
        """
        if self._run.partial is not None:
            raise TVOFError(f"no figures of partial results: {self.message or 'the run '}"
                            "stopped early")
        _check_snapshot_times(snapshot_times, self._run.t_final)
        return _figure_set(self._run, snapshot_times)

    def save(self, out_dir: str | Path, *, overwrite: bool = False,
             snapshot_times: Sequence[float] | None = None, figures: bool = True) -> Path:
        """Write the folder ``tvof-control reproduce NAME --out DIR`` writes.

        The files go to a temporary folder beside ``out_dir`` and are moved into place
        at the end (see the command line's output folders).

        Parameters
        ----------
        out_dir : str or Path
            A new or empty folder (or, with ``overwrite``, one holding only a previous
            run's outputs).
        overwrite : bool
            Replace a previous run's outputs.
        snapshot_times : sequence of float, optional
            Instants of the snapshot figure (default: start, formation, settled, end).
        figures : bool
            Draw the figures (needs matplotlib).

        Returns
        -------
        Path
            The folder written.

        Raises
        ------
        TVOFError
            The folder is refused, the snapshot times lie beyond the horizon, or the
            report was saved already.
        """
        if self._run.out is not None:
            raise TVOFError(f"this report was saved already, to {self._run.out}; make a new "
                            "one with tvof_control.reproduce to save it again")
        _check_snapshot_times(snapshot_times, self._run.t_final)
        with _OutputFolder(str(out_dir), overwrite) as folder:
            self._write(folder, figures=figures, snapshot_times=snapshot_times,
                        out=_Out(True, library=True))
        return folder.path

    def _write(self, folder: _OutputFolder, *, figures: bool,
               snapshot_times: Sequence[float] | None, out: _Out) -> None:
        run = self._run
        with _warnings_to(run, out):
            staging = folder.staging
            assert staging is not None
            run.simulation.save(staging / "simulation.npz")
            net_cert = run.design.certificate if run.design.network is not None else None
            if net_cert is not None and hasattr(net_cert, "groups"):
                # the network certificate, re-verifiable with numpy (NetworkCertificate.load)
                net_cert.save(staging / "network_certificate.npz")
            if figures and run.partial is None:
                self._draw(staging, snapshot_times, out)
            elif figures:
                run.figures = {"skipped": "the simulation stopped early: no figures of partial "
                                          "results"}
            figs = (run.figures or {}).get("files", [])
            run.files = ["simulation.npz", *figs, "summary.json", "summary.txt"]
            if net_cert is not None and hasattr(net_cert, "groups"):
                run.files.insert(1, "network_certificate.npz")
            run.out = folder.path
            run.timings["total"] = time.perf_counter() - self._t0
            text = summary_text(run)
            (staging / "summary.json").write_text(
                json.dumps(summary_json(run), indent=2) + "\n", encoding="utf-8")
            (staging / "summary.txt").write_text(text, encoding="utf-8")
            folder.commit()

    def _draw(self, staging: Path, snapshot_times: Sequence[float] | None, out: _Out) -> None:
        run = self._run
        t = float(run.simulation.t[-1])
        try:
            _figures(run, staging, snapshot_times, out)
        except KeyboardInterrupt:
            run.partial = {"reason": "interrupted", "t_reached": t,
                           "message": "interrupted (Ctrl-C) while drawing the figures; the "
                                      "simulation is complete, the figures are not"}
            self._stop = _Stopped(EXIT_STATUS["interrupted"], run.partial["message"])
        except Exception as exc:  # noqa: BLE001 - keep the simulation, report the failure
            why = f"{type(exc).__name__}: {_one_line(str(exc))}"
            run.partial = {"reason": "figures failed", "t_reached": t,
                           "message": f"drawing the figures failed ({why}); the simulation is "
                                      "complete, the figures are not"}
            code = EXIT_STATUS["error" if isinstance(exc, TVOFError) else "internal"]
            self._stop = _Stopped(code, f"error: {run.partial['message']}")


def _check_snapshot_times(times: Sequence[float] | None, t_final: float) -> None:
    if times and times[-1] > t_final * (1 + 1e-12):
        raise TVOFError(f"snapshot_times: {times[-1]:g} s is beyond the horizon "
                        f"(t_final = {t_final:g} s)")


def reproduce(name_or_file: Any, *, t_final: float | None = None, certify: bool = True,
              bisection: bool = True, bracket: bool = True,
              margin_tol: float = 1e-3) -> Report:
    """Reproduce a paper example, or run a scenario file, end to end.

    The library function of ``tvof-control reproduce NAME --out DIR``: the problem check
    and Algorithm 1, the LMI certificate of K1, the largest delay bound each LMI method
    certifies beside the exact delay margin, the delay bracket, and the closed-loop
    simulation. ``Report.save(dir)`` then draws the figures and writes the same folder
    as the command line.

    Parameters
    ----------
    name_or_file : str, path or Scenario
        ``"example1"``, ``"example2"`` or ``"directed_example"`` (the built-in examples,
        reported beside the reference solution), the name of a bundled scenario file, a
        scenario file (TOML, :mod:`tvof_control.io.scenario`) or a Scenario.
    t_final : float, optional
        The horizon in s (default the scenario's).
    certify : bool
        Certify K1 with the delay-dependent LMI.
    bisection : bool
        Also bisect the largest delay bound each LMI method certifies (tens of seconds).
    bracket : bool
        Also bracket the true delay bound between that certified bound and the smallest
        destabilizing delay signal found (needs ``bisection``).
    margin_tol : float
        Tolerance in s of the bisection.

    Returns
    -------
    Report

    Raises
    ------
    ScenarioError
        An unknown name or an invalid scenario file.
    TVOFError
        The design fails (e.g. an infeasible LMI).

    Examples
    --------
    >>> import tvof_control as tv
    >>> r = tv.reproduce("example2", t_final=0.5, certify=False, bisection=False)
    >>> r.status, r.design.K1.shape
    ('complete', (4, 4))

    The full reproduction (certificate, bisection, bracket, 50 s; about a minute) and
    its folder: ``tv.reproduce("example1").save("results")``.
    """
    from pathlib import PurePath

    if isinstance(name_or_file, str) and name_or_file in _EXAMPLES:
        scenario = _EXAMPLES[name_or_file]()
        run = _Run("reproduce", scenario, f"built-in example {name_or_file} "
                   "(tvof_control.examples)", float(scenario.t_final), reference=True)
    elif isinstance(name_or_file, (str, PurePath)):
        scenario, source = _load(str(name_or_file))
        run = _Run("simulate", scenario, source, float(scenario.t_final))
    elif hasattr(name_or_file, "problem") and hasattr(name_or_file, "design"):
        scenario = name_or_file
        run = _Run("simulate", scenario, f"Scenario {scenario.name}", float(scenario.t_final))
    else:
        raise ScenarioError(f"reproduce: expected an example name ({', '.join(_EXAMPLES)}), a "
                            f"scenario file or a Scenario, got {type(name_or_file).__name__}")
    if t_final is not None:
        run.t_final = _horizon(t_final, scenario)
    return _compute(run, certify=certify or bisection, bisection=bisection,
                    margin_tol=margin_tol, out=_Out(True, library=True), bracket=bracket)

"""``tvof-control study FILE --out DIR [--workers N | --scheduler ADDR] [--resume]``.

Runs a study file (:mod:`tvof_control.studies.files`) and writes to ``DIR``:

* ``study.zarr`` -- the store (resumable, see :mod:`tvof_control.studies.store`);
* ``summary.csv`` -- one row per point: parameters, seed, scalar metrics,
  status, error, wall time;
* ``summary.json`` -- the study (hash, dims, counts, per-metric min / median /
  max, the first failures, timings, files);
* ``figures/*.png`` -- the charts of the file's ``[[charts]]`` or, by default,
  a stability chart per metric for two varying parameters, a sweep plot for
  one, and a Monte Carlo histogram when there are several seeds.

The subcommand is added to the main parser by ``add_study_parser``;
``run_study_command`` returns the exit status (errors are raised as
:class:`~tvof_control.TVOFError`, which the main program turns into status 2).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..utils.jsonio import to_json
from ._deadline import check_timeout
from .errors import StudyError, StudyInterrupted
from .files import read_study_file
from .validation import check_cli_output

# A local cluster runs at most this many worker processes per CPU of the machine.
_MAX_WORKERS_PER_CPU = 8

# The CLI plumbing of ``tvof-control study``: nothing here is API for users.
__all__: list[str] = []

_BOOKKEEPING = ("delay_bound", "rate_bound")


def add_study_parser(subparsers: Any, draw_chart: Any = None) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to ``subparsers`` (of ``argparse``).

    ``draw_chart(ds, chart) -> plot with .figure`` draws one chart of the results
    (:func:`tvof_control.plotting.studies.plot_chart`; the application passes it, so the
    studies import no figure code); without it the charts are skipped with a note."""
    p = subparsers.add_parser(
        "study", help="run a design study (parameter sweep / Monte Carlo) from a study file",
        description="Run a design study from a study file (TOML): a scenario file, a grid over "
                    "its dotted keys, metrics and seeds. Writes study.zarr, summary.csv, "
                    "summary.json and figures/ to --out.")
    p.add_argument("file", help="study file (TOML), or the name of a bundled study "
                                "(e.g. study_example1)")
    p.add_argument("--out", required=True, help="output folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run on a local dask cluster of N worker processes (default: "
                            "serially in this process)")
    where.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="run on the dask cluster at this scheduler address "
                            "(tcp://host:port)")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in DIR/study.zarr (finished points are kept)")
    p.add_argument("--overwrite", action="store_true",
                   help="discard an existing DIR/study.zarr and start over")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: recompute the points that failed")
    p.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                   help="stop a point that runs longer and record it as failed (default: "
                        "no limit)")
    p.add_argument("--no-figures", action="store_true", help="skip the charts")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no report")
    p.set_defaults(func=functools.partial(run_study_command, draw_chart=draw_chart))
    return p


def _stats(v: np.ndarray) -> dict[str, Any]:
    v = v[~np.isnan(v)]
    fin = v[np.isfinite(v)]
    out: dict[str, Any] = {"n": int(v.size), "n_inf": int(v.size - fin.size)}
    if fin.size:
        out.update(min=float(fin.min()), median=float(np.median(fin)), max=float(fin.max()))
    return out


def _scalar_metrics(ds: Any, study: Any) -> list[str]:
    point_dims = set(ds["status"].dims)
    return [m.name for m in study.metrics if set(ds[m.name].dims) == point_dims]


def _default_charts(ds: Any, study: Any) -> list[dict[str, Any]]:
    varying = [d for d in study.grid if ds.sizes[d] > 1]
    metrics = [m for m in _scalar_metrics(ds, study) if m not in _BOOKKEEPING]
    charts: list[dict[str, Any]] = []
    for m in metrics:
        if len(varying) == 2 and study.samples is None:
            charts.append({"kind": "stability", "metric": m, "x": varying[0], "y": varying[1]})
        elif len(varying) == 1:
            charts.append({"kind": "study", "metric": m, "x": varying[0]})
        if len(study.seeds) > 1 or study.samples is not None:
            charts.append({"kind": "monte_carlo", "metric": m})
    return charts[:16]


def run_study_command(args: argparse.Namespace, draw_chart: Any = None) -> int:
    """Run ``tvof-control study``; returns the exit status (0: the study ran; failed
    points are results, counted in the summary).

    Raises
    ------
    StudyError
        A bad study file, an existing store without ``--resume`` /
        ``--overwrite``, or a store of another study.
    """
    quiet = bool(getattr(args, "quiet", False))
    timeout = check_timeout(getattr(args, "timeout", None))   # before anything is written
    sf = read_study_file(args.file)
    study = sf.study
    out = Path(args.out)
    store = out / "study.zarr"
    check_cli_output(out, bool(args.resume), bool(args.overwrite))  # never the user's files
    if store.exists() and any(store.iterdir()) and not (args.resume or args.overwrite):
        raise StudyError(f"{store} exists: pass --resume to continue it (finished points are "
                         "kept) or --overwrite to start over")
    if args.retry_failed and not args.resume:
        raise StudyError("--retry-failed goes with --resume")
    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers must be >= 1, got {args.workers}")
    cpus = os.cpu_count() or 1
    if args.workers is not None and args.workers > _MAX_WORKERS_PER_CPU * cpus:
        raise StudyError(f"--workers {args.workers} would start that many processes on this "
                         f"machine of {cpus} CPU(s); at most {_MAX_WORKERS_PER_CPU * cpus} "
                         "(use --scheduler ADDR for a larger cluster)")
    made_out = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    executor: Any = args.workers if args.workers is not None else args.scheduler
    if not quiet:
        sys.stderr.write(f"tvof-control: {study!r}\n")
    t0 = time.perf_counter()
    try:
        ds = study.run(executor, store=store, progress=not quiet, overwrite=args.overwrite,
                       retry_failed=args.retry_failed, timeout=timeout)
    except BaseException as exc:
        if made_out:                      # nothing kept: no empty output folder either
            with contextlib.suppress(OSError):
                out.rmdir()               # only if empty
        if not isinstance(exc, StudyInterrupted):
            raise
        sys.stdout.flush()                # one line, exit status 130; the store is resumable
        said = (f"{exc.finished} of {study.n_points} points are in {store}; continue with "
                f"tvof-control study {args.file} --out {out} --resume"
                if exc.store is not None else
                "no point had finished; nothing was kept (the empty store was removed)")
        sys.stderr.write(f"tvof-control: study {sf.name} interrupted (Ctrl-C): {said}\n")
        return 130
    run_time = time.perf_counter() - t0
    files = [store]
    scalars = _scalar_metrics(ds, study)
    table = ds[[*scalars, "status", "error", "wall_time"]].to_dataframe().reset_index()
    csv_path = out / "summary.csv"
    table.to_csv(csv_path, index=False)
    files.append(csv_path)
    notes: list[str] = []
    figs: list[Path] = []
    if not args.no_figures and draw_chart is None:
        notes.append("charts skipped: no chart drawer was given (tvof_control.plotting."
                     "studies.plot_chart)")
    elif not args.no_figures:
        charts = sf.charts or _default_charts(ds, study)
        fig_dir = out / "figures"
        fig_dir.mkdir(exist_ok=True)
        for c in charts:
            extra = "_".join(str(c[k]) for k in ("x", "y") if k in c)
            path = fig_dir / (f"{c['kind']}_{c['metric']}" + (f"_{extra}" if extra else "")
                              + ".png").replace("/", "_")
            try:
                draw_chart(ds, c).figure.savefig(path, dpi=120)
            except StudyError as exc:
                notes.append(f"chart {c['kind']} of {c['metric']} skipped: {exc}")
                continue
            figs.append(path)
        files += figs
    status = np.asarray(ds["status"].values).ravel()
    errors = np.asarray(ds["error"].values).ravel()
    failures = []
    for i in np.flatnonzero(status == "failed")[:20]:
        params, seed = study.point(int(i))
        failures.append({"params": params, "seed": seed, "error": errors[i]})
    summary = {
        "name": sf.name, "description": sf.description, "study_file": sf.source,
        "scenario": getattr(study.build, "source", None), "study_hash": study.hash,
        "toolbox_version": ds.attrs["toolbox_version"],
        "dims": {d: int(n) for d, n in zip(study.dims, study.shape, strict=True)},
        "n_points": study.n_points,
        "counts": {k: int(np.sum(status == k)) for k in ("ok", "failed", "skipped")},
        "points_computed": int(ds.attrs["points_computed"]),
        "points_reused": int(ds.attrs["points_reused"]),
        "run_time": run_time,
        "point_wall_time_total": float(np.nansum(ds["wall_time"].values)),
        "metrics": {m: {"units": ds[m].attrs.get("units", ""),
                        "definition": ds[m].attrs.get("definition", ""),
                        **_stats(np.asarray(ds[m].where(ds["status"] == "ok").values,
                                            dtype=float).ravel())} for m in scalars},
        "failures": failures, "notes": notes,
        "files": [str(f) for f in files] + [str(out / "summary.json")],
    }
    data = to_json(summary, nonfinite="string", other=lambda v: v)  # others as they are
    (out / "summary.json").write_text(json.dumps(data, indent=2) + "\n",
                                      encoding="utf-8")
    if not quiet:
        c = summary["counts"]
        lines = [f"study {sf.name}: {study.n_points} points "
                 f"({', '.join(f'{d}={n}' for d, n in summary['dims'].items())}); "
                 f"{c['ok']} ok, {c['failed']} failed, {c['skipped']} skipped; "
                 f"{summary['points_computed']} computed, {summary['points_reused']} reused "
                 f"from the store; {run_time:.1f} s"]
        for m, s in summary["metrics"].items():
            if "median" in s:
                lines.append(f"  {m} [{s['units']}]: min {s['min']:.4g}, median "
                             f"{s['median']:.4g}, max {s['max']:.4g}"
                             + (f" ({s['n_inf']} inf)" if s["n_inf"] else ""))
        for f in failures[:3]:
            lines.append(f"  failed {f['params']} seed {f['seed']}: {f['error'][:160]}")
        lines += notes
        lines.append(f"files written ({len(summary['files'])}):")
        lines += [f"  {f}" for f in summary["files"]]
        sys.stdout.write("\n".join(lines) + "\n")
    return 0

"""Command-line interface: ``tvof-control`` (also ``python -m tvof_control``).

Subcommands
-----------
``tvof-control reproduce example1|example2 [--out DIR]``
    Without ``--out``: print the problem check and the design of a built-in example.
    With ``--out``: the full reproduction -- design, LMI certificate of K1, the largest
    delay bound each LMI method certifies against the exact delay margin, the delay
    bracket (that certified bound beside the smallest destabilizing delay signal found;
    ``--no-bracket`` skips it), simulation, every figure (PNG and PDF), the data (npz)
    and a summary (JSON and text) with the errors beside the reference solution.
``tvof-control design FILE [--json] [--certify] [--bracket]``
    Check a scenario file (:mod:`tvof_control.io.scenario`) and run Algorithm 1.
``tvof-control simulate FILE --out DIR [--t-final T] [--certify] [--bracket] [--no-figures]``
    Design, simulate, and write ``simulation.npz``, ``summary.json``, ``summary.txt``
    and ``figures/`` to ``DIR``.
``tvof-control examples [export NAME DIR]``
    List the scenario files shipped with the package, or copy one to ``DIR``. A bundled
    name (``example1``) is accepted wherever a FILE is expected.

Options every subcommand has: ``--quiet`` (print nothing but errors: no report, no
notes, no progress bar; the files are written as usual) and ``--debug`` (the traceback
of an error). ``tvof-control --version`` prints the versions.

Output folders
--------------
``--out DIR`` is written all at once: the files go to a temporary folder beside
``DIR`` and are moved into place at the end, so a failed run never leaves a mixed
folder. A non-empty ``DIR`` is refused unless ``--overwrite`` is given, and then only
when it holds nothing but a previous run's outputs. On Ctrl-C during the simulation,
or when the simulation diverges, what was computed is saved (``"status": "partial"``
in ``summary.json``, a ``PARTIAL RESULTS`` line in ``summary.txt``).

Text for people names the agents as the figures do: by their systems' names, or as
the paper numbers them (followers 1..N, leaders N+1..N+M); ``summary.json`` lists
agents in order with their 0-based Python index and that name.

Exit status
-----------
===  =================================================================================
0    success
1    an unexpected internal error (a bug; ``--debug`` shows the traceback)
2    a toolbox or usage error: an invalid scenario file or option, an infeasible
     design, a refused output folder, a diverging simulation (partial results saved)
3    a required component is not installed
4    a file-system error: a file that cannot be read, an output folder that cannot
     be written (permissions, a read-only disk, a full disk)
130  interrupted by Ctrl-C (partial results saved when the simulation had started)
===  =================================================================================
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import secrets
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import LMIInfeasibleError, StudyError, TVOFError
from ..studies.cli import add_study_parser  # design studies (dask/xarray load when run)
from .report import _OutputFolder, _run_to_folder
from .run import (
    _EXAMPLES,
    _MAX_SNAPSHOTS,
    EXIT_STATUS,
    _bundled,
    _bundled_names,
    _certify,
    _check_snapshots,
    _CommandError,
    _design,
    _horizon,
    _load,
    _Missing,
    _one_line,
    _optional,
    _os_message,
    _Out,
    _Run,
    _Stopped,
    _warnings_to,
    bundled_files,
)
from .summary import _wrap, summary_json, summary_text

__all__ = ["main", "build_parser", "bundled_files", "EXIT_STATUS"]


def _snapshot_times(text: str) -> tuple[float, ...]:
    """argparse type of ``--snapshot-times``: ``T1,T2,...`` in s, increasing, >= 0."""
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise argparse.ArgumentTypeError(
            f"expected times in s separated by commas (e.g. 0,6,36,50), got {text!r}")
    times = []
    for p in parts:
        try:
            t = float(p)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{p!r} is not a number of seconds") from None
        if not (math.isfinite(t) and t >= 0):
            raise argparse.ArgumentTypeError(f"{p!r}: a snapshot time must be finite and >= 0")
        times.append(t)
    if len(times) > _MAX_SNAPSHOTS:
        raise argparse.ArgumentTypeError(f"at most {_MAX_SNAPSHOTS} snapshot times, got "
                                         f"{len(times)}")
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise argparse.ArgumentTypeError(f"snapshot times must increase, got {text}")
    return tuple(times)


def _tolerance(text: str) -> float:
    """argparse type of ``--margin-tol``: a finite number of seconds > 0."""
    try:
        tol = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(tol) and tol > 0):
        raise argparse.ArgumentTypeError(f"the bisection tolerance must be a finite number of "
                                         f"seconds > 0 (e.g. 1e-3), got {text}")
    if tol < _MIN_MARGIN_TOL:  # refused now, not by the LMI search after the certificate
        raise argparse.ArgumentTypeError(f"the bisection tolerance {text} s is below the "
                                         f"smallest supported {_MIN_MARGIN_TOL:g} s")
    return tol


# The smallest tolerance the LMI bisection accepts (tvof_control.lmi._MIN_TOL; not imported
# here, so that the command line parses without loading cvxpy).
_MIN_MARGIN_TOL = 1e-9



def _cmd_design(args: argparse.Namespace) -> int:
    out = _Out(args.quiet)
    scenario, source = _load(args.file)
    run = _Run("design", scenario, source, float(scenario.t_final))
    with _warnings_to(run, out):
        _design(run)
        if args.certify or args.bracket or run.design.certificate is not None:
            _certify(run, bisection=args.bracket, margin_tol=1e-3, out=out)
    if args.json:
        out.print(json.dumps(summary_json(run), indent=2))
    else:
        out.print(summary_text(run).rstrip("\n"))
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    out = _Out(args.quiet)
    scenario, source = _load(args.file)
    t_final = _horizon(args.t_final, scenario)
    _check_snapshots(args.snapshot_times, t_final)
    run = _Run("simulate", scenario, source, t_final)
    with _OutputFolder(args.out, args.overwrite) as folder:
        _run_to_folder(run, folder, certify=args.certify or args.bracket,
                       bisection=args.bracket, margin_tol=1e-3, figures=not args.no_figures,
                       snapshot_times=args.snapshot_times, out=out)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    out = _Out(args.quiet)
    scenario = _EXAMPLES[args.example]()
    run = _Run("reproduce", scenario, f"built-in example {args.example} "
               "(tvof_control.examples)", float(scenario.t_final), reference=True)
    if args.out is None:
        with _warnings_to(run, out):
            _design(run)
        out.print(summary_text(run).rstrip("\n"))
        out.note("pass --out DIR for the full reproduction (certificate, simulation, figures, "
                 "data, summary)")
        return 0
    _check_snapshots(args.snapshot_times, run.t_final)
    with _OutputFolder(args.out, args.overwrite) as folder:
        _run_to_folder(run, folder, certify=True, bisection=not args.no_bisection,
                       margin_tol=args.margin_tol, figures=True,
                       snapshot_times=args.snapshot_times, out=out,
                       bracket=not args.no_bracket)
    return 0


def _cmd_examples(args: argparse.Namespace) -> int:
    out = _Out(args.quiet)
    files = bundled_files()
    for kind, head in (("scenario", "Bundled scenario files (give the name wherever a FILE is "
                                    "expected; copy one with tvof-control examples export NAME "
                                    "DIR):"),
                       ("study", "Bundled study files (tvof-control study NAME --out DIR):")):
        group = [f for f in files if f["kind"] == kind]
        if not group:
            continue
        out.print("\n".join(_wrap(head, "", "")))
        w = max(len(f["name"]) for f in group)
        for f in group:      # the whole description, wrapped under itself
            out.print("\n".join(_wrap(f"{f['name']:<{w}}  {f['description']}", "  ",
                                       " " * (w + 4))))
    return 0


def _cmd_examples_export(args: argparse.Namespace) -> int:
    out = _Out(args.quiet)
    found = _bundled(args.name, kind=None)
    if found is None:
        raise _CommandError(f"{args.name!r} is not a bundled file (bundled: "
                            f"{_bundled_names(None)})")
    folder = Path(args.dir).expanduser()
    if folder.exists() and not folder.is_dir():
        raise _CommandError(f"{args.dir} is a file; give a folder to export to")
    target = folder / f"{found['name']}.toml"
    if target.exists() and not args.overwrite:
        raise _CommandError(f"{target} exists; pass --overwrite to replace it")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        data = found["path"].read_bytes()
        # a temporary file beside the target, then a rename: atomic; created 0o666 less the
        # user's umask, as any file the user makes (mkstemp would make it 0600)
        tmp = folder / f".{target.name}.{secrets.token_hex(6)}.tmp"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0),
                     0o666)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError as exc:
        raise _CommandError(f"cannot export to {args.dir} ({_os_message(exc)})",
                            EXIT_STATUS["os"]) from None
    out.print(f"wrote {target}")
    return 0


# --------------------------------------------------------------------------- parser


def _common(quiet_help: str) -> argparse.ArgumentParser:
    """--quiet and --debug, shared by every subcommand."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="on an error, also print the traceback")
    return p


def _out_options(p: argparse.ArgumentParser, required: bool) -> None:
    p.add_argument("--out", required=required, metavar="DIR",
                   help="output folder (new or empty; written all at once at the end)"
                   + ("" if required else "; without it only the design is printed"))
    p.add_argument("--overwrite", action="store_true",
                   help="replace a previous run's results in a non-empty --out (a folder "
                        "holding other files is still refused)")
    p.add_argument("--snapshot-times", type=_snapshot_times, default=None, metavar="T1,T2,...",
                   help="instants of the snapshot figure in s, e.g. 0,6,36,50 (default: "
                   "start, formation, settled, end)")


def _bracket_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bracket", action="store_true",
                   help="certify K1, bisect the largest delay bound each LMI certifies (as "
                        "reproduce does; seconds to a minute) and bracket the true bound "
                        "between it and the smallest destabilizing delay signal found")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``tvof-control`` (one subparser per subcommand).

    Returns
    -------
    argparse.ArgumentParser
        Each subcommand's parser sets ``func``, the function that runs it.

    Examples
    --------
    >>> args = build_parser().parse_args(["simulate", "example2", "--out", "run1"])
    >>> args.command, args.out, args.overwrite, args.snapshot_times
    ('simulate', 'run1', False, None)
    """
    import control

    parser = argparse.ArgumentParser(
        prog="tvof-control",
        description="Time-varying output formation tracking of heterogeneous multi-agent systems "
                    "with delays and switching topologies.",
        epilog="Exit status: 0 success, 1 internal error, 2 toolbox or usage error, 3 missing "
               "component, 4 a file or folder that cannot be read or written, 130 interrupted "
               "(see the docs page cli).")
    parser.add_argument("--version", action="version", version=(
        f"tvof-control {__version__} (python-control {control.__version__}, numpy "
        f"{np.__version__}, Python {platform.python_version()})"))
    parser.add_argument("--debug", action="store_true",
                        help="on an error, also print the traceback")
    sub = parser.add_subparsers(dest="command", required=True)
    quiet = "print nothing but errors (no report, notes or progress bar); files are written"

    rep = sub.add_parser(
        "reproduce", help="reproduce one of the paper's examples", parents=[_common(quiet)],
        description="Reproduce Example 1 or 2 of the paper. Without --out: print the problem "
                    "check and the design. With --out: design, LMI certificate of K1, the "
                    "largest delay bound each LMI certifies against the exact delay margin, "
                    "the delay bracket (certified vs falsified), simulation, every figure "
                    "(PNG and PDF), the data (simulation.npz) and a summary (summary.json, "
                    "summary.txt) with the reference values.")
    rep.add_argument("example", choices=sorted(_EXAMPLES),
                     help="the paper's Example 1 or Example 2 (built into the package)")
    _out_options(rep, required=False)
    rep.add_argument("--margin-tol", type=_tolerance, default=1e-3, metavar="TOL",
                     help="tolerance in s of the largest-certified-delay bisection "
                          "(default 1e-3)")
    rep.add_argument("--no-bisection", action="store_true",
                     help="skip the largest-certified-delay bisection (saves about 20 s) and "
                          "with it the delay bracket, which needs it")
    rep.add_argument("--no-bracket", action="store_true",
                     help="skip the delay bracket (the search for a destabilizing delay signal "
                          "beside the largest certified sigma, about a second); the summary "
                          "says it was skipped")
    rep.set_defaults(func=_cmd_reproduce)

    des = sub.add_parser(
        "design", help="check a scenario file and run Algorithm 1",
        parents=[_common("print nothing but errors: only the exit status says whether the "
                         "design succeeded")],
        description="Check every assumption of a scenario file and run Algorithm 1; print the "
                    "report (or JSON). Nothing is written.")
    des.add_argument("file", help="scenario file (TOML), or the name of a bundled example")
    des.add_argument("--json", action="store_true", help="machine-readable output")
    des.add_argument("--certify", action="store_true",
                     help="also certify K1 with the delay-dependent LMI")
    _bracket_option(des)
    des.set_defaults(func=_cmd_design)

    sim = sub.add_parser(
        "simulate", help="design and simulate a scenario file", parents=[_common(quiet)],
        description="Design and simulate a scenario file; write simulation.npz, summary.json, "
                    "summary.txt and figures/ to --out.")
    sim.add_argument("file", help="scenario file (TOML), or the name of a bundled example")
    _out_options(sim, required=True)
    sim.add_argument("--t-final", type=float, default=None, metavar="T",
                     help="horizon in s (default: the file's t_final; at most the scenario "
                          "files' limit)")
    sim.add_argument("--certify", action="store_true",
                     help="also certify K1 with the delay-dependent LMI")
    _bracket_option(sim)
    sim.add_argument("--no-figures", action="store_true", help="skip the figures")
    sim.set_defaults(func=_cmd_simulate)

    exa = sub.add_parser(
        "examples", help="list the bundled scenario files, or export one",
        parents=[_common("print nothing but errors")],
        usage="tvof-control examples [-h] [--quiet] [--debug] [export NAME DIR]",
        description="List the scenario files shipped with the package, one line each. Their "
                    "names are accepted wherever a FILE is expected (tvof-control design "
                    "example1); 'examples export NAME DIR' copies one to edit.")
    exa.set_defaults(func=_cmd_examples)
    exa_sub = exa.add_subparsers(dest="action", title="actions")
    exp = exa_sub.add_parser("export", help="copy a bundled file to a folder",
                             prog="tvof-control examples export",
                             parents=[_common("print nothing but errors")],
                             description="Copy a bundled file to DIR/NAME.toml.")
    exp.add_argument("name", metavar="NAME",
                     help="a bundled file's name (see tvof-control examples)")
    exp.add_argument("dir", metavar="DIR", help="folder to write NAME.toml to (created if "
                                                "needed)")
    exp.add_argument("--overwrite", action="store_true", help="replace an existing NAME.toml")
    exp.set_defaults(func=_cmd_examples_export)

    add_study_parser(sub, draw_chart=_draw_chart)
    return parser


def _draw_chart(ds: Any, chart: dict[str, Any]) -> Any:
    """One chart of ``tvof-control study`` (the studies draw nothing themselves)."""
    try:
        plots = _optional("tvof_control.plotting.studies", "the charts need matplotlib")
    except _Missing as exc:                      # the chart is skipped with this note
        raise StudyError(str(exc)) from None
    return plots.plot_chart(ds, chart)


# --------------------------------------------------------------------------- entry point



def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tvof-control`` console script.

    Every error becomes one line on standard error (with ``--debug``, after its
    traceback) and an exit status (:data:`EXIT_STATUS`, the module docstring).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.

    Examples
    --------
    >>> main(["examples", "--quiet"])
    0
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:            # --help, --version, a usage error (argparse: 2)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_STATUS["error"]
    debug = bool(getattr(args, "debug", False))

    def fail(code: int, message: str) -> int:
        if debug:
            traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.write(f"tvof-control: {_one_line(message)}\n")
        return code

    try:
        return int(args.func(args))
    except _Stopped as exc:
        return fail(exc.code, str(exc))
    except KeyboardInterrupt:
        return fail(EXIT_STATUS["interrupted"], "interrupted (Ctrl-C) before any result was "
                                                "saved; nothing was written")
    except _CommandError as exc:
        return fail(exc.code, f"error: {exc}")
    except LMIInfeasibleError as exc:
        hint = ("what to try: a smaller delay bound sigma, another method ([design.lmi] method"
                "), a higher order of the Bessel-Legendre LMI, or a given K1")
        return fail(EXIT_STATUS["error"], f"error: {exc} -- {hint}")
    except TVOFError as exc:
        return fail(EXIT_STATUS["error"], f"error: {exc}")
    except _Missing as exc:
        return fail(EXIT_STATUS["missing"], f"error: {exc}")
    except OSError as exc:
        return fail(EXIT_STATUS["os"], f"error: {_os_message(exc)}")
    except Exception as exc:  # noqa: BLE001 - the last line of defence, reported as a bug
        return fail(EXIT_STATUS["internal"],
                    f"internal error: {type(exc).__name__}: {exc} (this is a bug in "
                    "tvof-control; run again with --debug for the traceback and report it)")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

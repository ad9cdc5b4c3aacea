"""The summaries of a run: ``summary.json`` and ``summary.txt``."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..model.naming import ProblemInfo
from ..synthesis.display import DIRECTED_NOTE as _DIRECTED
from ..synthesis.display import design_text_lines
from ..utils.jsonio import to_json
from ..utils.plain import num as _num
from ..utils.plain import nums as _nums
from ..utils.plain import wrap as _wrap
from ..utils.text import MAX_AGENTS
from .network import communication_json, communication_lines
from .run import (
    _NUMBERING,
    _REFERENCE,
    _bracket_json,
    _errors_at,
    _report_times,
    _Run,
    _witness_text,
)


def _certificate_json(cert: Any) -> dict[str, Any] | None:
    if cert is None:
        return None
    keys = ("feasible", "method", "order", "solver", "status", "sigma", "delta", "decay_rate",
            "delay_model", "lyapunov", "solve_time", "vertices", "margin")
    out = {k: getattr(cert, k) for k in keys if hasattr(cert, k)}
    out["worst_relative_margin"] = getattr(cert, "worst_margin", None)
    out["status_note"] = _status_note(str(getattr(cert, "status", "")))
    return out


def _check_json(run: _Run) -> dict[str, Any]:
    rep = run.report
    rows = _check_rows(rep, run.design.problem, run.info, cap=None)
    lam = rep.lambda_range
    return {"ok": rep.ok,
            "items": [{"name": name, "passed": it.passed, "detail": detail,
                       "required": it.required} for it, name, detail in rows],
            "lambda_range": None if lam is None else list(lam),
            "lambda_range_note": None if lam is not None else _DIRECTED,
            "beta": rep.beta}


def _design_json(run: _Run) -> dict[str, Any]:
    d, info = run.design, run.info
    pr = d.problem
    followers = []
    for i, fd in enumerate(pr.follower_data):
        reg, fe = d.regulator[i], d.feasibility[i]
        followers.append({
            "index": i, "name": info.follower_names[i], "n": fd.n, "m": fd.m,
            "E": d.E[i], "F": d.F[i], "K2": d.K2[i], "K3": d.K3[i],
            "closed_loop_poles": np.sort_complex(d.closed_loop_poles[i]),
            "regulator_residual": reg.residual, "regulator_unique": reg.unique,
            "feasible": fe.feasible, "feasibility_tail_residual": fe.tail_residual,
        })
    lam = d.lambda_range
    st = d.observer_stability
    return {
        "N": pr.N, "M": pr.M, "q": pr.q, "p": pr.p, "beta": d.beta,
        "lambda_range": None if lam is None else list(lam),
        "lambda_range_note": None if lam is not None else _DIRECTED,
        "delay": {"sigma": pr.delay.sigma, "delta": pr.delay.delta},
        "K1": d.K1, "k2_method": d.k2_method,
        "observer_stability": None if st is None else {
            "stable": st.stable, "zero_delay_abscissa": st.zero_delay_abscissa,
            "exact_delay_margin": st.margin, "lambda_at_margin": st.lambda_at_margin},
        "followers": followers,
    }


def _network_certification_lines(c: dict[str, Any]) -> list[str]:
    nc, ex = c.get("network_certificate"), c["exact"]
    groups = ", ".join(f"{s:g}" for s in c["sigmas"])
    lines = [f"K1 certificate (network-level LMI: directed graphs / delay groups with bounds "
             f"{groups} s):"]
    if nc is None or not nc["feasible"]:
        lines += _wrap("result: NOT certified: no network LMI certificate was found for this "
                       "K1; the exact check below is a necessary condition only")
    else:
        deltas = ", ".join("any" if d is None else f"{d:g}" for d in nc["deltas"])
        lines += _wrap(f"result: CERTIFIED ({nc['method']} method, {nc['structure']} "
                       f"Lyapunov-Krasovskii matrices) for every delay tau_l(t) in [0, sigma_l] "
                       f"with |tau_l'(t)| <= {deltas}, under arbitrary switching among the "
                       "topologies")
    if nc is not None:
        from ..lmi import RTOL

        topo = sum(1 for k in nc["blocks"] if k.startswith("LMI"))
        verdict = "passed" if nc["feasible"] else "FAILED"
        lines += _wrap(f"solver: {nc['solver']}, status \"{nc['status']}\", "
                       f"{nc['solve_time']:.2f} s")
        lines += _wrap(f"re-verification (numpy eigenvalues of the full blocks): {topo} "
                       f"topology blocks and {len(nc['blocks']) - topo} positivity blocks; "
                       f"worst relative margin {nc['worst_relative_margin']:.2e} (needs > "
                       f"{RTOL:g}): {verdict}")
        note = _status_note(nc["status"])
        if note:
            lines += _wrap(f"note: {note}")
    lines += _wrap(f"exact check (constant delays theta * sigma_l, characteristic roots): "
                   f"stable for theta < {ex['ray_margin']:.4g} (smallest in topology "
                   f"{ex['ray_margin_topology']})")
    for k, a in ex["abscissa_at_sigma"].items():
        lines += _wrap(f"{k}: spectral abscissa {a:.4g} at tau = sigma, "
                       f"{ex['zero_delay_abscissa'][k]:.4g} without delay; theta* = "
                       f"{ex['theta_star'][k]:.4g}", "    ")
    return lines


def _certification_json(c: dict[str, Any] | None) -> dict[str, Any] | None:
    if c is None:
        return None
    if c.get("network"):
        return dict(c)
    out = {k: v for k, v in c.items()
           if k not in ("certificate", "methods_available", "bracket")}
    out["certificate"] = _certificate_json(c.get("certificate"))
    if "bracket" in c:
        out["bracket"] = _bracket_json(c["bracket"])
    if c.get("available") and not c["certificate"].feasible:
        out["what_to_try"] = _lmi_hint(c)
    return out


def summary_json(run: _Run) -> dict[str, Any]:
    """The machine-readable summary: ``summary.json``, ``design --json``."""
    info = run.info
    data: dict[str, Any] = {
        "tvof_control_version": __version__,
        "command": run.command,
        "status": "partial" if run.partial else "complete",
        "partial": run.partial,
        "name": run.scenario.name, "description": run.scenario.description,
        "source": run.source,
        "numbering": _NUMBERING,
        "warnings": run.warnings,
        "agents": {"followers": [{"index": i, "name": n}
                                 for i, n in enumerate(info.follower_names)],
                   "leaders": [{"index": k, "name": n}
                               for k, n in enumerate(info.leader_names)],
                   "topologies": [{"index": j, "name": n}
                                  for j, n in enumerate(info.topology_names)]},
        "check": _check_json(run),
        "design": _design_json(run),
        "certification": _certification_json(run.certification),
    }
    sim = run.simulation
    if sim is not None:
        t_end = float(sim.t[-1])
        data["simulation"] = {"t_final": run.t_final, "t_reached": t_end,
                              "samples": int(sim.t.size),
                              "errors": _errors_at(sim, _report_times(t_end)),
                              "stats": dict(sim.stats)}
        if run.reference and run.scenario.name in _REFERENCE:
            data["simulation"]["reference"] = [
                {"t": float(t), "tracking": e, "observer": o}
                for t, (e, o) in _REFERENCE[run.scenario.name].items()]
    net = communication_json(run.scenario, sim, _shows_certificate(run))
    if net is not None:
        data["communication"] = net
    if run.figures is not None:
        data["figures"] = run.figures
    if run.out is not None:
        data["out"] = str(run.out)
        data["files"] = run.files
    data["timings"] = run.timings
    return to_json(data, nonfinite="string", other="str")


# --------------------------------------------------------------------------- text builder

def _listing(items: Sequence[Any], cap: int = MAX_AGENTS) -> str:
    items = [str(x) for x in items]
    if len(items) <= cap:
        return ", ".join(items)
    return ", ".join(items[:cap]) + f", ... ({len(items) - cap} more)"


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _follower_prefixes(problem: Any, info: ProblemInfo) -> list[tuple[str, str]]:
    return [(f"{d.label}: ", f"{info.follower_names[i]}: ")
            for i, d in enumerate(problem.follower_data)]


# a numpy vector as array2string prints it: "[0.5 0.5]"
_NUMPY_LIST = re.compile(r"\[\s*(-?[\d.]+(?:e[-+]?\d+)?(?:\s+-?[\d.]+(?:e[-+]?\d+)?)+)\s*\]")


def _check_rows(report: Any, problem: Any, info: ProblemInfo,
                cap: int | None = MAX_AGENTS) -> list[tuple[Any, str, str]]:
    """(item, name, detail) of the problem check, agents named for people.

    The library's check names followers by their 0-based labels and informed
    followers by index; here they get :attr:`ProblemInfo.follower_names` and the
    topologies :attr:`ProblemInfo.topology_names`. With ``cap``, the passed checks of
    followers beyond the first ``cap`` are left out (the failed ones never are).
    """
    fol = _follower_prefixes(problem, info)
    tops = [(f"{G.name or f'topology {j}'}: ", f"{info.topology_names[j]}: ", G)
            for j, G in enumerate(problem.topologies)]
    rows = []
    for it in report.items:
        name, detail, agent = it.name, it.detail, None
        for i, (old, new) in enumerate(fol):
            if name.startswith(old):
                name, agent = new + name[len(old):], i
                break
        for old, new, G in tops:
            if name.startswith(old):
                name = new + name[len(old):]
                who = _listing([info.follower_names[i] for i in G.informed])
                detail = re.sub(r"informed \[[^\]]*\]$", f"informed {who}", detail)
                break
        name = re.sub(r"^delay group (\d+):", lambda m: f"delay group {int(m[1]) + 1}:", name)
        detail = _NUMPY_LIST.sub(lambda m: "(" + ", ".join(m[1].split()) + ")", detail)
        if cap is not None and agent is not None and agent >= cap and it.passed:
            continue
        rows.append((it, name, detail))
    return rows


def _check_lines(run: _Run) -> list[str]:
    rep, pr, info = run.report, run.design.problem, run.info
    rows = _check_rows(rep, pr, info)
    head = "all assumptions hold" if rep.ok else f"{len(rep.failures)} check(s) FAILED"
    lines = [f"Problem check: {head}"]
    w = max((len(n) for _, n, _ in rows if len(n) <= 48), default=0)
    for it, name, detail in rows:
        mark = "ok  " if it.passed else ("FAIL" if it.required else "note")
        prefix = f"  [{mark}] "
        if len(name) > w:                    # longer than the column: on lines of its own
            lines += _wrap(name, prefix, " " * len(prefix))
            first = " " * (len(prefix) + w + 2)
        else:
            first = f"{prefix}{name:<{w}}  "
        lines += _wrap(detail, first, " " * len(first)) if detail else [first.rstrip()]
    hidden = pr.N - MAX_AGENTS
    if hidden > 0:
        lines.append(f"  [ok  ] the other checks of the remaining {hidden} followers passed"
                     if all(it.passed for it in rep.items) else
                     f"  (passed checks of the last {hidden} followers not shown)")
    return lines


def _design_lines(run: _Run) -> list[str]:
    return design_text_lines(run.design, run.info)


def _status_note(status: str) -> str | None:
    """What a solver status means for the certificate."""
    s = status.lower()
    if s == "optimal" or not s:
        return None
    if s == "optimal_inaccurate":
        return ("the solver stopped short of its full accuracy (\"optimal_inaccurate\"); the "
                "certificate does not rest on it: the solver's matrices were re-verified in "
                "numpy, and that check alone decides feasible or not")
    if s.startswith("infeasible"):
        return f"the solver reports the LMI infeasible (\"{status}\")"
    return f"solver status \"{status}\""


def _lmi_hint(c: dict[str, Any]) -> str:
    """What to try when an LMI does not certify K1."""
    cert = c["certificate"]
    margin = c.get("exact_delay_margin")
    known = margin is not None and np.isfinite(margin)
    if known and cert.sigma >= margin:
        return (f"what to try: sigma = {cert.sigma:g} s is beyond the exact delay margin of K1 "
                f"({margin:.4g} s), so no LMI can certify it: a smaller delay bound sigma "
                '([delay] bound in a scenario file), or another K1 (K1 = "lmi" synthesizes one)')
    tries = ["a smaller delay bound sigma ([delay] bound in a scenario file"
             + (f"; the exact delay margin of K1 is {margin:.4g} s" if known else "") + ")"]
    methods = c.get("methods_available", ())
    better = {"jensen": ("wirtinger", "bessel-legendre"), "paper": ("wirtinger",),
              "wirtinger": ("bessel-legendre",)}.get(cert.method, ())
    others = [m for m in better if m in methods]
    if others:
        tries.append("another method (" + " or ".join(f'"{m}"' for m in others)
                     + f" is less conservative than \"{cert.method}\")")
    if "bessel-legendre" in methods:
        tries.append("a higher order of the Bessel-Legendre LMI (order = 2, 3, ...)")
    tries.append('another K1 (K1 = "lmi" synthesizes one)')
    return "what to try: " + "; ".join(tries)


def _certification_lines(run: _Run) -> list[str]:
    c = run.certification
    if c is None:
        return []
    if not c.get("available"):
        return _wrap(f"K1 certificate: not available -- {c.get('reason')}", "")
    if c.get("network"):
        return _network_certification_lines(c)
    cert, pr = c["certificate"], run.design.problem
    label = getattr(cert, "label", cert.method)
    blocks = getattr(cert, "margin", {}) or {}
    neg = sum(1 for k in blocks if k.startswith("LMI"))
    scope = ("common Lyapunov-Krasovskii matrices for every lambda in the range, so it holds "
             "under arbitrary switching among the topologies"
             if getattr(cert, "lyapunov", "common") == "common" else
             "Lyapunov-Krasovskii matrices that depend on lambda: valid for every fixed "
             "topology, not under switching")
    lines = [f"K1 certificate (delay-dependent LMI, {label} method):"]
    if cert.feasible:
        lines += _wrap(f"result: CERTIFIED for every delay with 0 <= tau(t) <= {cert.sigma:g} s"
                       f" and |tau'(t)| <= {cert.delta} ({scope})")
    else:
        lines += _wrap(f"result: NOT certified for sigma = {cert.sigma:g} s, delta = "
                       f"{cert.delta}")
    lines += _wrap(f"solver: {cert.solver}, status \"{cert.status}\", "
                   f"{cert.solve_time:.2f} s")
    from ..lmi import RTOL

    verdict = "passed" if cert.feasible else "FAILED"
    lines += _wrap(f"re-verification (numpy eigenvalues of the solver's matrices): {neg} LMI "
                   f"blocks (one per vertex) and {len(blocks) - neg} positivity blocks; worst "
                   f"relative margin {cert.worst_margin:.2e} (needs > {RTOL:g}): {verdict}")
    note = _status_note(str(cert.status))
    if note:
        lines += _wrap(f"note: {note}")
    margin = c.get("exact_delay_margin")
    if margin is not None:
        lines += _wrap(f"exact delay margin of K1 (constant delays, from the characteristic "
                       f"roots): {margin:.4g} s at lambda = {c['margin_lambda']:.4g}")
    if c.get("certified_delay"):
        lines += _wrap(f"largest sigma each LMI certifies at delta = {pr.delay.delta:g} "
                       f"(bisection to {c['margin_tol']:g} s) and its certified/exact ratio "
                       "(higher is better; at most 1, since no sound certificate exceeds the "
                       "exact margin):")
        w = max(len(m) for m in c["certified_delay"])
        for m, v in c["certified_delay"].items():
            r = c["certified_exact_ratio"].get(m)
            lines.append(f"    {m:<{w}}  {v:.4g} s" + ("" if r is None else
                                                         f"   certified/exact ratio {r:.3f}"))
    if not cert.feasible:
        lines += _wrap(_lmi_hint(c))
    return lines + _bracket_lines(c.get("bracket"))


def _bracket_lines(c: dict[str, Any] | None) -> list[str]:
    """The delay bracket: certified and falsified sigma, the witness, their ratio."""
    if c is None:
        return []
    if not c["computed"]:
        return _wrap(f"delay bracket: not computed -- {c['reason']}")
    b = c["bracket"]
    lines = _wrap(f"delay bracket at delta = {b.delta:g} (the true largest stable delay bound "
                  "lies between the two numbers):")
    lines += _wrap(f"certified  {b.certified:.4g} s: the largest sigma an LMI certifies "
                   f"({c['certified_by']}, bisection above)", "    ", "      ")
    if b.witness is None:
        lines += _wrap("falsified  none: no constant delay destabilizes the observer (the "
                       "exact delay margin is infinite), so no delay signal was searched",
                       "    ", "      ")
        return lines
    lines += _wrap(f"falsified  {b.falsified:.4g} s, the smallest destabilizing delay signal "
                   f"a quick search found: {_witness_text(b.witness)}", "    ", "      ")
    lines += _wrap(f"certified/falsified ratio {b.ratio:.3f} (higher is better; 1: the bracket "
                   "is closed)", "    ", "      ")
    return lines


def _simulation_lines(run: _Run) -> list[str]:
    sim = run.simulation
    t_end = float(sim.t[-1])
    ref = _REFERENCE.get(run.scenario.name) if run.reference else None
    lines = [f"Simulation on [0, {t_end:g}] s" + (f" (of {run.t_final:g} s)" if run.partial
                                                   else "") + ":"]
    head = "  t [s]      |e|          |zeta_tilde|  |V|"
    if ref:
        head += "          reference |e| (|zeta_tilde|)"
    lines.append(head)
    for row in _errors_at(sim, _report_times(t_end)):
        line = (f"  {row['t']:<9.4g}  {row['tracking']:<11.3e}  {row['observer']:<12.3e}  "
                f"{row['formation']:<11.3e}")
        if ref and row["t"] == int(row["t"]) and int(row["t"]) in ref:
            e, o = ref[int(row["t"])]
            line += f"  {e:.3g} ({o:.3g})"
        lines.append(line.rstrip())
    lines += _wrap("|e|: tracking error, |zeta_tilde|: observer error, |V|: formation error "
                   "(Euclidean norms over all followers)")
    def value(v: Any) -> str:
        if isinstance(v, dict):  # e.g. the work estimate: "(steps 6050, memory 6.4e+06)"
            return "(" + ", ".join(f"{k} {value(x)}" for k, x in v.items()) + ")"
        return _num(v) if isinstance(v, float) else str(v)

    lines += _wrap("solver: " + ", ".join(f"{k} {value(v)}" for k, v in sim.stats.items()))
    return lines


def _figure_lines(run: _Run) -> list[str]:
    f = run.figures
    if f is None:
        return []
    if f.get("skipped"):
        return _wrap(f"Figures: not drawn -- {f['skipped']}", "")
    stems = list(dict.fromkeys(Path(p).stem for p in f["files"]))
    lines = _wrap(f"Figures ({', '.join(f['formats'])}, in {f['folder']}/): {', '.join(stems)}",
                  "")
    if "snapshots" in stems:
        lines += _wrap(f"snapshots at t = {_nums(f['snapshot_times'], 6)} s")
    for stem, note in f.get("notes", {}).items():
        lines += _wrap(f"{stem}: {note}")
    return lines


def _shows_certificate(run: _Run) -> bool:
    """Whether the summary shows a delay certificate (or the exact margin) of K1."""
    c = run.certification
    return bool(c and c.get("available"))


def summary_text(run: _Run) -> str:
    """The text summary: ``summary.txt``, and what ``design`` and ``reproduce`` print.

    Lines of at most :data:`WIDTH` characters; agents named as the figures name them.
    """
    sc = run.scenario
    lines = _wrap(f"{sc.name}: {sc.description}".rstrip(": "), "", "")
    if run.partial:
        lines += [""] + _wrap(f"PARTIAL RESULTS: {run.partial['message']}. The data and this "
                              f"summary cover [0, {run.partial['t_reached']:g}] s.", "", "")
    if run.warnings:
        lines += [""] + [w for x in run.warnings for w in _wrap(f"warning: {x['message']}", "")]
    lines += [""] + _check_lines(run) + [""] + _design_lines(run)
    for part in (_certification_lines(run),
                 _simulation_lines(run) if run.simulation is not None else [],
                 communication_lines(run.scenario, run.simulation, _shows_certificate(run),
                                     _wrap, [*run.info.follower_names,
                                             *run.info.leader_names]),
                 _figure_lines(run)):
        if part:
            lines += [""] + part
    if run.out is not None:
        figs = len((run.figures or {}).get("files", []))
        more = f", figures/ ({figs} files)" if figs else ""
        lines += [""] + _wrap(f"Files in {run.out}: simulation.npz, summary.json, "
                              f"summary.txt{more}", "")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- subcommands


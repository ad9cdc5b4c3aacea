"""Every view of a :class:`~tvof_control.Design`: the notebook output (``_repr_html_``,
``_repr_latex_``), :meth:`Design.summary <tvof_control.synthesis.Design.summary>` and the
Design section of a run's text summary (``summary.txt``, :func:`design_text_lines`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.display import delay_text
from ..model.naming import ProblemInfo, agent_names
from ..utils.plain import matrix_lines, nums, wrap
from ..utils.text import (
    MAX_AGENTS,
    MAX_GROUPS,
    Field,
    Matrix,
    fmt,
    listing,
    render_html,
    render_latex,
)

__all__ = ["design_html", "design_latex", "design_summary", "design_text_lines",
           "DIRECTED_NOTE", "delay_words"]

#: Why a directed problem has no real Laplacian eigenvalue range.
DIRECTED_NOTE = ("directed topologies: the Laplacian spectra are complex, so there is no "
                 "real eigenvalue range (see the docs page theory/generalized)")


def delay_words(delay: Any) -> str:
    """The delay bounds in words, with units.

    Examples
    --------
    >>> import tvof_control as tv
    >>> delay_words(tv.examples.example1().problem.delay)
    "time-varying, 0 <= tau(t) <= sigma = 0.06 s, |tau'(t)| <= delta = 0.01"
    """
    kind = "constant" if getattr(delay, "is_constant", False) else "time-varying"
    return (f"{kind}, 0 <= tau(t) <= sigma = {delay.sigma:g} s, |tau'(t)| <= delta = "
            f"{delay.delta:g}")


def _fingerprint(*arrays: Any) -> tuple[Any, ...]:
    key: list[Any] = []
    for a in arrays:
        if a is None:
            key.append(None)
        else:
            arr = np.ascontiguousarray(a)
            key.append((arr.shape, arr.tobytes()))
    return tuple(key)


def _design_report(d: Any) -> tuple[str, list[Field], list[Matrix], list[Any], str | None]:
    pr = d.problem
    fn, _ = agent_names(pr)
    N = pr.N
    fields: list[Field] = [
        ("problem", f"N = {N} followers, M = {pr.M} leaders, q = {pr.q}, p = {pr.p}"),
        ("K2 by", str(d.k2_method)),
        ("Laplacian eigenvalues",
         "complex (directed topologies: network-level analysis)" if d.lambda_range is None
         else f"lambda in [{d.lambda_range[0]:.6g}, {d.lambda_range[1]:.6g}]"),
        ("delay", delay_text(pr.delay)),
    ]
    st = getattr(d, "observer_stability", None)
    if d.K1 is None:
        fields.append(("K1", "not set"))
    if st is not None:
        fields.append(("observer (exact, constant delays)", st.summary()))
    net = getattr(d, "network", None)
    if net is not None:
        fields.append(("observer (exact network roots)", " ".join(net.summary().split())[:300]))
    cert = getattr(d, "certificate", None)
    if cert is not None:
        fields.append(("K1 certificate", " ".join(str(cert).split())[:200]))
    matrices: list[Matrix] = [] if d.K1 is None else [("K<sub>1</sub>", "K_1", d.K1)]
    Gs = getattr(d, "G", None)
    Gs = list(Gs) if Gs is not None else [None] * N
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i in range(N):
        key = _fingerprint(d.E[i], d.F[i], d.K2[i], d.K3[i], Gs[i])
        groups.setdefault(key, []).append(i)
    sections = []
    for idx in list(groups.values())[:MAX_GROUPS]:
        i = idx[0]
        who = ("follower " if len(idx) == 1 else "followers ") + listing([fn[j] for j in idx])
        dd = pr.follower_data[i]
        poles = np.sort_complex(np.linalg.eigvals(dd.A + dd.B @ d.K2[i]))
        f = [("n, m", f"{dd.n}, {dd.m}"),
             ("eig(A + B K2)", listing([fmt(s, 4) for s in poles]))]
        feas = d.feasibility[i] if i < len(d.feasibility) else None
        if feas is not None:
            f.append(("formation feasibility (21)", "holds" if feas.feasible else "FAILS"))
        m: list[Matrix] = [("E", "E", d.E[i]), ("F", "F", d.F[i]),
                           ("K<sub>2</sub>", "K_2", d.K2[i]), ("K<sub>3</sub>", "K_3", d.K3[i])]
        if Gs[i] is not None:
            m.append(("G", "G", Gs[i]))
        sections.append((who, f, m))
    note = None
    if len(groups) > MAX_GROUPS:
        rest = sum(len(v) for v in list(groups.values())[MAX_GROUPS:])
        note = (f"... {len(groups) - MAX_GROUPS} more gain groups ({rest} followers); "
                "see design.E[i], design.K2[i] ... (0-based i)")
    title = f"TVOF design (Algorithm 1): {N} followers"
    return title, fields, matrices, sections, note


def design_html(design: Any) -> str:
    """Notebook HTML of a :class:`~tvof_control.Design` (``_repr_html_``).

    The options and diagnostics (K2 method, lambda range, delay, the exact observer
    margin, the certificate when present), K1, and per group of followers with
    equal gains: E, F, K2, K3 (and the output-feedback gain G when present), the
    closed-loop poles and formation feasibility. At most :data:`MAX_GROUPS` groups.

    Parameters
    ----------
    design : Design

    Returns
    -------
    str

    Examples
    --------
    >>> import tvof_control as tv
    >>> design_html(tv.examples.example1().design())[:60]
    '<div class="tvof-report"><strong>TVOF design (Algorithm 1): '
    """
    title, fields, matrices, sections, note = _design_report(design)
    return render_html(title, fields, matrices, sections=sections, note=note)


def design_latex(design: Any) -> str:
    """The report of :func:`design_html` in LaTeX (``_repr_latex_``).

    Parameters
    ----------
    design : Design

    Returns
    -------
    str

    Examples
    --------
    >>> import tvof_control as tv
    >>> design_latex(tv.examples.example1().design()).startswith("$$")
    True
    """
    title, fields, matrices, sections, note = _design_report(design)
    return render_latex(title, fields, matrices, sections=sections, note=note)


def design_text_lines(design: Any, info: Any = None, elsewhere: str = "summary.json"
                      ) -> list[str]:
    """The Design section of a run's text summary (``summary.txt``), line by line.

    The problem's size and agents, beta, the Laplacian eigenvalue range, the delay, K1
    and the exact observer check, then per group of followers whose values print the
    same: E, F, the regulator residual, K2, K3, the closed-loop poles, formation
    feasibility (and the output-feedback gain G). At most :data:`MAX_AGENTS` groups;
    matrices too large to print are named with their shape and ``elsewhere``.

    Parameters
    ----------
    design : Design
    info : ProblemInfo, optional
        The agents' and topologies' names (default: those of ``design.problem``).
    elsewhere : str, default "summary.json"
        Where the matrices and followers not printed are found.

    Returns
    -------
    list of str

    Examples
    --------
    >>> import tvof_control as tv
    >>> design_text_lines(tv.examples.example1().design())[0]
    'Design (Algorithm 1): N = 4 followers, M = 3 leaders, q = 3, p = 3'
    """
    d = design
    info = ProblemInfo.from_problem(d.problem) if info is None else info
    pr = d.problem
    lines = [f"Design (Algorithm 1): N = {pr.N} followers, M = {pr.M} leaders, q = {pr.q}, "
             f"p = {pr.p}"]
    lines += wrap(f"followers: {listing(info.follower_names)}; leaders: "
                  f"{listing(info.leader_names)}")
    lines += wrap(f"beta (leader weights): {nums(d.beta, 6)}")
    n_top = len(pr.topologies)
    tops = f"{n_top} topolog{'y' if n_top == 1 else 'ies'} ({listing(info.topology_names)})"
    if d.lambda_range is None:
        lines += wrap(f"Laplacian eigenvalues over {tops}: none real -- {DIRECTED_NOTE}")
    else:
        lo, hi = d.lambda_range
        lines += wrap(f"Laplacian eigenvalues over {tops}: lambda in [{lo:.6g}, {hi:.6g}]")
    lines += wrap(f"delay: {delay_words(pr.delay)}")
    lines.append(f"  K2 by: {d.k2_method}")
    if d.K1 is None:
        lines.append("  K1: not set")
    else:
        lines += matrix_lines("K1 (observer gain)", d.K1, "  ", elsewhere)
    st = d.observer_stability
    if st is not None:
        if st.zero_delay_abscissa >= 0:
            text = (f"observer check (exact): K1 does NOT stabilize the observer even without "
                    f"delay (max Re eig(S - lambda K1) = {st.zero_delay_abscissa:.4g} at "
                    f"lambda = {st.lambda_worst:.6g})")
        elif not np.isfinite(st.margin):
            text = "observer check (exact): no constant delay destabilizes the observer"
        else:
            verdict = ("stable for every constant delay up to sigma" if st.stable else
                       "NOT stable for every constant delay up to sigma")
            text = (f"observer check (exact, constant delays): {verdict}; delay margin "
                    f"{st.margin:.6g} s at lambda = {st.lambda_at_margin:.6g} (sigma = "
                    f"{st.sigma:g} s is {st.sigma / st.margin:.3f} of it)")
        lines += wrap(text)
    # followers whose values print the same are shown once, with the others' names
    groups: dict[tuple[str, ...], list[int]] = {}
    for i in range(pr.N):
        groups.setdefault(tuple(_follower_lines(d, i, elsewhere)), []).append(i)
    for k, (body, idx) in enumerate(groups.items()):
        if k == MAX_AGENTS:
            lines.append(f"  ... {len(groups) - k} more followers with other values (in "
                         f"{elsewhere})")
            break
        fd = pr.follower_data[idx[0]]
        lines.append(f"  {info.follower_names[idx[0]]} (n = {fd.n}, m = {fd.m}):")
        lines += body[1:]
        if len(idx) > 1:
            lines += wrap("the same values for " + listing([info.follower_names[i]
                                                             for i in idx[1:]]), "    ")
    return lines


def _follower_lines(d: Any, i: int, elsewhere: str) -> list[str]:
    """The gains and diagnostics of follower ``i`` (without its name)."""
    fd = d.problem.follower_data[i]
    reg, fe = d.regulator[i], d.feasibility[i]
    lines = [f"n = {fd.n}, m = {fd.m}"]      # part of the comparison, not printed
    at = {"elsewhere": elsewhere}
    lines += matrix_lines("E", d.E[i], **at) + matrix_lines("F", d.F[i], **at)
    lines.append(f"    regulator residual {reg.residual:.2e}"
                 + ("" if reg.unique else f" (minimum-norm, nullity {reg.nullity})"))
    lines += matrix_lines("K2", d.K2[i], **at) + matrix_lines("K3 = F - K2 E", d.K3[i], **at)
    lines += wrap(f"eig(A + B K2): {nums(np.sort_complex(d.closed_loop_poles[i]))}", "    ")
    lines.append(f"    feasibility (21): {'holds' if fe.feasible else 'FAILS'}, tail residual "
                 f"{fe.tail_residual:.1e}")
    G = getattr(d, "G", None)
    if G and G[i] is not None:
        method = d.G_method[i] if getattr(d, "G_method", None) else "given"
        lines += matrix_lines(f"output feedback: local observer gain G (by {method})", G[i],
                              **at)
        lines += wrap(f"eig(A - G C): {nums(np.sort_complex(d.estimation_poles[i]))}", "    ")
    return lines


def design_summary(design: Any) -> str:
    """A readable account of every step of Algorithm 1 (:meth:`Design.summary
    <tvof_control.synthesis.Design.summary>`, ``str(design)``).

    The problem's size, beta, the Laplacian eigenvalue range, the delay, the K2 method,
    K1 with the exact observer check and its certificate, then per follower E, F, the
    regulator residual, K2, K3, the closed-loop poles and formation feasibility (and the
    output-feedback gain G).

    Examples
    --------
    >>> import tvof_control as tv
    >>> design_summary(tv.examples.example1().design()).splitlines()[0]
    'TVOF design: N=4 followers, M=3 leaders, q=3, p=3'
    """
    pr = design.problem
    np_opts = {"precision": 4, "suppress_small": True, "max_line_width": 100}

    def mat(a: np.ndarray, indent: str = "      ") -> str:
        a = np.asarray(a, dtype=float)
        a = np.where(np.abs(a) <= 1e-12 * max(1.0, float(np.abs(a).max(initial=0.0))), 0.0, a)
        return indent + np.array2string(a, **np_opts).replace("\n", "\n" + indent)

    if design.lambda_range is None:
        lam = (f"  spectrum of L^F over {len(pr.topologies)} topologies: complex "
               "(directed topologies)")
    else:
        lam = (f"  lambda range of L^F over {len(pr.topologies)} topologies: "
               f"[{design.lambda_range[0]:.6g}, {design.lambda_range[1]:.6g}]")
    lines = [f"TVOF design: N={pr.N} followers, M={pr.M} leaders, q={pr.q}, p={pr.p}",
             f"  beta = {np.array2string(design.beta, precision=6)}",
             lam,
             f"  delay: {pr.delay!r}",
             f"  K2 by {design.k2_method}"]
    if not pr.uniform_delay:
        lines.append(f"  {len(pr.delay_groups)} delay groups")
    if design.K1 is not None:
        lines += ["  K1 (observer gain):", mat(design.K1)]
    else:
        lines.append("  K1: not set")
    if design.observer_stability is not None:
        lines.append("  " + design.observer_stability.summary())
    if design.network is not None:
        lines.append("  " + design.network.summary())
    if design.is_network and design.K1 is not None:
        cert = design.certificate
        if cert is None or not cert.feasible:
            lines.append("  K1 has NO network-level LMI certificate; best exact margin "
                         f"theta* = {design.network.margin[0]:.6g}")
        if cert is not None:
            lines.append("  K1 network certificate: "
                         + cert.summary().replace("\n", "\n    "))
    elif design.certificate is not None:
        lines.append("  K1 certificate: " + str(design.certificate).replace("\n", "\n    "))
    for i, d in enumerate(pr.follower_data):
        reg, fe = design.regulator[i], design.feasibility[i]
        poles = np.sort_complex(design.closed_loop_poles[i])
        lines += [
            f"  {d.label} (n={d.n}, m={d.m}):",
            "    E =", mat(design.E[i]), "    F =", mat(design.F[i]),
            f"    regulator residual {reg.residual:.2e}"
            + ("" if reg.unique else f" (minimum-norm, nullity {reg.nullity})"),
            "    K2 =", mat(design.K2[i]), "    K3 = F - K2 E =", mat(design.K3[i]),
            f"    eig(A + B K2) = {np.array2string(poles, precision=4)}",
            f"    feasibility (21): {'holds' if fe.feasible else 'FAILS'}, tail residual "
            f"{fe.tail_residual:.1e}",
        ]
        if design.G and design.G[i] is not None:
            obs = np.sort_complex(design.estimation_poles[i])
            method = design.G_method[i] if design.G_method else "given"
            lines += [f"    output feedback, local observer gain G (by {method}) =",
                      mat(design.G[i]),
                      f"    eig(A - G C) = {np.array2string(obs, precision=4)}"]
    return "\n".join(lines)

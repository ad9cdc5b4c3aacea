"""What a person reads: agent names in the paper's numbering, and rich notebook output.

Two parts:

* **Names.** The Python API indexes followers and leaders from 0. Everything a person
  reads -- figures, legends, notebook reports -- names an agent by the ``name`` of its
  ``control.StateSpace`` system when it was given one, and otherwise as the paper
  numbers agents: followers ``"follower 1"`` .. ``"follower N"``, leaders
  ``"leader N+1"`` .. ``"leader N+M"`` (:func:`agent_names`). :class:`ProblemInfo`
  carries those names, the signal labels and the few matrices the plots need (beta,
  S, U), so that a :class:`~tvof_control.simulation.Simulation` can be drawn and
  labelled without its problem.
* **Rich output.** :func:`matrix_html` / :func:`matrix_latex` render a matrix as an
  HTML table or a LaTeX ``bmatrix`` with a size cap (a matrix larger than
  :data:`MAX_ROWS` x :data:`MAX_COLS` is shown by its shape and its corner entries, so
  that a notebook does not hang on a large problem -- python-control issue #278);
  :func:`render_html` / :func:`render_latex` lay out a titled report of fields and
  matrices (used by ``TVOFProblem``, ``Design`` and the LMI certificate's
  ``_repr_html_`` / ``_repr_latex_``). The cost of a report is bounded by the caps, not
  by N.

Nothing here imports more than numpy.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

__all__ = [
    "MAX_ROWS", "MAX_COLS", "MAX_AGENTS", "MAX_GROUPS",
    "ProblemInfo", "agent_names", "default_agent_names",
    "matrix_html", "matrix_latex", "render_html", "render_latex",
    "problem_html", "problem_latex", "design_html", "design_latex",
]

#: Largest matrix shown in full (rows, columns); larger ones show their corners.
MAX_ROWS = 8
MAX_COLS = 8
#: Rows of an agent table before "... and n more".
MAX_AGENTS = 8
#: Per-follower gain groups shown in a Design report before "... and n more".
MAX_GROUPS = 4

_AUTO_NAME = re.compile(r"sys\[\d+\]")


# ----------------------------------------------------------------------------- names
def _given_name(sys: Any) -> str | None:
    """The user-given name of a system, None for python-control's automatic ``sys[k]``."""
    name = getattr(sys, "name", None)
    if not name or _AUTO_NAME.fullmatch(str(name)):
        return None
    return str(name)


def default_agent_names(n_followers: int, n_leaders: int) -> tuple[tuple[str, ...],
                                                                   tuple[str, ...]]:
    """The paper's numbering: followers 1..N, leaders N+1..N+M.

    Parameters
    ----------
    n_followers, n_leaders : int

    Returns
    -------
    followers, leaders : tuple of str

    Examples
    --------
    >>> default_agent_names(2, 1)
    (('follower 1', 'follower 2'), ('leader 3',))
    """
    N, M = int(n_followers), int(n_leaders)
    return (tuple(f"follower {i + 1}" for i in range(N)),
            tuple(f"leader {N + k + 1}" for k in range(M)))


def _unique(names: list[str | None], defaults: Sequence[str]) -> tuple[str, ...]:
    """Given names where present, defaults elsewhere; a repeated name gets its number."""
    out = [n if n is not None else d for n, d in zip(names, defaults, strict=True)]
    seen: dict[str, int] = {}
    for n in out:
        seen[n] = seen.get(n, 0) + 1
    return tuple(f"{n} ({d.rsplit(' ', 1)[-1]})" if seen[n] > 1 else n
                 for n, d in zip(out, defaults, strict=True))


def agent_names(problem: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names of the followers and leaders of a problem, as figures and reports show them.

    The ``name`` of each agent's ``StateSpace`` when the user gave one (not
    python-control's automatic ``sys[k]``), otherwise the paper's numbering
    (:func:`default_agent_names`). A name used by two agents is suffixed with the
    agent's number, so that legends stay unambiguous.

    Parameters
    ----------
    problem : TVOFProblem, Design, Scenario or ProblemInfo

    Returns
    -------
    followers : tuple of str, length N
    leaders : tuple of str, length M

    Examples
    --------
    >>> import tvof_control as tv
    >>> agent_names(tv.examples.example2().problem)
    (('ugv1', 'ugv2', 'ugv3', 'ugv4'), ('uav1', 'uav2'))
    """
    if isinstance(problem, ProblemInfo):
        return problem.follower_names, problem.leader_names
    pr = _problem(problem)
    fd, ld = default_agent_names(len(pr.follower_data), len(pr.leaders))
    return (_unique([_given_name(s) for s in _follower_meta(pr)], fd),
            _unique([_given_name(s) for s in pr.leaders], ld))


class _Named:
    """What _given_name and _labels read, from a problem's plain per-follower data."""

    __slots__ = ("name", "input_labels", "output_labels", "state_labels")

    def __init__(self, name: Any, labels: Any) -> None:
        self.name = name
        self.input_labels, self.output_labels, self.state_labels = labels or (None,) * 3


def _follower_meta(pr: Any) -> list[Any]:
    """The followers' names and labels without building their StateSpace copies."""
    meta = getattr(pr, "_follower_meta", None)
    if meta is None:
        return list(pr.followers)
    return [_Named(name, labels) for name, labels in meta()]


def _problem(obj: Any) -> Any:
    """The TVOFProblem behind a Scenario, a Design or a problem (also for the plots)."""
    for _ in range(3):
        if hasattr(obj, "follower_data") and hasattr(obj, "switching"):
            return obj
        obj = getattr(obj, "problem", None)
        if obj is None:
            break
    raise TypeError("expected a TVOFProblem, a Design or a Scenario (an object with .problem)")


def _labels(sys: Any, attr: str, n: int, letter: str) -> tuple[str, ...]:
    labels = list(getattr(sys, attr, None) or [])
    return tuple(labels) if len(labels) == n else tuple(f"{letter}[{j}]" for j in range(n))


@dataclass(frozen=True, eq=False)
class ProblemInfo:
    """The names and the few matrices needed to label and draw a simulation.

    A light reference to a :class:`~tvof_control.TVOFProblem` (no callables, no
    topologies' matrices): what :meth:`Simulation.plot
    <tvof_control.simulation.Simulation.plot>` and ``to_timeresponse`` need when the
    problem itself is not at hand.

    Attributes
    ----------
    follower_names : tuple of str, length N
    leader_names : tuple of str, length M
        See :func:`agent_names`.
    output_labels, state_labels, input_labels : tuple of tuple of str
        Per follower, the signal names of its ``StateSpace`` (``y[0]`` ... by default).
    leader_state_labels : tuple of str, length q
        Signal names of the leaders' states (from the first leader).
    topology_names : tuple of str
        ``G.name`` or ``"topology j"`` (1-based) per topology.
    beta : ndarray, shape (M,)
    S : ndarray, shape (q, q)
    U : ndarray, shape (p, q)
    identity_outputs : bool
        Whether every follower has ``C_i = I`` (then the formation error
        ``V_i = x_i - E_i (zeta + h_i)`` equals the tracking error ``e_i``).
    """

    follower_names: tuple[str, ...]
    leader_names: tuple[str, ...]
    output_labels: tuple[tuple[str, ...], ...] = field(repr=False)
    state_labels: tuple[tuple[str, ...], ...] = field(repr=False)
    input_labels: tuple[tuple[str, ...], ...] = field(repr=False)
    leader_state_labels: tuple[str, ...] = field(repr=False)
    topology_names: tuple[str, ...]
    beta: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    U: np.ndarray = field(repr=False)
    identity_outputs: bool = False

    @classmethod
    def from_problem(cls, problem: Any) -> ProblemInfo:
        """Collect the names and matrices of a problem (or of a Design or Scenario).

        Parameters
        ----------
        problem : TVOFProblem, Design or Scenario

        Returns
        -------
        ProblemInfo

        Examples
        --------
        >>> import tvof_control as tv
        >>> info = ProblemInfo.from_problem(tv.examples.example1())
        >>> info.follower_names[0], info.leader_names, info.identity_outputs
        ('follower1', ('leader5', 'leader6', 'leader7'), True)
        """
        pr = _problem(problem)
        fn, ln = agent_names(pr)
        fd = pr.follower_data
        meta = _follower_meta(pr)
        outs = tuple(_labels(s, "output_labels", d.p, "y") for s, d in zip(meta, fd, strict=True))
        sts = tuple(_labels(s, "state_labels", d.n, "x") for s, d in zip(meta, fd, strict=True))
        ins = tuple(_labels(s, "input_labels", d.m, "u") for s, d in zip(meta, fd, strict=True))
        q = int(np.shape(pr.S)[0])
        lsl = _labels(pr.leaders[0], "state_labels", q, "x")
        ident = all(d.C.shape == (d.n, d.n) and np.array_equal(d.C, np.eye(d.n)) for d in fd)
        tops = tuple(G.name or f"topology {j + 1}" for j, G in enumerate(pr.topologies))
        return cls(fn, ln, outs, sts, ins, lsl, tops, _ro(pr.beta), _ro(pr.S), _ro(pr.U),
                   bool(ident))

    def to_json(self) -> dict[str, Any]:
        """A JSON-compatible dict (what :meth:`Simulation.save` stores).

        Returns
        -------
        dict
            Names, signal labels and the matrices as nested lists; :meth:`from_json`
            restores an equal object.
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    @classmethod
    def from_json(cls, data: Any) -> ProblemInfo:
        """Rebuild from :meth:`to_json` output; a malformed dict raises ValueError.

        Parameters
        ----------
        data : dict

        Returns
        -------
        ProblemInfo
        """
        if not isinstance(data, dict) or set(data) != {f.name for f in fields(cls)}:
            raise ValueError("not a ProblemInfo record (wrong or missing keys)")

        def names(v: Any) -> tuple[str, ...]:
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise ValueError("names must be lists of strings")
            return tuple(v)

        def mat(v: Any, ndim: int) -> np.ndarray:
            a = np.array(v, dtype=float)
            if a.ndim != ndim or not np.all(np.isfinite(a)):
                raise ValueError(f"expected a finite {ndim}-D array")
            return _ro(a)

        return cls(names(data["follower_names"]), names(data["leader_names"]),
                   tuple(names(v) for v in data["output_labels"]),
                   tuple(names(v) for v in data["state_labels"]),
                   tuple(names(v) for v in data["input_labels"]),
                   names(data["leader_state_labels"]), names(data["topology_names"]),
                   mat(data["beta"], 1), mat(data["S"], 2), mat(data["U"], 2),
                   bool(data["identity_outputs"]))

    @property
    def N(self) -> int:
        """Number of followers."""
        return len(self.follower_names)

    @property
    def M(self) -> int:
        """Number of leaders."""
        return len(self.leader_names)


def _ro(a: Any) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------- matrices
def _clean(a: np.ndarray) -> np.ndarray:
    """Entries below 1e-12 of the largest magnitude set to 0 (round-off shows as 0)."""
    big = float(np.abs(a).max(initial=0.0)) if a.size else 0.0
    return np.where(np.abs(a) <= 1e-12 * max(1.0, big), 0, a)


def _fmt(x: Any, precision: int) -> str:
    if isinstance(x, (complex, np.complexfloating)) and x.imag != 0:
        re_, im = _fmt(x.real, precision), _fmt(abs(x.imag), precision)
        return f"{re_}{'-' if x.imag < 0 else '+'}{im}j"
    x = float(np.real(x))
    if x == 0:
        return "0"
    return f"{x:.{precision}g}"


def _window(n: int, cap: int) -> tuple[list[int], bool]:
    """Indices shown out of n (first cap-1 and the last when n > cap), and whether cut."""
    if n <= cap:
        return list(range(n)), False
    return [*range(cap - 1), n - 1], True


def _as_matrix(a: Any) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1)
    elif arr.ndim > 2:
        raise ValueError(f"can only render 0-, 1- or 2-D arrays, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) and arr.dtype != bool:
        raise ValueError(f"can only render numeric arrays, got dtype {arr.dtype}")
    return arr


def matrix_html(a: Any, *, max_rows: int = MAX_ROWS, max_cols: int = MAX_COLS,
                precision: int = 4) -> str:
    """An HTML table of a matrix; larger than the cap, its corners and its shape.

    Parameters
    ----------
    a : array_like, shape (r, c), (c,) or ()
    max_rows, max_cols : int
        Shown in full up to this size; beyond it the first ``max - 1`` rows (columns),
        an ellipsis and the last one.
    precision : int, default 4
        Significant digits.

    Returns
    -------
    str

    Examples
    --------
    >>> print(matrix_html([[1.0, 0.5]]))  # doctest: +NORMALIZE_WHITESPACE
    <table class="tvof-matrix"><tr><td>1</td><td>0.5</td></tr></table>
    >>> "1000&times;3" in matrix_html(np.zeros((1000, 3)))
    True
    """
    arr = _as_matrix(a)
    r, c = arr.shape
    rows, rcut = _window(r, max_rows)
    cols, ccut = _window(c, max_cols)
    sub = _clean(arr[np.ix_(rows, cols)]) if arr.size else arr
    out = ['<table class="tvof-matrix">']
    for n in range(len(rows)):
        if rcut and n == len(rows) - 1:
            out.append("<tr>" + "".join("<td>&#8942;</td>" for _ in cols)
                       + ("<td></td>" if ccut else "") + "</tr>")
        cells = [f"<td>{_fmt(sub[n, k], precision)}</td>" for k in range(len(cols))]
        if ccut:
            cells.insert(len(cols) - 1, "<td>&#8943;</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    if rcut or ccut:
        out.append(f'<caption style="caption-side:bottom">{r}&times;{c}</caption>')
    out.append("</table>")
    return "".join(out)


def matrix_latex(a: Any, *, max_rows: int = MAX_ROWS, max_cols: int = MAX_COLS,
                 precision: int = 4) -> str:
    """A LaTeX ``bmatrix`` of a matrix (math mode, no delimiters); capped like
    :func:`matrix_html`, a cut matrix shows ``\\cdots``/``\\vdots`` and its shape as a
    subscript.

    Parameters
    ----------
    a : array_like, shape (r, c), (c,) or ()
    max_rows, max_cols, precision : int
        As in :func:`matrix_html`.

    Returns
    -------
    str

    Examples
    --------
    >>> matrix_latex([[1.0, 0.0], [0.0, -2.5]])
    '\\\\begin{bmatrix}1 & 0 \\\\\\\\ 0 & -2.5\\\\end{bmatrix}'
    """
    arr = _as_matrix(a)
    r, c = arr.shape
    rows, rcut = _window(r, max_rows)
    cols, ccut = _window(c, max_cols)
    sub = _clean(arr[np.ix_(rows, cols)]) if arr.size else arr
    lines = []
    for n in range(len(rows)):
        if rcut and n == len(rows) - 1:
            dots = [r"\vdots"] * len(cols)
            if ccut:
                dots.insert(len(cols) - 1, r"\ddots")
            lines.append(" & ".join(dots))
        cells = [_fmt(sub[n, k], precision).replace("j", "i") for k in range(len(cols))]
        if ccut:
            cells.insert(len(cols) - 1, r"\cdots")
        lines.append(" & ".join(cells))
    body = r"\begin{bmatrix}" + r" \\ ".join(lines) + r"\end{bmatrix}"
    if rcut or ccut:
        body += rf"_{{{r}\times {c}}}"
    return body


# ----------------------------------------------------------------------------- reports
_TEX_SPECIAL = {"\\": r"\backslash ", "{": r"\{", "}": r"\}", "#": r"\#", "$": r"\$",
                "%": r"\%", "&": r"\&", "_": r"\_", "^": r"\hat{}", "~": r"\sim "}


def _tex_text(s: str) -> str:
    """Plain text inside ``\\text{...}``."""
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in str(s))


Field = tuple[str, Any]
Matrix = tuple[str, str, Any]


def render_html(title: str, fields: Sequence[Field] = (), matrices: Sequence[Matrix] = (), *,
                sections: Sequence[tuple[str, Sequence[Field], Sequence[Matrix]]] = (),
                note: str | None = None) -> str:
    """A titled HTML report: a table of fields, then matrices side by side.

    The renderer shared by the notebook output of ``TVOFProblem``, ``Design`` and the
    LMI certificate.

    Parameters
    ----------
    title : str
    fields : sequence of (str, object)
        Label and value (``str()`` of it, HTML-escaped), one row each.
    matrices : sequence of (str, str, array_like)
        ``(html_name, latex_name, matrix)``; rendered with :func:`matrix_html` (the
        HTML name may contain markup such as ``K<sub>1</sub>``).
    sections : sequence of (str, fields, matrices)
        Sub-reports with a heading each (e.g. one per follower group).
    note : str, optional
        A closing line (escaped).

    Returns
    -------
    str
    """
    out = ['<div class="tvof-report">', f"<strong>{html.escape(title)}</strong>"]
    out += _html_body(fields, matrices)
    for head, f, m in sections:
        out.append(f'<div style="margin-top:0.4em"><em>{html.escape(head)}</em>')
        out += _html_body(f, m)
        out.append("</div>")
    if note:
        out.append(f"<div><small>{html.escape(note)}</small></div>")
    out.append("</div>")
    return "".join(out)


def _html_body(fields: Sequence[Field], matrices: Sequence[Matrix]) -> list[str]:
    out = []
    if fields:
        out.append('<table class="tvof-fields">')
        out += [f'<tr><th style="text-align:left">{html.escape(str(k))}</th>'
                f'<td style="text-align:left">{html.escape(str(v))}</td></tr>'
                for k, v in fields]
        out.append("</table>")
    if matrices:
        out.append('<div style="display:flex;flex-wrap:wrap;gap:1.2em;align-items:center">')
        out += [f'<div style="display:flex;align-items:center;gap:0.3em">{name} = '
                f"{matrix_html(a)}</div>" for name, _, a in matrices]
        out.append("</div>")
    return out


def render_latex(title: str, fields: Sequence[Field] = (), matrices: Sequence[Matrix] = (), *,
                 sections: Sequence[tuple[str, Sequence[Field], Sequence[Matrix]]] = (),
                 note: str | None = None) -> str:
    """The report of :func:`render_html` as one LaTeX display (``$$...$$``).

    Fields are ``\\text{}`` lines, matrices :func:`matrix_latex` with their LaTeX name;
    the output renders with MathJax and KaTeX.

    Parameters
    ----------
    title, fields, matrices, sections, note
        As in :func:`render_html`.

    Returns
    -------
    str
    """
    rows = [rf"\textbf{{{_tex_text(title)}}}"]
    rows += _latex_body(fields, matrices)
    for head, f, m in sections:
        rows.append(rf"\textit{{{_tex_text(head)}}}")
        rows += _latex_body(f, m)
    if note:
        rows.append(rf"\text{{{_tex_text(note)}}}")
    return "$$\\begin{array}{l}\n" + " \\\\\n".join(rows) + "\n\\end{array}$$"


def _latex_body(fields: Sequence[Field], matrices: Sequence[Matrix]) -> list[str]:
    rows = [rf"\text{{{_tex_text(k)}: {_tex_text(v)}}}" for k, v in fields]
    if matrices:
        rows.append(r",\quad ".join(f"{tex} = {matrix_latex(a)}" for _, tex, a in matrices))
    return rows


# ----------------------------------------------------------------------------- problem
def _listing(items: Sequence[Any], cap: int = MAX_AGENTS) -> str:
    items = list(items)
    if len(items) <= cap:
        return ", ".join(map(str, items))
    return ", ".join(map(str, items[:cap])) + f", ... ({len(items) - cap} more)"


def _count_edges(G: Any) -> int:
    W = getattr(G, "W_F_sparse", None)
    if W is not None:
        nnz = int(W.nnz)
    else:
        nnz = int(np.count_nonzero(G.W_F))
    return nnz if getattr(G, "directed", False) else nnz // 2


def _problem_report(problem: Any) -> tuple[str, list[Field], list[Matrix], list[Any]]:
    pr = problem
    fn, ln = agent_names(pr)
    N, M = pr.N, pr.M
    fd = pr.follower_data
    # followers grouped by their sizes: a swarm of 1000 shows a few lines
    kinds: dict[tuple[int, int], list[str]] = {}
    for name, d in zip(fn, fd, strict=True):
        kinds.setdefault((d.n, d.m), []).append(name)
    fields: list[Field] = [("followers", f"N = {N}, outputs p = {pr.p}")]
    fields += [(f"  n = {n}, m = {m}", f"{len(v)} follower{'s' * (len(v) > 1)}: {_listing(v)}")
               for (n, m), v in kinds.items()]
    fields.append(("leaders", f"M = {M}, q = {pr.q}: {_listing(ln)}"))
    # directed topologies: complex spectra, no real range (network-level analysis)
    lam_text = ("complex (directed topologies: network-level analysis)"
                if getattr(pr, "directed", False) else
                "lambda in [{:.6g}, {:.6g}]".format(*pr.lambda_range))
    sw = pr.switching
    names = []
    for j, G in enumerate(pr.topologies):
        nm = G.name or f"topology {j + 1}"
        names.append(nm)
        kind = "directed" if getattr(G, "directed", False) else "undirected"
        inf = [fn[i] for i in G.informed]
        fields.append((f"topology {nm}", f"{kind}, {_count_edges(G)} links, informed: "
                                         f"{_listing(inf)}"))
    seq = [f"{names[int(j)]} at {t:g} s" for t, j in zip(sw.switch_times, sw.sequence,
                                                        strict=True)]
    fields += [
        ("switching", _listing(seq) + (f" (dwell time {sw.dwell_time:g} s)"
                                       if np.isfinite(sw.dwell_time) else "")),
        ("Laplacian eigenvalues", lam_text),
        ("beta (leader weights)", _listing(np.round(np.asarray(pr.beta, float), 6).tolist())),
        ("delay", _delay_text(pr.delay)),
        ("formation", f"h(t) of shape {pr.formation.shape}, h' by "
                      f"{pr.formation.derivative_method}"),
    ]
    matrices: list[Matrix] = [("S", "S", pr.S), ("U", "U", pr.U)]
    title = f"TVOF problem: {N} followers, {M} leaders, {len(pr.topologies)} topologies"
    return title, fields, matrices, []


def _delay_text(delay: Any) -> str:
    sigma = getattr(delay, "sigma", None)
    delta = getattr(delay, "delta", None)
    if sigma is None or delta is None:
        return str(delay)
    kind = "constant" if getattr(delay, "is_constant", False) else "time-varying"
    return f"{kind}, 0 <= tau(t) <= sigma = {sigma:g}, |tau'(t)| <= delta = {delta:g}"


def problem_html(problem: Any) -> str:
    """Notebook HTML of a :class:`~tvof_control.TVOFProblem` (``_repr_html_``).

    Agents (grouped by size, names as :func:`agent_names`), topologies, switching,
    the Laplacian spectrum range, beta, the delay, the formation, and S and U.
    Bounded cost: agent listings are capped at :data:`MAX_AGENTS`, matrices at
    :data:`MAX_ROWS` x :data:`MAX_COLS`.

    Parameters
    ----------
    problem : TVOFProblem

    Returns
    -------
    str
    """
    title, fields, matrices, sections = _problem_report(problem)
    return render_html(title, fields, matrices, sections=sections)


def problem_latex(problem: Any) -> str:
    """The report of :func:`problem_html` in LaTeX (``_repr_latex_``).

    Parameters
    ----------
    problem : TVOFProblem

    Returns
    -------
    str
    """
    title, fields, matrices, sections = _problem_report(problem)
    return render_latex(title, fields, matrices, sections=sections)


# ----------------------------------------------------------------------------- design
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
        ("delay", _delay_text(pr.delay)),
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
        who = ("follower " if len(idx) == 1 else "followers ") + _listing([fn[j] for j in idx])
        dd = pr.follower_data[i]
        poles = np.sort_complex(np.linalg.eigvals(dd.A + dd.B @ d.K2[i]))
        f = [("n, m", f"{dd.n}, {dd.m}"),
             ("eig(A + B K2)", _listing([_fmt(s, 4) for s in poles]))]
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
    """
    title, fields, matrices, sections, note = _design_report(design)
    return render_latex(title, fields, matrices, sections=sections, note=note)

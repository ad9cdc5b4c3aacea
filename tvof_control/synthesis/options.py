"""The options of :func:`~tvof_control.synthesis.design`, checked at the boundary.

Every option is validated before any step of Algorithm 1 runs: types (a method name, a
real matrix, a list of numbers, a mapping), shapes, finiteness, and the definiteness
that the LQR and Kalman gains need (``Q >= 0``, ``R > 0``, ``QN >= 0``, ``RN > 0``).
An invalid option is a :class:`~tvof_control.errors.TVOFError` naming the argument,
the follower where it is per follower, and what would be valid. Nothing is cast
silently: complex entries are refused, not truncated to their real parts. An option
that is valid but has no effect with the others (``poles`` with ``K2="lqr"``,
``lmi_options`` with a given K1, ...) is reported by :func:`validate` as a sentence for
one :class:`~tvof_control.errors.UnusedOptionWarning`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import GainError, LMIOptionError, ShapeError
from ..model.agents import agent_label, agent_numbers
from . import deferred

# Internal-but-public (io.scenario uses it): no __all__, so none of this is user API.

# Relative tolerances: asymmetry of a quadratic weight, and the eigenvalue threshold of
# its (semi)definiteness, both relative to the weight's largest |eigenvalue|.
SYMMETRY_RTOL = 1e-10
DEFINITE_RTOL = 1e-12

_SEQUENCES = (list, tuple, np.ndarray)
_K2_FORMS = ('"place", "lqr", one real (m_i, n_i) matrix for every follower, or a list of N '
             "such matrices")
_G_FORMS = 'None, "place", "lqe", an (n_i, p) matrix, or a list of N of these'


def describe(v: Any) -> str:
    """A short description of a value for an error message ("the string 'abc'")."""
    if v is None:
        return "None"
    if isinstance(v, (bool, np.bool_)):
        return f"the boolean {bool(v)}"
    if isinstance(v, (complex, np.complexfloating)):
        return f"the complex number {complex(v)!r}"
    if isinstance(v, (int, float, np.integer, np.floating)):
        return f"the number {v!r}" if not isinstance(v, np.generic) else f"the number {v.item()!r}"
    if isinstance(v, (str, bytes)):
        text = repr(v[:40]) + ("..." if len(v) > 40 else "")
        return f"the string {text}"
    if isinstance(v, Mapping):
        return f"a {type(v).__name__} with keys {list(v)[:8]}"
    if isinstance(v, np.ndarray):
        return f"an array of shape {v.shape} and dtype {v.dtype}"
    if isinstance(v, (list, tuple)):
        return f"a {type(v).__name__} of {len(v)} entries"
    return f"a {type(v).__name__}"


def _row_lengths(v: Any) -> list[int] | None:
    if isinstance(v, (list, tuple)) and all(isinstance(r, _SEQUENCES) for r in v):
        return [len(r) for r in v]
    return None


def real_matrix(v: Any, what: str, expect: str, *, scalar_ok: bool = False,
                error: type[Exception] = GainError) -> np.ndarray:
    """``v`` as a finite real float array of ndim 2 (1-D: one row), or an error.

    Parameters
    ----------
    v : array_like
    what : str
        The argument (and follower) for messages, e.g. ``"follower 2: K2"``.
    expect : str
        What would be valid, e.g. ``"2 x 3 matrix"``.
    scalar_ok : bool
        Accept a number as a 1 x 1 matrix.
    error : exception type
        Raised for a wrong type (non-numeric, complex, boolean) or non-finite entries;
        a wrong dimension or ragged rows are a :class:`ShapeError`.
    """
    scalar = isinstance(v, (int, float, complex, np.number)) and not isinstance(
        v, (bool, np.bool_))
    if (v is None or isinstance(v, (str, bytes, bool, np.bool_, Mapping, set, frozenset))
            or (scalar and not scalar_ok and not isinstance(v, (complex, np.complexfloating)))):
        hint = (f" (a 1 x 1 matrix is written [[{v!r}]])" if scalar else "")
        raise error(f"{what} must be a real {expect}, got {describe(v)}{hint}")
    try:
        a = np.asarray(v)
    except (ValueError, TypeError):
        lengths = _row_lengths(v)
        got = f"rows of different lengths {lengths}" if lengths else describe(v)
        raise ShapeError(f"{what} must be a real {expect}, got {got}") from None
    if a.dtype.kind == "c" or (a.dtype == object and any(
            isinstance(x, (complex, np.complexfloating)) for x in a.ravel())):
        raise error(f"{what} has complex entries; it must be a real {expect} (complex values "
                    "are refused, not cast to their real parts)")
    if a.dtype == object:
        lengths = _row_lengths(v)
        if lengths and len(set(lengths)) > 1:
            raise ShapeError(f"{what} must be a real {expect}, got rows of different lengths "
                             f"{lengths}")
    if a.dtype.kind not in "iuf":
        raise error(f"{what} must be a real {expect}, got entries of type "
                    f"{'boolean' if a.dtype.kind == 'b' else a.dtype}")
    if a.ndim > 2:
        raise ShapeError(f"{what} must be a real {expect}, got an array of shape {a.shape}")
    if a.size == 0:
        raise ShapeError(f"{what} must be a real {expect}, got an empty array")
    a = np.atleast_2d(a.astype(float))
    if not np.all(np.isfinite(a)):
        raise error(f"{what} contains NaN or infinite entries")
    return a


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, complex, np.number)) and not isinstance(x, (bool, np.bool_))


def is_pole_list(v: Any) -> bool:
    """One list of poles (for every follower), as opposed to a list of per-follower lists."""
    if isinstance(v, np.ndarray):
        return v.ndim == 1
    return isinstance(v, (list, tuple)) and not any(
        x is None or isinstance(x, _SEQUENCES) for x in v)


def pole_list(v: Any, what: str) -> np.ndarray:
    """A list of finite numbers as a complex 1-D array, or a GainError naming ``what``."""
    if isinstance(v, np.ndarray):
        if v.ndim != 1 or v.dtype.kind not in "iufc":
            raise GainError(f"{what} must be a list of numbers, got {describe(v)}")
        vals = list(v)
    elif isinstance(v, (list, tuple)):
        vals = list(v)
    else:
        raise GainError(f"{what} must be a list of numbers (complex poles as Python complex "
                        f"numbers, e.g. -1+2j), got {describe(v)}")
    for k, x in enumerate(vals):
        if not _is_number(x):
            hint = (" (complex poles are Python complex numbers, e.g. -1+2j, not strings)"
                    if isinstance(x, str) else "")
            raise GainError(f"{what}[{k}] must be a number, got {describe(x)}{hint}")
        z = complex(x)
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise GainError(f"{what}[{k}] = {z!r}: poles must be finite")
    return np.array([complex(x) for x in vals], dtype=complex)


def weight(v: Any, what: str, k: int, symbol: str, *, definite: bool) -> np.ndarray | None:
    """A quadratic weight or noise covariance: k x k, real, symmetric, >= 0 (or > 0).

    None stays None (the caller's default, the identity). The definiteness is decided on
    the eigenvalues of the symmetric matrix, relative to its largest |eigenvalue|, and
    a failure gives the smallest eigenvalue.
    """
    if v is None:
        return None
    W = real_matrix(v, what, f"{k} x {k} matrix", scalar_ok=True)
    if W.shape != (k, k):
        raise ShapeError(f"{what} must be {k} x {k}, got {W.shape}")
    scale = float(np.max(np.abs(W)))
    asym = float(np.max(np.abs(W - W.T)))
    if asym > SYMMETRY_RTOL * scale:
        raise GainError(f"{what} must be symmetric, got max |{symbol} - {symbol}^T| = "
                        f"{asym:.3g} (max |{symbol}| = {scale:.3g})")
    W = 0.5 * (W + W.T)
    ev = np.linalg.eigvalsh(W)
    lo, big = float(ev[0]), float(np.max(np.abs(ev)))
    if definite and not lo > DEFINITE_RTOL * big:
        tiny = (f" (not above {DEFINITE_RTOL:g} x its largest, {big:.6g}: numerically "
                "singular)" if lo > 0 else "")
        raise GainError(f"{what} must be positive definite ({symbol} > 0): its smallest "
                        f"eigenvalue is {lo:.6g}{tiny}")
    if not definite and lo < -DEFINITE_RTOL * big:
        raise GainError(f"{what} must be positive semidefinite ({symbol} >= 0): its smallest "
                        f"eigenvalue is {lo:.6g}")
    return W


def expand(value: Any, N: int, name: str, *, is_single: Callable[[Any], bool],
           forms: str) -> list[Any]:
    """One value for all followers, or a list of N values (anything else: an error)."""
    if is_single(value):
        return [value] * N
    if not isinstance(value, _SEQUENCES):
        raise GainError(f"{name} must be {forms}; got {describe(value)}")
    vals = list(value)
    if len(vals) != N:
        raise ShapeError(f"{name}: expected one value for all followers or a list of N = {N}, "
                         f"got {len(vals)}")
    return vals


def _depth(v: Any) -> int:
    """Nesting depth of a (possibly ragged) nest of sequences; arrays count their ndim."""
    if isinstance(v, np.ndarray):
        return v.ndim
    if isinstance(v, (list, tuple)):
        return 1 + (_depth(v[0]) if len(v) else 0)
    return 0


def is_matrix(v: Any) -> bool:
    """One matrix (or None) for every follower, as opposed to a list of per-follower values."""
    return v is None or _depth(v) == 2 or (_is_number(v) and not isinstance(v, str))


#: lmi_options of design() that only the network LMI (directed / per-link delay problems) has
NETWORK_ONLY_LMI_OPTIONS = ("structure", "merge_groups")


def lmi_option_names() -> tuple[str, ...]:
    """The keyword options of :func:`tvof_control.lmi.observer_gain` (imports cvxpy)."""
    import inspect

    params = inspect.signature(deferred.load_lmi().observer_gain).parameters
    return tuple(list(params)[4:])  # after S, lambda_range, sigma, delta


def check_network_structure(structure: Any, name: str = "lmi_options['structure']") -> Any:
    """``lmi_options["structure"]``: "auto", one of the network LMI's structures or a
    non-empty sequence of them (LMIOptionError otherwise, before any work). ``name``: how
    the message calls the option (a scenario file gives its key, ``design.lmi.structure``)."""
    # cvxpy loads only when an LMI is asked for
    return deferred.load_lmi().options.check_structure(structure, name)


def network_only_message(only: Sequence[str], name: str = "lmi_options") -> str:
    """Why the network LMI's own options are refused on the paper's problem class."""
    return (f"{name} {', '.join(map(repr, only))}: an option of the network LMI, "
            "for directed or per-link delay problems only; this problem (undirected "
            "topologies, one delay) uses tvof_control.lmi.observer_gain, whose options "
            f"are {', '.join(lmi_option_names())}")


@dataclass(frozen=True)
class Options:
    """The validated options of one design() call, per follower where they are."""

    k2_method: str                          # "place" | "lqr" | "given"
    poles: list[np.ndarray | None]          # with "place"
    Q: list[np.ndarray | None]              # with "lqr" (None: identity)
    R: list[np.ndarray | None]
    K2: list[np.ndarray | None]             # with "given" (shape checked by check_k2)
    K1: np.ndarray | str | None             # (q, q), "lmi" or None
    lmi_options: dict[str, Any]
    window: tuple[float, float] | None
    G_method: tuple[str | None, ...]        # None | "place" | "lqe" | "given"
    G: list[np.ndarray | None]              # with "given"
    observer_poles: list[np.ndarray | None]
    QN: list[np.ndarray | None]
    RN: list[np.ndarray | None]
    unused: tuple[str, ...]                 # sentences for one UnusedOptionWarning


def _window(v: Any) -> tuple[float, float] | None:
    if v is None:
        return None
    forms = "a pair (t_start, t_end) of finite numbers with 0 <= t_start < t_end"
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, _SEQUENCES):
        raise ShapeError(f"feasibility_window must be {forms}, got {describe(v)}")
    vals = list(np.asarray(v).ravel()) if isinstance(v, np.ndarray) else list(v)
    if len(vals) != 2:
        raise ShapeError(f"feasibility_window must be {forms}, got {len(vals)} values")
    out = []
    for k, x in enumerate(vals):
        if not _is_number(x) or isinstance(x, (complex, np.complexfloating)):
            raise ShapeError(f"feasibility_window[{k}] must be a real number, got {describe(x)}")
        if not math.isfinite(float(x)):
            raise ShapeError(f"feasibility_window[{k}] must be finite, got {float(x)!r}")
        out.append(float(x))
    t0, t1 = out
    if t0 < 0:
        raise ShapeError(f"feasibility_window must start at t >= 0, got t_start = {t0:g}")
    if not t1 > t0:
        raise ShapeError(f"feasibility_window must have t_end > t_start, got {tuple(out)}")
    return t0, t1


def _lmi_options(v: Any) -> dict[str, Any]:
    """``lmi_options`` (a dict or an LMIOptions) as the given options, each checked."""
    if v is None or (isinstance(v, Mapping) and not v):
        return {}
    LMIOptions = deferred.load_lmi().LMIOptions  # cvxpy loads only when LMI options are given
    if not isinstance(v, (Mapping, LMIOptions)):
        raise LMIOptionError(f"lmi_options must be a dict of keyword options of "
                       f"tvof_control.lmi.observer_gain (e.g. {{'method': 'wirtinger'}}) or "
                       f"an LMIOptions, got {describe(v)}")
    return LMIOptions.from_mapping(v).as_dict()


def _k1(v: Any, q: int) -> np.ndarray | str | None:
    if v is None:
        return None
    if isinstance(v, str):
        if v.lower() != "lmi":
            raise GainError(f'K1 must be a (q, q) matrix, "lmi" or None, got {v!r}')
        return "lmi"
    K1 = real_matrix(v, "K1", f"q x q = {q} x {q} matrix (or \"lmi\", or None)", scalar_ok=True)
    if K1.shape != (q, q):
        raise ShapeError(f"K1 must be q x q = {q} x {q}, got {K1.shape}")
    return K1


def _joined(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def validate(problem: Any, K2: Any, poles: Any, Q: Any, R: Any, K1: Any, lmi_options: Any,
             feasibility_window: Any, G: Any, observer_poles: Any, QN: Any,
             RN: Any) -> Options:
    """Check every option of design() (see the module docstring); nothing is computed."""
    fdata = problem.follower_data
    N, q = problem.N, problem.q
    unused: list[str] = []
    weights: dict[tuple[int, int, str], np.ndarray | None] = {}

    def weight_of(v: Any, i: int, name: str, k: int, definite: bool) -> np.ndarray | None:
        key = (id(v), k, name)          # one value for all followers is checked once per size
        if key not in weights:
            weights[key] = weight(v, f"{fdata[i].label}: {name}", k, name, definite=definite)
        return weights[key]

    # K2 and its options.
    none: list[Any] = [None] * N
    plist, Qs, Rs, K2s = none, none, none, none
    if isinstance(K2, str):
        method = K2.lower()
        if method not in ("place", "lqr"):
            raise GainError(f"K2 must be {_K2_FORMS}; got {K2!r}")
    elif K2 is None or not isinstance(K2, _SEQUENCES):
        raise GainError(f"K2 must be {_K2_FORMS}; got {describe(K2)}")
    else:
        method = "given"
    if method == "place":
        if poles is None or isinstance(poles, str):
            raise GainError('K2="place" needs poles=[...] (one list, or one per follower), '
                            f"got {poles!r}")
        entries = expand(poles, N, "poles", is_single=is_pole_list,
                         forms="a list of numbers or a list of N such lists")
        plist = []
        for i, e in enumerate(entries):
            if e is None:
                raise GainError(f'{fdata[i].label}: K2="place" needs poles, but poles[{i}] is '
                                "None")
            plist.append(pole_list(e, "poles" if is_pole_list(poles) else f"poles[{i}]"))
    elif method == "lqr":
        qs = expand(Q, N, "Q", is_single=is_matrix, forms="a matrix or a list of N matrices")
        rs = expand(R, N, "R", is_single=is_matrix, forms="a matrix or a list of N matrices")
        Qs = [weight_of(qs[i], i, "Q", d.n, False) for i, d in enumerate(fdata)]
        Rs = [weight_of(rs[i], i, "R", d.m, True) for i, d in enumerate(fdata)]
    else:
        single = _depth(K2) == 2
        entries = expand(K2, N, "K2", is_single=lambda v: _depth(v) == 2, forms=_K2_FORMS)
        K2s = []
        cache: dict[int, np.ndarray] = {}
        for e, d in zip(entries, fdata, strict=True):
            if id(e) not in cache:
                what = "K2" if single else f"{d.label}: K2"
                cache[id(e)] = real_matrix(e, what, f"m x n = {d.m} x {d.n} matrix")
            if cache[id(e)].shape != (d.m, d.n):
                raise ShapeError(f"{d.label}: K2 must be m x n = {d.m} x {d.n}, got "
                                 f"{cache[id(e)].shape}")
            K2s.append(cache[id(e)])
    idle = [nm for nm, v, users in (("poles", poles, ("place",)), ("Q", Q, ("lqr",)),
                                    ("R", R, ("lqr",))) if v is not None and method not in users]
    if idle:
        why = ("K2 is given as matrices" if method == "given" else
               f'they are not used with K2="{method}"' if len(idle) > 1 else
               f'it is not used with K2="{method}"')
        unused.append(f"{_joined(idle)} {'is' if len(idle) == 1 else 'are'} ignored: {why} "
                      '(poles go with K2="place", Q and R with K2="lqr")')

    # K1 and the LMI options.
    K1v = _k1(K1, q)
    lopts = _lmi_options(lmi_options)
    if lopts and not isinstance(K1v, str):
        why = "K1 is None" if K1v is None else "K1 is a given matrix"
        unused.append(f'lmi_options is ignored: {why} (the options are used with K1="lmi")')
    window = _window(feasibility_window)

    # Local observers.
    g_entries = expand(G, N, "G", is_single=lambda v: v is None or isinstance(v, str)
                       or _depth(v) == 2, forms=_G_FORMS)
    g_methods: list[str | None] = []
    g_mats: list[np.ndarray | None] = []
    for i, (e, d) in enumerate(zip(g_entries, fdata, strict=True)):
        if e is None:
            g_methods.append(None)
            g_mats.append(None)
        elif isinstance(e, str):
            if e.lower() not in ("place", "lqe"):
                raise GainError(f"G[{i}] ({agent_label('follower', i)}) must be None, "
                                '"place", "lqe" or an (n_i, p) '
                                f"matrix, got {e!r}")
            g_methods.append(e.lower())
            g_mats.append(None)
        else:
            who = f"{d.label}, observer gain G"
            Gi = real_matrix(e, who, f"n x p = {d.n} x {d.p} matrix")
            if Gi.shape == (1, d.n) and d.p == 1:     # a 1-D gain of a single-output follower
                Gi = Gi.T
            if Gi.shape != (d.n, d.p):
                raise ShapeError(f"{who}: the observer gain G must be n x p = {d.n} x {d.p}, "
                                 f"got {Gi.shape}")
            g_methods.append("given")
            g_mats.append(Gi)
    place = [i for i, m in enumerate(g_methods) if m == "place"]
    lqe = [i for i, m in enumerate(g_methods) if m == "lqe"]
    ops: list[Any] = [None] * N
    if place:
        if observer_poles is None or isinstance(observer_poles, str):
            raise GainError(f'G="place" (follower(s) {agent_numbers(place)}) needs '
                            "observer_poles=[...] (one "
                            f"list, or one per follower), got {observer_poles!r}")
        entries = expand(observer_poles, N, "observer_poles", is_single=is_pole_list,
                         forms="a list of numbers or a list of N such lists (None allowed)")
        single = is_pole_list(observer_poles)
        for i in place:
            if entries[i] is None:
                raise GainError(f'{fdata[i].label}, observer gain G: G="place" needs poles, but '
                                f"observer_poles[{i}] is None")
            ops[i] = pole_list(entries[i], "observer_poles" if single else
                               f"observer_poles[{i}]")
    elif observer_poles is not None and not is_pole_list(observer_poles):
        expand(observer_poles, N, "observer_poles", is_single=is_pole_list,
               forms="a list of numbers or a list of N such lists (None allowed)")
    unused += _unused({"observer_poles": (observer_poles, ops if place else None)}, place,
                      '"place"', is_pole_list, N)
    QNs: list[Any] = [None] * N
    RNs: list[Any] = [None] * N
    qn_all: list[Any] = [None] * N
    rn_all: list[Any] = [None] * N
    if lqe or QN is not None or RN is not None:
        qn_all = expand(QN, N, "QN", is_single=is_matrix, forms="a matrix or a list of N "
                        "matrices (None allowed)")
        rn_all = expand(RN, N, "RN", is_single=is_matrix, forms="a matrix or a list of N "
                        "matrices (None allowed)")
    for i in lqe:
        d = fdata[i]
        QNs[i] = weight_of(qn_all[i], i, "QN", d.n, False)
        RNs[i] = weight_of(rn_all[i], i, "RN", d.p, True)
    unused += _unused({"QN": (QN, qn_all), "RN": (RN, rn_all)}, lqe, '"lqe"', is_matrix, N)
    return Options(method, plist, Qs, Rs, K2s, K1v, lopts, window, tuple(g_methods), g_mats,
                   ops, QNs, RNs, tuple(unused))


def _unused(options: dict[str, tuple[Any, list[Any] | None]], users: list[int], kind: str,
            is_single: Callable[[Any], bool], N: int) -> list[str]:
    """Sentences for observer options that no follower (or not the follower they are listed
    for) uses: ``options`` maps a name to (the option, its per-follower values)."""
    given = [nm for nm, (opt, _) in options.items() if opt is not None]
    if not given:
        return []
    if not users:
        return [f"{' and '.join(given)} {'is' if len(given) == 1 else 'are'} ignored: no "
                f"follower uses G={kind}"]
    idle: dict[str, list[int]] = {}
    for nm in given:
        opt, vals = options[nm]
        if is_single(opt) or vals is None:
            continue
        raw = expand(opt, N, nm, is_single=is_single, forms="")
        who = [i for i in range(N) if i not in users and raw[i] is not None]
        if who:
            idle[nm] = who
    if not idle:
        return []
    who = sorted({i for v in idle.values() for i in v})
    return [f"{' and '.join(idle)} entries for follower(s) {agent_numbers(who)} are ignored: "
            "they do not use "
            f"G={kind}"]

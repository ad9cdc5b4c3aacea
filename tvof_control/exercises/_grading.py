"""Seeded sheets per student, answer files, and grading a folder of answers."""

from __future__ import annotations

import hashlib
import html
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._base import Exercise, ExerciseError, Feedback
from ._catalogue import CATALOGUE, build

__all__ = ["names", "get", "sheet", "seed_for", "save_answers", "grade", "GradeReport"]


def names() -> list[str]:
    """The names of the exercises, in the order of the method.

    Returns
    -------
    list of str

    Examples
    --------
    >>> from tvof_control import exercises
    >>> exercises.names()
    ['regulator', 'feasibility', 'k2_placement', 'laplacian', 'delay_margin', \
'certified_delay', 'k1_design']
    """
    return list(CATALOGUE)


def get(name: str, seed: int = 0) -> Exercise:
    """One exercise with the data of ``seed``.

    The data are drawn by ``numpy.random.default_rng`` from ``seed`` and the
    exercise's name, and validated with the package's own checks (stabilizable
    followers, solvable regulator equations, connected and informed topologies,
    ``delta < 1``, a certified reference gain, ...). The same seed gives equal data;
    different seeds give different data.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    seed : int, default 0
        A non-negative integer.

    Returns
    -------
    Exercise

    Raises
    ------
    ExerciseError
        An unknown name (the message lists the known ones) or a seed that is not a
        non-negative integer.

    Examples
    --------
    >>> from tvof_control import exercises
    >>> ex = exercises.get("regulator", seed=7)
    >>> ex.data["A"].shape, ex.data["S"].shape
    ((3, 3), (2, 2))
    >>> bool(np.array_equal(ex.data["A"], exercises.get("regulator", seed=7).data["A"]))
    True
    >>> exercises.get("regulators")
    Traceback (most recent call last):
    ...
    tvof_control.exercises._base.ExerciseError: unknown exercise 'regulators'; known: ...
    """
    if not isinstance(name, str) or name not in CATALOGUE:
        raise ExerciseError(f"unknown exercise {name!r}; known: {', '.join(CATALOGUE)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ExerciseError(f"seed must be a non-negative integer, got {seed!r}")
    return build(name, int(seed))


def sheet(seed: int, names: Sequence[str] | None = None) -> dict[str, Exercise]:
    """A student's sheet: every exercise (or those named) with the data of ``seed``.

    Parameters
    ----------
    seed : int
        The student's seed (for instance :func:`seed_for` of their id).
    names : sequence of str, optional
        The exercises to include (default: all, in order).

    Returns
    -------
    dict
        Name -> :class:`Exercise`.

    Examples
    --------
    >>> from tvof_control import exercises
    >>> s = exercises.sheet(11, ["regulator", "laplacian"])
    >>> list(s), s["laplacian"].seed
    (['regulator', 'laplacian'], 11)
    """
    chosen = list(_names()) if names is None else list(names)
    return {n: get(n, seed) for n in chosen}


_names = names


def seed_for(student: str, salt: str = "") -> int:
    """A reproducible seed for a student id (and a course-specific ``salt``).

    The first 8 bytes of ``sha256(salt + ":" + student)``: the same id and salt always
    give the same seed, on every machine and Python version (no ``hash()``).

    Parameters
    ----------
    student : str
        Any identifier (login, e-mail, matriculation number).
    salt : str, default ""
        A secret of the course, so that seeds cannot be guessed across courses.

    Returns
    -------
    int
        In ``[0, 2**63)``.

    Examples
    --------
    >>> from tvof_control import exercises
    >>> exercises.seed_for("alice") == exercises.seed_for("alice")
    True
    >>> exercises.seed_for("alice") != exercises.seed_for("alice", salt="ctrl-2026")
    True
    """
    if not isinstance(student, str) or not isinstance(salt, str):
        raise ExerciseError(f"student and salt must be strings, got {student!r}, {salt!r}")
    digest = hashlib.sha256(f"{salt}:{student}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def _jsonable(x: Any, where: str) -> Any:
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, (int, float)):
        return x
    if isinstance(x, np.generic):
        return _jsonable(x.item(), where)
    if isinstance(x, np.ndarray):
        if np.iscomplexobj(x):
            raise ExerciseError(f"{where}: complex arrays cannot be saved; give real numbers")
        return x.tolist()
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v, f"{where}[{k!r}]") for k, v in x.items()}
    if isinstance(x, complex):
        raise ExerciseError(f"{where}: complex numbers cannot be saved; give real numbers")
    if isinstance(x, Iterable):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(x)]
    raise ExerciseError(f"{where}: cannot save an object of type {type(x).__name__}")


def save_answers(path: str | os.PathLike, seed: int, answers: Mapping[str, Any]) -> Path:
    """Write a student's answers to a JSON file that :func:`grade` reads.

    The file is ``{"seed": seed, "answers": {name: answer}}`` with numpy arrays as
    nested lists.

    Parameters
    ----------
    path : str or path-like
        The file to write (conventionally ``<student>.json`` in the course folder).
    seed : int
        The seed of the student's sheet.
    answers : mapping
        Exercise name -> answer, as given to :meth:`Exercise.check`.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ExerciseError
        An unknown exercise name or an answer that cannot be written as JSON.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from tvof_control import exercises
    >>> ex = exercises.get("regulator", seed=5)
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> p = exercises.save_answers(d / "bob.json", 5, {"regulator": ex.solution()})
    >>> exercises.grade(d).score("bob")
    (1, 7)
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ExerciseError(f"seed must be a non-negative integer, got {seed!r}")
    if not isinstance(answers, Mapping):
        raise ExerciseError(f"answers must be a mapping name -> answer, got {type(answers)}")
    unknown = [k for k in answers if k not in _names()]
    if unknown:
        raise ExerciseError(f"unknown exercises {unknown}; known: {', '.join(_names())}")
    payload = {"seed": int(seed), "answers": _jsonable(dict(answers), "answers")}
    path = Path(path)
    path.write_text(json.dumps(payload, indent=1), encoding="utf-8")
    return path


@dataclass(frozen=True)
class GradeReport:
    """The feedback on every exercise of every student, from :func:`grade`.

    Attributes
    ----------
    feedback : dict
        Student -> {exercise name -> :class:`Feedback`}. A submission that could not
        be read has one entry ``"<file>"`` saying why.
    seeds : dict
        Student -> the seed graded against (None if unreadable).

    Examples
    --------
    >>> from tvof_control import exercises
    >>> rep = exercises.grade({"carol": {"seed": 2, "answers": {}}}, names=["regulator"])
    >>> rep.score("carol"), rep.feedback["carol"]["regulator"].mistake
    ((0, 1), 'unanswered')
    >>> print(rep.summary())
    student  seed  score  regulator
    carol    2     0/1    -
    """

    feedback: dict[str, dict[str, Feedback]]
    seeds: dict[str, int | None]

    def score(self, student: str) -> tuple[int, int]:
        """(number correct, number of exercises graded) of one student."""
        fb = self.feedback[student]
        return sum(f.ok for f in fb.values()), len(fb)

    def rows(self) -> list[tuple[str, str, bool, str | None, str]]:
        """(student, exercise, ok, mistake, message) for every check, for a spreadsheet."""
        return [(s, n, f.ok, f.mistake, f.message)
                for s, fbs in self.feedback.items() for n, f in fbs.items()]

    def summary(self) -> str:
        """A plain-text table: one line per student, ``ok``/mistake code per exercise
        (``-`` for not answered)."""
        cols = sorted({n for fbs in self.feedback.values() for n in fbs},
                      key=lambda n: (_names().index(n) if n in _names() else 99, n))
        table = [["student", "seed", "score", *cols]]
        for s, fbs in self.feedback.items():
            ok, tot = self.score(s)
            cells = []
            for n in cols:
                f = fbs.get(n)
                cells.append("" if f is None else "ok" if f.ok else
                             "-" if f.mistake == "unanswered" else str(f.mistake))
            table.append([s, str(self.seeds.get(s)), f"{ok}/{tot}", *cells])
        widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
        return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
                         for r in table)

    def _repr_html_(self) -> str:
        body = "".join(f"<tr><td>{html.escape(s)}</td><td>{html.escape(n)}</td>"
                       f"<td>{'&#10003;' if ok else '&#10007;'}</td>"
                       f"<td>{html.escape(str(m or ''))}</td><td>{html.escape(msg)}</td></tr>"
                       for s, n, ok, m, msg in self.rows())
        return ("<table><tr><th>student</th><th>exercise</th><th>ok</th><th>mistake</th>"
                f"<th>message</th></tr>{body}</table>")

    def __str__(self) -> str:
        return self.summary()


def _read_folder(folder: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for p in sorted(folder.glob("*.json")):
        try:
            out[p.stem] = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            out[p.stem] = _Unreadable(f"{p.name} could not be read: {exc}")
    return out


class _Unreadable:
    def __init__(self, why: str) -> None:
        self.why = why


def grade(source: str | os.PathLike | Mapping[str, Any], *,
          names: Sequence[str] | None = None) -> GradeReport:
    """Grade a folder of answer files, or a mapping student -> submission.

    A submission is ``{"seed": int, "answers": {name: answer}}`` (what
    :func:`save_answers` writes); in a folder every ``*.json`` file is one student,
    named by the file's stem. Each answer is checked against the sheet of the
    submission's seed; missing answers are "not answered yet". Nothing raises on a bad
    submission: an unreadable file, a missing seed or an unknown exercise becomes a
    feedback entry.

    Parameters
    ----------
    source : path-like or mapping
        The folder, or ``{student: submission}``.
    names : sequence of str, optional
        The exercises to grade (default: all).

    Returns
    -------
    GradeReport

    Raises
    ------
    ExerciseError
        ``source`` is neither an existing folder nor a mapping, or ``names`` holds an
        unknown exercise.

    Examples
    --------
    >>> from tvof_control import exercises
    >>> ex = exercises.get("k2_placement", seed=4)
    >>> subs = {"dan": {"seed": 4, "answers": {"k2_placement": ex.solution().tolist()}},
    ...         "eve": {"seed": 4, "answers": {"k2_placement": (-ex.solution()).tolist()}}}
    >>> rep = exercises.grade(subs, names=["k2_placement"])
    >>> rep.feedback["dan"]["k2_placement"].ok, rep.feedback["eve"]["k2_placement"].mistake
    (True, 'python-control-sign')
    """
    chosen = list(_names()) if names is None else list(names)
    bad = [n for n in chosen if n not in _names()]
    if bad:
        raise ExerciseError(f"unknown exercises {bad}; known: {', '.join(_names())}")
    if isinstance(source, Mapping):
        subs = dict(source)
    else:
        folder = Path(source)
        if not folder.is_dir():
            raise ExerciseError(f"{str(folder)!r} is not a folder of answer files "
                                "(or pass a mapping student -> submission)")
        subs = _read_folder(folder)
    feedback: dict[str, dict[str, Feedback]] = {}
    seeds: dict[str, int | None] = {}
    for student, sub in subs.items():
        student = str(student)
        problem = None
        if isinstance(sub, _Unreadable):
            problem = sub.why
        elif not isinstance(sub, Mapping) or "seed" not in sub:
            problem = "the submission must be {'seed': int, 'answers': {name: answer}}"
        else:
            seed = sub["seed"]
            answers = sub.get("answers", {})
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                problem = f"the seed must be a non-negative integer, got {seed!r}"
            elif not isinstance(answers, Mapping):
                problem = "'answers' must map exercise names to answers"
        if problem is not None:
            feedback[student] = {"<file>": Feedback(False, problem, "malformed", "<file>")}
            seeds[student] = None
            continue
        seeds[student] = int(seed)
        fbs = {n: get(n, seed).check(answers.get(n)) for n in chosen}
        for n in answers:
            if n not in _names():
                fbs[n] = Feedback(False, f"unknown exercise {n!r}; known: "
                                  f"{', '.join(_names())}", "malformed", str(n))
        feedback[student] = fbs
    return GradeReport(feedback, seeds)

r"""Delay-dependent LMI certificates as data: the blocks, their numpy check, files.

This module is numpy-only (it never imports cvxpy), so a certificate produced by
:mod:`tvof_control.lmi` can be saved on one machine and checked on another where
no SDP solver is installed:

>>> import tempfile
>>> from pathlib import Path
>>> import numpy as np
>>> from tvof_control.lmi import certify_delay_system        # the solver side (cvxpy)
>>> from tvof_control.certificate import Certificate, verify_certificate
>>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
>>> folder = tempfile.TemporaryDirectory()
>>> path = certify_delay_system(A, Ad, 4.0, 0.0).save(Path(folder.name) / "benchmark")
>>> path.name
'benchmark.npz'

and, anywhere (numpy only):

>>> cert = Certificate.load(path)
>>> verify_certificate(cert, A, Ad).ok
True
>>> verify_certificate(cert, A, 1.1 * Ad).ok                 # another system: not certified
False
>>> folder.cleanup()

The algebra of every LMI lives here, written once for numpy arrays and cvxpy
expressions alike (only ``@``, ``+``, ``*``, ``.T`` and a block constructor
passed in by the caller are used), so the blocks :func:`verify_certificate`
rebuilds are, term by term, the blocks the solver saw. The LMIs, their
derivation and the papers are in :doc:`/theory/lmi`; in short, for

.. math::  \dot x(t) = A\,x(t) + A_d\,x(t-\tau(t)),\qquad 0\le\tau\le h,\quad
           |\dot\tau|\le d<1,

the Bessel--Legendre hierarchy of order :math:`N` (Seuret & Gouaisbaut 2015,
2018) bounds :math:`h\int\dot x^TR\dot x` by the first :math:`N+1` Legendre
projections of :math:`\dot x` on each delay interval; ``"jensen"`` is the order
0 and ``"wirtinger"`` the order 1 of the same construction.
"""


from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import CertificateError, LMIError, LMIOptionError, TVOFError  # noqa: F401 - re-exported
from ..io.files import atomic_write
from ..utils.jsonio import to_json
from . import dwell_blocks as _dwell
from . import timevarying as _tv
from .blocks import (
    LYAPUNOV,
    METHODS,
    RTOL,
    Vertex,
    all_variable_shapes,
    delay_model,
    n_groups,
    numeric_blocks,
    numpy_margins,
    observer_vertices,
    system_vertices,
)
from .certificate_checks import (
    check_claims,
    check_lk_matrices,
    check_pair,
    read_certificate_archive,
)

__all__ = ["Certificate", "Verification", "verify_certificate"]

_FORMAT = "tvof_control.certificate"


_FORMAT_VERSION = 1


# --------------------------------------------------------------------------- the data class


_LATEX_CAP = 12  # largest matrix dimension written out entry by entry


_LATEX_BLOCKS = 4  # LMI blocks rendered at most


@dataclass(frozen=True, eq=False)
class Certificate:
    """Result of an LMI stability test, re-checked in numpy.

    Attributes
    ----------
    feasible : bool
        True only if the numpy check confirms every LMI block below
        ``-RTOL * scale`` and every positivity block above ``RTOL * scale``.
    method : str
        ``"jensen"``, ``"wirtinger"``, ``"bessel-legendre"``, ``"generalized-rcc"``,
        ``"delay-product"``, ``"extended-product"`` or ``"paper"``.
    solver : str
        Solver that produced the matrices (``"CLARABEL"`` or ``"SCS"``).
    matrices : dict of str to ndarray
        The LK matrices (``P``, ``S``, ``Q``, ``R``, ``R12``; ``R``, ``Q``, ``X``
        for ``"paper"``).
    margin : dict of str to float
        Largest eigenvalue of each LMI block (``"LMI[...]"`` keys, must be < 0)
        and smallest eigenvalue of each positivity block (must be > 0), in numpy.
    vertices : tuple of str
        Labels of the vertex systems checked.
    sigma, delta : float, float or None
        Delay bound and delay-derivative bound (``delta=0``: constant delay in
        ``[0, sigma]``; ``None``: derivative unknown).
    decay_rate : float
        Certified exponential decay rate alpha (0 unless requested and feasible).
    solve_time : float
        Wall time of build + solve + check, seconds.
    status : str
        Solver status string.
    delay_model : str
        ``"constant"``, ``"time-varying"`` or ``"fast-varying"``.
    details : dict
        ``worst_relative_margin``, ``t`` (the solver's margin), ``functional``
        and, for a synthesized K1, the synthesis record.
    order : int
        Bessel-Legendre order (0 for jensen, 1 for wirtinger, -1 for paper).
    alpha : float
        The decay rate that was requested (the alpha-shift of the vertices).
    augmented : bool
        Time-varying delay: whether the augmented functional was used.
    lyapunov : {"common", "parameter-dependent"}
        ``"common"``: one LK functional for every vertex (valid under arbitrary
        switching among topologies); ``"parameter-dependent"``: LK matrices affine
        in lambda (one set per vertex, ``name@j``, plus common descriptor slacks
        ``P2``, ``P3``), valid for every FIXED lambda in the range.
    system : dict
        What was certified: ``{"kind": "observer", "lambda_range": [lo, hi]}`` or
        ``{"kind": "system", "labels": [...]}``; with the matrices themselves
        (``S``, ``K1`` or ``A``, ``Ad``) for display in :meth:`to_latex`; a
        dwell-time certificate also carries the Laplacians ``L`` (shape (P, N, N)).
    switching : dict
        The switching class a dwell-time certificate covers (empty otherwise, see
        :attr:`switching_class`): ``{"class": "dwell", "dwell": T_d, "alpha": 0.0,
        "mu": 1.0, "pieces": K, "labels": [...], "eigenvalues": [[...], ...],
        "functional": "clock-dependent"}`` -- every switching signal among the
        topologies ``L`` whose switch instants are at least ``T_d`` apart
        (:doc:`/theory/lmi`, section 6b).

    Examples
    --------
    Certificates are made by :mod:`tvof_control.lmi`:

    >>> from tvof_control.lmi import certify_delay_system
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> cert = certify_delay_system(A, Ad, 4.0, 0.0, "wirtinger")
    >>> cert
    Certificate(feasible=True, method='wirtinger', sigma=4, delta=0.0, decay_rate=0,
                vertices=2, worst_margin=..., solver='CLARABEL')
    >>> cert.label, cert.delay_model, sorted(cert.matrices), cert.matrices["P"].shape
    ('wirtinger', 'constant', ['P', 'R', 'S'], (4, 4))
    >>> cert.worst_margin > 1e-9, all(v < 0 for k, v in cert.margin.items() if "LMI" in k)
    (True, True)
    >>> print(cert.summary())
    FEASIBLE: wirtinger LMI, constant delay, sigma=4, delta=0.0, decay_rate=0
      solver CLARABEL (optimal), ... ms, vertices: Ad, h=0, Ad
      LMI[Ad, h=0]                 max eig -...
      LMI[Ad]                      max eig -...
      P+S/h                        min eig  ...
      S                            min eig  ...
      R                            min eig  ...
      worst relative margin ... (needs > 1e-09)
    >>> tex = cert.to_latex(max_blocks=1)          # also what a notebook shows
    >>> tex[:2], "wirtinger certificate" in tex, tex.count(r"\\prec 0")
    ('$$', True, 1)
    """

    feasible: bool
    method: str
    solver: str
    matrices: dict[str, np.ndarray]
    margin: dict[str, float]
    vertices: tuple[str, ...]
    sigma: float
    delta: float | None
    decay_rate: float = 0.0
    solve_time: float = 0.0
    status: str = ""
    delay_model: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    order: int = 1
    alpha: float = 0.0
    augmented: bool = True
    system: dict[str, Any] = field(default_factory=dict)
    lyapunov: str = "common"
    switching: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ views

    @property
    def switching_class(self) -> str:
        """Which switching signals the certificate covers.

        ``"arbitrary"`` (one functional for every lambda: any switching among
        topologies with spectra in the range), ``"fixed topology"`` (the
        parameter-dependent functional: no switching) or ``"dwell >= T_d"`` (a
        dwell-time certificate: switching among its topologies with switch instants
        at least T_d apart).
        """
        if self.switching.get("class") == "dwell":
            return f"dwell >= {float(self.switching.get('dwell', float('nan'))):g}"
        return "arbitrary" if self.lyapunov == "common" else "fixed topology"

    @property
    def worst_margin(self) -> float:
        """Smallest relative margin over all blocks (> 0 iff every block is strict)."""
        return float(self.details.get("worst_relative_margin", -np.inf))

    @property
    def label(self) -> str:
        """``"bessel-legendre N=3"``, ``"wirtinger"``, ..."""
        with_order = self.method == "bessel-legendre" or self.method in _tv.TV_METHODS
        return f"{self.method} N={self.order}" if with_order else self.method

    def summary(self) -> str:
        """Multi-line human-readable summary: the verdict, the solver, every block's
        extreme eigenvalue and the worst relative margin.

        Returns
        -------
        str
        """
        head = "FEASIBLE" if self.feasible else "NOT certified"
        lines = [
            f"{head}: {self.label} LMI, {self.delay_model} delay, sigma={self.sigma:g}, "
            f"delta={self.delta}, decay_rate={self.decay_rate:g}",
            f"  solver {self.solver} ({self.status}), {self.solve_time * 1e3:.1f} ms, "
            f"vertices: {', '.join(self.vertices)}",
        ]
        if self.switching.get("class") == "dwell":
            sw = self.switching
            lines.insert(1, f"  switching: dwell time >= {sw.get('dwell')} among "
                            f"{len(sw.get('eigenvalues') or [])} topologies (clock-dependent "
                            f"functional, {sw.get('pieces')} pieces, alpha={sw.get('alpha')}, "
                            f"mu={sw.get('mu')})")
        for name, val in self.margin.items():
            sign = "max eig" if name.startswith("LMI") else "min eig"
            lines.append(f"  {name:<28s} {sign} {val: .3e}")
        lines.append(f"  worst relative margin {self.worst_margin:.3e} (needs > {RTOL:g})")
        return "\n".join(lines)

    def __repr__(self) -> str:
        with_order = self.method == "bessel-legendre" or self.method in _tv.TV_METHODS
        order = f", order={self.order}" if with_order else ""
        return (
            f"Certificate(feasible={self.feasible}, method={self.method!r}{order}, "
            f"sigma={self.sigma:g}, delta={self.delta}, decay_rate={self.decay_rate:g}, "
            f"vertices={len(self.vertices)}, worst_margin={self.worst_margin:.2e}, "
            f"solver={self.solver!r})"
        )

    def _repr_html_(self) -> str:
        esc = html.escape
        head = "FEASIBLE" if self.feasible else "NOT certified"
        rows = [
            ("method", self.label), ("delay", f"{self.delay_model}, sigma = {self.sigma:g}, "
                                              f"delta = {self.delta}"),
            ("decay rate", f"{self.decay_rate:g}"), ("solver", f"{self.solver} ({self.status})"),
            ("worst relative margin", f"{self.worst_margin:.3e} (needs > {RTOL:g})"),
            ("LK matrices", ", ".join(f"{k} {v.shape[0]}x{v.shape[1]}"
                                      for k, v in self.matrices.items())),
        ]
        body = "".join(f"<tr><th style='text-align:left'>{esc(k)}</th><td>{esc(v)}</td></tr>"
                       for k, v in rows)
        marg = "".join(
            f"<tr><td>{esc(k)}</td><td>{'max' if k.startswith('LMI') else 'min'} eig</td>"
            f"<td>{v: .3e}</td></tr>" for k, v in list(self.margin.items())[:40])
        more = (f"<p>... {len(self.margin) - 40} more blocks</p>" if len(self.margin) > 40 else "")
        return (f"<div><b>Certificate: {esc(head)}</b><table>{body}</table>"
                f"<table><tr><th>block</th><th></th><th>eigenvalue</th></tr>{marg}</table>"
                f"{more}</div>")

    def _repr_latex_(self) -> str:
        return self.to_latex()

    def to_latex(self, *, digits: int = 4, max_size: int = _LATEX_CAP,
                 max_blocks: int = _LATEX_BLOCKS) -> str:
        r"""LaTeX of the LK matrices and of the numeric LMI blocks, for teaching.

        Matrices larger than ``max_size`` are summarized by their extreme
        eigenvalues instead of written out, and at most ``max_blocks`` LMI blocks
        are rendered (so a large certificate does not hang a notebook). The LMI
        blocks are shown when the certificate carries its system matrices
        (every certificate made by :mod:`tvof_control.lmi` does).

        Parameters
        ----------
        digits : int, default 4
            Significant digits of every entry.
        max_size : int
            Matrices with more rows or columns are summarized.
        max_blocks : int
            LMI blocks written out at most.

        Returns
        -------
        str
            A ``$$ ... $$`` display string.
        """
        parts = [rf"\text{{{self.label} certificate, {self.delay_model} delay, }}"
                 rf"\sigma={self.sigma:g},\ \delta={self.delta}"]
        for name, M in self.matrices.items():
            parts.append(f"{_latex_name(name)} = {_latex_matrix(M, digits, max_size)}")
        blocks = self._blocks_for_display()
        for name, _kind, M in blocks[:max_blocks]:
            label = name[4:-1] if name.startswith("LMI[") else name
            parts.append(rf"\Phi\ [\text{{{_latex_text(label)}}}] = "
                         f"{_latex_matrix(M, digits, max_size)} \\prec 0")
        if len(blocks) > max_blocks:
            parts.append(rf"\text{{... {len(blocks) - max_blocks} more LMI blocks}}")
        return "$$\\begin{gathered}" + " \\\\ ".join(parts) + "\\end{gathered}$$"

    def _blocks_for_display(self) -> list[tuple[str, str, np.ndarray]]:
        try:
            sysm = self.system
            if self.switching.get("class") == "dwell":
                blocks, _ = _dwell.rebuild_dwell_blocks(
                    self, finite_square(sysm["S"], "S"), finite_square(sysm["K1"], "K1"),
                    check_lk_matrices)
                return [b for b in blocks if b[1] == "negative"]
            if sysm.get("kind") == "observer" and "S" in sysm:
                verts = self.rebuild_vertices(sysm["S"], sysm["K1"])
            elif sysm.get("kind") == "system" and "A" in sysm:
                verts = self.rebuild_vertices(sysm["A"], sysm["Ad"])
            else:
                return []
            return [b for b in numeric_blocks(self.method, self.order, verts, self.matrices,
                                              self.delta, self.augmented, self.lyapunov)
                    if b[1] == "negative"]
        except (KeyError, ValueError, TVOFError):
            return []

    # ------------------------------------------------------------------ rebuilding

    def rebuild_vertices(self, M1: Any, M2: Any) -> list[Vertex]:
        """The vertex list of this certificate for the system ``(S, K1)`` or ``(A, Ad)``.

        Rebuilt from the metadata (method, order, sigma, delta, alpha, lambda range),
        never from stored per-vertex data, so an edited sigma or delta changes
        the blocks that are checked.

        Parameters
        ----------
        M1, M2 : array_like
            ``(S, K1)``, shapes (q, q), for an observer certificate; ``(A, Ad)``,
            shapes (n, n) (``Ad`` or a list of polytope vertices), for a system one.

        Returns
        -------
        list of Vertex

        Raises
        ------
        CertificateError
            Matrices that are not finite and square of the certified size, a number
            of ``Ad`` vertices other than the certified one, or an unknown kind.
        """
        kind = self.system.get("kind")
        M1 = finite_square(M1, "S" if kind == "observer" else "A")
        n = M1.shape[0]
        if kind == "observer":
            K1 = finite_square(M2, "K1", n)
            lo, hi = (float(v) for v in self.system["lambda_range"])
            return observer_vertices(M1, K1, lo, hi, self.sigma, self.delta, self.alpha,
                                     self.order, self.augmented, self.method)
        if kind == "system":
            Ads = [M2] if (np.ndim(M2) == 2 or np.isscalar(M2)) else list(M2)
            Ads = [finite_square(M, f"Ad[{j}]", n) for j, M in enumerate(Ads)]
            labels = list(self.system.get("labels") or [])
            if len(labels) != len(Ads):
                raise CertificateError(
                    f"the certificate covers {len(labels)} Ad vertex(es) {labels}, got {len(Ads)}")
            return system_vertices(M1, Ads, labels, self.sigma, self.delta, self.alpha,
                                   self.order, self.augmented, self.method)
        raise CertificateError(f"certificate system kind {kind!r} is not 'observer' or 'system'")

    # ------------------------------------------------------------------ files

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe metadata (everything but the matrices).

        Returns
        -------
        dict
            What :meth:`save` writes as ``metadata``: format, method, order, sigma,
            delta, margins, vertices, the names of the matrices ...
        """
        sysm = {k: v for k, v in self.system.items() if k in ("kind", "lambda_range", "labels")}
        return {
            "format": _FORMAT, "version": _FORMAT_VERSION,
            "feasible": bool(self.feasible), "method": self.method, "order": int(self.order),
            "solver": self.solver, "status": self.status, "sigma": float(self.sigma),
            "delta": None if self.delta is None else float(self.delta),
            "alpha": float(self.alpha), "decay_rate": float(self.decay_rate),
            "augmented": bool(self.augmented), "delay_model": self.delay_model,
            "lyapunov": self.lyapunov,
            "switching": to_json(self.switching, complex_as="repr"),
            "vertices": list(self.vertices),
            "margin": {k: float(v) for k, v in self.margin.items()},
            "solve_time": float(self.solve_time), "system": sysm,
            "details": to_json(self.details, complex_as="repr"),
            "matrices": sorted(self.matrices),
            "system_matrices": sorted(_system_arrays(self.system)),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write the certificate to ``path`` (``.npz`` appended if missing), atomically.

        The archive holds every LK matrix (``matrix/<name>``), the system
        matrices (``system/<name>``) and the metadata as UTF-8 JSON
        (``metadata``); no pickles. It is written to a temporary file in the same
        folder and moved into place with :func:`os.replace`, so an interrupted
        save never leaves a truncated file under ``path``.

        Parameters
        ----------
        path : str or os.PathLike
            Target file; ``".npz"`` is appended when it has another suffix.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        CertificateError
            ``path`` is a folder, its folder does not exist, or the file system refuses
            the write (the message names the file).
        """
        arrays = {f"matrix/{k}": np.asarray(v, dtype=float) for k, v in self.matrices.items()}
        arrays.update({f"system/{k}": v for k, v in _system_arrays(self.system).items()})
        return write_certificate_archive(path, arrays, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Certificate:
        """Read a certificate written by :meth:`save` (no pickles are ever loaded).

        Parameters
        ----------
        path : str or os.PathLike
            The file (found with or without its ``.npz`` suffix).

        Returns
        -------
        Certificate

        Raises
        ------
        CertificateError
            Missing, truncated, foreign or inconsistent file (names the file and
            what is wrong).
        """
        try:
            p = Path(path)
        except TypeError:
            raise CertificateError(f"Certificate.load: expected a path (str or os.PathLike), "
                                   f"got {type(path).__name__}") from None
        try:
            if not p.exists() and p.suffix != ".npz":
                p = _npz_path(path)
            missing = not os.path.lexists(p)
        except (OSError, ValueError):
            missing = False  # (a NUL or a name too long: read_certificate_archive reports it)
        if missing:
            raise CertificateError(f"no certificate file at {p}")
        # limits (file size, member shapes and dtypes from their headers, metadata size,
        # depth and strings) are checked before anything is allocated; no pickles
        data, meta = read_certificate_archive(p)
        if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
            raise CertificateError(f"{p}: not a {_FORMAT} file")
        if meta.get("version") != _FORMAT_VERSION:
            raise CertificateError(f"{p}: unsupported certificate version {meta.get('version')!r}")
        try:
            mats = {k: data[f"matrix/{k}"].astype(float) for k in meta["matrices"]}
            sysarr = {k: data[f"system/{k}"].astype(float) for k in meta["system_matrices"]}
            system = dict(meta["system"])
            if "Ad" in sysarr and sysarr["Ad"].ndim == 3:
                sysarr["Ad"] = list(sysarr["Ad"])
            system.update(sysarr)
            cert = cls(
                feasible=bool(meta["feasible"]), method=str(meta["method"]),
                solver=str(meta["solver"]), matrices=mats,
                margin={k: float(v) for k, v in meta["margin"].items()},
                vertices=tuple(meta["vertices"]), sigma=float(meta["sigma"]),
                delta=None if meta["delta"] is None else float(meta["delta"]),
                decay_rate=float(meta["decay_rate"]), solve_time=float(meta["solve_time"]),
                status=str(meta["status"]), delay_model=str(meta["delay_model"]),
                details=dict(meta.get("details") or {}), order=int(meta["order"]),
                alpha=float(meta["alpha"]), augmented=bool(meta["augmented"]), system=system,
                lyapunov=str(meta.get("lyapunov", "common")),
                switching=dict(meta.get("switching") or {}),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CertificateError(f"{p}: inconsistent certificate ({exc!r})") from exc
        for k, M in mats.items():
            if M.ndim != 2 or not np.all(np.isfinite(M)):
                raise CertificateError(f"{p}: LK matrix {k} is not a finite 2-D array")
        return cert

    def with_matrices(self, **mats: np.ndarray) -> Certificate:
        """A copy with some LK matrices replaced (to test what verification catches).

        Parameters
        ----------
        **mats : array_like
            New matrices by name (``P=...``).

        Returns
        -------
        Certificate
            The metadata unchanged (``feasible`` is not recomputed: verify it).
        """
        new = dict(self.matrices)
        new.update({k: np.asarray(v, dtype=float) for k, v in mats.items()})
        return replace(self, matrices=new)


def _latex_name(name: str) -> str:
    base, _, group = name.partition("@")
    base = {"R12": "X_{12}", "P2": "P_2", "P3": "P_3"}.get(base, base)
    return f"{base}^{{({group})}}" if group else base


def _latex_text(s: str) -> str:
    return s.replace("\\", "").replace("_", r"\_").replace("^", r"\^{}").replace("'", "'")


def _latex_matrix(M: np.ndarray, digits: int, max_size: int) -> str:
    M = np.asarray(M, dtype=float)
    if max(M.shape) > max_size:
        e = np.linalg.eigvalsh(0.5 * (M + M.T)) if M.shape[0] == M.shape[1] else None
        ext = (rf",\ \lambda\in[{e[0]:.{digits}g}, {e[-1]:.{digits}g}]" if e is not None else "")
        return rf"\left[\text{{{M.shape[0]}x{M.shape[1]} matrix}}{ext}\right]"
    rows = [" & ".join(f"{v:.{digits}g}" for v in row) for row in M]
    return r"\begin{bmatrix}" + r" \\ ".join(rows) + r"\end{bmatrix}"


def _system_arrays(system: dict[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k in ("S", "K1", "A", "Ad", "L"):
        if k in system:
            v = system[k]
            out[k] = np.asarray(v, dtype=float) if not isinstance(v, list) else np.stack(v)
    return out



def _npz_path(path: str | os.PathLike) -> Path:
    p = Path(path)
    return p if p.suffix == ".npz" or p.is_dir() else p.with_name(p.name + ".npz")


def write_certificate_archive(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                              meta: dict[str, Any]) -> Path:
    """Write ``arrays`` and ``meta`` (as the UTF-8 JSON member ``metadata``) to ``path``
    (``.npz`` appended if missing), atomically and without pickles; the one writer of
    the paper-class and the network certificates. Returns the file written.

    Raises
    ------
    CertificateError
        ``path`` is a folder, its folder does not exist, or the file system refuses the
        write (the message names the file).
    """
    p = _npz_path(path)
    if p.is_dir():
        raise CertificateError(f"{p} is a folder; give a file name for the certificate")
    if not p.parent.is_dir():
        raise CertificateError(f"folder {p.parent} does not exist")
    text = json.dumps(meta, allow_nan=True, sort_keys=True)
    members = {**arrays, "metadata": np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}
    # created 0o666 less the user's umask, as any file the user makes (not mkstemp's 0600)
    atomic_write(p, lambda fh: np.savez(fh, **members), error=CertificateError,
                 what="the certificate file")
    return p


def finite_square(M: Any, name: str, n: int | None = None,
                  error: type[Exception] = CertificateError) -> np.ndarray:
    """``M`` as a finite real square (n x n) float array, else ``error`` naming ``name``.

    Complex entries with a non-zero imaginary part are refused (numpy would drop the
    imaginary part with only a ComplexWarning).
    """
    try:
        M = np.asarray(M)
        if np.iscomplexobj(M):
            if np.any(np.imag(M) != 0):
                raise error(f"{name} has complex entries; it must be a real matrix (complex "
                            "values are refused, not cast to their real parts)")
            M = np.real(M)
        M = np.atleast_2d(np.asarray(M, dtype=float))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, error):
            raise
        raise error(f"{name} must be a real matrix: {exc}") from exc
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise error(f"{name} must be a square matrix, got shape {M.shape}")
    if n is not None and M.shape[0] != n:
        raise error(f"{name} must be {n} x {n}, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise error(f"{name} has non-finite entries")
    return M


# --------------------------------------------------------------------------- verification


class Verification(NamedTuple):
    """Outcome of :func:`verify_certificate`.

    Attributes
    ----------
    ok : bool
        Every LMI block is negative definite and every positivity block positive
        definite with relative margin above ``RTOL``.
    worst_margin : float
        The smallest relative margin over all blocks (> RTOL iff ``ok``).
    margins : dict of str to float
        Largest eigenvalue of every LMI block, smallest of every positivity block.
    worst_block : str
        The block attaining ``worst_margin``.
    message : str

    Examples
    --------
    >>> from tvof_control.lmi import certify_delay_system
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]]); Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> cert = certify_delay_system(A, Ad, 4.0, 0.0)
    >>> v = verify_certificate(cert, A, Ad)
    >>> v.ok, v.worst_margin == cert.worst_margin, sorted(v.margins)
    (True, True, ['LMI[Ad, h=0]', 'LMI[Ad]', 'P+S/h', 'R', 'S'])
    >>> bad = verify_certificate(cert.with_matrices(P=-cert.matrices["P"]), A, Ad)
    >>> bad.ok, bad.worst_margin < 0
    (False, True)
    """

    ok: bool
    worst_margin: float
    margins: dict[str, float]
    worst_block: str
    message: str

    def __repr__(self) -> str:
        return (f"Verification(ok={self.ok}, worst_margin={self.worst_margin:.3e}, "
                f"worst_block={self.worst_block!r})")


def verify_certificate(cert: Certificate, M1: Any = None, M2: Any = None, *,
                       lambda_range: Sequence[float] | None = None,
                       topologies_groups: Any = None) -> Verification:
    r"""Check a certificate against a system with numpy only (no solver).

    ``verify_certificate(cert, S, K1)`` for an observer certificate,
    ``verify_certificate(cert, A, Ad)`` for system (D) (``Ad`` a matrix or the
    list of polytope vertices). Every LMI block is rebuilt from the saved LK
    matrices and the certificate's metadata (method, order, sigma, delta, alpha,
    lambda range) by the same algebra the solver saw, and its extreme
    eigenvalue is computed with :func:`numpy.linalg.eigvalsh`.

    Parameters
    ----------
    cert : Certificate
    M1, M2 : array_like
        ``(S, K1)``, shapes (q, q), or ``(A, Ad)``, shapes (n, n).
    lambda_range : (float, float), optional
        Observer only: the Laplacian eigenvalue range the user needs; it must lie
        inside the certificate's range.
    topologies_groups : array_like (P, G, N, N), optional
        Network certificates only (:class:`tvof_control.lmi.NetworkCertificate`, which
        also store S, K1 and the group Laplacians: then ``verify_certificate(cert)``
        suffices): the group Laplacian parts to check against.

    Returns
    -------
    Verification
        ``ok``, ``worst_margin`` (relative, > ``RTOL`` iff ok), per-block margins.

    Raises
    ------
    CertificateError
        Shapes that do not fit, an LK matrix missing, or a lambda range outside
        the certified one.

    Examples
    --------
    A hand-made Jensen certificate of the scalar system x' = -2x + x(t - tau),
    stable for every delay (V = x^2 + S-integral), checked for sigma = 1:

    >>> import numpy as np
    >>> cert = Certificate(True, "jensen", "hand", {"P": np.eye(1), "S": np.eye(1),
    ...                    "R": 0.01 * np.eye(1)}, {}, ("Ad",), 1.0, 0.0, order=0,
    ...                    system={"kind": "system", "labels": ["Ad"]})
    >>> verify_certificate(cert, [[-2.0]], [[1.0]]).ok
    True
    >>> verify_certificate(cert.with_matrices(S=[[5.0]]), [[-2.0]], [[1.0]]).ok
    False
    """
    if not isinstance(cert, Certificate) and callable(getattr(cert, "verify", None)) \
            and hasattr(cert, "groups"):  # a NetworkCertificate (numpy check of its blocks)
        if lambda_range is not None:
            raise CertificateError("lambda_range applies to observer certificates only")
        return cert.verify(M1, M2, topologies_groups)
    if not isinstance(cert, Certificate):
        raise CertificateError(f"verify_certificate needs a Certificate, got {type(cert).__name__}")
    if M1 is None or M2 is None:
        raise CertificateError("verify_certificate(cert, S, K1) or (cert, A, Ad): give both "
                               "matrices for a paper-class certificate")
    if cert.method not in METHODS:
        raise CertificateError(f"unknown certificate method {cert.method!r}; one of {METHODS}")
    if isinstance(cert.switching, dict) and cert.switching.get("class") == "dwell":
        return _verify_dwell(cert, M1, M2, lambda_range)
    if cert.lyapunov not in LYAPUNOV:
        raise CertificateError(f"unknown functional {cert.lyapunov!r}; one of {LYAPUNOV}")
    check_claims(cert)  # every claimed parameter, before anything is rebuilt from it
    verts = cert.rebuild_vertices(M1, M2)
    if lambda_range is not None:
        if cert.system.get("kind") != "observer":
            raise CertificateError("lambda_range applies to observer certificates only")
        lo, hi = check_pair(lambda_range, "lambda_range")
        clo, chi = (float(v) for v in cert.system["lambda_range"])
        if lo < clo or hi > chi:
            raise CertificateError(
                f"lambda range [{lo:g}, {hi:g}] is not inside the certified [{clo:g}, {chi:g}]")
    if cert.method == "paper":
        shapes = {k: ((verts[0].A.shape[0],) * 2, True) for k in ("R", "Q", "X")}
    else:
        shapes = all_variable_shapes(delay_model(cert.delta), cert.order, verts[0].A.shape[0],
                                     cert.delta, cert.augmented, cert.lyapunov, n_groups(verts),
                                     cert.method)
    # real, finite, of the needed shapes, symmetric where the functional needs it
    mats = check_lk_matrices(cert.matrices, shapes)
    blocks = numeric_blocks(cert.method, cert.order, verts, mats, cert.delta, cert.augmented,
                            cert.lyapunov)
    return verification_of(blocks, mats, f"{cert.label} LMI at sigma={cert.sigma:g}, "
                                         f"delta={cert.delta}")


def _verify_dwell(cert: Certificate, S: Any, K1: Any, lambda_range: Any) -> Verification:
    """:func:`verify_certificate` of a dwell-time certificate (its own Laplacians)."""
    check_claims(cert)
    if lambda_range is not None:
        raise CertificateError("lambda_range does not apply to a dwell-time certificate: it "
                               "covers its own topologies (system['L'])")
    S = finite_square(S, "S")
    K1 = finite_square(K1, "K1", S.shape[0])
    blocks, mats = _dwell.rebuild_dwell_blocks(cert, S, K1, check_lk_matrices)
    return verification_of(blocks, mats, f"{cert.label} dwell-time LMI (dwell >= "
                                         f"{cert.switching['dwell']:g}) at sigma="
                                         f"{cert.sigma:g}, delta={cert.delta}")


def verification_of(blocks: Sequence[tuple[str, str, np.ndarray]],
                    mats: dict[str, np.ndarray], lmi: str) -> Verification:
    """The :class:`Verification` of rebuilt numeric ``blocks`` (name, kind, matrix).

    Each block's extreme eigenvalue and the worst relative margin come from
    ``numpy_margins``; the block attaining it is named, and the certificate holds
    when that margin exceeds :data:`RTOL`. ``lmi`` describes the LMI in the message.
    Shared by the paper-class and the network certificates.
    """
    margins, worst = numpy_margins(blocks, mats)
    # the block attaining the worst relative margin
    mscale = max([np.linalg.norm(M, 2) for M in mats.values()] + [1e-300])
    rel = {}
    for name, kind, M in blocks:
        s = max(np.linalg.norm(0.5 * (M + M.T), 2), mscale)
        rel[name] = (-margins[name] if kind == "negative" else margins[name]) / s
    worst_block = min(rel, key=lambda k: np.nan_to_num(rel[k], nan=-np.inf))
    ok = bool(worst > RTOL)
    msg = (f"{'verified' if ok else 'NOT verified'}: {len(blocks)} blocks of the {lmi}; "
           f"worst relative margin {worst:.3e} at {worst_block} (needs > {RTOL:g})")
    return Verification(ok, float(worst), margins, worst_block, msg)

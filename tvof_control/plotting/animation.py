"""Animated formation: followers, leaders and the formation polygon over time.

Show an animation in a notebook with ``HTML(anim.to_jshtml())``
(``from IPython.display import HTML``), or save it as a GIF. A small figure keeps
this example fast; the defaults draw 60 frames of a 5.6 x 4.8 in figure.

>>> import matplotlib; matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> import tvof_control as tv
>>> sc = tv.examples.example2()
>>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
>>> fig = plt.figure(figsize=(3.0, 2.5), dpi=40)
>>> anim = animate_formation(sim, sc, ax=fig.add_subplot(), frames=3)
>>> anim.to_jshtml().count("data:image/png;base64")     # the three frames, embedded
3

:func:`save_animation` writes the GIF, or an mp4 video where ffmpeg is installed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TVOFError
from ._common import (
    COMBINATION_COLOR,
    LEADER_COLOR,
    _Context,
    _follower_color,
    _is_3d,
    _new_axes,
    _pts,
    _snapshot_mode,
    _time_indices,
)

__all__ = ["animate_formation", "save_animation"]


def _set(line: Any, coords: list[np.ndarray]) -> None:
    if len(coords) == 3:
        line.set_data_3d(*coords)
    else:
        line.set_data(*coords)


def animate_formation(sim: Any, design_or_problem: Any, ax: Any = None, frames: Any = 60,
                      interval: float = 80, *, leader_height: float | None = None,
                      components: Any = None, trail: float | None = 2 * np.pi) -> Any:
    """Animate the outputs of followers and leaders with the formation polygon.

    Every frame shows the followers' outputs (circles, one colour each) joined
    into the formation polygon, their recent trails, the leaders' outputs (red
    triangles; at ``leader_height`` above the plane when given) and the
    leaders' convex combination ``sum_k beta_k y_k`` (black cross). The axes
    are 3-D for p = 3 or when ``leader_height`` is given, as in
    :func:`~tvof_control.plotting.plot_snapshots`.

    Parameters
    ----------
    sim : Simulation
        Needs ``t`` (T,), ``y`` (T, N, p) and ``z`` (T, M, q) (or ``leader_outputs``).
    design_or_problem : Design, TVOFProblem or Scenario
        For U and beta.
    ax : matplotlib Axes, optional
        3-D when the picture is 3-D; default a new figure.
    frames : int or array_like, default 60
        Number of frames evenly spaced over the horizon, or the frame times.
    interval : float, default 80
        Delay between frames in milliseconds.
    leader_height : float, optional
        Planar outputs only: draw the leaders at this height in 3-D.
    components : sequence of int, optional
        Output components (default the first three, or two).
    trail : float or None, default 2 pi
        Length in seconds of the trails behind the followers (None: whole past).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Show it with ``anim.to_jshtml()`` in a notebook, or save it with
        :func:`save_animation`. Keep a reference while it is used.

    Raises
    ------
    ValueError
        Axes that are not 3-D for a 3-D picture, ``frames < 1``, components that are
        not two or three valid indices, or ``leader_height`` with three components.

    Examples
    --------
    Planar outputs with the leaders drawn 5 m above the plane (the UAVs of
    Example 2), at three chosen instants:

    >>> import matplotlib; matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> ax = plt.figure(figsize=(3.0, 2.5), dpi=40).add_subplot(projection="3d")
    >>> anim = animate_formation(sim, sc, ax=ax, frames=[0.0, 2.5, 5.0], leader_height=5.0)
    >>> ax.get_title(), list(anim.new_frame_seq())
    ('t = 0.00 s', [0, 1, 2])
    >>> ax.get_zlim()[1] > 5.0 and [t.get_text() for t in ax.get_legend().get_texts()][-2:]
    ['leaders', "leaders' combination"]
    >>> html = anim.to_jshtml()                 # renders the frames
    >>> ax.get_title()
    't = 5.00 s'
    >>> animate_formation(sim, sc, frames=0)
    Traceback (most recent call last):
    ...
    ValueError: frames must be >= 1, got 0
    """
    from matplotlib.animation import FuncAnimation

    ctx = _Context(sim, design_or_problem)
    t = np.asarray(sim.t, dtype=float)
    Y = np.asarray(sim.y, dtype=float)
    T, N, p = Y.shape
    YL = ctx.leader_outputs(sim)
    Yc = ctx.combination(sim)
    comps, three_d = _snapshot_mode(p, leader_height, components)
    if ax is None:
        ax = _new_axes("3d" if three_d else None, figsize=(5.6, 4.8))
    elif three_d and not _is_3d(ax):
        raise ValueError("this animation is 3-D: pass axes made with projection='3d'")
    if np.ndim(frames) == 0:
        n = int(frames)
        if n < 1:
            raise ValueError(f"frames must be >= 1, got {frames!r}")
        idx = np.unique(np.linspace(0, T - 1, n).round().astype(int))
    else:
        idx = _time_indices(t, frames)
    ground = 0.0 if leader_height is not None else None

    # Fixed limits from the whole run, so the picture does not jump.
    allpts = [np.concatenate([Y.reshape(-1, p), YL.reshape(-1, p)])[:, c] for c in comps]
    lims = [(float(a.min()), float(a.max())) for a in allpts]
    if leader_height is not None:
        lims.append((0.0, float(leader_height)))
    for setter, (lo, hi) in zip((ax.set_xlim, ax.set_ylim, getattr(ax, "set_zlim", None)),
                                lims, strict=False):
        pad = 0.05 * (hi - lo) + 1e-9
        setter(lo - pad, hi + pad)
    # Plain-text labels and few ticks: text layout dominates the cost of a frame.
    names = [f"y{c + 1}" for c in comps]
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", None)):
        if axis is not None:
            axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    if three_d:
        ax.set_zlabel(names[2] if len(names) > 2 else "height (m)")

    empty = [np.zeros(0)] * (3 if three_d else 2)
    trails = [ax.plot(*empty, color=_follower_color(i), lw=1.0, alpha=0.7)[0] for i in range(N)]
    heads = [ax.plot(*empty, ls="none", marker="o", ms=7, color=_follower_color(i),
                     label=ctx.followers[i])[0] for i in range(N)]
    polygon = ax.plot(*empty, color="0.25", lw=1.3)[0]
    leaders = ax.plot(*empty, ls="none", marker="^", ms=8, color=LEADER_COLOR,
                      label="leaders")[0]
    center = ax.plot(*empty, ls="none", marker="x", ms=8, color=COMBINATION_COLOR,
                     label="leaders' combination")[0]
    title = ax.set_title("")
    ax.legend(fontsize=7, loc="upper left")

    def update(frame: int) -> list[Any]:
        j = int(idx[frame])
        j0 = 0 if trail is None else int(np.searchsorted(t, t[j] - trail))
        step = max(1, (j - j0) // 120)
        for i in range(N):
            _set(trails[i], _pts(Y[j0:j + 1:step, i], comps, ground))
            _set(heads[i], _pts(Y[j:j + 1, i], comps, ground))
        _set(polygon, _pts(np.concatenate([Y[j], Y[j, :1]]), comps, ground))
        _set(leaders, _pts(YL[j], comps, leader_height))
        _set(center, _pts(Yc[j:j + 1], comps, ground))
        title.set_text(f"t = {t[j]:.2f} s")
        return [*trails, *heads, polygon, leaders, center, title]

    update(0)
    return FuncAnimation(ax.figure, update, frames=len(idx), interval=interval, blit=False)


#: Writers of :func:`save_animation` and the file suffix each writes by default.
_WRITERS = {"pillow": ".gif", "ffmpeg": ".mp4"}


def save_animation(anim: Any, path: str | Path, *, fps: float | None = None,
                   dpi: int = 80, writer: str | None = None) -> Path:
    """Save an animation as a GIF (Pillow) or an mp4 video (ffmpeg).

    Parameters
    ----------
    anim : matplotlib.animation.Animation
    path : str or Path
        Target file; parent folders are created.
    fps : float, optional
        Frames per second; default from the animation's interval.
    dpi : int, default 80
    writer : {"pillow", "ffmpeg"}, optional
        ``"pillow"``: an animated GIF; ``"ffmpeg"``: an H.264 mp4 through the ffmpeg
        program (``matplotlib.rcParams["animation.ffmpeg_path"]``, by default
        ``ffmpeg`` on the PATH). Default from the suffix of ``path``: ``.mp4`` ->
        ffmpeg, anything else -> pillow.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    TVOFError
        An unknown ``writer``, or ``writer="ffmpeg"`` (an ``.mp4`` path) where the
        ffmpeg program cannot be found: the message says how to install it or to save
        a GIF instead.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> import tempfile
    >>> from pathlib import Path
    >>> from PIL import Image
    >>> import tvof_control as tv
    >>> sc = tv.examples.example2()
    >>> sim = tv.simulate(sc.design(), 5.0, sc.x0, sc.z0, sc.zeta0)
    >>> fig = plt.figure(figsize=(3.0, 2.5), dpi=40)
    >>> anim = animate_formation(sim, sc, ax=fig.add_subplot(), frames=4, interval=250)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = save_animation(anim, Path(tmp) / "sub" / "f.gif", dpi=40)
    ...     with Image.open(path) as im:
    ...         im.n_frames, im.size, im.info["duration"]
    (4, (120, 100), 250)
    >>> save_animation(anim, "f.avi", writer="imagemagick")
    Traceback (most recent call last):
    ...
    tvof_control.errors.TVOFError: writer must be "pillow" (GIF) or "ffmpeg" (mp4), got ...
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter, writers

    path = Path(path)
    if writer is None:
        writer = "ffmpeg" if path.suffix.lower() == ".mp4" else "pillow"
    if writer not in _WRITERS:
        raise TVOFError(f'writer must be "pillow" (GIF) or "ffmpeg" (mp4), got {writer!r}')
    if writer == "ffmpeg" and not writers.is_available("ffmpeg"):
        import matplotlib

        exe = matplotlib.rcParams["animation.ffmpeg_path"]
        raise TVOFError(
            f"save_animation: writing {path.name} as mp4 needs the ffmpeg program, and "
            f"{exe!r} (matplotlib.rcParams['animation.ffmpeg_path']) is not found. Install "
            "ffmpeg (apt install ffmpeg, brew install ffmpeg or conda install ffmpeg) or "
            "set that rcParam to its path; or save a GIF: writer='pillow' with a .gif path")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fps is None:
        fps = 1000.0 / float(getattr(anim, "_interval", 100) or 100)
    if writer == "ffmpeg":
        # yuv420p: the pixel format every player reads; even frame sizes are required
        pad = "pad=ceil(iw/2)*2:ceil(ih/2)*2"
        w = FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p", "-vf", pad])
    else:
        w = PillowWriter(fps=fps)
    anim.save(path, writer=w, dpi=dpi)
    return path

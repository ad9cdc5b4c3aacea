"""Communication topologies (paper Fig. 2 / Fig. 7), with links routed around the nodes.

Followers sit on a circle (follower 1 at the left, counter-clockwise) and leaders on
an arc above it. A straight link between two nodes may pass through a third node
(Example 1's G1: 5 -> 3 and 7 -> 1 run through node 4), which reads as two links.
Every link is therefore drawn as a quadratic Bezier curve ``B(s) = (1-s)^2 P_a +
2 s (1-s) C + s^2 P_b`` with its control point ``C = (P_a + P_b)/2 + r R (P_b - P_a)``
(``R`` the rotation by -90 degrees, the convention of matplotlib's ``arc3``); the
bend ``r`` is the smallest in a fixed list (0 first, straight) for which the curve
keeps a clearance of :data:`CLEARANCE` node radii from every node it does not join,
with a penalty for running along a link already drawn. The geometry is exact in
data units (nodes are patches, not markers), so a test can check it.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import PlotError, ShapeError, TVOFWarning
from ._common import (
    FOLLOWER_EDGE,
    FOLLOWER_FACE,
    INFORMED_COLOR,
    LEADER_COLOR,
    TVOFPlot,
    _problem_of,
)

__all__ = ["plot_topologies", "topology_layout", "PlotWarning"]

#: Distance from a link to a node it does not join, in node radii: wanted, and the least
#: accepted (below it a PlotWarning names the link).
CLEARANCE = 2.2
MIN_CLEARANCE = 1.4
#: Bends tried, in this order (the first that clears every node wins, ties by overlap).
BENDS = (0.0, 0.12, -0.12, 0.22, -0.22, 0.33, -0.33, 0.45, -0.45, 0.6, -0.6, 0.8, -0.8,
         1.0, -1.0, 1.3, -1.3)
#: Above this many nodes links are drawn straight (routing costs O(links x nodes)).
MAX_ROUTED_NODES = 80
#: Links at one node closer than this angle (cosine) are penalized as crowded.
COS_CROWD = float(np.cos(np.radians(22.0)))
#: Weights of the routing cost (see ``_route``).
W_OVERLAP = 2.0
W_CROWD = 0.35
_NEIGHBOURS = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
#: Samples per link path.
SAMPLES = 121
LINK_COLOR = "0.35"


class PlotWarning(TVOFWarning):
    """A figure could not be drawn as intended (e.g. a link that touches a node)."""


# ----------------------------------------------------------------------------- inputs
def _is_topology(G: Any) -> bool:
    return all(hasattr(G, a) for a in ("n_followers", "n_leaders", "edges", "W_FE"))


def _topologies_of(obj: Any) -> list[Any]:
    """Topologies from a Topology (or an object with its attributes), a SwitchingSignal,
    a sequence of them, or a problem / design / scenario."""
    if _is_topology(obj):
        return [obj]
    if hasattr(obj, "topologies") and not hasattr(obj, "follower_data"):
        return list(obj.topologies)
    if isinstance(obj, Sequence) and not isinstance(obj, str):
        tops = list(obj)
        if not tops or not all(_is_topology(G) for G in tops):
            raise TypeError("a sequence passed to plot_topologies must hold Topology objects")
        return tops
    return list(_problem_of(obj).topologies)


# ----------------------------------------------------------------------------- geometry
def topology_layout(n_followers: int, n_leaders: int, layout: str = "above"
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """Node positions and radius of the topology figure.

    Followers on the unit circle, follower 1 at the left, counter-clockwise. Leaders
    (``layout="above"``) on an arc of radius 2.1 above the circle, leader N+1 at the
    left, or (``layout="center"``) on a small circle at its centre (one leader: at the
    centre), from where every leader link runs radially between the followers.
    Deterministic.

    Parameters
    ----------
    n_followers, n_leaders : int
    layout : {"above", "center"}

    Returns
    -------
    followers : ndarray, shape (N, 2)
    leaders : ndarray, shape (M, 2)
    radius : float
        Node radius in data units (followers' circles; a leader's square has the
        same circumradius).

    Raises
    ------
    ValueError
        An unknown ``layout``.

    Examples
    --------
    >>> f, ld, r = topology_layout(4, 3)
    >>> f.round(6).tolist()[0], ld.round(3).tolist()[0], round(r, 3)
    ([-1.0, 0.0], [-1.007, 1.843], 0.16)
    """
    N, M = int(n_followers), int(n_leaders)
    ang = np.pi + 2 * np.pi * np.arange(N) / N
    fpos = np.column_stack([np.cos(ang), np.sin(ang)])
    radius = 0.16 if layout == "above" else 0.13
    if N > 1:
        radius = min(radius, 0.3 * 2 * np.sin(np.pi / N))
    if layout == "above":
        span = min(2.4, 0.5 * max(M - 1, 0))
        la = np.pi / 2 + span / 2 - span * np.arange(M) / max(M - 1, 1)
        lpos = 2.1 * np.column_stack([np.cos(la), np.sin(la)])
        if M > 1:
            radius = min(radius, 0.3 * 2.1 * span / (M - 1))
    elif layout == "center":
        rho = 0.0 if M == 1 else 0.32
        la = np.pi / 2 + 2 * np.pi * np.arange(M) / max(M, 1)
        lpos = rho * np.column_stack([np.cos(la), np.sin(la)])
        if M > 1:
            radius = min(radius, 0.3 * 2 * rho * np.sin(np.pi / M))
    else:
        raise ValueError(f'layout must be "auto", "above" or "center", got {layout!r}')
    return fpos, lpos, float(radius)


def _bezier(a: np.ndarray, b: np.ndarray, bend: Any, n: int = SAMPLES) -> np.ndarray:
    """Samples of the quadratic Bezier from a to b: shape (n, 2), or (K, n, 2) for K bends."""
    d = b - a
    bend = np.asarray(bend, dtype=float)
    c = 0.5 * (a + b) + bend[..., None, None] * np.array([d[1], -d[0]])      # (..., 1, 2)
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) ** 2 * a + 2 * s * (1 - s) * c + s ** 2 * b


def _min_dist(path: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Distance from each center to the polyline ``path`` (exact for the segments)."""
    if centers.size == 0:
        return np.zeros(0)
    p0, p1 = path[:-1], path[1:]
    seg = p1 - p0
    L2 = np.maximum((seg ** 2).sum(axis=1), 1e-300)
    rel = centers[:, None, :] - p0[None, :, :]
    s = np.clip((rel * seg[None]).sum(axis=2) / L2[None], 0.0, 1.0)
    foot = p0[None] + s[..., None] * seg[None]
    return np.sqrt(((centers[:, None, :] - foot) ** 2).sum(axis=2)).min(axis=1)


def _route(links: list[tuple[int, int, bool]], pos: np.ndarray, radii: np.ndarray,
           n_followers: int, sweeps: int = 3) -> tuple[list[np.ndarray], list[float],
                                                       list[float]]:
    """A path per link ``(a, b, two_way)``: a Bezier whose bend is chosen from :data:`BENDS`.

    A bend is admissible when the path stays :data:`MIN_CLEARANCE` node radii from
    every node the link does not join. Among the admissible bends the one of least
    cost ``w |bend| + 2 [clearance < CLEARANCE] + 3 overlap + 0.5 crowded`` wins:
    ``w`` is 3 for follower links and 1 for leader links (follower links stay
    straight where they can), ``overlap`` the share of the path (away from its ends)
    within about one node radius of another link, ``crowded`` the number of links meeting
    it at a node within 22 degrees. Links are routed one after another, then re-routed
    against all the others (``sweeps`` passes, deterministic). ``two_way`` (a directed
    pair drawn both ways) forces a positive bend of at least 0.15, so that a -> b and
    b -> a bend to opposite sides. When no bend is admissible the one with the largest
    clearance is used.

    Returns the sampled paths (centre to centre), the bends and the clearances (the
    least distance to a node not joined, in node radii).
    """
    if len(pos) > MAX_ROUTED_NODES:        # too many to route: straight, not checked
        paths = [_bezier(pos[a], pos[b], 0.0) for a, b, _ in links]
        return paths, [0.0] * len(links), [float("nan")] * len(links)
    idx = np.arange(len(pos))
    h = 0.35 * float(radii.min()) if radii.size else 1.0
    cand: list[list[dict[str, Any]]] = []
    for a, b, two_way in links:
        others = idx[(idx != a) & (idx != b)]
        bends = np.array([r for r in BENDS if r >= 0.15] if two_way else BENDS)
        paths = _bezier(pos[a], pos[b], bends)                          # (K, S, 2)
        if others.size:   # dense samples (spacing << r): point distances suffice here
            d = np.hypot(*(paths[:, :, None, :] - pos[others][None, None]).transpose(3, 0, 1, 2))
            margins = (d.min(axis=1) / radii[others][None]).min(axis=1)
        else:
            margins = np.full(bends.size, np.inf)
        da = np.hypot(*(paths - pos[a]).transpose(2, 0, 1))
        db = np.hypot(*(paths - pos[b]).transpose(2, 0, 1))
        rows = []
        for k, rad in enumerate(bends):
            path, margin = paths[k], float(margins[k])
            base = (abs(rad) * (1.0 if a >= n_followers else 3.0)
                    + (2.0 if margin < CLEARANCE else 0.0))
            rows.append({"bend": float(rad), "path": path, "ok": margin > MIN_CLEARANCE,
                         "margin": margin, "base": base,
                         "away": (da[k] > 3 * radii[a]) & (db[k] > 3 * radii[b]),
                         "ends": {a: _end_direction(path, da[k], 2.5 * radii[a], 0),
                                  b: _end_direction(path, db[k], 2.5 * radii[b], -1)}})
        if not any(r["ok"] for r in rows):        # no admissible bend: the clearest one
            rows = [max(rows, key=lambda r: r["margin"])]
            rows[0]["ok"] = True
        else:
            rows = sorted((r for r in rows if r["ok"]), key=lambda r: r["base"])
        cand.append(rows)
    # Overlap on an occupancy grid of cell h = 0.35 r: a link marks the cells of its
    # samples and their 8 neighbours, so "near another link" means within about 0.35 r
    # to 1 r of it.
    allp = np.concatenate([r["path"] for rows in cand for r in rows]) if cand else pos
    origin = allp.min(axis=0) - 2 * h
    shape = tuple(((allp.max(axis=0) - origin) / h).astype(int) + 3)
    grid = np.zeros(shape[0] * shape[1], dtype=np.int32)
    for rows in cand:
        for r in rows:
            ij = ((r["path"] - origin) / h).astype(int)
            ring = (ij[:, None, :] + _NEIGHBOURS[None]).reshape(-1, 2)
            r["cells"] = ring[:, 0] * shape[1] + ring[:, 1]
            inner = ij[r["away"]]
            r["inner"] = inner[:, 0] * shape[1] + inner[:, 1]
    choice: list[dict[str, Any] | None] = [None] * len(links)

    def mark(row: dict[str, Any], sign: int) -> None:
        np.add.at(grid, row["cells"], sign)

    def extra(n: int, row: dict[str, Any]) -> float:
        overlap = float(np.mean(grid[row["inner"]] > 0)) if row["inner"].size else 0.0
        crowd = sum(1 for m, c in enumerate(choice) if c is not None and m != n
                    for x, u in row["ends"].items()
                    if x in c["ends"] and float(u @ c["ends"][x]) > COS_CROWD)
        return W_OVERLAP * overlap + W_CROWD * crowd

    for _ in range(max(1, sweeps)):
        changed = False
        for n, rows in enumerate(cand):
            if choice[n] is not None:
                mark(choice[n], -1)               # the grid holds the other links only
            best, best_cost = rows[0], np.inf
            for row in rows:                      # sorted by base cost: branch and bound
                if row["base"] >= best_cost:
                    break
                c = row["base"] + extra(n, row)
                if c < best_cost - 1e-12:
                    best, best_cost = row, c
            changed |= best is not choice[n]
            choice[n] = best
            mark(best, +1)
        if not changed:
            break
    picked = [c for c in choice if c is not None]
    return [c["path"] for c in picked], [c["bend"] for c in picked], [c["margin"]
                                                                       for c in picked]


def _end_direction(path: np.ndarray, dist_to_end: np.ndarray, dist: float,
                   end: int) -> np.ndarray:
    """Unit direction in which a path leaves its first (``end=0``) or last (``end=-1``)
    point, seen where it is ``dist`` away from it."""
    far = np.flatnonzero(dist_to_end >= dist)
    if far.size:
        q = path[far[0]] if end == 0 else path[far[-1]]
    else:
        q = path[-1] if end == 0 else path[0]
    u = q - path[end]
    return u / max(float(np.hypot(*u)), 1e-300)


def _cut_start(path: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """The path from where it leaves the disc (center, radius), the crossing point
    interpolated on its segment."""
    d = np.hypot(*(path - center).T)
    out = np.flatnonzero(d >= radius)
    if out.size == 0 or out[0] == 0:
        return path
    i = int(out[0])
    w = (radius - d[i - 1]) / max(d[i] - d[i - 1], 1e-300)
    return np.vstack([path[i - 1] + w * (path[i] - path[i - 1]), path[i:]])


def _clip(path: np.ndarray, a: np.ndarray, ra: float, b: np.ndarray, rb: float) -> np.ndarray:
    """The part of a path outside the two end nodes (with a gap of 8 % of the radius)."""
    out = _cut_start(path, a, 1.08 * ra)
    out = _cut_start(out[::-1], b, 1.08 * rb)[::-1]
    return out if len(out) >= 2 else path[[0, -1]]


def _arrowhead(path: np.ndarray, size: float) -> np.ndarray:
    """Triangle at the end of a path pointing along its last direction, tip at the end."""
    tip = path[-1]
    back = path[0]
    for j in range(len(path) - 2, -1, -1):
        if np.hypot(*(tip - path[j])) >= size:
            back = path[j]
            break
    u = tip - back
    u = u / max(np.hypot(*u), 1e-300)
    n = np.array([-u[1], u[0]])
    base = tip - size * u
    return np.array([tip, base + 0.45 * size * n, base - 0.45 * size * n])


def _shorten(path: np.ndarray, length: float) -> np.ndarray:
    """The path without its last ``length`` (arc length), so an arrowhead can end it."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    back = np.concatenate([[0.0], np.cumsum(seg[::-1])])[::-1]   # distance to the end
    keep = back >= length
    out = path[keep]
    return out if len(out) >= 2 else path[[0, -1]]


# ----------------------------------------------------------------------------- drawing
def _legend_handles(directed: bool, any_informed: bool) -> list[Any]:
    from matplotlib.lines import Line2D

    h = [Line2D([], [], ls="none", marker="o", ms=10, mfc=FOLLOWER_FACE, mec=FOLLOWER_EDGE,
                label="follower")]
    if any_informed:
        h.append(Line2D([], [], ls="none", marker="o", ms=10, mfc=FOLLOWER_FACE,
                        mec=INFORMED_COLOR, mew=2.2, label="informed follower (hears the leaders)"))
    h.append(Line2D([], [], ls="none", marker="s", ms=9, mfc=LEADER_COLOR, mec="#7b241c",
                    label="leader"))
    h.append(Line2D([], [], color=LINK_COLOR, lw=1.6,
                    label="link j \u2192 i (i hears j)" if directed else "follower link"))
    if any_informed:
        h.append(Line2D([], [], color=INFORMED_COLOR, lw=1.2, ls="--",
                        label="leader \u2192 informed follower"))
    return h


def _given_positions(G: Any, pos: Any, name: str) -> tuple[np.ndarray, float]:
    """Node positions from a networkx-style ``{node: (x, y)}`` dict, and a node radius.

    Nodes are those of ``G.to_networkx()``: followers ``0..N-1``, leaders ``N..N+M-1``.
    The radius is 4 % of the drawing's larger extent (0.16 for the default layout's
    span of about 4), at most 0.3 times the smallest distance between two nodes.
    """
    N, M = int(G.n_followers), int(G.n_leaders)
    if not hasattr(pos, "keys"):
        raise ShapeError(f"pos for {name} must be a dict {{node: (x, y)}} (as networkx "
                         f"layouts return), got {type(pos).__name__}")
    missing = [k for k in range(N + M) if k not in pos]
    if missing:
        raise ShapeError(f"pos for {name} has no position for node(s) {missing[:8]} (followers "
                         f"are 0..{N - 1}, leaders {N}..{N + M - 1}, as in "
                         "Topology.to_networkx())")
    extra = sorted(set(pos) - set(range(N + M)), key=str)
    if extra:
        raise ShapeError(f"pos for {name} names node(s) {extra[:8]} that {name} does not have "
                         f"(it has {N + M}: followers 0..{N - 1}, leaders {N}..{N + M - 1})")
    xy = np.empty((N + M, 2))
    for k in range(N + M):
        v = np.asarray(pos[k], dtype=float)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ShapeError(f"pos[{k}] for {name} must be two finite numbers (x, y), got "
                             f"{pos[k]!r}")
        xy[k] = v
    diff = xy[:, None, :] - xy[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1]) + np.diag(np.full(N + M, np.inf))
    dmin = float(dist.min()) if N + M > 1 else np.inf
    if dmin <= 0.0:
        i, j = np.unravel_index(int(np.argmin(dist)), dist.shape)
        raise ShapeError(f"pos for {name}: nodes {i} and {j} are at the same place {xy[i]}")
    span = float(np.ptp(xy, axis=0).max()) if N + M > 1 else 4.0
    return xy, float(min(0.04 * span, 0.3 * dmin)) if span > 0 else 0.16


def _plan(G: Any, layout: str, pos: Any = None, name: str = "") -> dict[str, Any]:
    """Positions and routed links of one topology (no drawing)."""
    N, M = int(G.n_followers), int(G.n_leaders)
    directed = bool(getattr(G, "directed", False))
    if pos is None:
        fpos, lpos, r = topology_layout(N, M, layout)
        pos = np.vstack([fpos, lpos])
    else:
        pos, r = _given_positions(G, pos, name)
        layout = "pos"
    radii = np.full(N + M, r)
    W_FE = np.asarray(G.W_FE, dtype=float)
    informed = [int(i) for i in G.informed]
    edges = [(int(a), int(b), float(w)) for a, b, w in G.edges]
    pairs = {(a, b) for a, b, _ in edges}
    leader_links = [(i, k) for i in informed for k in range(M) if W_FE[i, k] > 0]
    links = [(a, b, directed and (b, a) in pairs) for a, b, _ in edges]
    links += [(N + k, i, False) for i, k in leader_links]
    weights = [w for *_, w in edges] + [float(W_FE[i, k]) for i, k in leader_links]
    paths, bends, margins = _route(links, pos, radii, N)
    return {"N": N, "M": M, "directed": directed, "informed": informed, "radius": r,
            "positions": pos, "radii": radii, "links": links, "weights": weights,
            "n_edges": len(edges), "paths": paths, "bends": bends, "clearance": margins,
            "layout": layout}


def _worst(plans: list[dict[str, Any]]) -> float:
    return min((min(p["clearance"], default=np.inf) for p in plans), default=np.inf)


def _topology_plans(tops: list[Any], pos: Any, layout: str) -> list[dict[str, Any]]:
    """The drawing plan of every topology (positions, routed links) of plot_topologies."""
    n = len(tops)
    if pos is not None:
        per = [pos] * n if hasattr(pos, "keys") else list(pos)
        if len(per) != n:
            raise ShapeError(f"pos is a sequence of {len(per)} position dicts for {n} "
                             "topologies: give one dict for all, or one per topology")
        return [_plan(G, "pos", p, G.name or f"topology {j + 1}")
                for j, (G, p) in enumerate(zip(tops, per, strict=True))]
    if layout == "auto":
        plans = [_plan(G, "above") for G in tops]
        if _worst(plans) < CLEARANCE:           # (NaN, unrouted, compares False)
            alt = [_plan(G, "center") for G in tops]
            if _worst(alt) > _worst(plans):
                plans = alt
        return plans
    return [_plan(G, layout) for G in tops]


def _topology_axes(axes: Any, n: int) -> tuple[Any, list[Any]]:
    """(figure, one axes per topology): the axes given, checked, or a new row of panels."""
    if axes is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(3.2 * n, 3.9), layout="constrained")
        return fig, list(fig.subplots(1, n, squeeze=False)[0])
    from matplotlib.axes import Axes

    axes_list = [axes] if isinstance(axes, Axes) else list(np.ravel(np.asarray(axes,
                                                                              dtype=object)))
    bad = [a for a in axes_list if not isinstance(a, Axes)]
    if bad:
        raise PlotError(f"axes must be a matplotlib Axes or a sequence of Axes, got a "
                        f"{type(bad[0]).__name__} among them")
    if len(axes_list) < n:
        raise PlotError(f"plot_topologies needs {n} axes (one per topology), "
                        f"got {len(axes_list)}")
    return axes_list[0].figure, axes_list


def _draw_links(ax: Any, plan: dict[str, Any], name: str, show_weights: bool | None,
                art: dict[str, list[Any]]) -> list[str]:
    """The links of one topology (lines, arrowheads, weights); returns the uncleared ones."""
    from matplotlib.patches import Polygon

    pos, radii, r = plan["positions"], plan["radii"], plan["radius"]
    label_w = show_weights if show_weights is not None else any(
        abs(w - 1.0) > 1e-12 for w in plan["weights"])
    head = 0.9 * r
    uncleared = []
    for n_link, ((a, b, _), path, w, clear) in enumerate(zip(
            plan["links"], plan["paths"], plan["weights"], plan["clearance"], strict=True)):
        if clear <= MIN_CLEARANCE:
            uncleared.append(f"{name}: {a + 1} -> {b + 1}")
        leader_link = n_link >= plan["n_edges"]
        color = INFORMED_COLOR if leader_link else LINK_COLOR
        body = _clip(path, pos[a], radii[a], pos[b], radii[b])
        arrow = leader_link or plan["directed"]
        tip_path = body
        if arrow:
            body = _shorten(body, 0.8 * head)
        (ln,) = ax.plot(*body.T, color=color, lw=1.2 if leader_link else 1.6,
                        ls="--" if leader_link else "-", zorder=1,
                        solid_capstyle="butt", dash_capstyle="butt")
        art["informed_links" if leader_link else "edges"].append(ln)
        if arrow:
            tri = Polygon(_arrowhead(tip_path, head), closed=True, fc=color, ec="none",
                          zorder=2)
            ax.add_patch(tri)
            art["arrows"].append(tri)
        if label_w:
            mid = path[len(path) // 2]
            art["weights"].append(ax.text(
                *mid, f"{w:g}", fontsize=7 if leader_link else 8, ha="center",
                va="center", color=color if leader_link else "0.2", zorder=3,
                bbox={"fc": "white", "ec": "none", "pad": 0.4, "alpha": 0.85}))
    return uncleared


def _draw_nodes(ax: Any, plan: dict[str, Any], art: dict[str, list[Any]]) -> None:
    """The followers (circles, informed ones ringed), the leaders (squares), the numbers."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, RegularPolygon

    N, r, pos = plan["N"], plan["radius"], plan["positions"]
    is_inf = np.isin(np.arange(N), plan["informed"])
    fc = PatchCollection([Circle(p, r) for p in pos[:N]], facecolors=FOLLOWER_FACE,
                         edgecolors=[INFORMED_COLOR if b else FOLLOWER_EDGE for b in is_inf],
                         linewidths=[2.4 if b else 1.0 for b in is_inf], zorder=3)
    lc = PatchCollection([RegularPolygon(p, 4, radius=r, orientation=np.pi / 4)
                          for p in pos[N:]], facecolors=LEADER_COLOR, edgecolors="#7b241c",
                         linewidths=1.0, zorder=3)
    ax.add_collection(fc)
    ax.add_collection(lc)
    art["followers"].append(fc)
    art["leaders"].append(lc)
    fs = max(4.0, min(9.0, 9.0 * r / 0.16))
    for k, p in enumerate(pos):
        art["labels"].append(ax.text(*p, str(k + 1), color="white", ha="center",
                                     va="center", fontsize=fs, fontweight="bold", zorder=4))


def plot_topologies(problem_or_topologies: Any, axes: Any = None, *,
                    show_weights: bool | None = None, legend: bool = True,
                    layout: str = "auto", pos: Any = None) -> TVOFPlot:
    """Draw every communication topology, one panel each (paper Fig. 2 / Fig. 7).

    Followers are blue circles numbered 1..N, leaders red squares numbered
    N+1..N+M (the paper's numbering). Follower links are solid grey, with an
    arrowhead at the receiver when the topology is directed (``topology.directed``;
    edges ``(sender, receiver, w)``); the links with which the informed followers
    (orange ring) hear the leaders are dashed orange arrows. Links are routed so
    that none passes through a node it does not join (see the module docstring).
    Edge weights are written at the middle of the links when they are not all 1.
    One legend explains the symbols. Every panel has the same scale and node places.

    Parameters
    ----------
    problem_or_topologies : TVOFProblem, Design, Scenario, SwitchingSignal, Topology or
        sequence of Topology
        Anything with the attributes of a Topology (``n_followers``, ``n_leaders``,
        ``edges``, ``informed``, ``W_FE``, ``name``, optionally ``directed``) works.
    axes : Axes or sequence of Axes, optional
        One per topology; by default a new figure with one row of panels.
    show_weights : bool, optional
        Force weight labels on (True) or off (False); default: only when a weight
        differs from 1.
    legend : bool, default True
        Add the legend (below the panels when the figure uses the constrained layout,
        else in the last panel).
    layout : {"auto", "above", "center"}, default "auto"
        Where the leaders are (:func:`topology_layout`). "auto": above the followers,
        unless some link then comes closer than :data:`CLEARANCE` node radii to a node
        it does not join and the centre layout keeps the links clearer (dense graphs).
    pos : dict or sequence of dict, optional
        Node positions ``{node: (x, y)}`` as networkx layouts return them for
        ``Topology.to_networkx()`` (followers ``0..N-1``, leaders ``N..N+M-1``), e.g.
        ``networkx.spring_layout(G.to_networkx(), seed=1)``: one dict for every
        panel, or one per topology. Replaces ``layout``; the node radius is 4 % of the
        drawing's extent (at most 0.3 times the closest two nodes' distance). Links are
        routed around the nodes as with the built-in layouts.

    Returns
    -------
    TVOFPlot
        ``artists`` keys: ``"followers"``, ``"leaders"`` (one PatchCollection per
        panel), ``"edges"``, ``"informed_links"`` (Line2D, one per link),
        ``"arrows"`` (Polygon arrowheads), ``"weights"``, ``"labels"`` (Text).
        ``data["nodes"]``: per panel a dict with ``"positions"`` (N+M, 2),
        ``"radii"`` (N+M,), ``"links"`` (``(a, b, two_way)`` node indices, leaders
        after the followers; the first ``"n_edges"`` are follower links),
        ``"directed"``, ``"paths"`` (the full centre-to-centre path of every
        link, in the order of ``edges`` then ``informed_links``), ``"bends"``,
        ``"clearance"`` (node radii), ``"layout"`` (``"pos"`` with ``pos=``).

    Warns
    -----
    PlotWarning
        When a link cannot be kept :data:`MIN_CLEARANCE` node radii from every node it
        does not join (very dense graphs), or when a topology has more than
        :data:`MAX_ROUTED_NODES` nodes (then links are straight, ``clearance`` NaN).

    Raises
    ------
    ValueError
        ``axes`` given with a number of axes other than the number of topologies.
    ShapeError
        ``pos`` lacks a node, names a node the topology does not have, gives a position
        that is not two finite numbers or two nodes at one place, or is a sequence of
        another length than the topologies.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import tvof_control as tv
    >>> from tvof_control.plotting import plot_topologies
    >>> out = plot_topologies(tv.examples.example1())
    >>> out.axes.shape, [a.get_title() for a in out.axes[0]]
    ((1, 3), ['G1', 'G2', 'G3'])
    >>> min(min(p["clearance"]) for p in out.data["nodes"]) > 1
    True

    Positions from networkx, the same for every panel:

    >>> import networkx as nx
    >>> G1 = tv.examples.example1().problem.topologies[0]
    >>> pos = nx.circular_layout(G1.to_networkx())
    >>> out = plot_topologies(tv.examples.example1(), pos=pos)
    >>> bool(np.allclose(out.data["nodes"][0]["positions"][6], pos[6]))
    True
    """
    tops = _topologies_of(problem_or_topologies)
    n = len(tops)
    plans = _topology_plans(tops, pos, layout)
    fig, axes_list = _topology_axes(axes, n)
    art: dict[str, list[Any]] = {k: [] for k in ("followers", "leaders", "edges",
                                                 "informed_links", "arrows", "weights",
                                                 "labels")}
    uncleared: list[str] = []
    boxes: list[tuple[np.ndarray, np.ndarray]] = []
    for j, (G, ax, plan) in enumerate(zip(tops, axes_list, plans, strict=False)):
        name = G.name or f"topology {j + 1}"
        uncleared += _draw_links(ax, plan, name, show_weights, art)
        _draw_nodes(ax, plan, art)
        r = plan["radius"]
        allpts = np.vstack([plan["positions"], *plan["paths"]])
        boxes.append((allpts.min(axis=0) - 1.6 * r, allpts.max(axis=0) + 1.6 * r))
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(name)
    # one scale for every panel: the union of the boxes
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    for ax in axes_list[:n]:
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    if any(len(p["positions"]) > MAX_ROUTED_NODES for p in plans):
        warnings.warn(f"plot_topologies: more than {MAX_ROUTED_NODES} nodes; links are drawn "
                      "straight and may pass through other nodes", PlotWarning, stacklevel=2)
    if uncleared:
        warnings.warn("plot_topologies: these links pass close to a node they do not join "
                      "(the graph is too dense for the layout): " + ", ".join(uncleared),
                      PlotWarning, stacklevel=2)
    if legend:
        handles = _legend_handles(any(p["directed"] for p in plans),
                                  any(p["informed"] for p in plans))
        engine = fig.get_layout_engine()
        if engine is not None and type(engine).__name__ == "ConstrainedLayoutEngine":
            fig.legend(handles=handles, loc="outside lower center",
                       ncol=min(len(handles), n, 3), fontsize=8, frameon=False)
        else:
            axes_list[n - 1].legend(handles=handles, loc="upper right", fontsize=7,
                                    framealpha=0.9)
    nodes = [{k: p[k] for k in ("positions", "radii", "links", "n_edges", "directed", "paths",
                                "bends", "clearance", "layout")} for p in plans]
    return TVOFPlot(fig, axes_list[:n], art, {"nodes": nodes})

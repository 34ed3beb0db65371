"""Matplotlib pictures of the map and of trajectories on it (thesis Figure 6).

* `draw_map(ax, roadmap=None, street_names=True)` draws the road (segments, junctions
  with rounded kerbs, the roundabout), dashed lane dividers and the street names along the
  middle of the roads, in screen orientation (y down). Other figures (rollouts of trained
  policies) draw on top of it.
* `plot_routes(trajectories_by_behavior, path)` draws the map with a few trajectories per
  behaviour, coloured by collection, with arrows for the direction of travel, the
  ambiguous behaviour under a yellow glow and the ambiguous area outlined; it writes a PNG
  atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as pe
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle

from lcil.sim.elements import Segment
from lcil.sim.mapfile import load_map
from lcil.sim.road import RoadMap
from lcil.viz.figures import save_figure
from lcil.viz.style import COLLECTION_COLORS

ROAD = "#8f9398"
BLOCK = "#dfe8d3"
ISLAND = "#b9d3a0"
DIVIDER = "#f4f4f4"
GLOW = "#ffd21f"


def _default_map(roadmap: RoadMap | None) -> RoadMap:
    return roadmap if roadmap is not None else load_map()


def _centreline(s: Segment) -> np.ndarray:
    """(2, 2) px: a map's segment's visible centreline (the `RoadMap` computes it)."""
    cl = s.centreline
    assert cl is not None  # set on every segment of a RoadMap
    return cl


def _rect_corners(c: np.ndarray, u: np.ndarray, hl: float, hw: float) -> np.ndarray:
    n = np.array([-u[1], u[0]])
    return np.array([c + hl * u + hw * n, c - hl * u + hw * n, c - hl * u - hw * n, c + hl * u - hw * n])


def draw_map(ax: plt.Axes, roadmap: RoadMap | None = None, street_names: bool = True) -> None:
    """Draw the road network on `ax` (pixels, y down the screen, equal aspect)."""
    m = _default_map(roadmap)
    xmin, ymin, xmax, ymax = m.bounds
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, color=BLOCK, zorder=0))
    hw = m.lane_width
    for s in m.segments.values():
        a, b, u = np.asarray(s.a), np.asarray(s.b), s.direction
        e0 = hw if m.nodes[s.from_node].kind == "junction" else 0.0
        e1 = hw if m.nodes[s.to_node].kind == "junction" else 0.0
        p0, p1 = a + e0 * u, b - e1 * u
        ax.add_patch(
            Polygon(_rect_corners((p0 + p1) / 2, u, np.hypot(*(p1 - p0)) / 2, hw), fc=ROAD, ec=ROAD, lw=0.6, zorder=1)
        )
    rho = m.corner_radius
    for j in m.junctions.values():
        c = np.asarray(j.at)
        dirs = [m._arm_direction(j.id, sid) for sid in j.arms]
        ax.add_patch(Polygon(_rect_corners(c, dirs[0], hw, hw), fc=ROAD, ec=ROAD, lw=0.6, zorder=1))
        if rho <= 0:
            continue
        for i, u1 in enumerate(dirs):
            for u2 in dirs[i + 1 :]:
                if abs(u1 @ u2) > 1e-6:
                    continue
                corner = c + hw * (u1 + u2)
                cc = corner + rho * (u1 + u2)
                phi = np.linspace(0, np.pi / 2, 16)
                arc = cc - rho * (np.cos(phi)[:, None] * u2 + np.sin(phi)[:, None] * u1)
                ax.add_patch(Polygon(np.vstack([corner, arc]), fc=ROAD, ec=ROAD, lw=0.6, zorder=1))
    if m.roundabout is not None:
        r = m.roundabout
        ax.add_patch(Circle(r.centre, r.outer_radius, fc=ROAD, ec=ROAD, lw=0.6, zorder=1))
        ax.add_patch(Circle(r.centre, r.island_radius, color=ISLAND, lw=0, zorder=2))
        ax.add_patch(Circle(r.centre, r.lane_radius, fill=False, ec=DIVIDER, lw=0.6, ls=(0, (1, 4)), zorder=2))
    # Lane dividers along each segment's visible centreline.
    for s in m.segments.values():
        cl = _centreline(s)
        ax.plot(cl[:, 0], cl[:, 1], color=DIVIDER, lw=0.8, ls=(0, (6, 6)), zorder=2)
    if street_names:
        for st in m.streets.values():
            if not st.name:
                continue
            seg = max((m.segments[i] for i in st.segments), key=lambda s: np.hypot(*np.diff(_centreline(s), axis=0)[0]))
            mid = _centreline(seg).mean(axis=0)
            u = seg.direction
            angle = np.degrees(np.arctan2(-u[1], u[0]))  # text angle on a y-down axis
            if angle > 90:
                angle -= 180
            elif angle <= -90:
                angle += 180
            ax.text(
                mid[0],
                mid[1],
                st.name,
                rotation=angle,
                rotation_mode="anchor",
                ha="center",
                va="center",
                fontsize=9,
                color="white",
                fontweight="bold",
                zorder=6,
                path_effects=[pe.withStroke(linewidth=2.2, foreground="#3a3d42")],
            )
        if m.roundabout is not None:
            r = m.roundabout
            ax.text(
                r.centre[0], r.centre[1], "roundabout", ha="center", va="center", fontsize=7, color="#2f5d1e", zorder=6
            )
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymax, ymin)  # y grows down the screen
    ax.set_aspect("equal")


def _xy(t: object) -> np.ndarray:
    states = getattr(t, "states", t)
    return np.asarray(states, dtype=np.float64)[:, :2]


def _arrows(ax: plt.Axes, xy: np.ndarray, color: str, every: float = 450.0, zorder: int = 5) -> None:
    """Arrowheads along a polyline, every `every` px of its length, pointing the way it goes."""
    if len(xy) < 3:
        return
    d = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(d)])
    for target in np.arange(every * 0.5, s[-1] - 20.0, every):
        i = int(np.searchsorted(s, target))
        j = min(int(np.searchsorted(s, target + 25.0)), len(xy) - 1)
        if j <= i:
            continue
        ax.annotate(
            "",
            xy=xy[j],
            xytext=xy[i],
            zorder=zorder,
            arrowprops={"arrowstyle": "-|>,head_length=0.6,head_width=0.35", "color": color, "lw": 1.2},
        )


def plot_routes(
    trajectories_by_behavior: Mapping[str, Sequence],
    path: str | os.PathLike,
    title: str = "Expert demonstrations of the nine behaviours",
    roadmap: RoadMap | None = None,
    dpi: int = 150,
) -> Path:
    """Draw trajectories (objects with `.states`, or (T, ≥2) arrays) per behaviour id on the map; write a PNG."""
    m = _default_map(roadmap)
    xmin, ymin, xmax, ymax = m.bounds
    fig, ax = plt.subplots(figsize=(10, 10 * (ymax - ymin) / (xmax - xmin) + 0.6))
    draw_map(ax, m)
    if m.ambiguous_area is not None:
        x0, y0, x1, y1 = m.ambiguous_area.rect
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=GLOW, lw=1.6, ls="--", zorder=3))
        ax.text(
            x1 + 15,
            y0 + 10,
            "ambiguous\narea",
            color="#8a6d00",
            fontsize=8,
            va="top",
            ha="left",
            zorder=6,
            path_effects=[pe.withStroke(linewidth=2, foreground="white")],
        )
    handles: dict[str, Line2D | None] = {}
    placed: list[np.ndarray] = []
    for bid, trajs in trajectories_by_behavior.items():
        coll = bid.split("/")[0]  # behaviour ids are "<collection>/<name>"
        color = COLLECTION_COLORS.get(coll, "#333333")
        for k, t in enumerate(trajs):
            xy = _xy(t)
            if len(xy) == 0:
                continue
            if coll == "ambiguous":
                ax.plot(xy[:, 0], xy[:, 1], color=GLOW, lw=9, alpha=0.55, solid_capstyle="round", zorder=3)
            (line,) = ax.plot(xy[:, 0], xy[:, 1], color=color, lw=1.0, alpha=0.8, zorder=4)
            if k == 0:
                _arrows(ax, xy, color)
                ax.plot(*xy[0], marker="o", ms=4, color=color, zorder=5)
                # The behaviour's name at its end, stacked where routes end together.
                at = xy[-1] + np.array([12.0, 0.0])
                while any(np.hypot(*(at - q)) < 60 for q in placed):
                    at = at + np.array([0.0, 70.0])
                placed.append(at)
                ax.text(
                    at[0],
                    at[1],
                    bid.split("/")[-1].replace("_", " "),
                    fontsize=7,
                    color=color,
                    ha="left",
                    va="center",
                    zorder=7,
                    path_effects=[pe.withStroke(linewidth=2, foreground="white")],
                )
        handles.setdefault(coll, line if trajs else None)
    labels = {
        "multi": "multi-behaviour collection (6)",
        "composite": "composite collection (2)",
        "ambiguous": "ambiguous behaviour (yellow glow)",
    }
    hs = [(h, labels.get(c, c)) for c, h in handles.items() if h is not None]
    if hs:
        ax.legend([h for h, _ in hs], [label for _, label in hs], loc="upper right", fontsize=9, framealpha=0.9)
    ax.set_title(title, fontsize=12)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px, down the screen)")
    ax.tick_params(labelsize=7)
    return save_figure(fig, path, dpi)

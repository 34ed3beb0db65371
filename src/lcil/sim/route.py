"""Reference paths: the line a behaviour's route asks the car to drive.

`ReferencePath.for_behavior(b)` turns a route (an ordered list of directed lanes) into a
smooth path of straight lines and circular arcs, sampled every `SPACING` px:

* along a lane, its centre line;
* straight through a junction, the lane's line across the box;
* a left or right turn, one arc tangent to both lanes (radius `turns.left_radius` /
  `turns.right_radius` of the map file): a right turn's arc starts before the junction box,
  concentric with the rounded kerb;
* a U-turn, a "bulb": a right-hand swing (`uturn_entry_radius`), a counter-clockwise loop
  of `uturn_radius` centred on the junction that swings into its arms, and a right-hand
  swing back onto the opposite lane;
* at the roundabout, a right-hand arc onto the ring (`roundabout_entry_radius`), the ring
  counter-clockwise at `lane_radius`, and a right-hand arc off it onto the exit lane.

Every arc is at least as wide as the map file's radii, which the loader keeps above the
car's minimum turning radius (≈ 86.6 px). A route that ends at a dead end or at the map
edge stops `END_MARGIN` px before it, so a car completes it while still on the road.

`project` / `progress` find the nearest point of the path: globally (a k-d tree over the
samples, then the two neighbouring pieces) or, given `near_s` (the previous arc length of
each car), in a window around it, which is cheaper and cannot jump to a distant part of a
path that comes close to itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional, Union

import numpy as np
from scipy.spatial import cKDTree

from lcil.sim.dynamics import wrap_angle
from lcil.sim.road import Lane, RoadMap

if TYPE_CHECKING:  # pragma: no cover
    from lcil.behaviors import Behavior

#: Distance between the path's samples (px).
SPACING = 2.0
#: A route ending at a dead end or the map edge stops this far before it (px): two
#: steps at the top speed, so a car completes it before it can leave the road.
END_MARGIN = 40.0
#: Window of `project(near_s=...)`: samples behind / ahead of the previous position.
WINDOW_BACK, WINDOW_AHEAD = 8, 16


class RouteError(ValueError):
    """A route cannot be turned into a path (lanes do not meet, a segment is too short...)."""


def _left(theta: float) -> np.ndarray:
    """Unit vector to the left of heading θ (dynamics convention)."""
    return np.array([math.cos(theta), -math.sin(theta)])


def _dir(theta: float) -> np.ndarray:
    return np.array([math.sin(theta), math.cos(theta)])


@dataclass(frozen=True)
class _Line:
    p0: np.ndarray
    p1: np.ndarray

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.p1 - self.p0)))

    def sample(self, sig: np.ndarray):
        L = self.length
        d = (self.p1 - self.p0) / L if L > 0 else np.array([0.0, 1.0])
        pts = self.p0 + sig[:, None] * d
        th = math.atan2(d[0], d[1])
        return pts, np.full(len(sig), th), np.zeros(len(sig))

    @property
    def end(self) -> np.ndarray:
        return self.p1


@dataclass(frozen=True)
class _Arc:
    """Circular arc from heading θ0 turning by `sweep` (rad, > 0 = left) at `radius`."""

    centre: np.ndarray
    radius: float
    theta0: float
    sweep: float

    @property
    def length(self) -> float:
        return self.radius * abs(self.sweep)

    def _pos(self, th):
        sign = 1.0 if self.sweep > 0 else -1.0
        # Left turn: the centre is on the car's left, p = c - r·left(θ); right: p = c + r·left(θ).
        return self.centre - sign * self.radius * np.stack([np.cos(th), -np.sin(th)], axis=-1)

    def sample(self, sig: np.ndarray):
        sign = 1.0 if self.sweep > 0 else -1.0
        th = self.theta0 + sign * sig / self.radius
        return self._pos(th), th, np.full(len(sig), sign / self.radius)

    @property
    def start(self) -> np.ndarray:
        return self._pos(np.array(self.theta0))

    @property
    def end(self) -> np.ndarray:
        return self._pos(np.array(self.theta0 + self.sweep))


def _arc_from(p: np.ndarray, theta: float, radius: float, sweep: float) -> _Arc:
    sign = 1.0 if sweep > 0 else -1.0
    return _Arc(p + sign * radius * _left(theta), radius, theta, sweep)


def _fillet(a: Lane, b: Lane, radius: float) -> list:
    """One arc tangent to lane a's line and lane b's line."""
    ta, tb = a.theta, b.theta
    turn = float(wrap_angle(tb - ta))
    da, db = a.direction, b.direction
    # Intersection X of the two lane lines: a.end + λ da = b.start + μ db.
    m = np.array([[da[0], -db[0]], [da[1], -db[1]]])
    lam, _ = np.linalg.solve(m, b.start - a.end)
    x = a.end + lam * da
    t = radius * math.tan(abs(turn) / 2)
    return [_arc_from(x - t * da, ta, radius, turn)]


def _onto_circle(lane: Lane, centre: np.ndarray, ring_r: float, r: float, entering: bool):
    """Right-hand arc of radius r between a lane's line and a circle driven counter-clockwise.

    Returns (point on the lane's line, heading on the circle at the tangency point, arc).
    Entering: the arc starts on the lane (before the circle); leaving: it ends on the lane.
    """
    d = lane.direction
    nr = -_left(lane.theta)  # the car's right
    base = lane.start + r * nr  # the arc's centre runs along this line: base + λ d
    rel = base - centre
    bd = rel @ d
    disc = bd * bd - (rel @ rel - (ring_r + r) ** 2)
    if disc < 0:
        raise RouteError(f"lane {lane.id!r} passes too far from the circle at {centre.tolist()} to join it")
    lam = -bd - math.sqrt(disc) if entering else -bd + math.sqrt(disc)
    q = base + lam * d
    p_lane = lane.start + lam * d
    tangency = centre + ring_r * (q - centre) / np.hypot(*(q - centre))
    # On a counter-clockwise circle left(θ) points from the car to the centre.
    u = (centre - tangency) / ring_r
    th_ring = math.atan2(-u[1], u[0])
    if entering:
        sweep = -((lane.theta - th_ring) % (2 * math.pi))
        arc = _Arc(q, r, lane.theta, sweep)
    else:
        sweep = -((th_ring - lane.theta) % (2 * math.pi))
        arc = _Arc(q, r, th_ring, sweep)
    return p_lane, th_ring, arc


def _circle_between(centre: np.ndarray, radius: float, th_in: float, th_out: float) -> _Arc:
    sweep = (th_out - th_in) % (2 * math.pi)
    p = centre - radius * _left(th_in)
    return _arc_from(p, th_in, radius, sweep)


def connector(roadmap: RoadMap, a: Lane, b: Lane) -> list:
    """The arcs that take a car from lane a onto lane b (empty: straight on)."""
    kind = roadmap.manoeuvre(a.id, b.id)
    node = roadmap.nodes[a.to_node]
    turns = roadmap.turns
    centre = np.asarray(node.at, dtype=np.float64)
    if kind == "straight":
        return []
    if kind == "left":
        return _fillet(a, b, turns.left_radius)
    if kind == "right":
        return _fillet(a, b, turns.right_radius)
    if kind == "uturn":
        ring_r, r = turns.uturn_radius, turns.uturn_entry_radius
    else:  # roundabout exit
        ring_r, r = roadmap.roundabout.lane_radius, turns.roundabout_entry_radius
    _, th1, arc_in = _onto_circle(a, centre, ring_r, r, entering=True)
    _, th2, arc_out = _onto_circle(b, centre, ring_r, r, entering=False)
    return [arc_in, _circle_between(centre, ring_r, th1, th2), arc_out]


class ReferencePath:
    """A behaviour's path, sampled every `SPACING` px (see the module docstring).

    Attributes: `points` (M, 2) px, `headings` (M,) rad (dynamics convention), `s` (M,)
    arc length px, `curvature` (M,) 1/px (> 0 turning left), `length` px, `lanes` (the
    route), `node_spans` {node id: (s_first, s_last) of the path within 100 px of the node's
    area} for the nodes the route passes through.
    """

    def __init__(self, pieces: list, lanes: tuple[str, ...], roadmap: RoadMap, nodes: tuple[str, ...]) -> None:
        lengths = np.array([p.length for p in pieces])
        total = float(lengths.sum())
        n = int(math.floor(total / SPACING))
        s = np.arange(n + 1) * SPACING
        if total - s[-1] > 1e-9:
            s = np.append(s, total)
        starts = np.concatenate([[0.0], np.cumsum(lengths)])
        which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(pieces) - 1)
        pts = np.empty((len(s), 2))
        th = np.empty(len(s))
        kap = np.empty(len(s))
        for i, p in enumerate(pieces):
            m = which == i
            if m.any():
                pts[m], th[m], kap[m] = p.sample(np.clip(s[m] - starts[i], 0.0, p.length))
        self.points = pts
        self.headings = np.asarray(wrap_angle(th))
        self.s = s
        self.curvature = kap
        self.length = total
        self.lanes = lanes
        self.roadmap = roadmap
        self._pieces = pieces
        seg = np.diff(pts, axis=0)
        self._seg = seg
        self._seg_len2 = np.maximum((seg**2).sum(axis=1), 1e-12)
        self._seg_heading = np.arctan2(seg[:, 0], seg[:, 1])
        self._tree = cKDTree(pts)
        self.node_spans: dict[str, tuple[float, float]] = {}
        for nid in nodes:
            node = roadmap.nodes[nid]
            reach = (roadmap.lane_width if node.kind == "junction" else roadmap.roundabout.outer_radius) + 100.0
            near = np.hypot(*(pts - np.asarray(node.at)).T) <= reach
            if near.any():
                idx = np.flatnonzero(near)
                self.node_spans[nid] = (float(s[idx[0]]), float(s[idx[-1]]))

    # -- construction ------------------------------------------------------------------

    @classmethod
    def for_route(cls, lanes: tuple[str, ...], roadmap: Optional[RoadMap] = None) -> "ReferencePath":
        """Path along a route given as directed lane ids (cached per map)."""
        if roadmap is None:
            from lcil.sim.mapfile import load_map

            roadmap = load_map()
        lanes = tuple(lanes)
        cache = roadmap.path_cache()
        hit = cache.get(lanes)
        if hit is not None:
            return hit
        if not lanes:
            raise RouteError("a route needs at least one lane")
        L = [roadmap.lane(i) for i in lanes]
        pieces: list = []
        cursor = L[0].start.copy()
        nodes = []
        for a, b in zip(L[:-1], L[1:]):
            try:
                arcs = connector(roadmap, a, b)
            except ValueError as e:
                raise RouteError(str(e)) from None
            nodes.append(a.to_node)
            if not arcs:
                off = (cursor - b.start) @ _left(b.theta)
                if abs(off) > 1e-6:
                    raise RouteError(f"{a.id!r} → {b.id!r}: straight on, but the lanes are {abs(off):.1f} px apart")
                continue
            first = arcs[0].start
            if (first - cursor) @ a.direction < -1e-6:
                raise RouteError(f"lane {a.id!r} is too short for the turn onto {b.id!r}")
            pieces.append(_Line(cursor, first))
            pieces.extend(arcs)
            cursor = arcs[-1].end
        last = L[-1]
        end = last.end.copy()
        if roadmap.nodes[last.to_node].kind == "end":
            end = end - END_MARGIN * last.direction
        if (end - cursor) @ last.direction < -1e-6:
            raise RouteError(f"lane {last.id!r} is too short after the turn onto it")
        pieces.append(_Line(cursor, end))
        pieces = [p for p in pieces if p.length > 1e-9]
        path = cls(pieces, lanes, roadmap, tuple(nodes))
        cache[lanes] = path
        return path

    @classmethod
    def for_behavior(cls, behavior: Union["Behavior", str], roadmap: Optional[RoadMap] = None) -> "ReferencePath":
        """The reference path of a behaviour (a `Behavior` or its id)."""
        if isinstance(behavior, str):
            from lcil.behaviors import get_behavior

            behavior = get_behavior(behavior)
        return cls.for_route(behavior.route, roadmap)

    # -- queries -----------------------------------------------------------------------

    def _index(self, s: np.ndarray) -> np.ndarray:
        return np.minimum((np.asarray(s) * (1.0 / SPACING)).astype(np.intp), len(self.s) - 2)

    def _project_on(self, xy: np.ndarray, seg: np.ndarray):
        """Nearest point on candidate pieces seg (N, K) of the polyline."""
        p0 = self.points[seg]  # (N, K, 2)
        d = self._seg[seg]
        rx, ry = xy[:, 0:1] - p0[..., 0], xy[:, 1:2] - p0[..., 1]
        t = np.clip((rx * d[..., 0] + ry * d[..., 1]) / self._seg_len2[seg], 0.0, 1.0)
        ex, ey = rx - t * d[..., 0], ry - t * d[..., 1]
        k = np.argmin(ex * ex + ey * ey, axis=1)
        rows = np.arange(len(xy))
        j = seg[rows, k]
        tt = t[rows, k]
        s = self.s[j] + tt * (self.s[j + 1] - self.s[j])
        s = np.where(tt >= 1.0, self.s[j + 1], s)
        h = self._seg_heading[j]
        # Lateral offset: positive to the left of the path (dynamics convention).
        lat = (rx[rows, k] * np.cos(h) - ry[rows, k] * np.sin(h))
        return s, lat, h

    def project(self, xy: np.ndarray, near_s: Optional[np.ndarray] = None):
        """Nearest path point per point (N, 2): (s (N,) px, lateral (N,) px, heading (N,) rad).

        `lateral` > 0 means the point is to the left of the path. With `near_s` (N,) (each
        car's previous arc length) the search looks only `WINDOW_BACK` samples behind and
        `WINDOW_AHEAD` ahead of it; without, it is global.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        m = len(self.s) - 1  # number of polyline pieces
        if near_s is None:
            _, i = self._tree.query(xy)
            i = np.asarray(i, dtype=np.intp).reshape(-1)
            seg = np.stack([np.maximum(i - 1, 0), np.minimum(i, m - 1)], axis=1)
        else:
            i0 = self._index(np.asarray(near_s, dtype=np.float64).reshape(-1))
            seg = np.clip(i0[:, None] + np.arange(-WINDOW_BACK, WINDOW_AHEAD + 1), 0, m - 1)
        return self._project_on(xy, seg)

    def progress(self, xy: np.ndarray, near_s: Optional[np.ndarray] = None) -> np.ndarray:
        """(N,) fraction of the path completed, in [0, 1]; exactly 1.0 once past its end."""
        s, _, _ = self.project(xy, near_s)
        return np.clip(s / self.length, 0.0, 1.0)

    def pose_at(self, s: np.ndarray, lateral: Union[float, np.ndarray] = 0.0) -> np.ndarray:
        """(N, 3) x, y, θ at arc lengths s (N,) px, `lateral` px to the left of the path."""
        s = np.clip(np.asarray(s, dtype=np.float64).reshape(-1), 0.0, self.length)
        i = self._index(s)
        t = (s - self.s[i]) / np.maximum(self.s[i + 1] - self.s[i], 1e-12)
        p = self.points[i] + t[:, None] * self._seg[i]
        # Interpolate the heading through the shorter way round.
        th = self.headings[i] + t * wrap_angle(self.headings[i + 1] - self.headings[i])
        lat = np.broadcast_to(np.asarray(lateral, dtype=np.float64), s.shape)
        out = np.empty((len(s), 3))
        out[:, 0] = p[:, 0] + lat * np.cos(th)
        out[:, 1] = p[:, 1] - lat * np.sin(th)
        out[:, 2] = wrap_angle(th)
        return out

    def curvature_at(self, s: np.ndarray) -> np.ndarray:
        """(N,) path curvature (1/px, > 0 turning left) at arc lengths s."""
        return self.curvature[self._index(np.clip(s, 0.0, self.length))]

    def __repr__(self) -> str:
        return f"ReferencePath({len(self.lanes)} lanes, {self.length:.0f} px, {len(self.s)} samples)"

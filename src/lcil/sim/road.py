"""Road geometry: the drivable area of a map, queried for many points at once.

A `RoadMap` is built from a map file (`lcil.sim.mapfile.load_map`) and answers, for
(N, 2) arrays of points in pixels (x right, y down the screen):

* `on_road(xy)`: is the point on the road;
* `locate(xy)`: the id of the segment, junction or roundabout it is on (None off road),
  `street_name(xy)` the street's name;
* `ray_distance(xy, angles)`: how far the road goes along rays (Monicar's beam features);
* `in_ambiguous_area(xy)`: inside the map's "ambiguous area".

## Geometry

The road is a union of simple shapes, minus some holes:

* every segment is a rectangle 2 × `lane_width` wide along its centreline;
* every junction is a square of the same width, plus a rounded kerb (radius
  `corner_radius`) at each corner between two arms: a small square minus a disk;
* the roundabout is a disk of `outer_radius` minus its island (`island_radius`).

Where shapes overlap, a point belongs to the junction, then the roundabout, then the
segment. A raster of the labels (4 px cells, built on first use) answers most queries with
one look-up; only points in cells a boundary crosses are classified exactly, so answers
are exact and a single point costs a few microseconds.

## Lanes

Each segment has two directed lanes, one per driving direction, named
`"<segment id>:<heading>"` with the compass heading of travel (N, NE, E, ..., NW; north is
up the screen). Right-hand traffic: a lane's centre is `lane_width / 2` to the right of
the centreline.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from lcil.sim.dynamics import wrap_angle
from lcil.sim.elements import (
    AmbiguousArea,
    Junction,
    Lane,
    MapGeometryError,
    Node,
    Roundabout,
    Segment,
    Street,
    Turns,
    compass,
    right_normal,
)

#: Raster cell size (px) of the label look-up table.
RASTER_CELL = 4.0
#: Label of a raster cell that a boundary crosses (classified exactly per point).
_MIXED = -2
#: Label of a point off the road.
OFF_ROAD = -1

_RayTables = tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int
]
"""`RoadMap._ray_tables`: the rectangles' axes, offsets and half sizes, the disks' centres
(2, D), |c|² - r² per disk, and how many of the disks are road (the rest are holes)."""


def _point(p: Sequence[float]) -> tuple[float, float]:
    x, y = map(float, p)
    return x, y


class RoadMap:
    """The drivable area of a map; see the module docstring. Treat it as immutable."""

    def __init__(
        self,
        *,
        name: str,
        bounds: tuple[float, float, float, float],
        lane_width: float,
        corner_radius: float,
        turns: Turns,
        junctions: Sequence[Junction],
        roundabout: Roundabout | None,
        streets: Sequence[Street],
        segments: Sequence[Segment],
        ambiguous_area: AmbiguousArea | None = None,
        source: str = "<map>",
    ) -> None:
        self.name = name
        xmin, ymin, xmax, ymax = map(float, bounds)
        self.bounds = (xmin, ymin, xmax, ymax)
        self.lane_width = float(lane_width)
        self.corner_radius = float(corner_radius)
        self.turns = turns
        self.source = source
        self.ambiguous_area = ambiguous_area
        self.streets = {s.id: s for s in streets}
        seg_by_id = {s.id: s for s in segments}

        # Arms per node, then junctions / roundabout with their arms and names.
        arms: dict[str, list[str]] = {}
        for s in segments:
            arms.setdefault(s.from_node, []).append(s.id)
            arms.setdefault(s.to_node, []).append(s.id)

        def names(ids: Iterable[str]) -> str:
            out: list[str] = []
            for i in ids:
                n = seg_by_id[i].name
                if n and n not in out:
                    out.append(n)
            return " × ".join(out)

        self.junctions = {
            j.id: Junction(j.id, _point(j.at), tuple(arms.get(j.id, ())), j.name or names(arms.get(j.id, ())))
            for j in junctions
        }
        self.roundabout: Roundabout | None = None
        if roundabout is not None:
            r = roundabout
            self.roundabout = Roundabout(
                r.id,
                _point(r.centre),
                float(r.island_radius),
                float(r.outer_radius),
                float(r.lane_radius),
                r.name,
                tuple(arms.get(r.id, ())),
            )
        self.nodes: dict[str, Node] = {}
        for j in self.junctions.values():
            self.nodes[j.id] = Node(j.id, "junction", j.at, j.arms)
        if self.roundabout is not None:
            r = self.roundabout
            self.nodes[r.id] = Node(r.id, "roundabout", r.centre, r.arms)
        for s in segments:
            for nid, pos in ((s.from_node, s.a), (s.to_node, s.b)):
                if nid not in self.nodes:
                    self.nodes[nid] = Node(nid, "end", _point(pos), (s.id,))

        self.segments: dict[str, Segment] = {}
        self.lanes: dict[str, Lane] = {}
        for s in segments:
            self._add_segment(s)
        self._check_junctions()
        self._build_shapes()
        self._raster: np.ndarray | None = None
        self._rays: _RayTables | None = None
        self._path_cache: dict[tuple[str, ...], object] = {}

    # -- construction ------------------------------------------------------------------

    def _node_extent(self, node_id: str, offset: float) -> float:
        """Distance from a node's centre to where a lane `offset` px off the centreline leaves it."""
        node = self.nodes[node_id]
        if node.kind == "junction":
            return self.lane_width
        if node.kind == "roundabout":
            assert self.roundabout is not None  # a node of kind "roundabout" is the map's roundabout
            r = self.roundabout.outer_radius
            return math.sqrt(max(r * r - offset * offset, 0.0))
        return 0.0

    def _add_segment(self, s: Segment) -> None:
        a, b = np.asarray(s.a, float), np.asarray(s.b, float)
        u = (b - a) / np.hypot(*(b - a))
        e0, e1 = self._node_extent(s.from_node, 0.0), self._node_extent(s.to_node, 0.0)
        if e0 + e1 >= s.length:
            raise MapGeometryError(
                f"{self.source}: segment {s.id!r} is {s.length:.0f} px long, shorter than its nodes' extents"
            )
        centre = np.stack([a + e0 * u, b - e1 * u])
        seg = Segment(s.id, s.street, s.name, s.from_node, s.to_node, (a[0], a[1]), (b[0], b[1]), centre)
        self.segments[s.id] = seg
        off = self.lane_width / 2.0
        for forward in (True, False):
            d = u if forward else -u
            p_from, p_to = (a, b) if forward else (b, a)
            n_from, n_to = (s.from_node, s.to_node) if forward else (s.to_node, s.from_node)
            shift = off * right_normal(d)
            start = p_from + shift + self._node_extent(n_from, off) * d
            end = p_to + shift - self._node_extent(n_to, off) * d
            lane = Lane(f"{s.id}:{compass(d)}", s.id, forward, n_from, n_to, start, end, d)
            self.lanes[lane.id] = lane

    def _arm_direction(self, node_id: str, seg_id: str) -> np.ndarray:
        """Unit vector pointing from the node out along the arm."""
        s = self.segments[seg_id]
        return s.direction if s.from_node == node_id else -s.direction

    def _check_junctions(self) -> None:
        for j in self.junctions.values():
            if len(j.arms) < 2:
                raise MapGeometryError(
                    f"{self.source}: junction {j.id!r} has {len(j.arms)} street segment(s); needs 2 or more"
                )
            u0 = self._arm_direction(j.id, j.arms[0])
            for sid in j.arms[1:]:
                u = self._arm_direction(j.id, sid)
                if abs(u0[0] * u[1] - u0[1] * u[0]) > 1e-6 and abs(u0 @ u) > 1e-6:
                    raise MapGeometryError(
                        f"{self.source}: junction {j.id!r}: segment {sid!r} does not meet {j.arms[0]!r} "
                        "at a right angle"
                    )

    def _build_shapes(self) -> None:
        """Stack every shape into arrays for vectorised tests (see the module docstring)."""
        hw = self.lane_width
        ids: list[str] = []
        rects_j: list[tuple[float, ...]] = []  # (cx, cy, ux, uy, half_len, half_wid, label)
        rects_s: list[tuple[float, ...]] = []
        neg: list[tuple[float, ...]] = []  # (cx, cy, r)
        pos: list[tuple[float, ...]] = []  # (cx, cy, r, label)
        rho = self.corner_radius
        for j in self.junctions.values():
            lab = len(ids)
            ids.append(j.id)
            c = np.asarray(j.at)
            u0 = self._arm_direction(j.id, j.arms[0])
            rects_j.append((c[0], c[1], u0[0], u0[1], hw, hw, lab))
            if rho <= 0:
                continue
            dirs = [self._arm_direction(j.id, sid) for sid in j.arms]
            for i, u1 in enumerate(dirs):
                for u2 in dirs[i + 1 :]:
                    if abs(u1 @ u2) > 1e-6:
                        continue  # collinear arms: a straight kerb, no corner
                    corner = c + hw * (u1 + u2)
                    mid = corner + 0.5 * rho * (u1 + u2)
                    rects_j.append((mid[0], mid[1], u1[0], u1[1], rho / 2, rho / 2, lab))
                    cc = corner + rho * (u1 + u2)
                    neg.append((cc[0], cc[1], rho))
        if self.roundabout is not None:
            r = self.roundabout
            lab = len(ids)
            ids.append(r.id)
            pos.append((r.centre[0], r.centre[1], r.outer_radius, lab))
            neg.append((r.centre[0], r.centre[1], r.island_radius))
        for s in self.segments.values():
            lab = len(ids)
            ids.append(s.id)
            a, b, u = np.asarray(s.a), np.asarray(s.b), s.direction
            # Rectangles reach into a junction's box edge, to the roundabout's centre.
            e0 = hw if self.nodes[s.from_node].kind == "junction" else 0.0
            e1 = hw if self.nodes[s.to_node].kind == "junction" else 0.0
            p0, p1 = a + e0 * u, b - e1 * u
            m = (p0 + p1) / 2
            rects_s.append((m[0], m[1], u[0], u[1], np.hypot(*(p1 - p0)) / 2, hw, lab))
        self.element_ids: tuple[str, ...] = tuple(ids)
        kinds = {**dict.fromkeys(self.junctions, "junction"), **dict.fromkeys(self.segments, "segment")}
        if self.roundabout is not None:
            kinds[self.roundabout.id] = "roundabout"
        self.element_kinds = tuple(kinds[i] for i in ids)
        self._names: list[str] = []
        for eid in ids:
            if eid in self.segments:
                self._names.append(self.segments[eid].name)
            elif eid in self.junctions:
                self._names.append(self.junctions[eid].name)
            else:
                assert self.roundabout is not None  # every other element is the roundabout
                self._names.append(self.roundabout.name)
        self._ids_or_none: list[str | None] = [*ids, None]  # index -1 → None
        self._names_or_none: list[str | None] = [*self._names, None]

        def arr(rows: list[tuple[float, ...]], width: int) -> NDArray[np.float64]:
            return np.asarray(rows, dtype=np.float64).reshape(-1, width)

        rj, rs = arr(rects_j, 7), arr(rects_s, 7)
        self._nj = len(rj)
        rects = np.concatenate([rj, rs])
        self._rc = rects[:, 0:2].copy()
        self._ru = rects[:, 2:4].copy()
        self._rhl = rects[:, 4].copy()
        self._rhw = rects[:, 5].copy()
        self._rlab = rects[:, 6].astype(np.int64)
        p = arr(pos, 4)
        self._pc, self._pr, self._plab = p[:, 0:2].copy(), p[:, 2].copy(), p[:, 3].astype(np.int64)
        q = arr(neg, 3)
        self._nc, self._nr = q[:, 0:2].copy(), q[:, 2].copy()

    # -- exact classification ----------------------------------------------------------

    def _classify_exact(self, xy: np.ndarray) -> np.ndarray:
        """Element label (index into `element_ids`) per point, OFF_ROAD (-1) off the road."""
        x, y = xy[:, 0:1], xy[:, 1:2]
        dx, dy = x - self._rc[:, 0], y - self._rc[:, 1]
        ux, uy = self._ru[:, 0], self._ru[:, 1]
        inside = (np.abs(dx * ux + dy * uy) <= self._rhl) & (np.abs(dy * ux - dx * uy) <= self._rhw)
        nj = self._nj
        lab = np.full(len(xy), OFF_ROAD, dtype=np.int64)
        # Lowest priority first, so that higher ones overwrite: segments, roundabout, junctions.
        hit_s = inside[:, nj:]
        any_s = hit_s.any(axis=1)
        lab[any_s] = self._rlab[nj:][hit_s[any_s].argmax(axis=1)]
        if len(self._pr):
            hit_p = (x - self._pc[:, 0]) ** 2 + (y - self._pc[:, 1]) ** 2 <= self._pr**2
            any_p = hit_p.any(axis=1)
            lab[any_p] = self._plab[hit_p[any_p].argmax(axis=1)]
        hit_j = inside[:, :nj]
        any_j = hit_j.any(axis=1)
        lab[any_j] = self._rlab[:nj][hit_j[any_j].argmax(axis=1)]
        if len(self._nr):
            holes = ((x - self._nc[:, 0]) ** 2 + (y - self._nc[:, 1]) ** 2 < self._nr**2).any(axis=1)
            lab[holes] = OFF_ROAD
        return lab

    def _classify_chunked(self, xy: np.ndarray, chunk: int = 65536) -> np.ndarray:
        return (
            np.concatenate([self._classify_exact(xy[i : i + chunk]) for i in range(0, len(xy), chunk)])
            if len(xy)
            else np.zeros(0, np.int64)
        )

    # -- raster ------------------------------------------------------------------------

    def _paint_corners(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Exact labels at the grid points gx × gy, shape by shape inside each bounding box.

        Same answer as `_classify_exact` (same priorities), at a cost proportional to the
        road's area instead of the map's area times the number of shapes.
        """
        out = np.full((len(gy), len(gx)), OFF_ROAD, dtype=np.int64)

        def window(x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
            i0, i1 = np.searchsorted(gx, x0, "left"), np.searchsorted(gx, x1, "right")
            j0, j1 = np.searchsorted(gy, y0, "left"), np.searchsorted(gy, y1, "right")
            return slice(j0, j1), slice(i0, i1)

        def paint_rects(idx: list[int]) -> None:
            for r in reversed(idx):  # the lowest index wins, as argmax does
                c, u, hl, hw = self._rc[r], self._ru[r], self._rhl[r], self._rhw[r]
                ex = abs(u[0]) * hl + abs(u[1]) * hw
                ey = abs(u[1]) * hl + abs(u[0]) * hw
                sy, sx = window(c[0] - ex, c[0] + ex, c[1] - ey, c[1] + ey)
                dx = gx[sx][None, :] - c[0]
                dy = gy[sy][:, None] - c[1]
                m = (np.abs(dx * u[0] + dy * u[1]) <= hl) & (np.abs(dy * u[0] - dx * u[1]) <= hw)
                out[sy, sx][m] = self._rlab[r]

        def disks(
            centres: np.ndarray, radii: np.ndarray, strict: bool
        ) -> Iterator[tuple[slice, slice, NDArray[np.bool_]]]:
            for c, rad in zip(centres, radii):
                sy, sx = window(c[0] - rad, c[0] + rad, c[1] - rad, c[1] + rad)
                d2 = (gx[sx][None, :] - c[0]) ** 2 + (gy[sy][:, None] - c[1]) ** 2
                yield sy, sx, (d2 < rad**2) if strict else (d2 <= rad**2)

        nj = self._nj
        paint_rects(list(range(nj, len(self._rc))))
        for k, (sy, sx, m) in reversed(list(enumerate(disks(self._pc, self._pr, False)))):
            out[sy, sx][m] = self._plab[k]
        paint_rects(list(range(nj)))
        for sy, sx, m in disks(self._nc, self._nr, True):
            out[sy, sx][m] = OFF_ROAD
        return out

    def _build_raster(self) -> np.ndarray:
        xmin, ymin, xmax, ymax = self.bounds
        c = RASTER_CELL
        nx, ny = int(math.ceil((xmax - xmin) / c)), int(math.ceil((ymax - ymin) / c))
        corners = self._paint_corners(xmin + c * np.arange(nx + 1), ymin + c * np.arange(ny + 1))
        a, b, d, e = corners[:-1, :-1], corners[:-1, 1:], corners[1:, :-1], corners[1:, 1:]
        mixed = ~((a == b) & (a == d) & (a == e))
        # A shape's corner can poke into a cell without covering any of the cell's corners;
        # it then crosses a neighbour's corners, so the 8 neighbours of a mixed cell are
        # classified per point too.
        grown = mixed.copy()
        grown[1:, :] |= mixed[:-1, :]
        grown[:-1, :] |= mixed[1:, :]
        rows = grown.copy()
        grown[:, 1:] |= rows[:, :-1]
        grown[:, :-1] |= rows[:, 1:]
        grid = np.where(grown, _MIXED, a).astype(np.int16)
        self._raster_shape = (nx, ny)
        self._inv_cell = 1.0 / c
        self._raster = grid
        return grid

    def labels(self, xy: np.ndarray) -> np.ndarray:
        """(N,) int64 element label per point: an index into `element_ids`, or -1 off the road.

        The vectorised form of `locate`, for callers that compare many points.
        """
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim == 1:
            xy = xy.reshape(1, 2)
        grid = self._raster if self._raster is not None else self._build_raster()
        xmin, ymin, xmax, ymax = self.bounds
        nx, ny = self._raster_shape
        inv = self._inv_cell
        if xy.shape[0] == 1:  # the single-car hot path: plain floats, no temporaries
            px, py = float(xy[0, 0]), float(xy[0, 1])
            if not (xmin <= px <= xmax and ymin <= py <= ymax):
                return np.array([OFF_ROAD], dtype=np.int64)
            cell = int(grid[min(int((py - ymin) * inv), ny - 1), min(int((px - xmin) * inv), nx - 1)])
            if cell == _MIXED:
                return self._classify_exact(xy)
            return np.array([cell], dtype=np.int64)
        x, y = xy[:, 0], xy[:, 1]
        inb = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        ix = np.minimum((np.where(inb, x, xmin) - xmin) * inv, nx - 1).astype(np.intp)
        iy = np.minimum((np.where(inb, y, ymin) - ymin) * inv, ny - 1).astype(np.intp)
        lab = grid[iy, ix].astype(np.int64)
        lab[~inb] = OFF_ROAD
        m = lab == _MIXED
        if m.any():
            lab[m] = self._classify_exact(xy[m])
        return lab

    # -- public queries ----------------------------------------------------------------

    def on_road(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: is each point (N, 2) px on the road (boundary included)."""
        return self.labels(xy) >= 0

    def locate(self, xy: np.ndarray) -> list[str | None]:
        """Id of the segment, junction or roundabout each point is on; None off the road."""
        ids = self._ids_or_none
        return [ids[i] for i in self.labels(xy).tolist()]

    def street_name(self, xy: np.ndarray) -> list[str | None]:
        """Name of the street (segment), junction ('A × B') or roundabout; None off the road.

        An unnamed street has the name ''.
        """
        names = self._names_or_none
        return [names[i] for i in self.labels(xy).tolist()]

    def in_ambiguous_area(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: on the road inside the map's ambiguous area (all False if it has none)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.ambiguous_area is None:
            return np.zeros(len(xy), dtype=bool)
        x0, y0, x1, y1 = self.ambiguous_area.rect
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        if inside.any():
            inside[inside] = self.on_road(xy[inside])
        return inside

    def _ray_tables(self) -> _RayTables:
        """Shapes rearranged so that a batch of rays meets all of them in a few matrix products."""
        rays: _RayTables | None = getattr(self, "_rays", None)
        if rays is None:
            u = self._ru
            n = np.stack([-u[:, 1], u[:, 0]], axis=1)
            c = self._rc
            # Columns: along-axis then lateral-axis coordinate of every rectangle.
            axes = np.concatenate([u, n]).T  # (2, 2R)
            offs = -np.concatenate([(c * u).sum(1), (c * n).sum(1)])  # (2R,)
            # Rectangles grow by 1e-6 px so that a ray along an edge (a car exactly on a box
            # edge or the map edge) stays inside, as on_road counts the boundary as road.
            half = np.concatenate([self._rhl, self._rhw]) + 1e-6
            disks = np.concatenate([self._pc, self._nc]).reshape(-1, 2)
            r2 = np.concatenate([self._pr, self._nr]) ** 2
            rays = self._rays = (axes, offs, half, disks.T.copy(), (disks**2).sum(1) - r2, len(self._pr))
        return rays

    def ray_distance(self, xy: np.ndarray, angles: np.ndarray, *, max_range: float = 500.0) -> np.ndarray:
        """(N, K) distance (px) from each point to the road edge along each absolute angle.

        `angles` is (N, K) or (K,) radians in the dynamics convention (direction
        (sin a, cos a)). A point off the road measures 0; no edge within `max_range` gives
        `max_range`. Exact: each ray is intersected with every shape analytically (the
        road is the union of intervals that chains from the car, cut at the first hole).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ang = np.asarray(angles, dtype=np.float64)
        n = len(xy)
        ang = np.broadcast_to(ang, (n, ang.shape[-1])) if ang.ndim == 1 else ang
        if ang.shape[0] != n:
            raise ValueError(f"angles must have shape (K,) or ({n}, K), got {np.shape(angles)}")
        k = ang.shape[1]
        out = np.zeros((n, k))
        on = self.on_road(xy)
        if k == 0 or not on.any():
            return out
        axes, offs, half, dc, dc2, npos = self._ray_tables()
        o = np.repeat(xy[on], k, axis=0)  # (P, 2) ray origins
        a = ang[on].ravel()
        d = np.stack([np.sin(a), np.cos(a)], axis=1)
        # Rectangles: slab intervals on both axes of every rectangle at once.
        po = o @ axes + offs
        pd = d @ axes
        pd[np.abs(pd) < 1e-12] = 1e-12
        inv = 1.0 / pd
        t1 = (-half - po) * inv
        t2 = (half - po) * inv
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        r = lo.shape[1] // 2
        t_in = np.maximum(lo[:, :r], lo[:, r:])
        t_out = np.minimum(hi[:, :r], hi[:, r:])
        # Disks: |o + t d - c|^2 = r^2.
        b = (o * d).sum(1)[:, None] - d @ dc
        c2 = (o * o).sum(1)[:, None] - 2.0 * (o @ dc) + dc2
        disc = b * b - c2
        sq = np.sqrt(np.maximum(disc, 0.0))
        ent, ext = -b - sq, -b + sq
        if npos:
            hit = disc[:, :npos] > 0
            t_in = np.concatenate([t_in, np.where(hit, ent[:, :npos], np.inf)], axis=1)
            t_out = np.concatenate([t_out, np.where(hit, ext[:, :npos], -np.inf)], axis=1)
        t_in[t_in > t_out] = np.inf
        reach = np.zeros(len(o))
        for _ in range(t_in.shape[1]):  # the union of intervals that chains from t = 0
            cover = (t_in <= reach[:, None] + 1e-6) & (t_out > reach[:, None])
            cover &= (reach < max_range)[:, None]
            if not cover.any():
                break
            reach = np.maximum(reach, np.where(cover, t_out, -np.inf).max(axis=1))
        if disc.shape[1] > npos:  # holes (island, kerb disks): the first entry ahead cuts the ray
            e = ent[:, npos:]
            e = np.where((disc[:, npos:] > 1e-9) & (e >= 0), e, np.inf)
            reach = np.minimum(reach, e.min(axis=1))
        out[on] = np.minimum(reach, max_range).reshape(-1, k)
        return out

    # -- topology ----------------------------------------------------------------------

    def lane(self, lane_id: str) -> Lane:
        """The directed lane `'<segment>:<heading>'`; KeyError listing the valid ids."""
        try:
            return self.lanes[lane_id]
        except KeyError:
            raise KeyError(f"unknown lane {lane_id!r}; valid lanes: {sorted(self.lanes)}") from None

    def manoeuvre(self, lane_in: str, lane_out: str) -> str:
        """The turn from one lane onto the next at their common node.

        'straight', 'left', 'right' or 'uturn' at a junction; 'exit1', 'exit2', ...
        (counted counter-clockwise from the entry) at the roundabout. ValueError when the
        lanes do not meet or the node does not allow the move.
        """
        a, b = self.lane(lane_in), self.lane(lane_out)
        if a.to_node != b.from_node:
            raise ValueError(f"lane {lane_out!r} does not start where {lane_in!r} ends (node {a.to_node!r})")
        node = self.nodes[a.to_node]
        if node.kind == "end":
            raise ValueError(f"lanes {lane_in!r} and {lane_out!r} meet at a dead end / map edge, not at a junction")
        if node.kind == "roundabout":
            entry_arm = -a.direction  # the arm the car comes from, pointing out of the roundabout

            def key(u: np.ndarray) -> float:  # counter-clockwise on screen = decreasing compass bearing
                be = math.atan2(entry_arm[0], -entry_arm[1])
                bu = math.atan2(u[0], -u[1])
                k = (be - bu) % (2 * math.pi)
                return k if k > 1e-9 else 2 * math.pi

            order = sorted(node.arms, key=lambda sid: key(self._arm_direction(node.id, sid)))
            return f"exit{order.index(b.segment) + 1}"
        if a.segment == b.segment:
            return "uturn"
        turn = float(wrap_angle(b.theta - a.theta))
        if abs(turn) < math.pi / 4:
            return "straight"
        if abs(turn) > 3 * math.pi / 4:
            raise ValueError(f"{lane_in!r} → {lane_out!r}: a U-turn onto another segment is not a junction move")
        return "left" if turn > 0 else "right"

    def path_cache(self) -> dict[tuple[str, ...], object]:
        """Per-map cache of reference paths by route (filled and read by `lcil.sim.route`, which
        this module cannot import: the values are typed there)."""
        return self._path_cache

    def __repr__(self) -> str:
        return (
            f"RoadMap({self.name!r}, {len(self.streets)} streets, {len(self.segments)} segments, "
            f"{len(self.junctions)} junctions, roundabout={self.roundabout is not None})"
        )

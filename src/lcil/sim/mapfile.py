"""Map files: TOML in, a validated `RoadMap` out.

The package ships `lcil/scenarios/warsaw.toml` (the thesis's map of central Warsaw); its
comments document the format. Copy it, edit it and pass the path to `load_map`.

Every problem is reported as a `MapFileError` whose message names the file and the field,
e.g. `warsaw.toml: streets[2].segments[0].to: unknown node 'krucza'; known nodes: [...]`.

Values are range-checked, not only typed: `bounds` finite and at most `MAX_MAP_SIDE` px a
side (the simulator rasterises the map), `lane_width` wider than the car (`CAR_WIDTH`),
`corner_radius` and the turn radii small enough for the shortest segment (`check_block_sizes`),
and streets that cross without a junction, or two segments on the same two nodes, rejected
(`check_crossings`).
"""

from __future__ import annotations

import functools
import math
import os
import tomllib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from lcil.sim.dynamics import CAR_WIDTH, MIN_TURN_RADIUS
from lcil.sim.elements import AmbiguousArea, Junction, MapGeometryError, Roundabout, Segment, Street, Turns
from lcil.sim.road import RoadMap

MAX_MAP_SIDE = 20_000.0
"""Largest map side (px) accepted: the shipped map is 3200 px; rasters of the map grow with its area."""

PathLike = str | os.PathLike[str]


class MapFileError(ValueError):
    """A map (or behaviours) file is malformed; the message names the file and the field."""


def shipped_path(name: str) -> Path:
    """Path of a data file shipped in `lcil/scenarios/`."""
    return Path(str(resources.files("lcil") / "scenarios" / name))


DEFAULT_MAP = "warsaw.toml"


class Fields:
    """Typed access to a parsed TOML table that reports `file: field: problem`."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, where: str, msg: str) -> MapFileError:
        return MapFileError(f"{self.source}: {where}: {msg}")

    def table(self, data: Any, where: str) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.error(where, f"expected a table, got {type(data).__name__}")
        return data

    def known(self, table: dict[str, Any], where: str, allowed: set[str]) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            raise self.error(
                f"{where}.{extra[0]}" if where else extra[0], f"unknown field; valid fields: {sorted(allowed)}"
            )

    def get(self, table: dict[str, Any], key: str, where: str, kind: str, default: Any = ...) -> Any:
        path = f"{where}.{key}" if where else key
        if key not in table:
            if default is not ...:
                return default
            raise self.error(path, f"missing required field ({kind})")
        v = table[key]
        if kind == "str":
            if not isinstance(v, str):
                raise self.error(path, f"expected a string, got {v!r}")
            return v
        if kind == "number":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self.error(path, f"expected a number, got {v!r}")
            return float(v)
        if kind == "point":
            return self.point(v, path)
        if kind == "list":
            if not isinstance(v, list):
                raise self.error(path, f"expected a list, got {v!r}")
            return v
        if kind == "table":
            return self.table(v, path)
        raise AssertionError(kind)

    def point(self, v: Any, path: str) -> tuple[float, float]:
        if (
            not isinstance(v, list)
            or len(v) != 2
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
        ):
            raise self.error(path, f"expected [x, y] (two numbers, px), got {v!r}")
        return float(v[0]), float(v[1])

    def positive(self, table: dict[str, Any], key: str, where: str, minimum: float = 0.0, default: Any = ...) -> float:
        v: float = self.get(table, key, where, "number", default)
        if not v > minimum:
            raise self.error(f"{where}.{key}", f"must be > {minimum:g}, got {v:g}")
        return v


def read_toml(path: PathLike) -> tuple[dict[str, Any], str]:
    """Parse a TOML file; a syntax error becomes a MapFileError naming the file."""
    p = Path(path)
    source = str(p)
    try:
        with open(p, "rb") as f:
            return tomllib.load(f), source
    except tomllib.TOMLDecodeError as e:
        raise MapFileError(f"{source}: invalid TOML: {e}") from None


def parse_map(data: dict[str, Any], source: str = "<map>") -> RoadMap:
    """Validate a parsed map file (a dict as `tomllib` returns it) and build the `RoadMap`."""
    f = Fields(source)
    f.table(data, "(top level)")
    f.known(data, "", {"map", "turns", "junctions", "roundabout", "ambiguous_area", "streets"})

    m = f.get(data, "map", "", "table")
    f.known(m, "map", {"name", "bounds", "lane_width", "corner_radius"})
    name = f.get(m, "name", "map", "str", "")
    b = f.get(m, "bounds", "map", "list")
    if len(b) != 4 or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in b):
        raise f.error("map.bounds", f"expected [xmin, ymin, xmax, ymax] (four numbers, px), got {b!r}")
    bounds = (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
    if not all(math.isfinite(c) for c in bounds):
        raise f.error("map.bounds", f"must be finite numbers, got {b!r}")
    if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
        raise f.error("map.bounds", f"needs xmin < xmax and ymin < ymax, got {list(bounds)}")
    if max(bounds[2] - bounds[0], bounds[3] - bounds[1]) > MAX_MAP_SIDE:
        raise f.error(
            "map.bounds",
            f"a map of {bounds[2] - bounds[0]:g} × {bounds[3] - bounds[1]:g} px is larger than "
            f"the {MAX_MAP_SIDE:g} px a side this simulator takes",
        )
    lane_width = f.positive(m, "lane_width", "map")
    if lane_width <= CAR_WIDTH:
        raise f.error("map.lane_width", f"{lane_width:g} px is not wider than the car ({CAR_WIDTH:g} px)")
    corner_radius = f.get(m, "corner_radius", "map", "number", 0.0)
    if corner_radius < 0:
        raise f.error("map.corner_radius", f"must be >= 0, got {corner_radius:g}")

    t = f.get(data, "turns", "", "table")
    fields = ("right_radius", "left_radius", "uturn_radius", "uturn_entry_radius", "roundabout_entry_radius")
    f.known(t, "turns", set(fields))
    radii = {}
    for k in fields:
        v = f.get(t, k, "turns", "number")
        if v < MIN_TURN_RADIUS:
            raise f.error(
                f"turns.{k}", f"{v:g} px is tighter than the car's minimum turning radius {MIN_TURN_RADIUS:.1f} px"
            )
        radii[k] = v
    turns = Turns(**radii)

    def inside(p: tuple[float, float], where: str) -> None:
        if not (bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3]):
            raise f.error(where, f"point {list(p)} lies outside map.bounds {list(bounds)}")

    used: dict[str, str] = {}

    def claim(i: str, where: str) -> None:
        if not i:
            raise f.error(where, "id must not be empty")
        if ":" in i or "@" in i:
            raise f.error(where, f"id {i!r} must not contain ':' or '@'")
        if i in used:
            raise f.error(where, f"duplicate id {i!r} (already used by {used[i]})")
        used[i] = where

    junctions = []
    for i, jt in enumerate(f.get(data, "junctions", "", "list", [])):
        w = f"junctions[{i}]"
        jt = f.table(jt, w)
        f.known(jt, w, {"id", "at", "name"})
        jid = f.get(jt, "id", w, "str")
        claim(jid, f"{w}.id")
        at = f.get(jt, "at", w, "point")
        inside(at, f"{w}.at")
        junctions.append(Junction(jid, at, name=f.get(jt, "name", w, "str", "")))

    roundabout = None
    if "roundabout" in data:
        rt = f.get(data, "roundabout", "", "table")
        f.known(rt, "roundabout", {"id", "name", "centre", "island_radius", "outer_radius", "lane_radius"})
        rid = f.get(rt, "id", "roundabout", "str")
        claim(rid, "roundabout.id")
        centre = f.get(rt, "centre", "roundabout", "point")
        inside(centre, "roundabout.centre")
        ri = f.positive(rt, "island_radius", "roundabout")
        ro = f.positive(rt, "outer_radius", "roundabout")
        rl = f.positive(rt, "lane_radius", "roundabout")
        if not ri < rl < ro:
            raise f.error(
                "roundabout.lane_radius",
                f"needs island_radius < lane_radius < outer_radius, got {ri:g}, {rl:g}, {ro:g}",
            )
        if rl < MIN_TURN_RADIUS:
            raise f.error(
                "roundabout.lane_radius",
                f"{rl:g} px is tighter than the car's minimum turning radius {MIN_TURN_RADIUS:.1f} px",
            )
        roundabout = Roundabout(rid, centre, ri, ro, rl, f.get(rt, "name", "roundabout", "str", "the roundabout"))

    nodes = {j.id: j.at for j in junctions}
    if roundabout is not None:
        nodes[roundabout.id] = roundabout.centre

    streets, segments = [], []
    seg_where: dict[str, str] = {}
    street_list = f.get(data, "streets", "", "list")
    if not street_list:
        raise f.error("streets", "a map needs at least one street")
    for i, st in enumerate(street_list):
        w = f"streets[{i}]"
        st = f.table(st, w)
        f.known(st, w, {"id", "name", "segments"})
        sid = f.get(st, "id", w, "str")
        claim(sid, f"{w}.id")
        sname = f.get(st, "name", w, "str")
        seg_ids = []
        seg_list = f.get(st, "segments", w, "list")
        if not seg_list:
            raise f.error(f"{w}.segments", "a street needs at least one segment")
        for seg_no, sg in enumerate(seg_list):
            ws = f"{w}.segments[{seg_no}]"
            sg = f.table(sg, ws)
            f.known(sg, ws, {"id", "from", "to"})
            gid = f.get(sg, "id", ws, "str")
            claim(gid, f"{ws}.id")
            ends = []
            for key in ("from", "to"):
                if key not in sg:
                    raise f.error(f"{ws}.{key}", "missing required field (a node id or [x, y])")
                v = sg[key]
                if isinstance(v, str):
                    if v not in nodes:
                        raise f.error(f"{ws}.{key}", f"unknown node {v!r}; known nodes: {sorted(nodes)}")
                    ends.append((v, nodes[v]))
                else:
                    p = f.point(v, f"{ws}.{key}")
                    inside(p, f"{ws}.{key}")
                    ends.append((f"{gid}@{key}", p))
            (n0, p0), (n1, p1) = ends
            if math.hypot(p1[0] - p0[0], p1[1] - p0[1]) < 1e-6:
                raise f.error(ws, f"segment {gid!r} has zero length")
            segments.append(Segment(gid, sid, sname, n0, n1, p0, p1))
            seg_where[gid] = ws
            seg_ids.append(gid)
        streets.append(Street(sid, sname, tuple(seg_ids)))

    ambiguous = None
    if "ambiguous_area" in data:
        at = f.get(data, "ambiguous_area", "", "table")
        f.known(at, "ambiguous_area", {"junction", "rect"})
        jid = f.get(at, "junction", "ambiguous_area", "str")
        if jid not in {j.id for j in junctions}:
            raise f.error(
                "ambiguous_area.junction",
                f"unknown junction {jid!r}; known junctions: {sorted(j.id for j in junctions)}",
            )
        r = f.get(at, "rect", "ambiguous_area", "list")
        if (
            len(r) != 4
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in r)
            or not (r[0] < r[2] and r[1] < r[3])
        ):
            raise f.error(
                "ambiguous_area.rect", f"expected [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax; got {r!r}"
            )
        ambiguous = AmbiguousArea(jid, (float(r[0]), float(r[1]), float(r[2]), float(r[3])))

    try:
        road = RoadMap(
            name=name,
            bounds=bounds,
            lane_width=lane_width,
            corner_radius=corner_radius,
            turns=turns,
            junctions=junctions,
            roundabout=roundabout,
            streets=streets,
            segments=segments,
            ambiguous_area=ambiguous,
            source=source,
        )
    except MapGeometryError as e:
        raise MapFileError(str(e)) from None
    # after the geometry's own checks (a junction's arms, ...), whose messages say more
    check_block_sizes(f, segments, lane_width, corner_radius, radii)
    check_crossings(f, segments, seg_where)
    return road


def check_block_sizes(
    f: Fields, segments: list[Segment], lane_width: float, corner_radius: float, radii: dict[str, float]
) -> None:
    """The rounded kerbs and the turns must fit the shortest segment (a block): its half-length
    holds a junction's half-width (`lane_width`) plus the kerb's `corner_radius`, and each turn
    radius at most that half-length."""
    shortest = min(segments, key=lambda s: s.length)
    half = shortest.length / 2
    if corner_radius > half - lane_width:
        raise f.error(
            "map.corner_radius",
            f"{corner_radius:g} px does not fit the shortest segment "
            f"{shortest.id!r} ({shortest.length:g} px): at most half its length minus "
            f"lane_width, {max(0.0, half - lane_width):g} px",
        )
    for k, v in radii.items():
        if v > half:
            raise f.error(
                f"turns.{k}",
                f"{v:g} px is more than half the shortest segment {shortest.id!r} ({shortest.length:g} px)",
            )


_Point = Sequence[float]
"""[x, y] px: a map file's point, or a segment's end."""


def _cross(o: _Point, a: _Point, b: _Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on(p: _Point, a: _Point, b: _Point) -> bool:
    """p lies on segment a–b (given collinear)."""
    return (
        min(a[0], b[0]) - 1e-9 <= p[0] <= max(a[0], b[0]) + 1e-9
        and min(a[1], b[1]) - 1e-9 <= p[1] <= max(a[1], b[1]) + 1e-9
    )


def _meet(a: _Point, b: _Point, c: _Point, d: _Point) -> bool:
    """Segments a–b and c–d share at least one point."""
    d1, d2, d3, d4 = _cross(c, d, a), _cross(c, d, b), _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True
    return (
        (d1 == 0 and _on(a, c, d))
        or (d2 == 0 and _on(b, c, d))
        or (d3 == 0 and _on(c, a, b))
        or (d4 == 0 and _on(d, a, b))
    )


def check_crossings(f: Fields, segments: list[Segment], where: dict[str, str]) -> None:
    """Two segments on the same two nodes (duplicate geometry), or two that meet anywhere but at a
    node they share (streets crossing without a junction), are a `MapFileError` naming both."""
    pairs: dict[frozenset[str], str] = {}
    for s in segments:
        key = frozenset((s.from_node, s.to_node))
        if key in pairs:
            raise f.error(where[s.id], f"duplicate geometry: it joins the same nodes as segment {pairs[key]!r}")
        pairs[key] = s.id
    for i, s in enumerate(segments):
        for t in segments[i + 1 :]:
            shared = {s.from_node, s.to_node} & {t.from_node, t.to_node}
            if shared:
                # segments on one node meet there; they overlap only if collinear and pointing the same way
                n = next(iter(shared))
                ps = s.b if s.from_node == n else s.a
                pt = t.b if t.from_node == n else t.a
                at = s.a if s.from_node == n else s.b
                u = (ps[0] - at[0], ps[1] - at[1])
                v = (pt[0] - at[0], pt[1] - at[1])
                if (
                    abs(u[0] * v[1] - u[1] * v[0]) < 1e-9 * math.hypot(*u) * math.hypot(*v)
                    and u[0] * v[0] + u[1] * v[1] > 0
                ):
                    raise f.error(where[t.id], f"overlaps segment {s.id!r} (duplicate geometry)")
                continue
            if _meet(s.a, s.b, t.a, t.b):
                raise f.error(
                    where[t.id],
                    f"crosses segment {s.id!r} where no junction is: streets meet only "
                    "at a junction or the roundabout (add one to [[junctions]])",
                )


@functools.lru_cache(maxsize=1)
def _default_map() -> RoadMap:
    data, source = read_toml(shipped_path(DEFAULT_MAP))
    return parse_map(data, source)


def load_map(path: PathLike | None = None) -> RoadMap:
    """Load a map file; None = the shipped Warsaw map (loaded once per process, shared)."""
    if path is None:
        return _default_map()
    data, source = read_toml(path)
    return parse_map(data, source)

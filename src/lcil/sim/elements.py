"""The elements a road map is made of: segments and their directed lanes, junctions, the
roundabout, streets, nodes, the ambiguous area, and the compass naming of directions.

Plain geometry records (after HighwayEnv's lane / road split); `lcil.sim.road.RoadMap`
assembles them and answers queries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

_COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


class MapGeometryError(ValueError):
    """The map's streets do not make a valid road (e.g. a junction's arms are not at right angles)."""


def heading_of(u: np.ndarray) -> float:
    """θ (radians, dynamics convention: 0 = down the screen, +π/2 = right) of a direction."""
    return math.atan2(float(u[0]), float(u[1]))


def compass(u: np.ndarray) -> str:
    """Eight-point compass name of a screen direction (north = up = -y)."""
    bearing = math.degrees(math.atan2(float(u[0]), -float(u[1]))) % 360.0
    return _COMPASS[int(round(bearing / 45.0)) % 8]


def right_normal(u: np.ndarray) -> np.ndarray:
    # On the screen (y down) the driver's right of direction (ux, uy) is (-uy, ux).
    return np.array([-u[1], u[0]])


@dataclass(frozen=True)
class Turns:
    """Radii (px) of the connector arcs that reference paths use at junctions."""

    right_radius: float
    """right turn; concentric with the rounded kerb when = lane_width / 2 + corner_radius"""
    left_radius: float
    """left turn, across the junction"""
    uturn_radius: float
    """the U-turn's loop, centred on the junction"""
    uturn_entry_radius: float
    """the right-hand swing into and out of the U-turn loop"""
    roundabout_entry_radius: float
    """the right-hand arcs onto and off the roundabout's ring"""


@dataclass(frozen=True)
class Junction:
    """An intersection of streets: a square of side 2 × lane_width centred at `at`."""

    id: str
    at: tuple[float, float]
    """centre (px)"""
    arms: tuple[str, ...] = ()
    """ids of the segments that meet here"""
    name: str = ""
    """the streets' names joined by ' × '"""


@dataclass(frozen=True)
class Roundabout:
    """A roundabout driven counter-clockwise on the screen."""

    id: str
    centre: tuple[float, float]
    """px"""
    island_radius: float
    """px, the central island (off road)"""
    outer_radius: float
    """px, the ring's outer kerb"""
    lane_radius: float
    """px, the circle cars drive on"""
    name: str = "the roundabout"
    arms: tuple[str, ...] = ()
    """ids of the segments that meet here"""


@dataclass(frozen=True)
class Segment:
    """A straight piece of a street between two nodes (junction, roundabout or end point)."""

    id: str
    street: str
    """the street's id"""
    name: str
    """the street's name ('' for an unnamed street)"""
    from_node: str
    """node id; an end point's node id is '<segment id>@from'"""
    to_node: str
    a: tuple[float, float]
    """position of the from-node (px)"""
    b: tuple[float, float]
    """position of the to-node (px)"""
    centreline: np.ndarray | None = field(repr=False, compare=False, default=None)
    """(2, 2) px: the visible centreline, from the from-node's edge to the to-node's edge
    (`RoadMap` computes it; None on the segments a map file lists)"""

    @property
    def direction(self) -> np.ndarray:
        d = np.subtract(self.b, self.a)
        unit: np.ndarray = d / np.hypot(d[0], d[1])
        return unit

    @property
    def length(self) -> float:
        return float(np.hypot(*np.subtract(self.b, self.a)))


@dataclass(frozen=True)
class Lane:
    """One driving direction of a segment."""

    id: str
    """'<segment id>:<compass heading>'"""
    segment: str
    forward: bool
    """True when driving from the segment's from-node to its to-node"""
    from_node: str
    to_node: str
    start: np.ndarray = field(repr=False, compare=False)
    """(2,) px, lane centre where the lane leaves its from-node (the route's entry edge)"""
    end: np.ndarray = field(repr=False, compare=False)
    """(2,) px, lane centre where the lane reaches its to-node"""
    direction: np.ndarray = field(repr=False, compare=False)
    """(2,) unit vector of travel"""

    @property
    def theta(self) -> float:
        """Heading of travel (radians, dynamics convention)."""
        return heading_of(self.direction)

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.end - self.start)))


@dataclass(frozen=True)
class AmbiguousArea:
    """The area where the composite behaviours diverge (thesis §7.2.3)."""

    junction: str
    rect: tuple[float, float, float, float]
    """xmin, ymin, xmax, ymax (px)"""


@dataclass(frozen=True)
class Street:
    id: str
    name: str
    segments: tuple[str, ...]


@dataclass(frozen=True)
class Node:
    """Where segments meet or end: kind 'junction', 'roundabout' or 'end'."""

    id: str
    kind: str
    at: tuple[float, float]
    arms: tuple[str, ...]

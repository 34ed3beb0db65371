"""Feature functions: what a car observes of its state (Monicar's pluggable feature function).

A feature function maps a batch of car states ⟨x, y, θ, v⟩ (N, 4) and the road map to an
(N, K) float32 array, and declares the bounds of each of its K values so that the
Gymnasium observation space can be built from it. The same function serves the env (N = 1),
batched rollouts of trained policies and datasets.

## Built-in feature sets

- `"pose"` (default), K = 4: x, y (px), θ (rad, θ = 0 points down the screen), v (px/step).
  Bounds: the map's bounds, [-π, π], [0, 20].
- `"beams"`, K = 9: 8 distances (px) from the car to the road edge along beams 45° apart,
  the first straight ahead, counter-clockwise (θ + k·π/4), then v.
  Bounds: [0, `max_range`] (500 px), [0, 20].
- `"ego"`, K = 16: the pose, the 8 beams, then what the lane under the car says (no route
  knowledge): on a lane (1, else 0), lateral offset from its centre (px, + to the right),
  heading error to its direction (rad), distance to its end, the next junction (px, ≤ 500).
  Bounds: the pose's, the beams', [0, 1], ±lane width, [-π, π], [0, 500].
- `"local"`, K = 16: `"ego"` with x, y and θ set to 0 (v kept): the road around the car, not
  where on the map it is. Bounds: as `"ego"`.

## Local features: the road, not the map

`"local"` (`observation="local"`) is `"ego"` without the map position and compass heading:
x, y and θ read 0, so what the networks see is the speed, the beams and the lane values,
alike at two junctions of one shape. It is the input that can carry a manoeuvre learned at
one junction to another (the transfer split, the `transfer` experiment); the vector keeps the
16 slots of `"ego"` so that the networks' normalisation is the same.

## Ego features: the road, not the route

`"ego"` is the learners' `observation="ego"` input (`lcil.train.TrainConfig`): the raw pose
plus what a driver sees of the road around the car. It uses no knowledge of the instructed
route, so it cannot leak the behaviour: the lane is the one of the segment under the car
whose direction is nearest the car's heading (two-way streets: the car's own side when it
drives along it). In a junction, on the roundabout or off the road there is no lane: the
four lane values are 0. `EGO_SCALE` is the unit of each of the 16 values that the networks
divide by (px by 500 or the lane width, radians by π).

The thesis tried the 8-beam representation (§7.1) and dropped it for poor results; it is
here so that the experiment can be repeated. A beam from a point off the road measures 0.

## Your own feature function

Pass any callable `f(states (N, 4), roadmap) -> (N, K)` to `make_features` (or as the env's
`features=` argument). Its bounds are either

* **declared**: wrap it as `custom(f, low=..., high=...)` (scalars or length-K arrays); or
* **inferred**: a bare callable is probed once on a state at the map centre to learn K, and
  its bounds are taken as (-inf, inf), since nothing else can be known about them.

The output is cast to float32; a wrong shape or a non-finite probe value raises
`FeatureError` naming the function.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from lcil.sim.dynamics import MAX_SPEED

if TYPE_CHECKING:  # pragma: no cover
    from lcil.sim.road import RoadMap

FeatureFn = Callable[[np.ndarray, "RoadMap"], np.ndarray]

#: Beam directions relative to the heading (rad): straight ahead, then every 45° to the left.
BEAM_ANGLES = np.arange(8) * (np.pi / 4)
#: Longest distance a beam measures (px); farther road edges read as this value.
BEAM_MAX_RANGE = 500.0


class FeatureError(ValueError):
    """A feature specification or a feature function's output is invalid."""


class FeatureFunction:
    """Base class: a named feature function with bounds. Subclasses override both methods."""

    name: str = "features"

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def bounds(self, roadmap: RoadMap) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        """(low, high), each (K,) float32."""
        raise NotImplementedError


class PoseFeatures(FeatureFunction):
    """The raw state ⟨x, y, θ, v⟩ (Monicar's default)."""

    name = "pose"

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        return np.asarray(states, dtype=np.float32).reshape(-1, 4).copy()

    def bounds(self, roadmap: RoadMap) -> tuple[np.ndarray, np.ndarray]:
        xmin, ymin, xmax, ymax = (float(b) for b in roadmap.bounds)
        low = np.array([xmin, ymin, -np.pi, 0.0], dtype=np.float32)
        high = np.array([xmax, ymax, np.pi, MAX_SPEED], dtype=np.float32)
        return low, high


@dataclass
class BeamFeatures(FeatureFunction):
    """Distances to the road edge along beams fixed to the car's heading, plus speed."""

    angles: np.ndarray = field(default_factory=lambda: BEAM_ANGLES.copy())
    """beam directions relative to the heading (rad), counter-clockwise; default 8 × 45°"""
    max_range: float = BEAM_MAX_RANGE
    """longest measured distance (px)"""
    name: str = "beams"

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        states = np.asarray(states).reshape(-1, 4)
        n, k = states.shape[0], len(self.angles)
        out = np.empty((n, k + 1), dtype=np.float32)
        rays = states[:, 2:3].astype(np.float64) + self.angles[None, :]
        out[:, :k] = roadmap.ray_distance(states[:, :2], rays, max_range=self.max_range)
        out[:, k] = states[:, 3]
        return out

    def bounds(self, roadmap: RoadMap) -> tuple[np.ndarray, np.ndarray]:
        k = len(self.angles)
        low = np.zeros(k + 1, dtype=np.float32)
        high = np.full(k + 1, self.max_range, dtype=np.float32)
        high[k] = MAX_SPEED
        return low, high


@dataclass
class CallableFeatures(FeatureFunction):
    """A user callable with declared or inferred bounds (see the module docstring)."""

    fn: FeatureFn
    """`fn(states (N, 4), roadmap) -> (N, K)`"""
    low: float | np.ndarray | None = None
    """lower bound, scalar or (K,); None = -inf (inferred)"""
    high: float | np.ndarray | None = None
    """upper bound, scalar or (K,); None = +inf (inferred)"""
    name: str = ""

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise FeatureError(f"features: expected a callable, got {type(self.fn).__name__}")
        if not self.name:
            self.name = getattr(self.fn, "__name__", type(self.fn).__name__)
        self._size: int | None = None

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        out = np.asarray(self.fn(states, roadmap), dtype=np.float32)
        if out.ndim == 1 and self._size is not None and out.shape[0] == self._size:
            out = out[None, :]
        return out

    def size(self, roadmap: RoadMap) -> int:
        """K, learned by probing the function once on a state at the map centre."""
        if self._size is None:
            xmin, ymin, xmax, ymax = (float(b) for b in roadmap.bounds)
            probe = np.array([[(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0, 0.0]], dtype=np.float32)
            try:
                out = np.asarray(self.fn(probe, roadmap), dtype=np.float32)
            except Exception as e:  # the user's bug, reported with the function's name
                raise FeatureError(f"feature function {self.name!r} failed on a (1, 4) probe state: {e}") from e
            if out.ndim != 2 or out.shape[0] != 1 or out.shape[1] < 1:
                raise FeatureError(
                    f"feature function {self.name!r} must return an (N, K) array for (N, 4) states; "
                    f"got shape {out.shape} for N = 1"
                )
            self._size = int(out.shape[1])
        return self._size

    def bounds(self, roadmap: RoadMap) -> tuple[np.ndarray, np.ndarray]:
        k = self.size(roadmap)
        low = np.full(k, -np.inf if self.low is None else 0.0, dtype=np.float32)
        high = np.full(k, np.inf if self.high is None else 0.0, dtype=np.float32)
        for arr, given, what in ((low, self.low, "low"), (high, self.high, "high")):
            if given is None:
                continue
            g = np.asarray(given, dtype=np.float32)
            if g.ndim > 1 or (g.ndim == 1 and g.shape[0] != k):
                raise FeatureError(f"feature function {self.name!r}: {what} must be a scalar or ({k},), got {g.shape}")
            arr[:] = g
        if np.any(low > high):
            raise FeatureError(f"feature function {self.name!r}: low > high in some component")
        return low, high


def custom(
    fn: FeatureFn, low: float | np.ndarray | None = None, high: float | np.ndarray | None = None, name: str = ""
) -> CallableFeatures:
    """Wrap `fn(states, roadmap) -> (N, K)` with declared bounds (scalars or (K,) arrays)."""
    return CallableFeatures(fn=fn, low=low, high=high, name=name)


#: Lane values of `EgoFeatures`: on a lane, lateral offset, heading error, distance to the lane's end.
LANE_VALUES = ("on_lane", "lateral", "heading_error", "to_junction")


_LaneTable = tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
"""`EgoFeatures._lane_table`: per element label, is it a segment, and its two lanes' (2, 2)
starts, directions and ends."""


class EgoFeatures(FeatureFunction):
    """The pose, the 8 road-edge beams and the lane under the car (see "Ego features")."""

    name = "ego"

    def __init__(self) -> None:
        self.beams = BeamFeatures()
        self._lanes: dict[int, tuple[RoadMap, _LaneTable]] = {}

    def _lane_table(self, roadmap: RoadMap) -> _LaneTable:
        """Per element label: is it a segment, and its two lanes' start, direction, end, heading."""
        key = id(roadmap)
        if key not in self._lanes:
            n = len(roadmap.element_ids)
            seg = np.zeros(n, bool)
            start, direc, end = (np.zeros((n, 2, 2)) for _ in range(3))
            for i, eid in enumerate(roadmap.element_ids):
                lanes = [ln for ln in roadmap.lanes.values() if ln.segment == eid]
                if eid in roadmap.segments and len(lanes) == 2:
                    seg[i] = True
                    for k, ln in enumerate(sorted(lanes, key=lambda ln: not ln.forward)):
                        start[i, k], direc[i, k], end[i, k] = ln.start, ln.direction, ln.end
            self._lanes[key] = (roadmap, (seg, start, direc, end))  # the map kept alive with its id
        return self._lanes[key][1]

    def lane_values(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        """(N, 4) float64 `LANE_VALUES` of each car (zeros where it is on no lane)."""
        states = np.asarray(states, dtype=np.float64).reshape(-1, 4)
        seg, start, direc, end = self._lane_table(roadmap)
        out = np.zeros((len(states), 4))
        lab = roadmap.labels(states[:, :2])
        on = lab >= 0
        on[on] = seg[lab[on]]
        if not on.any():
            return out
        xy, theta, lab = states[on, :2], states[on, 2], lab[on]
        lane_theta = np.arctan2(direc[lab, :, 0], direc[lab, :, 1])  # dynamics convention: (sin θ, cos θ)
        err = np.angle(np.exp(1j * (theta[:, None] - lane_theta)))  # wrapped to [-π, π]
        k = np.argmin(np.abs(err), axis=1)
        rows = np.arange(len(xy))
        d, p0, p1 = direc[lab, k], start[lab, k], end[lab, k]
        right = np.stack([-d[:, 1], d[:, 0]], axis=1)  # the driver's right on the screen (y down)
        out[on, 0] = 1.0
        out[on, 1] = np.einsum("ij,ij->i", xy - p0, right)
        out[on, 2] = err[rows, k]
        out[on, 3] = np.clip(np.einsum("ij,ij->i", p1 - xy, d), 0.0, BEAM_MAX_RANGE)
        return out

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32).reshape(-1, 4)
        beams = self.beams(states, roadmap)[:, :-1]
        return np.concatenate([states, beams, self.lane_values(states, roadmap)], axis=1).astype(np.float32)

    def bounds(self, roadmap: RoadMap) -> tuple[np.ndarray, np.ndarray]:
        pose_low, pose_high = PoseFeatures().bounds(roadmap)
        k = len(self.beams.angles)
        w = roadmap.lane_width
        low = np.concatenate([pose_low, np.zeros(k), [0.0, -2 * w, -np.pi, 0.0]]).astype(np.float32)
        high = np.concatenate([pose_high, np.full(k, BEAM_MAX_RANGE), [1.0, 2 * w, np.pi, BEAM_MAX_RANGE]]).astype(
            np.float32
        )
        return low, high


class LocalFeatures(EgoFeatures):
    """`EgoFeatures` with x, y and θ set to 0, v kept (see "Local features")."""

    name = "local"

    def __call__(self, states: np.ndarray, roadmap: RoadMap) -> np.ndarray:
        out = super().__call__(states, roadmap)
        out[:, :3] = 0.0
        return out


def ego_scale(roadmap: RoadMap) -> tuple[float, ...]:
    """The unit of each ego value past the pose (the networks' divisor): beams and the distance
    to the junction by 500 px, the lateral offset by the lane width, the heading error by π."""
    return (BEAM_MAX_RANGE,) * len(BEAM_ANGLES) + (1.0, float(roadmap.lane_width), float(np.pi), BEAM_MAX_RANGE)


#: Built-in feature sets by name.
BUILTIN_FEATURES: dict[str, Callable[[], FeatureFunction]] = {
    "pose": PoseFeatures,
    "beams": BeamFeatures,
    "ego": EgoFeatures,
    "local": LocalFeatures,
}

#: The learners' `observation` settings → the feature set their networks read.
OBSERVATIONS: dict[str, str] = {"state": "pose", "ego": "ego", "local": "local"}


def observation_features(observation: str) -> FeatureFunction:
    """The feature function of a learner's `observation` ("state": the pose; "ego"; "local")."""
    try:
        return make_features(OBSERVATIONS[observation])
    except KeyError:
        raise FeatureError(f"unknown observation {observation!r}; valid: {', '.join(OBSERVATIONS)}") from None


def make_features(spec: str | FeatureFunction | FeatureFn = "pose") -> FeatureFunction:
    """Resolve a `features=` argument: a built-in name, a `FeatureFunction` or a callable."""
    if isinstance(spec, FeatureFunction):
        return spec
    if isinstance(spec, str):
        try:
            return BUILTIN_FEATURES[spec]()
        except KeyError:
            raise FeatureError(
                f"unknown features {spec!r}; valid names: {sorted(BUILTIN_FEATURES)}, or a callable "
                "f(states (N, 4), roadmap) -> (N, K)"
            ) from None
    if callable(spec):
        return CallableFeatures(fn=spec)
    raise FeatureError(
        f"features must be one of {sorted(BUILTIN_FEATURES)}, a FeatureFunction or a callable; "
        f"got {type(spec).__name__}"
    )

"""Feature functions: what a car observes of its state (Monicar's pluggable feature function).

A feature function maps a batch of car states ⟨x, y, θ, v⟩ (N, 4) and the road map to an
(N, K) float32 array, and declares the bounds of each of its K values so that the
Gymnasium observation space can be built from it. The same function serves the env (N = 1),
batched rollouts of trained policies and datasets.

## Built-in feature sets

| name | K | values | bounds |
|---|---|---|---|
| `"pose"` (default) | 4 | x, y (px), θ (rad, θ = 0 points down the screen), v (px/step) | map bounds, [-π, π], [0, 20] |
| `"beams"` | 9 | 8 distances (px) from the car to the road edge along beams 45° apart, the first straight ahead, counter-clockwise (θ + k·π/4), then v | [0, `max_range`] (500 px), [0, 20] |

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

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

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

    def __call__(self, states: np.ndarray, roadmap: "RoadMap") -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def bounds(self, roadmap: "RoadMap") -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        """(low, high), each (K,) float32."""
        raise NotImplementedError


class PoseFeatures(FeatureFunction):
    """The raw state ⟨x, y, θ, v⟩ (Monicar's default)."""

    name = "pose"

    def __call__(self, states: np.ndarray, roadmap: "RoadMap") -> np.ndarray:
        return np.asarray(states, dtype=np.float32).reshape(-1, 4).copy()

    def bounds(self, roadmap: "RoadMap") -> tuple[np.ndarray, np.ndarray]:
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

    def __call__(self, states: np.ndarray, roadmap: "RoadMap") -> np.ndarray:
        states = np.asarray(states).reshape(-1, 4)
        n, k = states.shape[0], len(self.angles)
        out = np.empty((n, k + 1), dtype=np.float32)
        rays = states[:, 2:3].astype(np.float64) + self.angles[None, :]
        out[:, :k] = roadmap.ray_distance(states[:, :2], rays, max_range=self.max_range)
        out[:, k] = states[:, 3]
        return out

    def bounds(self, roadmap: "RoadMap") -> tuple[np.ndarray, np.ndarray]:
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
    low: Union[float, np.ndarray, None] = None
    """lower bound, scalar or (K,); None = -inf (inferred)"""
    high: Union[float, np.ndarray, None] = None
    """upper bound, scalar or (K,); None = +inf (inferred)"""
    name: str = ""

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise FeatureError(f"features: expected a callable, got {type(self.fn).__name__}")
        if not self.name:
            self.name = getattr(self.fn, "__name__", type(self.fn).__name__)
        self._size: int | None = None

    def __call__(self, states: np.ndarray, roadmap: "RoadMap") -> np.ndarray:
        out = np.asarray(self.fn(states, roadmap), dtype=np.float32)
        if out.ndim == 1 and self._size is not None and out.shape[0] == self._size:
            out = out[None, :]
        return out

    def size(self, roadmap: "RoadMap") -> int:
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

    def bounds(self, roadmap: "RoadMap") -> tuple[np.ndarray, np.ndarray]:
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


def custom(fn: FeatureFn, low=None, high=None, name: str = "") -> CallableFeatures:
    """Wrap `fn(states, roadmap) -> (N, K)` with declared bounds (scalars or (K,) arrays)."""
    return CallableFeatures(fn=fn, low=low, high=high, name=name)


#: Built-in feature sets by name.
BUILTIN_FEATURES: dict[str, Callable[[], FeatureFunction]] = {"pose": PoseFeatures, "beams": BeamFeatures}


def make_features(spec: Union[str, FeatureFunction, FeatureFn] = "pose") -> FeatureFunction:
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

"""NPC traffic: cars that drive a behaviour's reference path at a fixed speed.

Monicar let other cars with pre-specified behaviours share the road. Ours are kinematic:
an NPC sits on the lane centre of its behaviour's reference path and advances a fixed
arc length (its speed, px/step) every step; no controller runs. When it reaches the end
of its route it leaves the map (it is no longer drawn and cannot be hit). NPCs do not
collide with each other, only with the ego car.

Cars are `CAR_LENGTH` × `CAR_WIDTH` px rectangles when drawn. A collision is a
centre-to-centre distance below `COLLISION_DISTANCE` px (a circle test: cheap, and the
same for every relative heading).

All NPC poses of an episode are computed once at reset (`Traffic.build`) for every step
up to the step limit, so a step costs one distance test.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lcil.sim import dynamics

if TYPE_CHECKING:  # pragma: no cover
    from lcil.sim.route import ReferencePath

CAR_LENGTH = dynamics.CAR_LENGTH  # px, bumper to bumper (the car's size lives in lcil.sim.dynamics)
CAR_WIDTH = dynamics.CAR_WIDTH  # px

#: Centre-to-centre distance (px) below which two cars have collided.
COLLISION_DISTANCE = CAR_LENGTH
#: Default NPC speed (px/step); the expert cruises faster, so the ego catches up with NPCs.
NPC_SPEED = 6.0


class TrafficError(ValueError):
    """A `traffic=` specification is invalid."""


@dataclass(frozen=True)
class NPCSpec:
    """One NPC car."""

    behavior: str
    """id of the behaviour whose reference path it drives"""
    speed: float = NPC_SPEED
    """fixed speed (px/step), > 0"""
    start: float = 0.0
    """arc length (px) along the reference path where it is at reset"""


TrafficSpec = None | int | Sequence[NPCSpec | Mapping[str, Any]]


def parse_traffic(spec: TrafficSpec) -> int | tuple[NPCSpec, ...]:
    """Validate a `traffic=` argument: None/0 (off), an int n (n random NPCs per episode),
    or a sequence of `NPCSpec` / dicts with the same fields (the same NPCs every episode)."""
    if spec is None:
        return 0
    if isinstance(spec, (bool, np.bool_)):
        raise TrafficError("traffic: expected None, an int or a list of NPC specs, got a bool")
    if isinstance(spec, (int, np.integer)):
        if spec < 0:
            raise TrafficError(f"traffic: the number of NPC cars must be >= 0, got {spec}")
        return int(spec)
    if isinstance(spec, (str, bytes)) or not isinstance(spec, Iterable):
        raise TrafficError(f"traffic: expected None, an int or a list of NPC specs, got {type(spec).__name__}")
    out = []
    for i, item in enumerate(spec):
        if isinstance(item, Mapping):
            unknown = set(item) - {"behavior", "speed", "start"}
            if unknown or "behavior" not in item:
                raise TrafficError(
                    f"traffic[{i}]: expected keys 'behavior' (required), 'speed', 'start'; got {sorted(item)}"
                )
            item = NPCSpec(**item)
        if not isinstance(item, NPCSpec):
            raise TrafficError(f"traffic[{i}]: expected an NPCSpec or a dict, got {type(item).__name__}")
        if not (np.isfinite(item.speed) and item.speed > 0):
            raise TrafficError(f"traffic[{i}].speed: expected a finite speed > 0 px/step, got {item.speed}")
        if not np.isfinite(item.start) or item.start < 0:
            raise TrafficError(f"traffic[{i}].start: expected an arc length >= 0 px, got {item.start}")
        out.append(item)
    return tuple(out)


class Traffic:
    """The NPC cars of one episode, with their poses precomputed for steps 0..horizon."""

    def __init__(self, specs: Sequence[NPCSpec], poses: np.ndarray, active: np.ndarray) -> None:
        self.specs = tuple(specs)
        #: (n, horizon + 1, 4) float32 ⟨x, y, θ, v⟩ of every NPC at every step
        self.states = poses
        #: (n, horizon + 1) bool, False once an NPC has left the map
        self.active = active
        self._xy = np.ascontiguousarray(poses[:, :, :2].transpose(1, 0, 2)).astype(np.float64)  # (T, n, 2)
        self._act_t = np.ascontiguousarray(active.T)  # (T, n)
        self._horizon = poses.shape[1] - 1

    def __len__(self) -> int:
        return len(self.specs)

    @classmethod
    def build(
        cls,
        specs: Sequence[NPCSpec],
        path_for: Callable[[str], ReferencePath],
        horizon: int,
    ) -> Traffic:
        """Precompute poses; `path_for(behavior_id)` gives the reference path (cached by the caller)."""
        n = len(specs)
        t = np.arange(horizon + 1, dtype=np.float64)
        states = np.zeros((n, horizon + 1, 4), dtype=np.float32)
        active = np.zeros((n, horizon + 1), dtype=bool)
        for i, spec in enumerate(specs):
            path = path_for(spec.behavior)
            s = spec.start + spec.speed * t
            active[i] = s <= path.length
            pose = np.asarray(path.pose_at(np.minimum(s, path.length)))
            states[i, :, :3] = pose
            states[i, :, 3] = spec.speed
        return cls(specs, states, active)

    @classmethod
    def empty(cls) -> Traffic:
        return cls((), np.zeros((0, 1, 4), np.float32), np.zeros((0, 1), bool))

    def at(self, t: int) -> np.ndarray:
        """(n_active, 4) states of the NPCs still on the map at step t."""
        t = min(t, self._horizon)
        states: np.ndarray = self.states[self.active[:, t], t]
        return states

    def collides(self, xy: np.ndarray, t: int) -> bool:
        """Whether a car centred at `xy` (2,) px is within COLLISION_DISTANCE of an active NPC at step t."""
        if not self.specs:
            return False
        t = min(t, self._horizon)
        d = self._xy[t] - xy
        d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        return bool(np.any((d2 < COLLISION_DISTANCE * COLLISION_DISTANCE) & self._act_t[t]))


def random_specs(
    n: int,
    rng: np.random.Generator,
    behavior_ids: Sequence[str],
    path_for: Callable[[str], ReferencePath],
    ego_xy: np.ndarray,
    clearance: float = 3 * CAR_LENGTH,
    speed_range: tuple[float, float] = (3.0, 8.0),
    tries: int = 50,
) -> tuple[NPCSpec, ...]:
    """n NPCs on uniformly drawn behaviours, at uniform arc lengths and speeds, none starting
    within `clearance` px of the ego car's start (an instant collision is no test of driving)."""
    out: list[NPCSpec] = []
    for _ in range(n):
        for _ in range(tries):
            b = behavior_ids[int(rng.integers(len(behavior_ids)))]
            path = path_for(b)
            s0 = float(rng.uniform(0.0, path.length))
            xy = np.asarray(path.pose_at(np.array([s0])))[0, :2]
            if np.hypot(*(xy - ego_xy)) >= clearance:
                out.append(NPCSpec(behavior=b, speed=float(rng.uniform(*speed_range)), start=s0))
                break
        else:  # a map too small for the asked traffic
            raise TrafficError(f"traffic: could not place NPC {len(out)} at least {clearance} px from the ego car")
    return tuple(out)

"""The hand-made expert and the demonstrations it generates (thesis §7.2.1).

## The controller

`Expert(behavior).act(states)` is a pure function of the state ⟨x, y, θ, v⟩ (and of the
behaviour), vectorised over cars, so it can drive demonstrations and label any state a
learner visits (DAgger). Per car:

* **Where**: the nearest point of the behaviour's `ReferencePath` (arc length s, lateral
  offset e, path heading ψ).
* **Steering**: curvature feed-forward plus a heading loop that aims the car back at the
  path: desired heading error `-atan(e / lateral_length)`, reached with gain
  `1 / heading_length` per px (capped so that one step corrects at most half the error at
  high speed). The curvature becomes a steering angle through the bicycle model,
  `δ = atan(wheelbase · κ)`, clipped to the car's ±30°.
* **Speed**: a profile along the path: `cruise_speed` on straights, `junction_speed`
  within 100 px of every junction or roundabout the route passes through (turning or not,
  so that the approach alone does not tell the behaviours apart), and at most
  `sqrt(max_lateral_acc / |κ|)` in curves; a backward pass makes every slow-down reachable
  at `planned_deceleration`. The car accelerates at most at `max_acceleration`.

## Demonstrations

`demonstrate(behavior, n, seed)` samples n starts from the thesis's start distribution
(`sample_starts`: lateral offset uniform in {-20..20} px from the lane centre,
longitudinal offset uniform in {0..150} px from the route's entry edge, heading along the
path, speed 0), drives them all in one batched `rollout` and returns one `Trajectory`
per start. Any failure raises `ExpertFailure`: a failed demonstration is a bug, never
silently kept. The random stream is `numpy.random.default_rng([seed, crc32(id)])`, so
behaviours do not share their starts and the same seed gives bit-identical trajectories.
"""

from __future__ import annotations

import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

import numpy as np

from lcil.world.behaviors import BEHAVIORS, Behavior, get_behavior
from lcil.sim.dynamics import MAX_ACC, MAX_ANGLE, MAX_SPEED, WHEELBASE, wrap_angle
from lcil.sim.road import RoadMap
from lcil.sim.rollout import rollout
from lcil.files import atomic_path
from lcil.sim.route import ReferencePath

#: The thesis's start distribution (px).
START_LATERAL = 20
START_LONGITUDINAL = 150


class ExpertFailure(RuntimeError):
    """The expert failed on a start: a bug in the map, the route or the controller."""


@dataclass(frozen=True)
class ExpertConfig:
    """Settings of the expert controller (units: px, steps)."""

    cruise_speed: float = 5.0
    """px/step on straight road"""
    junction_speed: float = 3.5
    """px/step within 100 px of a junction or the roundabout the route passes through"""
    max_lateral_acc: float = 0.15
    """px/step²: curves are driven at most at sqrt(max_lateral_acc / |κ|)"""
    planned_deceleration: float = 0.05
    """px/step²: the speed profile's slow-downs start early enough for this"""
    max_acceleration: float = 0.1
    """px/step²: the car speeds up at most this fast"""
    max_braking: float = 0.3
    """px/step²: the car brakes at most this hard"""
    lateral_length: float = 40.0
    """px: a lateral offset decays over about this distance"""
    heading_length: float = 15.0
    """px: a heading error decays over about this distance"""


class SpeedProfile:
    """Target speed (px/step) along a path; see the module docstring.

    The junction zones are applied exactly (at their arc lengths, not at the nearest
    sample), so behaviours that share an approach share its speed to float precision;
    the curve limits come from the path's samples (with a backward pass at
    `planned_deceleration`).
    """

    def __init__(self, path: ReferencePath, config: ExpertConfig) -> None:
        self.config = config
        self.path = path
        v = np.full(len(path.s), config.cruise_speed)
        k = np.abs(path.curvature)
        curve = k > 1e-9
        v[curve] = np.minimum(v[curve], np.sqrt(config.max_lateral_acc / k[curve]))
        # v(s)^2 <= v(s')^2 + 2 a (s' - s) for every s' >= s: a reverse running minimum.
        a2 = 2.0 * config.planned_deceleration
        w = np.minimum.accumulate((v**2 + a2 * path.s)[::-1])[::-1]
        self._curve_v = np.sqrt(np.maximum(w - a2 * path.s, 0.0))
        spans = np.array(list(path.node_spans.values()), dtype=np.float64).reshape(-1, 2)
        self._z0, self._z1 = spans[:, 0], spans[:, 1]

    def __call__(self, s: np.ndarray) -> np.ndarray:
        c = self.config
        s = np.asarray(s, dtype=np.float64)
        v2 = np.minimum(np.interp(s, self.path.s, self._curve_v) ** 2, c.cruise_speed**2)
        if len(self._z0):
            ahead = np.maximum(self._z0 - s[:, None], 0.0)  # px to each zone's start
            zone = c.junction_speed**2 + 2.0 * c.planned_deceleration * ahead
            zone = np.where(s[:, None] <= self._z1, zone, np.inf)  # zones behind the car do not count
            v2 = np.minimum(v2, zone.min(axis=1))
        return np.sqrt(v2)


def speed_profile(path: ReferencePath, config: ExpertConfig = ExpertConfig()) -> np.ndarray:
    """(M,) target speed (px/step) at the path's samples; see the module docstring."""
    return SpeedProfile(path, config)(path.s)


class Expert:
    """The route-following controller of a behaviour (see the module docstring)."""

    def __init__(self, behavior: Union[Behavior, str], roadmap: Optional[RoadMap] = None,
                 config: ExpertConfig = ExpertConfig()) -> None:
        self.behavior = get_behavior(behavior)
        self.path = ReferencePath.for_behavior(self.behavior, roadmap)
        self.config = config
        self.speed = SpeedProfile(self.path, config)

    def act(self, states: np.ndarray, sentences: Optional[Sequence[str]] = None) -> np.ndarray:
        """(B, 2) float32 actions in [-1, 1] for states (B, 4); `sentences` is ignored."""
        states = np.asarray(states, dtype=np.float64).reshape(-1, 4)
        c = self.config
        path = self.path
        xy, theta, v = states[:, :2], states[:, 2], states[:, 3]
        s, lat, psi = path.project(xy)
        # Speed: the profile one step ahead, within the car's acceleration limits.
        ahead = np.minimum(s + np.maximum(v, 1.0), path.length)
        v_ref = self.speed(ahead)
        acc = np.clip(v_ref - v, -c.max_braking, c.max_acceleration)
        v_new = np.clip(v + acc, 0.0, MAX_SPEED)
        # Steering: curvature where the car will be, plus the heading loop.
        kappa_ff = path.curvature_at(s + v_new)
        psi_des = -np.arctan(lat / c.lateral_length)
        err = wrap_angle(psi_des - wrap_angle(theta - psi))
        gain = np.minimum(1.0 / c.heading_length, 0.5 / np.maximum(v_new, 1e-6))
        kappa = kappa_ff + gain * err
        steer = np.arctan(WHEELBASE * kappa) / MAX_ANGLE
        out = np.empty((len(states), 2), dtype=np.float32)
        out[:, 0] = acc / MAX_ACC
        out[:, 1] = np.clip(steer, -1.0, 1.0)
        return out

    __call__ = act


def sample_starts(behavior: Union[Behavior, str], n: int, rng: np.random.Generator,
                  roadmap: Optional[RoadMap] = None) -> np.ndarray:
    """(n, 4) float32 starts from the thesis's distribution (see the module docstring)."""
    path = ReferencePath.for_behavior(get_behavior(behavior), roadmap)
    lateral = rng.integers(-START_LATERAL, START_LATERAL + 1, size=n)
    along = rng.integers(0, START_LONGITUDINAL + 1, size=n)
    pose = path.pose_at(along.astype(np.float64), lateral.astype(np.float64))
    out = np.zeros((n, 4), dtype=np.float32)
    out[:, :3] = pose
    return out


@dataclass
class Trajectory:
    """One demonstration: the states before each action and the actions."""

    states: np.ndarray
    """(T, 4) float32 ⟨x, y, θ, v⟩"""
    actions: np.ndarray
    """(T, 2) float32 ⟨acceleration, steering⟩ in [-1, 1]"""
    behavior: str
    """behaviour id"""
    success: bool
    """route completed on the road"""

    def __len__(self) -> int:
        return len(self.states)


def behavior_rng(behavior: Union[Behavior, str], seed: int) -> np.random.Generator:
    """The random stream of `demonstrate(behavior, n, seed)`."""
    bid = get_behavior(behavior).id
    return np.random.default_rng([int(seed), zlib.crc32(bid.encode())])


def demonstrate(behavior: Union[Behavior, str], n: int, seed: int = 0,
                roadmap: Optional[RoadMap] = None, config: ExpertConfig = ExpertConfig()) -> list[Trajectory]:
    """n expert demonstrations of a behaviour; raises ExpertFailure if any start fails."""
    b = get_behavior(behavior)
    if int(n) < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    expert = Expert(b, roadmap, config)
    starts = sample_starts(b, int(n), behavior_rng(b, seed), roadmap)
    result = rollout(expert.act, starts, b, roadmap=roadmap)
    if not result.success.all():
        bad = np.flatnonzero(~result.success)
        detail = "; ".join(
            f"start {i} {starts[i].tolist()}: {result.outcome[i]} at progress {result.progress[i]:.3f}" for i in bad[:5]
        )
        raise ExpertFailure(f"expert failed {len(bad)}/{n} starts of {b.id} (seed {seed}): {detail}")
    return [Trajectory(st, ac, b.id, True) for st, ac in zip(result.states, result.actions)]


# -- files ---------------------------------------------------------------------------------


def save_demonstrations(path: Union[str, os.PathLike], trajectories: Sequence[Trajectory], **meta) -> Path:
    """Write trajectories to one compressed .npz, atomically (temp file + os.replace).

    Arrays: `states` (ΣT, 4) and `actions` (ΣT, 2) float32 concatenated, `offsets`
    (n + 1,) int64 (trajectory i is rows offsets[i]:offsets[i+1]), `behavior` (n,) str,
    `success` (n,) bool, plus any scalar `meta` (e.g. seed).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = [len(t) for t in trajectories]
    arrays = {
        "states": np.concatenate([t.states for t in trajectories]) if trajectories else np.zeros((0, 4), np.float32),
        "actions": np.concatenate([t.actions for t in trajectories]) if trajectories else np.zeros((0, 2), np.float32),
        "offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        "behavior": np.array([t.behavior for t in trajectories], dtype=str),
        "success": np.array([t.success for t in trajectories], dtype=bool),
    }
    for k, v in meta.items():
        arrays[f"meta_{k}"] = np.asarray(v)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return path


def load_demonstrations(path: Union[str, os.PathLike]) -> list[Trajectory]:
    """Read a file written by `save_demonstrations`."""
    with np.load(path) as z:
        states, actions, off = z["states"], z["actions"], z["offsets"]
        beh, ok = z["behavior"], z["success"]
        return [
            Trajectory(states[off[i]:off[i + 1]].copy(), actions[off[i]:off[i + 1]].copy(), str(beh[i]), bool(ok[i]))
            for i in range(len(beh))
        ]


def demonstration_file(out_dir: Union[str, os.PathLike], behavior_id: str) -> Path:
    """Where `write_world` puts a behaviour's file: `<out>/<collection>/<name>.npz`."""
    return Path(out_dir) / f"{behavior_id}.npz"


def write_world(out_dir: Union[str, os.PathLike], n: int = 100, seed: int = 0, plot: bool = True,
                per_behavior_plot: int = 5, log: Optional[Callable[[str], None]] = None) -> dict:
    """The thesis's demonstration set (every behaviour × n) as .npz files, plus `map.png`.

    Returns a summary: per behaviour id, the file, the number of trajectories and their
    mean / min / max length (steps); `seconds` the generation time; `map` the figure.
    `log` (e.g. print) gets one line per behaviour and one per written figure.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"behaviors": {}}
    shown: dict[str, list[Trajectory]] = {}
    t0 = time.perf_counter()
    generated = {b: demonstrate(b, n, seed) for b in BEHAVIORS}
    summary["seconds"] = time.perf_counter() - t0
    for bid, trajs in generated.items():
        f = save_demonstrations(demonstration_file(out, bid), trajs, seed=seed)
        lengths = np.array([len(t) for t in trajs])
        summary["behaviors"][bid] = {
            "file": str(f), "n": len(trajs),
            "mean_length": float(lengths.mean()) if len(trajs) else 0.0,
            "min_length": int(lengths.min()) if len(trajs) else 0,
            "max_length": int(lengths.max()) if len(trajs) else 0,
        }
        shown[bid] = trajs[:per_behavior_plot]
        if log is not None:
            r = summary["behaviors"][bid]
            log(f"{bid:32s} {r['n']:4d} trajectories, length mean {r['mean_length']:6.1f} "
                f"[{r['min_length']}, {r['max_length']}] steps -> {f}")
    if log is not None:
        log(f"generated {sum(len(t) for t in generated.values())} trajectories in {summary['seconds']:.2f} s")
    if plot:
        from lcil.viz.map import plot_routes

        summary["map"] = str(plot_routes(shown, out / "map.png"))
        if log is not None:
            log(f"map: {summary['map']}")
    return summary


# -- the approach-overlap check ------------------------------------------------------------


def approach_states(trajectories: Sequence[Trajectory], lane: str, distance: float,
                    roadmap: Optional[RoadMap] = None) -> np.ndarray:
    """(n, 4) state of each trajectory at the first step past a line across `lane`.

    The line is `distance` px before the lane's end (e.g. the junction box's edge).
    ValueError if a trajectory never crosses it.
    """
    if roadmap is None:
        from lcil.sim.mapfile import load_map

        roadmap = load_map()
    ln = roadmap.lane(lane)
    mark = ln.end - distance * ln.direction
    rows = []
    for i, t in enumerate(trajectories):
        past = (t.states[:, :2].astype(np.float64) - mark) @ ln.direction >= 0
        if not past.any():
            raise ValueError(f"trajectory {i} ({t.behavior}) never crosses the line {distance:g} px before the end of {lane!r}")
        rows.append(t.states[int(np.argmax(past))])
    return np.asarray(rows, dtype=np.float32)


#: Resolution of ⟨x, y, θ, v⟩ in `approach_overlap` (px, px, rad, px/step): ranges
#: narrower than this (cars converged onto the lane centre) count as this wide.
STATE_RESOLUTION = (1.0, 1.0, 0.01, 0.05)


def approach_overlap(trajectories_by_behavior: dict[str, Sequence[Trajectory]], lane: str = "alley_east:W",
                     distance: float = 150.0, folds: int = 5, seed: int = 0,
                     roadmap: Optional[RoadMap] = None,
                     resolution: Sequence[float] = STATE_RESOLUTION) -> dict:
    """How alike the behaviours' states are where they cross a line before a junction.

    For each behaviour, the states ⟨x, y, θ, v⟩ at the first step past the line
    (`approach_states`). Returns `ranges` {behaviour: (4, 2) min/max}, `range_overlap`
    (4,) per dimension, |intersection| / |union| of the behaviours' ranges, each widened
    by `resolution` / 2 on both sides (1 = the same range), and the `folds`-fold
    cross-validated accuracy of two classifiers that try to tell the behaviour from the
    state (`accuracy_logistic`, `accuracy_knn`, 15 neighbours), next to `chance` = 1 /
    number of behaviours. Overlapping distributions give accuracies near chance.

    The classifiers see the state in units of `resolution` (not standardised): a feature
    that is constant up to float32 rounding, such as θ on a straight lane, would otherwise
    be blown up to unit variance and its last-bit noise "learned".
    """
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    names = list(trajectories_by_behavior)
    xs = [approach_states(trajectories_by_behavior[b], lane, distance, roadmap).astype(np.float64) for b in names]
    X = np.concatenate(xs) / np.asarray(resolution, dtype=np.float64)
    y = np.concatenate([np.full(len(x), i) for i, x in enumerate(xs)])
    ranges = {b: np.stack([x.min(0), x.max(0)], axis=1) for b, x in zip(names, xs)}
    pad = np.asarray(resolution, dtype=np.float64) / 2
    lo = np.max([r[:, 0] for r in ranges.values()], axis=0) - pad
    hi = np.min([r[:, 1] for r in ranges.values()], axis=0) + pad
    ulo = np.min([r[:, 0] for r in ranges.values()], axis=0) - pad
    uhi = np.max([r[:, 1] for r in ranges.values()], axis=0) + pad
    overlap = np.maximum(hi - lo, 0.0) / (uhi - ulo)
    cv = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    # Centred (not scaled) so that the logistic regression's intercept is well conditioned.
    logit = make_pipeline(StandardScaler(with_std=False), LogisticRegression(max_iter=1000))
    knn = KNeighborsClassifier(n_neighbors=15)
    return {
        "behaviors": names,
        "lane": lane,
        "distance": float(distance),
        "n": [len(x) for x in xs],
        "ranges": ranges,
        "range_overlap": overlap,
        "accuracy_logistic": float(cross_val_score(logit, X, y, cv=cv).mean()),
        "accuracy_knn": float(cross_val_score(knn, X, y, cv=cv).mean()),
        "chance": 1.0 / len(names),
    }

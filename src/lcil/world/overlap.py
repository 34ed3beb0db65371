"""The approach-overlap check (thesis §7.2.1): do behaviours look alike before they part?

Behaviours that share an approach to a junction must not be told apart by the state
alone, or a learner needs no instruction. `approach_overlap` measures how alike the
states ⟨x, y, θ, v⟩ of demonstrations (`lcil.world.expert.Trajectory`) are where they
cross a line before the junction: the overlap of their ranges, and how well two
classifiers tell the behaviour from the state (near chance when they overlap).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from lcil.sim.mapfile import load_map
from lcil.sim.road import RoadMap

if TYPE_CHECKING:  # pragma: no cover
    from lcil.world.expert import Trajectory


def approach_states(
    trajectories: Sequence[Trajectory], lane: str, distance: float, roadmap: RoadMap | None = None
) -> np.ndarray:
    """(n, 4) state of each trajectory at the first step past a line across `lane`.

    The line is `distance` px before the lane's end (e.g. the junction box's edge).
    ValueError if a trajectory never crosses it.
    """
    if roadmap is None:
        roadmap = load_map()
    ln = roadmap.lane(lane)
    mark = ln.end - distance * ln.direction
    rows = []
    for i, t in enumerate(trajectories):
        past = (t.states[:, :2].astype(np.float64) - mark) @ ln.direction >= 0
        if not past.any():
            raise ValueError(
                f"trajectory {i} ({t.behavior}) never crosses the line {distance:g} px before the end of {lane!r}"
            )
        rows.append(t.states[int(np.argmax(past))])
    return np.asarray(rows, dtype=np.float32)


#: Resolution of ⟨x, y, θ, v⟩ in `approach_overlap` (px, px, rad, px/step): ranges
#: narrower than this (cars converged onto the lane centre) count as this wide.
STATE_RESOLUTION = (1.0, 1.0, 0.01, 0.05)


def approach_overlap(
    trajectories_by_behavior: dict[str, Sequence[Trajectory]],
    lane: str = "alley_east:W",
    distance: float = 150.0,
    folds: int = 5,
    seed: int = 0,
    roadmap: RoadMap | None = None,
    resolution: Sequence[float] = STATE_RESOLUTION,
) -> dict:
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
    # scikit-learn is loaded lazily: only this check needs it, and it is slow to import.
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    names = list(trajectories_by_behavior)
    xs = [approach_states(trajectories_by_behavior[b], lane, distance, roadmap).astype(np.float64) for b in names]
    X = np.concatenate(xs) / np.asarray(resolution, dtype=np.float64)
    y = np.concatenate([np.full(len(x), i) for i, x in enumerate(xs)])
    # Rows in a random order: demonstrations often cross the line in the very same state,
    # and the nearest-neighbour search breaks such ties by row order, which was class order.
    order = np.random.default_rng(seed).permutation(len(y))
    X, y = X[order], y[order]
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

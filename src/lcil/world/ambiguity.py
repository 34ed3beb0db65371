"""The ambiguity check of a test-only behaviour (the recombination and transfer splits'): is each
of its decisions a guess for BC?

At every decision point of the test behaviour, the training behaviours that arrive on
the same lane and decide there (`diverging_behaviors`) must arrive in the same state
distribution, or a learner can tell the branch from the state alone and needs no
instruction (the loophole of the thesis's composite-ambiguous split, §6.3). The check
classifies the training behaviour from the state ⟨x, y, θ, v⟩ where its demonstrations
cross a line `distance` px before the junction box (`lcil.world.overlap.approach_overlap`,
cross-validated logistic regression and 15-nearest-neighbours) and puts a Wilson 95%
interval on each accuracy: the decision is ambiguous when chance lies inside both.

The default `distance`, 100 px, is before any manoeuvre's arc starts (a right turn's
starts 70 px before the box) and inside the 100 px junction-speed zone's approach, so it
is the last state before the branches part.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from lcil.metrics.intervals import Interval, wilson
from lcil.world.behaviors import Behavior, Decision, get_behavior
from lcil.world.expert import demonstrate
from lcil.world.overlap import approach_overlap

#: px before the junction box where the state is read (see the module docstring).
DECISION_DISTANCE = 100.0


class NoDivergenceError(ValueError):
    """A decision of the test behaviour where fewer than two trained branches part."""


@dataclass(frozen=True)
class DecisionAmbiguity:
    """The classifier check at one decision point of a test behaviour."""

    behavior: str
    """test behaviour id"""
    at: str
    """node id of the decision"""
    branch: str
    """the branch the test behaviour takes there"""
    lane: str
    """the lane every compared behaviour arrives on"""
    distance: float
    """px before the lane's end where the state is read"""
    behaviors: tuple[str, ...]
    """the training behaviours compared (those that decide here, from this lane)"""
    branches: tuple[str, ...]
    """their branches here, in the same order"""
    n: int
    """states classified (all behaviours together)"""
    accuracy_logistic: float
    accuracy_knn: float
    chance: float
    """1 / number of behaviours compared"""

    def interval(self, classifier: str = "logistic") -> Interval:
        """Wilson 95% interval of a classifier's cross-validated accuracy over the n states."""
        acc = {"logistic": self.accuracy_logistic, "knn": self.accuracy_knn}[classifier]
        return wilson(int(round(acc * self.n)), self.n)

    @property
    def at_chance(self) -> bool:
        """Chance lies inside both classifiers' intervals."""
        return all(iv.low <= self.chance <= iv.high for iv in (self.interval("logistic"), self.interval("knn")))


def arriving_behaviors(decision: Decision, training: Sequence[Behavior]) -> list[tuple[Behavior, Decision]]:
    """The training behaviours that decide at `decision`'s node arriving on its lane, each
    with its own decision there (none, one or several; the branches may all be one)."""
    return [(b, d) for b in training for d in b.decisions if d.at == decision.at and d.lane_in == decision.lane_in]


def diverging_behaviors(decision: Decision, training: Sequence[Behavior]) -> list[tuple[Behavior, Decision]]:
    """`arriving_behaviors`; NoDivergenceError unless they take two branches or more."""
    found = arriving_behaviors(decision, training)
    if len({d.branch for _, d in found}) < 2:
        raise NoDivergenceError(
            f"at {decision.at!r} from {decision.lane_in!r} the training behaviours take "
            f"{sorted({d.branch for _, d in found}) or 'no'} branch(es): nothing to tell apart"
        )
    return found


def decision_ambiguity(
    test_behavior: Behavior | str,
    training: Sequence[Behavior | str],
    n: int = 100,
    seed: int = 0,
    distance: float = DECISION_DISTANCE,
) -> list[DecisionAmbiguity]:
    """The check at every decision point of `test_behavior`, in route order, from `n`
    expert demonstrations (seed `seed`) of each compared training behaviour."""
    test = get_behavior(test_behavior)
    train = [get_behavior(b) for b in training]
    demos: dict[str, list] = {}
    out = []
    for dec in test.decisions:
        found = diverging_behaviors(dec, train)
        for b, _ in found:
            if b.id not in demos:
                demos[b.id] = demonstrate(b, n, seed)
        r = approach_overlap({b.id: demos[b.id] for b, _ in found}, dec.lane_in, distance, seed=seed)
        out.append(
            DecisionAmbiguity(
                behavior=test.id,
                at=dec.at,
                branch=dec.branch,
                lane=dec.lane_in,
                distance=float(distance),
                behaviors=tuple(b.id for b, _ in found),
                branches=tuple(d.branch for _, d in found),
                n=int(sum(r["n"])),
                accuracy_logistic=r["accuracy_logistic"],
                accuracy_knn=r["accuracy_knn"],
                chance=r["chance"],
            )
        )
    return out

"""# Rollouts of trained runs for Figs. 15–17: seed 0 driving from test starts, beside the expert

`rollout_plan(preset, records)` lists what the three figures drive (`RolloutJob`s: one run,
some behaviours); each job is independent of the others, so `lcil reproduce` runs them in
its worker pool, longest first (`RolloutJob.cost`), and `rollout_job` is the one job.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcil.experiments.runner import RunRecord
from lcil.policy import Policy
from lcil.presets import Preset
from lcil.registry import ALGORITHM_IDS
from lcil.sim.rollout import default_max_steps, rollout
from lcil.train.data import Dataset
from lcil.train.rundir import RunDir
from lcil.world.behaviors import Behavior, collection_behaviors, get_behavior
from lcil.world.expert import Expert

AMBIGUOUS = "ambiguous/second_left"
AMBIGUOUS_ROLLOUT_STEPS = 200
"""Steps of the partial ambiguous rollouts (Fig. 17): enough to cross the area (≈ 450 px)."""


def test_starts(dataset: Dataset, split: str = "test") -> list[tuple[np.ndarray, str, str]]:
    """(start state (4,), sentence, behaviour id) of every trajectory of a split.

    A split stores its trajectories one after another, each with its own sentence, so a
    trajectory starts wherever the sentence (or the behaviour) changes. For the ambiguous
    behaviour, whose split is cut to the ambiguous area, this is where the car enters it.
    """
    s = dataset.splits[split]
    sent = s.sentence.numpy()
    beh = s.behavior.numpy()
    first = np.flatnonzero(np.r_[True, (sent[1:] != sent[:-1]) | (beh[1:] != beh[:-1])])
    states = s.states.numpy()
    return [(states[i].copy(), dataset.sentences[sent[i]], dataset.behaviors[beh[i]]) for i in first]


@dataclass
class RolloutSet:
    """Rollouts of one policy on one behaviour from a few test starts, one instruction."""

    algo: str
    """Algorithm id."""
    behavior: str
    """Behaviour id driven."""
    sentence: str
    """Instruction given (CIL: the behaviour id)."""
    paths: list[np.ndarray]
    """Per car, (T, 4) states."""
    outcomes: list[str]
    """Per car outcome."""
    expert: list[np.ndarray]
    """The expert's paths from the same starts."""


def _rollout_policy(
    run_dir: Path, algo: str, behavior: Behavior, starts: np.ndarray, sentence: str, max_steps: int | None
) -> tuple[list[np.ndarray], list[str]]:
    policy = Policy.load(run_dir, seed=0)
    cue = behavior.id if algo == "cil" else sentence
    act_rows = policy.instructed([cue])  # the instruction is encoded once, not at every step

    def act(states: np.ndarray) -> np.ndarray:
        return act_rows(states, np.zeros(len(states), dtype=np.int64))

    r = rollout(act, starts, behavior.path(), max_steps=max_steps)
    return list(r.states), list(r.outcome)


def rollouts(rec: RunRecord, behaviors: Sequence[str], n_starts: int, max_steps: int | None = None) -> list[RolloutSet]:
    """Seed 0 of a run driving each of `behaviors` from its first `n_starts` test starts
    (T, or the composite T of a composite-ambiguous run), cued by the first start's test
    sentence."""
    dataset = RunDir(rec.dir).load_dataset()  # verified against the run's manifest
    starts = [s for split in ("test", "confusion_test") if split in dataset.splits for s in test_starts(dataset, split)]
    out = []
    for b in behaviors:
        mine = [s for s in starts if s[2] == b][:n_starts]
        if not mine:
            continue
        xs = np.stack([s[0] for s in mine])
        behavior = get_behavior(b)
        paths, outcomes = _rollout_policy(rec.dir, rec.spec.algo, behavior, xs, mine[0][1], max_steps)
        ex = rollout(Expert(behavior).act, xs, behavior.path(), max_steps=max_steps)
        cue = b if rec.spec.algo == "cil" else mine[0][1]
        out.append(RolloutSet(rec.spec.algo, b, cue, paths, outcomes, list(ex.states)))
    return out


@dataclass(frozen=True)
class RolloutJob:
    """The rollouts of one run for one figure: `figure` is "multi" (Fig. 15), "composite"
    (Fig. 16) or "ambiguous" (Fig. 17)."""

    figure: str
    rec: RunRecord
    behaviors: tuple[str, ...]
    max_steps: int | None = None

    @property
    def cost(self) -> float:
        """Steps at most, per car (a car driving each behaviour to its time limit)."""
        return float(sum(self.max_steps or default_max_steps(get_behavior(b).path()) for b in self.behaviors))


def rollout_plan(preset: Preset, records: Sequence[RunRecord]) -> list[RolloutJob]:
    """What Figs. 15–17 drive: L-CIL on the multi behaviours and on the composite ones (of
    composite-ambiguous where the preset shares the composite runs), and every algorithm
    of composite-ambiguous on the ambiguous behaviour, cut after `AMBIGUOUS_ROLLOUT_STEPS`."""
    by = {(r.spec.train_experiment, r.spec.algo): r for r in records}
    plan = []
    if ("multi-confusion", "lcil") in by:
        plan.append(
            RolloutJob("multi", by[("multi-confusion", "lcil")], tuple(b.id for b in collection_behaviors("multi")))
        )
    comp_exp = "composite-ambiguous" if preset.share_composite else "composite-confusion"
    if (comp_exp, "lcil") in by:
        plan.append(
            RolloutJob("composite", by[(comp_exp, "lcil")], tuple(b.id for b in collection_behaviors("composite")))
        )
    for algo in ALGORITHM_IDS:
        rec = by.get(("composite-ambiguous", algo))
        if rec is not None:
            plan.append(RolloutJob("ambiguous", rec, (AMBIGUOUS,), AMBIGUOUS_ROLLOUT_STEPS))
    return plan


def rollout_job(job: RolloutJob, n_starts: int) -> list[RolloutSet]:
    """The rollouts of one job (see `rollouts`)."""
    return rollouts(job.rec, job.behaviors, n_starts, max_steps=job.max_steps)

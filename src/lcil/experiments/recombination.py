"""Issue 15's recombination experiment: its ambiguity check and its closed-loop branch choice.

`ambiguity_check(experiment)` runs `lcil.world.ambiguity.decision_ambiguity` on each
test-only behaviour of the experiment against its training behaviours: per decision point,
how well a classifier tells the diverging training behaviours apart from the state just
before it (at chance: the split has no state loophole). `branch_choice(run_dir)` drives a
trained run's policy (every seed) on the test-only behaviours and returns, per sentence
split, success, following and, per decision point, the share of the cars that took the
instructed branch there (started just before it): BC reads no instruction, so whatever it
takes there it takes for every sentence.
`recombination_section` renders both for the report (`lcil.report.ambiguity`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lcil.evaluate.closed_loop import SENTENCE_KINDS, closed_loop, policy_conditioning
from lcil.metrics.intervals import Interval
from lcil.policy import Policy
from lcil.registry import get_experiment
from lcil.report.ambiguity import ambiguity_markdown, branch_choice_markdown
from lcil.train.data import experiment_behaviors
from lcil.world.ambiguity import DecisionAmbiguity, decision_ambiguity
from lcil.world.behaviors import get_behavior
from lcil.world.expert import demonstrate
from lcil.world.overlap import approach_states

RECOMBINATION = "recombination"


def ambiguity_check(experiment: str = RECOMBINATION, n: int = 100, seed: int = 0) -> list[DecisionAmbiguity]:
    """The classifier check at every decision point of every test-only behaviour of `experiment`."""
    train_ids, test_ids = experiment_behaviors(get_experiment(experiment).id)
    return [c for b in test_ids for c in decision_ambiguity(b, train_ids, n=n, seed=seed)]


#: px before a decision's junction box where its branch-choice episodes start.
APPROACH_START = 250.0


@dataclass(frozen=True)
class BranchChoice:
    """A run's closed loop on one test-only behaviour with one kind of sentence."""

    behavior: str
    split: str
    """"test" (seen words) or "new_word"; "test" for a policy that reads no sentence"""
    success: Interval
    following: Interval
    """whole-route episodes from the thesis's start distribution"""
    decisions: tuple[tuple[str, str, Interval], ...]
    """(node, instructed branch, share of the cars that took a branch there that took that
    one), from episodes started `APPROACH_START` px before the node on the expert's states"""
    per_seed: tuple[tuple[Interval, ...], ...] = ()
    """the same share per seed, one tuple per decision (BC commits each seed to a branch)"""


def branch_choice(run_dir: str | Path, n_episodes: int = 50, seed: int = 0,
                  max_steps: int | None = None) -> list[BranchChoice]:
    """Closed-loop success and following of a run (every seed, Wilson intervals over the
    pooled episodes) on its experiment's test-only behaviours, and its branch choice at each
    decision point. The branch choice is driven from the test behaviour's own expert states
    `APPROACH_START` px before the decision (`n_episodes` demonstrations, seed `seed`), so
    that a policy that leaves the road earlier on the route is still asked at every decision."""
    policy = Policy.load_all(run_dir)
    experiment = policy.config.get("experiment", RECOMBINATION)
    _, test_ids = experiment_behaviors(get_experiment(experiment).id)
    splits = SENTENCE_KINDS if policy_conditioning(policy) == "sentence" else ("test",)
    out = []
    for b in test_ids:
        demos = demonstrate(b, n_episodes, seed)
        approach = {d.at: approach_states(demos, d.lane_in, APPROACH_START) for d in get_behavior(b).decisions}
        for split in splits:
            res = closed_loop(policy, b, n_episodes, seed, split=split, max_steps=max_steps)
            choice, per_seed = [], []
            for d in get_behavior(b).decisions:
                at = closed_loop(policy, b, n_episodes, seed, split=split, starts=approach[d.at], max_steps=max_steps)
                choice.append((d.at, d.branch, at.branch_choice(d.at)))
                per_seed.append(tuple(at.branch_choice(d.at, r) for r in range(len(at.seeds))))
            out.append(BranchChoice(b, split, res.interval_episodes("success"), res.interval_episodes("following"),
                                    tuple(choice), tuple(per_seed)))
    return out


def recombination_section(checks: Sequence[DecisionAmbiguity],
                          runs: Sequence[tuple[str, Sequence[BranchChoice]]] = ()) -> str:
    """The report's section: the ambiguity check, then each (label, run)'s branch choice."""
    body = ambiguity_markdown(checks)
    if runs:
        body += "\n\n" + branch_choice_markdown(runs)
    return body

"""The recombination and transfer splits: the ambiguity check, each run's closed loop and the table.

`ambiguity_check(experiment)` runs `lcil.world.ambiguity.decision_ambiguity` on each
test-only behaviour of the experiment against its training behaviours: per decision point,
how well a classifier tells the diverging training behaviours apart from the state just
before it (at chance: the split has no state loophole). `branch_choice(run_dir)` drives a
trained run's policy (every seed) on the test-only behaviours and returns, per sentence
split, success and following on the whole route, per decision point the share of the cars
that took the instructed branch there (started just before it), and the instruction swap
(`lcil.evaluate.swap`): the same starts told, in turn, to take each branch there. BC
reads no instruction, so whatever it takes there it takes for every sentence, and the
swap scores it at exactly 50%. `recombination_row(run_dir)` adds the run's offline test
MSE: a row of the experiment's table (`lcil.report.recombination`).
`recombination_section` renders all of it for the report and `lcil recombination`.

The transfer experiment is measured the same way (`branch_choice` and
`recombination_row` read the run's experiment): its test behaviour turns right at a
junction that the training behaviours only go straight through, with the training right
turn's sentences. `new_branches` says where its branch is new; `transfer_section` renders
that and the runs' table for the report and `lcil transfer`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lcil.evaluate.closed_loop import SENTENCE_KINDS, closed_loop, policy_conditioning
from lcil.evaluate.rates import Rate, matrix_rate
from lcil.evaluate.swap import InstructionSwap, instruction_swap
from lcil.experiments.results import metric_curves
from lcil.metrics.intervals import Interval
from lcil.policy import Policy
from lcil.registry import get_algorithm, get_experiment
from lcil.report.ambiguity import ambiguity_markdown, branch_choice_markdown
from lcil.report.recombination import SPLITS, RecombinationRow, recombination_table, swap_markdown
from lcil.train.data import experiment_behaviors
from lcil.train.rundir import RunDir
from lcil.world.ambiguity import DecisionAmbiguity, arriving_behaviors, decision_ambiguity
from lcil.world.behaviors import Decision, get_behavior
from lcil.world.expert import demonstrate
from lcil.world.overlap import approach_states

RECOMBINATION = "recombination"
TRANSFER = "transfer"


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
    success_rate: Rate | None = None
    following_rate: Rate | None = None
    """success and following with both intervals (per seed t, pooled Wilson)"""
    swap: InstructionSwap | None = None
    """the instruction swap from the same approach starts"""


def branch_choice(
    run_dir: str | Path,
    n_episodes: int = 50,
    seed: int = 0,
    max_steps: int | None = None,
    policy: Any = None,
    behaviors: Sequence[str] | None = None,
) -> list[BranchChoice]:
    """Closed-loop success and following of a run (every seed, Wilson intervals over the
    pooled episodes) on its experiment's test-only behaviours, its branch choice at each
    decision point and the instruction swap there. The branch choice and the swap are
    driven from the test behaviour's own expert states `APPROACH_START` px before the
    decision (`n_episodes` demonstrations, seed `seed`), so that a policy that leaves the
    road earlier on the route is still asked at every decision. `policy` drives instead of
    the run folder's (which still names the experiment); `behaviors` are driven instead of
    the test-only ones (the transfer split's control: `told_behaviors`)."""
    policy = Policy.load_all(run_dir) if policy is None else policy
    config = getattr(policy, "config", None)  # a hand-written policy (or the expert) has no run config
    experiment = config.get("experiment", RECOMBINATION) if isinstance(config, dict) else RECOMBINATION
    train_ids, test_ids = experiment_behaviors(get_experiment(experiment).id)
    splits = SENTENCE_KINDS if policy_conditioning(policy) == "sentence" else ("test",)
    out = []
    for b in test_ids if behaviors is None else behaviors:
        demos = demonstrate(b, n_episodes, seed)
        approach = {d.at: approach_states(demos, d.lane_in, APPROACH_START) for d in get_behavior(b).decisions}
        for split in splits:
            res = closed_loop(policy, b, n_episodes, seed, split=split, max_steps=max_steps)
            choice, per_seed, driven = [], [], {}
            for d in get_behavior(b).decisions:
                at = closed_loop(policy, b, n_episodes, seed, split=split, starts=approach[d.at], max_steps=max_steps)
                driven[d.at] = at
                choice.append((d.at, d.branch, at.branch_choice(d.at)))
                per_seed.append(tuple(at.branch_choice(d.at, r) for r in range(len(at.seeds))))
            swap = instruction_swap(policy, b, train_ids, approach, split, max_steps, driven=driven)
            out.append(
                BranchChoice(
                    b,
                    split,
                    res.interval_episodes("success"),
                    res.interval_episodes("following"),
                    tuple(choice),
                    tuple(per_seed),
                    matrix_rate(res.success),
                    matrix_rate(res.following),
                    swap,
                )
            )
    return out


def run_label(config: dict, dagger_round: int | None = None) -> tuple[str, bool]:
    """(row label, beside): the algorithm's label, with its levers where it has any (inputs
    other than the raw state, DART noise) and, for DAgger round k of a run, "+ DAgger k";
    beside the marking for a learner beyond the thesis or one with levers."""
    a = get_algorithm(config["algo"])
    obs = str(config.get("observation", "state"))
    dart = float(config.get("dart_noise") or 0.0)
    levers = ([] if obs == "state" else [obs]) + ([f"DART {dart:g}"] if dart > 0 else [])
    label = (
        a.label + (f" ({', '.join(levers)})" if levers else "") + (f" + DAgger {dagger_round}" if dagger_round else "")
    )
    return label, (not a.thesis) or bool(levers) or bool(dagger_round)


def dagger_round_of(run_dir: str | Path) -> int | None:
    """k where `run_dir` is DAgger round k of the run above it (`RunDir.dagger_round`); None
    for a run of its own."""
    path = Path(run_dir).resolve()
    rounds = RunDir(path.parent).dagger_rounds()
    return next((k for k, r in enumerate(rounds, 1) if r.path.resolve() == path), None)


def offline_mse(run_dir: str | Path) -> dict[str, np.ndarray]:
    """split → (S,) test MSE on the recombined behaviour at the run's last logged epoch."""
    out = {}
    for split in SPLITS:
        try:
            out[split] = metric_curves(Path(run_dir), f"{split}_mse")[:, -1]
        except KeyError:
            continue
    return out


def told_behaviors(experiment: str) -> list[str]:
    """The training behaviours a test-only behaviour of `experiment` is told as
    (`Behavior.instructed_as`: the transfer split's right turn at its training junction)."""
    _, test_ids = experiment_behaviors(get_experiment(experiment).id)
    return list(dict.fromkeys(t for t in (get_behavior(b).instructed_as for b in test_ids) if t))


def recombination_row(
    run_dir: str | Path, n_episodes: int = 50, seed: int = 0, max_steps: int | None = None, label: str | None = None
) -> RecombinationRow:
    """A run's row of the experiment's table: its offline MSE and `branch_choice`, and the
    same closed loop on `told_behaviors` (the control: the manoeuvre where it was trained)."""
    config = json.loads((Path(run_dir) / "config.json").read_text())
    own, beside = run_label(config, dagger_round_of(run_dir))
    told = told_behaviors(config.get("experiment", RECOMBINATION))
    control = branch_choice(run_dir, n_episodes, seed, max_steps, behaviors=told) if told else ()
    return RecombinationRow(
        label or own,
        config["algo"],
        offline_mse(run_dir),
        branch_choice(run_dir, n_episodes, seed, max_steps),
        beside,
        tuple(control),
    )


def unique_labels(rows: Sequence[RecombinationRow]) -> list[RecombinationRow]:
    """The rows, a label that repeats numbered ("L-CIL", "L-CIL #2", ...)."""
    seen: dict[str, int] = {}
    out = []
    for r in rows:
        seen[r.label] = seen.get(r.label, 0) + 1
        out.append(r if seen[r.label] == 1 else dataclasses.replace(r, label=f"{r.label} #{seen[r.label]}"))
    return out


def runs_markdown(rows: Sequence[RecombinationRow], experiment: str = RECOMBINATION) -> str:
    """The experiment's table, each run's branch choice and the instruction swap per decision point."""
    rows = unique_labels(rows)
    return "\n\n".join(
        (
            recombination_table(rows, experiment),
            branch_choice_markdown([(r.label, [*r.choices, *r.control]) for r in rows]),
            swap_markdown(rows),
        )
    )


def recombination_section(checks: Sequence[DecisionAmbiguity], rows: Sequence[RecombinationRow] = ()) -> str:
    """The report's section: the ambiguity check, then (with runs) `runs_markdown`."""
    body = ambiguity_markdown(checks)
    return body + ("\n\n" + runs_markdown(rows) if rows else "")


def new_branches(experiment: str = TRANSFER) -> list[tuple[str, Decision, tuple[str, ...]]]:
    """Per decision point of each test-only behaviour of `experiment`: (its id, the decision,
    the branches the training behaviours arriving on the same lane take there). In the
    transfer split the test behaviour's branch is none of them: it is trained elsewhere."""
    train_ids, test_ids = experiment_behaviors(get_experiment(experiment).id)
    training = [get_behavior(b) for b in train_ids]
    return [
        (b, d, tuple(sorted({t.branch for _, t in arriving_behaviors(d, training)})))
        for b in test_ids
        for d in get_behavior(b).decisions
    ]


def new_branches_markdown(experiment: str = TRANSFER) -> str:
    """Where the test behaviour's branch is new (`new_branches`): the table that opens the
    transfer experiment's section."""
    train_ids, _ = experiment_behaviors(get_experiment(experiment).id)
    lines = [
        "Where the test behaviour's branch is new: at each of its decision points, the branches the training "
        "behaviours arriving on the same lane take there, and the training behaviours that take its branch "
        "elsewhere.",
        "",
        "| test behaviour | decision point | from lane | its branch | trained there | trained elsewhere |",
        "|---|---|---|---|---|---|",
    ]
    for b, d, there in new_branches(experiment):
        elsewhere = [
            f"{t} (at {e.at})"
            for t in train_ids
            for e in get_behavior(t).decisions
            if e.branch == d.branch and (e.at, e.lane_in) != (d.at, d.lane_in)
        ]
        lines.append(
            f"| {b} | {d.at} | {d.lane_in} | {d.branch} | {', '.join(there) or 'nothing'} | "
            f"{', '.join(elsewhere) or 'nowhere'} |"
        )
    return "\n".join(lines)


def transfer_section(rows: Sequence[RecombinationRow] = ()) -> str:
    """The transfer experiment's section: where its test behaviour's branch was trained, then
    (with runs) `runs_markdown`."""
    return new_branches_markdown(TRANSFER) + ("\n\n" + runs_markdown(rows, TRANSFER) if rows else "")

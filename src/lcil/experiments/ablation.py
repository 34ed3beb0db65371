"""# The ablation part of `lcil reproduce`: each lever of a preset on and off

A preset that declares an ablation (`lcil.presets.Preset.ablation`, `Preset.ablation_runs`)
has runs of its own beside the grid (`lcil.experiments.grid.ablation_grid`), trained by
`run_grid` with it: ordinary run folders (cached, resumed, verified), a lever set that changes
nothing sharing the grid run's folder. Here they are evaluated closed-loop
(`lcil.evaluate.suite.evaluate_run`, the closed-loop section's episodes, starts and step limit)
— a folder the closed-loop section already evaluates is not driven twice — and rendered by
`lcil.report.ablation` into the report's "Ablation" section, with `ablation.json` (per-seed
rates, `lcil.report.closed_loop.summary_json`) beside it. The evaluations are jobs of the
closed-loop stage (`lcil.experiments.stages`: the worker pool or Ray tasks). A preset without an
ablation gets no runs, no jobs and no section.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from lcil.evaluate.suite import RunEval, RunRef, evaluate_run
from lcil.experiments.closed_loop import evaluation_cost
from lcil.experiments.parallel import Job
from lcil.experiments.runner import RunRecord
from lcil.experiments.stages import Evaluation
from lcil.files import atomic_write_text
from lcil.presets import Preset
from lcil.report.ablation import ablation_section
from lcil.report.closed_loop import summary_json

HEADING = "Ablation: each lever on and off"
"""The report section's heading."""


def grid_records(records: Sequence[RunRecord]) -> list[RunRecord]:
    """The records of the grid itself (Table 8.1, the figures, the closed-loop section)."""
    return [r for r in records if r.spec.levers is None]


def ablation_records(records: Sequence[RunRecord]) -> list[RunRecord]:
    """The records of the preset's ablation runs, in `ablation_grid`'s order."""
    return [r for r in records if r.spec.levers is not None]


def unique_runs(records: Sequence[RunRecord]) -> list[RunRecord]:
    """One record per run folder (an ablation run that is a grid run appears once)."""
    first: dict[Path, RunRecord] = {}
    for r in records:
        first.setdefault(r.dir, r)
    return list(first.values())


def _ref(rec: RunRecord) -> RunRef:
    return RunRef(rec.spec.algo, rec.spec.train_experiment, rec.dir)


@dataclass
class AblationPlan:
    """The ablation section's evaluations (see `plan`)."""

    records: list[RunRecord]
    """every ablation run"""
    todo: list[RunRecord]
    """those (one per folder) that no other evaluation of the report drives"""
    n_episodes: int
    seed: int
    max_steps: int | None

    def jobs(self) -> list[Job]:
        """The evaluations of `todo`, as jobs of a stage (`lcil.experiments.stages.run_stage`)."""
        return [
            Job(
                evaluate_run,
                (_ref(r), self.n_episodes, self.seed),
                {"max_steps": self.max_steps},
                evaluation_cost(r.spec.algo, r.spec.seeds),
                f"closed loop (ablation, {r.spec.levers}): {_ref(r).label} ({r.spec.train_experiment})",
                Evaluation(_ref(r), self.n_episodes, self.seed, self.max_steps),
            )
            for r in self.todo
        ]

    def by_dir(self, results: Sequence[RunEval], evaluated: Sequence[RunEval] = ()) -> dict[Path, RunEval]:
        """Run folder → evaluation, of the results of `jobs()` (in their order) and of the
        report's other evaluations (`evaluated`: their ordinary runs, not DAgger rounds)."""
        out = {ev.ref.dir: ev for ev in evaluated if ev.ref.dir is not None and not ev.ref.dagger_round}
        out.update({r.dir: ev for r, ev in zip(self.todo, results)})
        return out


def plan(preset: Preset, records: Sequence[RunRecord], evaluated: Collection[Path] = (), seed: int = 0) -> AblationPlan:
    """The evaluations of the ablation runs among `records` (`run_grid`'s) that are not among
    the folders of `evaluated` (those the closed-loop section drives), with that section's
    episodes per behaviour and step limit."""
    abl = ablation_records(records)
    done = set(evaluated)
    todo = [r for r in unique_runs(abl) if r.dir not in done]
    return AblationPlan(abl, todo, preset.closed_loop_episodes, seed, preset.closed_loop_max_steps)


def write_section(out_dir: Path, preset: Preset, p: AblationPlan, evals: Mapping[Path, RunEval]) -> str:
    """`ablation.json` (lever set → per-seed rates of its runs) and the section's Markdown."""
    runs = [(r.spec.levers or "", evals[r.dir]) for r in p.records]  # an ablation run has its lever set
    per_set: dict[str, list[RunEval]] = {}
    for levers, ev in runs:
        per_set.setdefault(levers, []).append(ev)
    data = {levers: summary_json(evs) for levers, evs in per_set.items()}
    atomic_write_text(Path(out_dir) / "ablation.json", json.dumps(data, indent=1) + "\n")
    return ablation_section(runs, preset.ablation, p.n_episodes, p.seed)

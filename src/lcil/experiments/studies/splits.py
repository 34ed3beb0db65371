"""# An evaluation split's study: a table row per run of its experiment and per last DAgger round

`SplitStudy` is what a split beyond the thesis's experiments reports (the recombination and
transfer studies are two): for every grid run trained on its experiment, and that run's last
trained DAgger round where the closed loop gave it rounds, the row of
`lcil.experiments.recombination.recombination_row` (offline MSE, closed-loop success and
following on the test-only behaviours, branch choice, the instruction swap) — a job of the
worker pool each — and a section under its heading: `preamble`, then the table, each run's
branch choice and the swap. A new split's study subclasses it with its experiment and
heading; it applies where the preset trains the experiment (`Preset.extra_experiments`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from lcil.dagger import dagger_runs
from lcil.experiments.closed_loop import evaluation_cost
from lcil.experiments.parallel import Job
from lcil.experiments.recombination import recombination_row, runs_markdown
from lcil.experiments.runner import RunRecord
from lcil.experiments.studies import dagger
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.report.recombination import RecombinationRow


def with_last_dagger_round(rec: RunRecord) -> list[Path]:
    """A run's folder and, where the closed loop gave it DAgger rounds, its last trained
    round's: the run's rows of a split's table."""
    rounds = dagger_runs(rec.dir)  # the run itself, then each trained round
    return [Path(rec.dir), *rounds[1:][-1:]]


class SplitStudy(Study):
    """The table of a split's runs (see the module docstring)."""

    experiment: ClassVar[str] = ""
    """The experiment id whose runs it reads (`lcil.registry.EXPERIMENTS`)."""
    heading: ClassVar[str] = ""
    after = (dagger.NAME,)

    def preamble(self) -> str:
        """What its section says before the runs' table ("": nothing)."""
        return ""

    def title(self, r: Reproduction) -> str:
        return f"{self.experiment} table"

    def jobs(self, r: Reproduction) -> list[Job]:
        p = r.preset
        return [
            Job(
                recombination_row,
                (d, p.closed_loop_episodes),
                {"max_steps": p.closed_loop_max_steps},
                evaluation_cost(rec.spec.algo, rec.spec.seeds),
                f"{self.experiment} table: {d.parent.name}/{d.name}",
            )
            for rec in r.records
            if rec.spec.train_experiment == self.experiment
            for d in with_last_dagger_round(rec)
        ]

    def collect(self, r: Reproduction, results: list[Any]) -> list[RecombinationRow]:
        return list(results)

    def render(self, r: Reproduction) -> list[Section]:
        rows: list[RecombinationRow] = r.results[self.name]
        if not rows:
            return []
        body = "\n\n".join(b for b in (self.preamble(), runs_markdown(rows, self.experiment)) if b)
        return [Section(self.heading, body)]

"""# The closed loop: every run of the grid driven, judged by the verifier, closed_loop.json

The evaluation of every grid run and of the expert of every training experiment
(`lcil.experiments.closed_loop.ClosedLoopPlan.evaluation_jobs`), with the preset's episodes
per behaviour and seed and its step limit; the DAgger study's last rounds join them as rows.
Renders the "Closed-loop evaluation" section with its figures (`lcil.report.closed_loop`)
and writes `closed_loop.json`.
"""

from __future__ import annotations

from typing import Any

from lcil.evaluate.suite import RunEval
from lcil.experiments import closed_loop
from lcil.experiments.parallel import Job
from lcil.experiments.studies import dagger
from lcil.experiments.studies.base import Reproduction, Section, Study

NAME = "closed_loop"
HEADING = "Closed-loop evaluation"


def evaluations(r: Reproduction) -> list[RunEval]:
    """Every evaluation of the section, in its order: the expert's and the runs', then each
    DAgger run's last round."""
    runs: list[RunEval] = r.results[NAME]
    return runs + [ev for _, ev in dagger.last_rounds(r)]


class ClosedLoop(Study):
    name = NAME

    def __init__(self) -> None:
        self._plan: closed_loop.ClosedLoopPlan | None = None

    def title(self, r: Reproduction) -> str:
        return f"closed loop, {r.preset.closed_loop_episodes} episodes per behaviour and seed"

    def _planned(self, r: Reproduction) -> closed_loop.ClosedLoopPlan:
        if self._plan is None:
            self._plan = closed_loop.plan(r.preset, r.records)
        return self._plan

    def jobs(self, r: Reproduction) -> list[Job]:
        return self._planned(r).evaluation_jobs()

    def collect(self, r: Reproduction, results: list[Any]) -> list[RunEval]:
        return list(results)

    def render(self, r: Reproduction) -> list[Section]:
        p = self._planned(r)
        md, figures = closed_loop.write_section(r.out, evaluations(r), p.n_episodes, p.seed)
        return [Section(HEADING, md, figures)]


STUDY = ClosedLoop

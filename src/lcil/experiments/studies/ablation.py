"""# The ablation: each lever of a preset on and off

A preset with an ablation (`Preset.ablation`) trains its lever sets' runs with the grid; here
those that the closed loop does not already drive are evaluated with its episodes and step
limit (`lcil.experiments.ablation`), and the "Ablation" section and `ablation.json` are
written. Presets without one get no jobs and no section.
"""

from __future__ import annotations

from lcil.experiments import ablation
from lcil.experiments.parallel import Job
from lcil.experiments.studies import closed_loop as closed_loop_study
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.presets import Preset

NAME = "ablation"


class Ablation(Study):
    name = NAME

    def __init__(self) -> None:
        self._plan: ablation.AblationPlan | None = None

    def applies(self, preset: Preset) -> bool:
        return bool(preset.ablation)

    def _planned(self, r: Reproduction) -> ablation.AblationPlan:
        if self._plan is None:  # the closed loop drives every grid run's folder
            self._plan = ablation.plan(r.preset, r.trained, evaluated=[rec.dir for rec in r.records])
        return self._plan

    def jobs(self, r: Reproduction) -> list[Job]:
        return self._planned(r).jobs()

    def render(self, r: Reproduction) -> list[Section]:
        p = self._planned(r)
        if not p.records:
            return []
        evals = p.by_dir(r.results[NAME], closed_loop_study.evaluations(r))
        return [Section(ablation.HEADING, ablation.write_section(r.out, r.preset, p, evals))]


STUDY = Ablation

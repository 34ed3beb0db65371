"""# The paraphrases: the language learners' Multi runs on the shipped paraphrases

After the closed loop and the DAgger rounds (it drives each learner's run as the closed-loop
section ends with it: its last round where it has rounds), once per unknown-word policy
(`lcil.experiments.paraphrases`). Writes `paraphrases.json` and renders a subsection of the
closed-loop section (`lcil.report.paraphrases`).
"""

from __future__ import annotations

from lcil.experiments import closed_loop
from lcil.experiments.parallel import Job
from lcil.experiments.studies import closed_loop as closed_loop_study
from lcil.experiments.studies import dagger
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.presets import Preset

NAME = "paraphrases"


class Paraphrases(Study):
    name = NAME
    after = (closed_loop_study.NAME, dagger.NAME)

    def __init__(self) -> None:
        self._plan: closed_loop.ParaphrasePlan | None = None

    def applies(self, preset: Preset) -> bool:
        return preset.paraphrase_episodes > 0

    def title(self, r: Reproduction) -> str:
        return self._plan.title if self._plan is not None else NAME

    def jobs(self, r: Reproduction) -> list[Job]:
        self._plan = closed_loop.paraphrase_plan_of(r.preset, closed_loop_study.evaluations(r))
        return self._plan.jobs if self._plan is not None else []

    def render(self, r: Reproduction) -> list[Section]:
        if self._plan is None:
            return []
        return [Section(closed_loop_study.HEADING, self._plan.write(r.out, r.results[NAME]))]


STUDY = Paraphrases

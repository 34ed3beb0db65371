"""# Learning curves the thesis does not draw: Fig. 18 and the in-training probe

Fig. 18: the preset's learners beyond the thesis against EL-CIL and L-CIL, test MSE per
epoch in every column of Table 8.1 (`lcil.report.thesis_figures.beyond_thesis_figure`); and
per training experiment whose runs logged the closed-loop probe, the test MSE beside it
(`lcil.report.figures.figure_probe`). Drawn from the runs' metrics, no jobs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lcil.experiments.runner import RunRecord
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.report.figures import figure_probe
from lcil.report.thesis_figures import beyond_thesis_figure
from lcil.train import read_metrics

NAME = "curves_beyond_thesis"


def probe_figures(out: Path, records: Sequence[RunRecord]) -> list[tuple[str, str]]:
    """Per training experiment whose runs logged the closed-loop probe: MSE beside it."""
    made = []
    by_exp: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for rec in records:
        rows = read_metrics(rec.dir)
        if any("probe_success" in r for r in rows):
            by_exp.setdefault(rec.spec.train_experiment, {})[rec.spec.algo] = rows
    for exp, runs in by_exp.items():
        name = f"probe_{exp}.png"
        figure_probe(out / name, runs, suptitle=f"{exp}: test MSE and the in-training closed-loop probe")
        made.append(
            (
                name,
                f"{exp}: test MSE per epoch beside the closed-loop probe's success and following "
                "(per seed, 95% t-bands; test sentences)",
            )
        )
    return made


class CurvesBeyondThesis(Study):
    name = NAME

    def render(self, r: Reproduction) -> list[Section]:
        figures = beyond_thesis_figure(r.out, r.offline.curves, r.preset.beyond_thesis)
        return [Section(None, "", figures + probe_figures(r.out, r.records))]


STUDY = CurvesBeyondThesis

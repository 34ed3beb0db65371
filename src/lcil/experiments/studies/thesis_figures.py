"""# The thesis's figures: Figs. 6–17 and the sentence embeddings of chapter 8's finding

Jobs of the worker pool, each drawing from different runs: Fig. 6 (the map with expert
routes), Figs. 7–11 (learning curves), Fig. 12 (BLEU), the t-SNE of every language run of
the thesis's learners (`embed_run`) and the seed-0 rollouts of Figs. 15–17
(`rollout_plan`); Figs. 13–17 are drawn here from the last two. The embeddings also give
chapter 8's finding on ambiguous sentences (`embeddings`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lcil.experiments.parallel import Job
from lcil.experiments.results import EmbeddingResults, embed_run, embedding_runs, gather_embeddings
from lcil.experiments.rollouts import AMBIGUOUS, RolloutJob, RolloutSet, rollout_job, rollout_plan
from lcil.experiments.runner import RunRecord
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.presets import Preset
from lcil.registry import ALGORITHMS
from lcil.report.thesis_figures import bleu_figure, learning_curve_figures, rollout_figures, tsne_figures
from lcil.sim.mapfile import load_map
from lcil.viz.map import plot_routes
from lcil.world.behaviors import THESIS_COLLECTIONS, collection_behaviors
from lcil.world.expert import demonstrate

NAME = "thesis_figures"

# Rough costs of the jobs, in the closed loop's units (`closed_loop.evaluation_cost`: one
# unit ≈ 2 s of an evaluation of the quick preset); they only order the jobs, longest first,
# and weigh the progress's time left.
TSNE_COST = 2.0
"""One run's embeddings and exact t-SNE (a few hundred sentences)."""
ROLLOUT_STEP_COST = 1e-3
"""One step of `RolloutJob.cost` (the policy and the expert, a few cars)."""
MAP_COST = 2.0
"""Fig. 6: the demonstrations it draws and the map."""
CURVES_COST = 1.0
"""Figs. 7–11 (Fig. 12 counts a fifth of it)."""
ZOOM_MARGIN = 250.0
"""Pixels shown around the ambiguous area in Fig. 17."""


def map_figure(out: Path, per_behavior: int = 5, seed: int = 0) -> tuple[str, str]:
    """Fig. 6: `per_behavior` expert demonstrations of each of the thesis's behaviours on the map."""
    trajs = {b.id: demonstrate(b, per_behavior, seed=seed) for c in THESIS_COLLECTIONS for b in collection_behaviors(c)}
    name = "fig06_map.png"
    plot_routes(trajs, out / name, title=f"Expert demonstrations ({per_behavior} per behaviour, seed {seed})")
    return name, "Fig. 6: the map with expert routes of the nine behaviours"


def thesis_runs(records: Sequence[RunRecord]) -> list[RunRecord]:
    """The runs of the thesis's learners: Figs. 13–14 and chapter 8's embedding finding are theirs."""
    return [r for r in records if ALGORITHMS[r.spec.algo].thesis]


def figure_jobs(preset: Preset, records: Sequence[RunRecord]) -> list[Job]:
    """The t-SNE of every language run (`embed_run`) and the rollouts of Figs. 15–17
    (`rollout_plan`), as jobs of a worker pool, in that order."""
    return [
        Job(embed_run, (rec, AMBIGUOUS), {}, TSNE_COST, f"t-SNE of {rec.dir.name}")
        for rec in embedding_runs(thesis_runs(records))
    ] + [
        Job(
            rollout_job,
            (job, preset.rollout_starts),
            {},
            job.cost * ROLLOUT_STEP_COST,
            f"{job.figure} rollouts of {job.rec.dir.name}",
        )
        for job in rollout_plan(preset, records)
    ]


@dataclass
class FigureData:
    """What the figure jobs gave: the figures they drew, the embeddings, the rollouts."""

    drawn: list[tuple[str, str]]
    """(file, caption) of Figs. 6–12, in order"""
    embeddings: EmbeddingResults
    rolled: dict[str, list[RolloutSet]]
    """figure ("multi", "composite", "ambiguous") → its rollout sets, in the plan's order"""


def figure_data(jobs: Sequence[Job], results: Sequence[Any]) -> FigureData:
    """The `FigureData` of these jobs' results, each read by what its job computed."""
    drawn: list[tuple[str, str]] = []
    embedded: list[Any] = []
    rolled: dict[str, list[RolloutSet]] = {"multi": [], "composite": [], "ambiguous": []}
    for job, result in zip(jobs, results):
        if job.fn is embed_run:
            embedded.append(result)
        elif job.fn is rollout_job:
            plan: RolloutJob = job.args[0]
            rolled[plan.figure] += result
        elif job.fn is map_figure:
            drawn.append(result)
        else:  # a list of figures
            drawn += result
    return FigureData(drawn, gather_embeddings(embedded), rolled)


def embeddings(r: Reproduction) -> EmbeddingResults:
    """The sentence embeddings of the thesis's language runs (chapter 8's finding)."""
    data: FigureData = r.results[NAME]
    return data.embeddings


def _rollout_figures(out: Path, rolled: dict[str, list[RolloutSet]]) -> list[tuple[str, str]]:
    area = load_map().ambiguous_area
    zoom = None
    if area is not None:
        x0, y0, x1, y1 = area.rect
        zoom = (x0 - ZOOM_MARGIN, x1 + ZOOM_MARGIN, y0 - ZOOM_MARGIN, y1 + ZOOM_MARGIN)
    return rollout_figures(out, rolled["multi"], rolled["composite"], rolled["ambiguous"], zoom)


class ThesisFigures(Study):
    name = NAME

    def __init__(self) -> None:
        self._jobs: list[Job] = []

    def title(self, r: Reproduction) -> str:
        return "figures, t-SNE and rollouts"

    def jobs(self, r: Reproduction) -> list[Job]:
        offline = r.offline
        self._jobs = [
            Job(map_figure, (r.out,), {}, MAP_COST, "figure 6: map with expert routes"),
            Job(learning_curve_figures, (r.out, offline.curves), {}, CURVES_COST, "figures 7-11: learning curves"),
            Job(bleu_figure, (r.out, offline.bleu), {}, CURVES_COST / 5, "figure 12: BLEU"),
            *figure_jobs(r.preset, r.records),
        ]
        return self._jobs

    def collect(self, r: Reproduction, results: list[Any]) -> FigureData:
        return figure_data(self._jobs, results)

    def render(self, r: Reproduction) -> list[Section]:
        data: FigureData = r.results[NAME]
        figures = data.drawn + tsne_figures(r.out, data.embeddings.points, data.embeddings.labels)
        return [Section(None, "", figures + _rollout_figures(r.out, data.rolled))]


STUDY = ThesisFigures

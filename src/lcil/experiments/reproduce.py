"""# `lcil reproduce`: train the grid, read it, write report.md with its figures

`reproduce(preset, out)` trains every run of `grid(preset)` (resuming), reads Table 8.1's
numbers, the curves, BLEU, embeddings and rollouts from the runs, adds the closed-loop
section (with the preset's DAgger rounds and the paraphrases), checks chapter 8's findings
and writes `out/report.md` with Figures 6–18 beside it (`lcil.report`).

The preset's learners beyond the thesis (`Preset.beyond_thesis`, ST-CIL) get rows of
their own, marked †, that leave the thesis's rows, bold and asterisks as they are; the
findings are the thesis's learners'. One whose optional extra is missing is skipped with
a line in the report.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from lcil.device import default_jobs, describe_machine, torch_threads
from lcil.experiments.closed_loop import reproduce_section
from lcil.experiments.deviations import deviations
from lcil.experiments.grid import without_missing_extras
from lcil.experiments.results import read_embeddings, read_offline
from lcil.experiments.rollouts import rollouts
from lcil.experiments.runner import RunRecord, TrainFn, check_out_dir, print_line, run_grid
from lcil.files import FolderLock
from lcil.metrics.stats import mark_beside, mark_column
from lcil.presets import Preset, get_preset
from lcil.registry import ALGORITHM_IDS, ALGORITHMS, BEYOND_THESIS_IDS, COLUMNS
from lcil.report import findings as fd
from lcil.report.markdown import ReportData, write_report
from lcil.report.thesis_figures import (
    beyond_thesis_figure,
    bleu_figure,
    learning_curve_figures,
    rollout_figures,
    tsne_figures,
)
from lcil.sim.mapfile import load_map
from lcil.train import read_metrics
from lcil.viz.map import plot_routes
from lcil.world.behaviors import BEHAVIORS, collection_behaviors
from lcil.world.expert import demonstrate

AMBIGUOUS = "ambiguous/second_left"
AMBIGUOUS_ROLLOUT_STEPS = 200
"""Steps of the partial ambiguous rollouts (Fig. 17): enough to cross the area (≈ 450 px)."""
ZOOM_MARGIN = 250.0
"""Pixels shown around the ambiguous area in Fig. 17."""


def _notes(preset: Preset, skipped: Sequence[str] = ()) -> list[str]:
    notes = [
        "Table 8.1's numbers are the test action MSE (clipped policy output against the expert) at the "
        "column's last epoch; Multi and Comp are read at the composite-confusion epoch count, Amb at "
        "composite-ambiguous's.",
        "Amb and Amb LG are measured only where the map marks the ambiguous area (the Swietokrzyska × "
        "Marszalkowska intersection), on all of the ambiguous behaviour's trajectories (§7.2.3).",
        "BC and CIL do not read sentences; the thesis leaves their new-word cells empty and so do we, but the "
        "LG learning-curve panels draw CIL as the thesis does (its curve equals its seen-word one).",
        "BLEU sets (Fig. 12): the composite behaviours' training sentences, their test sentences, and the "
        "ambiguous behaviour's test sentences, all decoded free-running (no teacher forcing).",
        "Rollouts (Figs. 15–17) use seed 0 of each run, start from the first test trajectories' starts "
        "(the ambiguous ones from where they enter the ambiguous area) and give every car of a panel the "
        "first of those trajectories' test sentences; CIL is given the behaviour id.",
    ]
    beyond = [ALGORITHMS[a].label for a in BEYOND_THESIS_IDS]
    if preset.beyond_thesis:
        notes.append(f"Beyond the thesis: {', '.join(ALGORITHMS[a].label for a in preset.beyond_thesis)} trains beside "
                     "the thesis's learners on every experiment (same data, seeds and epochs; composite runs shared "
                     "like EL-CIL's), and is shown in rows of its own (Table 8.1's †, the closed-loop tables, the "
                     "paraphrases, Fig. 18); the findings of chapter 8 and Figures 7–17 are about the thesis's "
                     "learners only.")
    elif beyond and not skipped:
        notes.append(f"This preset trains the thesis's learners only; {', '.join(beyond)} (beyond the thesis) trains "
                     "in the presets that list it (`Preset.beyond_thesis`: tuned, quick, smoke).")
    if preset.share_composite:
        notes.insert(1, "Composite-confusion and composite-ambiguous share their training runs (same training data "
                        "D, seeds, initialisation and batch order; the run trains for the longer of the two "
                        "epoch counts): the trainer evaluates the composite T and N (`confusion_test_mse`, "
                        "`confusion_new_word_mse`) and the ambiguous T and N in the same run, so Comp is read "
                        "at its epoch of the longer run. With a constant learning rate and no early stopping this "
                        "equals separate runs. Not shared: L-CIL f, whose freezing rule reads its experiment's "
                        "test sentences (the ambiguous ones in Amb, the composite ones in Comp); it trains once per "
                        "composite experiment, each run the one `lcil train --experiment ...` makes.")
    return notes


def reproduce(
    preset: str = "quick",
    out: str | Path | None = None,
    device: str = "auto",
    seeds: int | None = None,
    train_fn: TrainFn | None = None,
    log: Callable[[str], None] | None = print_line,
    command: str | None = None,
    threads: int | None = None,
    jobs: int | None = None,
    dagger: int | None = None,
    executor: Any = None,
) -> Path:
    """Train the grid of `preset` (resuming), then write `out/report.md` with Table 8.1,
    the findings of chapter 8 and Figures 6–18 beside it. Returns the report's path.

    `threads`: torch intra-op threads per process (None: `lcil.device.default_threads()`);
    `jobs`: training runs at once (None: `lcil.device.default_jobs()`); `dagger`: DAgger
    rounds on every run (None: the preset's `dagger_rounds`); `executor`: where the runs
    train (None: this machine's process pool; `lcil.experiments.ray_grid.RayExecutor`)."""
    t0 = time.perf_counter()
    with torch_threads(threads) as th:
        jobs = default_jobs(device, th.n) if jobs is None else jobs
        return _reproduce(preset, out, device, seeds, train_fn, log, command, t0, th.n, jobs, dagger, executor)


def _reproduce(preset, out, device, seeds, train_fn, log, command, t0, threads, jobs, dagger=None,
               executor=None) -> Path:
    p = get_preset(preset).with_seeds(seeds)
    if dagger is not None:
        p = dataclasses.replace(p, dagger_rounds=int(dagger))
    p, skipped = without_missing_extras(p)
    out = Path(out) if out is not None else Path("runs") / p.name
    check_out_dir(out)  # before the lock file: a foreign folder gets nothing written into it
    out.mkdir(parents=True, exist_ok=True)
    # One `lcil reproduce` per output folder at a time (each run folder has its own lock too).
    with FolderLock(out, "lcil reproduce output folder"):
        say = log or (lambda s: None)
        for line in skipped:
            say(line)
        records = run_grid(p, out, device=device, train_fn=train_fn, log=log, jobs=jobs, threads=threads,
                           executor=executor)

        say("reading metrics ...")
        offline = read_offline(records)
        figures: list[tuple[str, str]] = []

        say("figure 6: map with expert routes ...")
        figures.append(_map_figure(out))
        figures += learning_curve_figures(out, offline.curves)
        figures += bleu_figure(out, offline.bleu)
        figures += beyond_thesis_figure(out, offline.curves, p.beyond_thesis)

        say("sentence embeddings and t-SNE ...")
        emb = read_embeddings([r for r in records if ALGORITHMS[r.spec.algo].thesis], AMBIGUOUS)
        figures += tsne_figures(out, emb.points, emb.labels)

        say("rollouts ...")
        figures += _rollout_figures(out, p, records)

        say("closed-loop evaluation ...")
        closed_md, closed_figs = reproduce_section(out, p, records, log=log, jobs=jobs, threads=threads)
        figures += closed_figs

        finals = offline.thesis_finals  # chapter 8's findings and the columns' marking are about its learners
        marked = {}
        for col, by_algo in finals.items():
            beside = {a: v for a, v in offline.finals[col].items() if a not in by_algo}
            marked[col] = {**mark_column(by_algo), **(mark_beside(by_algo, beside) if beside else {})}
        findings = [
            fd.finding_bc_worst(finals),
            fd.finding_conditional_close(finals),
            fd.finding_cil_fails_ambiguous(finals),
            fd.finding_freezing_helps(finals),
            fd.finding_ambiguous_embeddings(emb.distances),
            fd.finding_bleu(offline.bleu),
        ]
        train_seconds = 0.0
        for rec in records:
            per_epoch = {r["epoch"]: r.get("seconds", 0.0) for r in read_metrics(rec.dir)}
            train_seconds += sum(per_epoch.values())
        cmd = command or (f"lcil reproduce --preset {p.name} --out {out}" + (f" --device {device}" if device != "auto" else "")
                          + (f" --seeds {seeds}" if seeds is not None else "")
                          + (f" --dagger {dagger}" if dagger is not None else ""))
        data = ReportData(
            preset=p.name,
            command=cmd,
            columns=[c.label for c in COLUMNS],
            algos=list(ALGORITHM_IDS),
            marked=marked,
            findings=findings,
            figures=figures,
            deviations=deviations(p),
            wall_seconds=time.perf_counter() - t0,
            train_seconds=train_seconds,
            runs=[(r.dir.name, r.status) for r in records],
            notes=_notes(p, skipped) + list(skipped),
            extra_sections=[("Closed-loop evaluation", closed_md)],
            machine=f"{describe_machine(device)}; {jobs} training process(es) × {threads} torch thread(s)",
            beside=list(p.beyond_thesis),
            skipped=skipped,
        )
        path = write_report(out, data)
        say(f"wrote {path} ({data.wall_seconds:.0f} s)")
        return path


def _map_figure(out: Path, per_behavior: int = 5, seed: int = 0) -> tuple[str, str]:
    trajs = {b: demonstrate(b, per_behavior, seed=seed) for b in BEHAVIORS}
    name = "fig06_map.png"
    plot_routes(trajs, out / name, title=f"Expert demonstrations ({per_behavior} per behaviour, seed {seed})")
    return name, "Fig. 6: the map with expert routes of the nine behaviours"


def _rollout_figures(out: Path, preset: Preset, records: Sequence[RunRecord]) -> list[tuple[str, str]]:
    by = {(r.spec.train_experiment, r.spec.algo): r for r in records}
    k = preset.rollout_starts
    multi = composite = ()
    if ("multi-confusion", "lcil") in by:
        multi = rollouts(by[("multi-confusion", "lcil")], [b.id for b in collection_behaviors("multi")], k)
    comp_exp = "composite-ambiguous" if preset.share_composite else "composite-confusion"
    if (comp_exp, "lcil") in by:
        composite = rollouts(by[(comp_exp, "lcil")], [b.id for b in collection_behaviors("composite")], k)
    ambiguous = []
    for algo in ALGORITHM_IDS:
        rec = by.get(("composite-ambiguous", algo))
        if rec is not None:
            ambiguous += rollouts(rec, [AMBIGUOUS], k, max_steps=AMBIGUOUS_ROLLOUT_STEPS)
    area = load_map().ambiguous_area
    zoom = None
    if area is not None:
        x0, y0, x1, y1 = area.rect
        zoom = (x0 - ZOOM_MARGIN, x1 + ZOOM_MARGIN, y0 - ZOOM_MARGIN, y1 + ZOOM_MARGIN)
    return rollout_figures(out, multi, composite, ambiguous, zoom)

"""# `lcil reproduce`: train the grid, read it, write report.md with its figures

`reproduce(preset, out)` trains every run of `grid(preset)` (resuming), reads Table 8.1's
numbers, the curves, BLEU, embeddings and rollouts from the runs, adds the closed-loop
section (with the preset's DAgger rounds and the paraphrases), checks chapter 8's findings
and writes `out/report.md` with Figures 6–18 beside it (`lcil.report`).

Two stages use every core (`--jobs` worker processes, `lcil.experiments.parallel`): the
training runs, then everything else that is made of different runs — the figures, the
t-SNE of each language run, the rollouts, each run's DAgger rounds and every closed-loop
evaluation — longest first; the paraphrases, which read the last DAgger rounds, follow as
a stage of their own. Each job is seeded by its own arguments: one process or many give
the same report.

A preset with an ablation (`Preset.ablation`: `drive`) also trains its lever sets' runs with
the grid and evaluates them in the closed-loop stage, for an "Ablation" section of their own
(`lcil.experiments.ablation`); Table 8.1, the figures and the closed-loop section stay the
grid's. Presets without one (`quick`, `thesis`, ...) get neither runs nor section.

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

from lcil.dagger import dagger_runs
from lcil.device import default_jobs, describe_machine, torch_threads
from lcil.experiments import ablation, closed_loop
from lcil.experiments.deviations import deviations
from lcil.experiments.grid import without_missing_extras
from lcil.experiments.parallel import Job, run_jobs
from lcil.experiments.recombination import (
    RECOMBINATION,
    TRANSFER,
    ambiguity_check,
    recombination_row,
    recombination_section,
    transfer_section,
)
from lcil.experiments.results import EmbeddingResults, embed_run, embedding_runs, gather_embeddings, read_offline
from lcil.experiments.rollouts import AMBIGUOUS, RolloutJob, RolloutSet, rollout_job, rollout_plan
from lcil.experiments.runner import RunRecord, TrainFn, check_out_dir, print_line, run_grid
from lcil.files import FolderLock
from lcil.metrics.stats import mark_with_beside
from lcil.presets import Preset, get_preset
from lcil.registry import ALGORITHM_IDS, ALGORITHMS, BEYOND_THESIS_IDS, COLUMNS
from lcil.report import findings as fd
from lcil.report.figures import figure_probe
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
from lcil.world.behaviors import THESIS_COLLECTIONS, collection_behaviors
from lcil.world.expert import demonstrate

# Rough costs of the jobs after training, in the closed loop's units
# (`closed_loop.evaluation_cost`: one unit ≈ 2 s of an evaluation of the quick preset);
# they only order the jobs, longest first, and weigh the progress's time left.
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
        notes.append(
            f"Beyond the thesis: {', '.join(ALGORITHMS[a].label for a in preset.beyond_thesis)} trains beside "
            "the thesis's learners on every experiment (same data, seeds and epochs; composite runs shared "
            "like EL-CIL's), and is shown in rows of its own (Table 8.1's †, the closed-loop tables, the "
            "paraphrases, Fig. 18); the findings of chapter 8 and Figures 7–17 are about the thesis's "
            "learners only."
        )
    elif beyond and not skipped:
        notes.append(
            f"This preset trains the thesis's learners only; {', '.join(beyond)} (beyond the thesis) trains "
            "in the presets that list it (`Preset.beyond_thesis`: tuned, quick, smoke)."
        )
    if preset.share_composite:
        notes.insert(
            1,
            "Composite-confusion and composite-ambiguous share their training runs (same training data "
            "D, seeds, initialisation and batch order; the run trains for the longer of the two "
            "epoch counts): the trainer evaluates the composite T and N (`confusion_test_mse`, "
            "`confusion_new_word_mse`) and the ambiguous T and N in the same run, so Comp is read "
            "at its epoch of the longer run. With a constant learning rate and no early stopping this "
            "equals separate runs. Not shared: L-CIL f, whose freezing rule reads its experiment's "
            "test sentences (the ambiguous ones in Amb, the composite ones in Comp); it trains once per "
            "composite experiment, each run the one `lcil train --experiment ...` makes.",
        )
    return notes


def reproduce(
    preset: str | Preset = "quick",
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

    `preset`: a name of `lcil.presets.PRESETS` or a `Preset` (a stand-in, say).

    `threads`: torch intra-op threads per process (None: `lcil.device.default_threads()`);
    `jobs`: training runs at once (None: `lcil.device.default_jobs()`); `dagger`: DAgger
    rounds on every run (None: the preset's `dagger_rounds`); `executor`: where the runs
    train and their DAgger rounds and evaluations run (None: this machine's process pool;
    `lcil.experiments.ray_grid.RayExecutor`); t-SNE and rollouts use the pool. `log=None`:
    quiet (no progress lines, no bars)."""
    t0 = time.perf_counter()
    with torch_threads(threads) as th:
        jobs = default_jobs(device, th.n) if jobs is None else jobs
        return _reproduce(preset, out, device, seeds, train_fn, log, command, t0, th.n, jobs, dagger, executor)


def _reproduce(
    preset, out, device, seeds, train_fn, log, command, t0, threads, jobs, dagger=None, executor=None
) -> Path:
    p = (preset if isinstance(preset, Preset) else get_preset(preset)).with_seeds(seeds)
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
        trained = run_grid(
            p,
            out,
            device=device,
            train_fn=train_fn,
            log=log,
            jobs=jobs,
            threads=threads,
            executor=executor,
            progress=None if log is not None else False,
        )  # log=None: quiet
        records = ablation.grid_records(trained)  # the ablation's runs are its section's alone

        say("reading metrics ...")
        offline = read_offline(records)

        emb, figures, closed_md, ablation_md = _figures_and_closed_loop(
            out, p, trained, offline, log, jobs, threads, executor
        )
        figures += beyond_thesis_figure(out, offline.curves, p.beyond_thesis)
        figures += _probe_figures(out, records)

        say("issue 15's tables ...")
        issue15 = _issue15_sections(p, records, log, jobs, threads)

        finals = offline.thesis_finals  # chapter 8's findings and the columns' marking are about its learners
        marked = {}
        for col, by_algo in finals.items():
            beside = {a: v for a, v in offline.finals[col].items() if a not in by_algo}
            marked[col] = mark_with_beside(by_algo, beside)
        findings = [
            fd.finding_bc_worst(finals),
            fd.finding_conditional_close(finals),
            fd.finding_cil_fails_ambiguous(finals),
            fd.finding_freezing_helps(finals),
            fd.finding_ambiguous_embeddings(emb.distances),
            fd.finding_bleu(offline.bleu),
        ]
        train_seconds = 0.0
        for rec in ablation.unique_runs(trained):
            per_epoch = {r["epoch"]: r.get("seconds", 0.0) for r in read_metrics(rec.dir)}
            train_seconds += sum(per_epoch.values())
        cmd = command or (
            f"lcil reproduce --preset {p.name} --out {out}"
            + (f" --device {device}" if device != "auto" else "")
            + (f" --seeds {seeds}" if seeds is not None else "")
            + (f" --dagger {dagger}" if dagger is not None else "")
        )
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
            runs=[(r.dir.name, r.status) for r in ablation.unique_runs(trained)],
            notes=_notes(p, skipped) + list(skipped),
            extra_sections=[("Closed-loop evaluation", closed_md)]
            + ([(ablation.HEADING, ablation_md)] if ablation_md else [])
            + issue15,
            machine=f"{describe_machine(device)}; {jobs} training process(es) × {threads} torch thread(s)",
            beside=list(p.beyond_thesis),
            skipped=skipped,
        )
        path = write_report(out, data)
        say(f"wrote {path} ({data.wall_seconds:.0f} s)")
        return path


def _issue15_sections(
    p: Preset, records: Sequence[RunRecord], log=None, jobs: int = 1, threads: int = 1
) -> list[tuple[str, str]]:
    """Issue 15's sections. The recombination one always: its ambiguity check (seconds), and
    where the preset trains the recombination runs (`Preset.extra_experiments`) the
    experiment's table (offline MSE, closed-loop success and following, the instruction swap)
    and each run's branch choice; the transfer one where it trains those runs. A row per run
    and per run's last DAgger round, each row a job of one stage of the worker pool."""
    todo = [
        (r.spec.train_experiment, d, closed_loop.evaluation_cost(r.spec.algo, r.spec.seeds))
        for r in records
        if r.spec.train_experiment in (RECOMBINATION, TRANSFER)
        for d in _with_last_dagger_round(r)
    ]
    kw = {"max_steps": p.closed_loop_max_steps}
    rows = (
        run_jobs(
            [
                Job(
                    recombination_row,
                    (d, p.closed_loop_episodes),
                    kw,
                    cost,
                    f"issue 15's table: {d.parent.name}/{d.name}",
                )
                for _, d, cost in todo
            ],
            "issue 15's tables",
            log,
            jobs,
            threads,
        )
        if todo
        else []
    )
    by_exp = {exp: [row for (e, _, _), row in zip(todo, rows) if e == exp] for exp in (RECOMBINATION, TRANSFER)}
    sections = [
        (
            "Recombination: a split the state cannot tell apart (issue 15)",
            recombination_section(ambiguity_check(n=p.ambiguity_demonstrations), by_exp[RECOMBINATION]),
        )
    ]
    if by_exp[TRANSFER]:
        sections.append(
            (
                "Transfer: a manoeuvre trained at one junction, asked at another (issue 15)",
                transfer_section(by_exp[TRANSFER]),
            )
        )
    return sections


def _with_last_dagger_round(rec: RunRecord) -> list[Path]:
    """A run's folder and, where the closed loop gave it DAgger rounds, its last trained
    round's: the rows of issue 15's tables."""
    rounds = dagger_runs(rec.dir)  # the run itself, then each trained round
    return [Path(rec.dir), *rounds[1:][-1:]]


def _probe_figures(out: Path, records) -> list[tuple[str, str]]:
    """Per training experiment whose runs logged the closed-loop probe: MSE beside it."""
    made = []
    by_exp: dict[str, dict[str, list[dict]]] = {}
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


def _map_figure(out: Path, per_behavior: int = 5, seed: int = 0) -> tuple[str, str]:
    trajs = {b.id: demonstrate(b, per_behavior, seed=seed) for c in THESIS_COLLECTIONS for b in collection_behaviors(c)}
    name = "fig06_map.png"
    plot_routes(trajs, out / name, title=f"Expert demonstrations ({per_behavior} per behaviour, seed {seed})")
    return name, "Fig. 6: the map with expert routes of the nine behaviours"


def _figure_jobs(preset: Preset, records: Sequence[RunRecord]) -> list[Job]:
    """The t-SNE of every language run (`embed_run`) and the rollouts of Figs. 15–17
    (`rollout_plan`), as jobs of a worker pool, in that order."""
    return [
        Job(embed_run, (rec, AMBIGUOUS), {}, TSNE_COST, f"t-SNE of {rec.dir.name}")
        for rec in embedding_runs(_thesis_runs(records))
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


def _thesis_runs(records: Sequence[RunRecord]) -> list[RunRecord]:
    """The runs of the thesis's learners: Figs. 13–14 and chapter 8's embedding finding are theirs."""
    return [r for r in records if ALGORITHMS[r.spec.algo].thesis]


def _figure_data(
    records: Sequence[RunRecord], plan: Sequence[RolloutJob], results: Sequence
) -> tuple[EmbeddingResults, dict[str, list[RolloutSet]]]:
    """The embeddings and {figure: rollout sets, in the plan's order} of `_figure_jobs`' results."""
    n = len(embedding_runs(_thesis_runs(records)))
    rolled: dict[str, list[RolloutSet]] = {"multi": [], "composite": [], "ambiguous": []}
    for job, sets in zip(plan, results[n:]):
        rolled[job.figure] += sets
    return gather_embeddings(results[:n]), rolled


def _figures_and_closed_loop(
    out: Path, preset: Preset, trained: Sequence[RunRecord], offline, log, jobs: int, threads: int, executor: Any
) -> tuple[EmbeddingResults, list[tuple[str, str]], str, str]:
    """Figures 6–17, the closed-loop section and the ablation section of `trained`
    (`run_grid`'s records): (embeddings, figures, closed-loop section, ablation section: "" if
    the preset has no ablation).

    The figures, the t-SNE, the rollouts, the DAgger rounds and the evaluations of different
    runs share nothing: they are one stage of `jobs` worker processes, longest first (with
    an executor, the closed loop and the ablation's evaluations are stages of their own there)."""
    say = log or (lambda s: None)
    records = ablation.grid_records(trained)
    drawn = [
        Job(_map_figure, (out,), {}, MAP_COST, "figure 6: map with expert routes"),
        Job(learning_curve_figures, (out, offline.curves), {}, CURVES_COST, "figures 7-11: learning curves"),
        Job(bleu_figure, (out, offline.bleu), {}, CURVES_COST / 5, "figure 12: BLEU"),
    ]
    local = drawn + _figure_jobs(preset, records)
    closed = closed_loop.plan(preset, records)
    abl = ablation.plan(preset, trained, evaluated=[r.dir for r in records] if executor is None else ())
    if executor is None:
        say("figures, t-SNE, rollouts and closed-loop evaluation ...")
        n_closed = len(local) + len(closed.jobs())
        done = run_jobs(
            local + closed.jobs() + abl.jobs(), "figures, t-SNE, rollouts and closed loop", log, jobs, threads
        )
    else:
        say("figures, t-SNE and rollouts ...")
        done = run_jobs(local, "figures, t-SNE and rollouts", log, jobs, threads)
    figures: list[tuple[str, str]] = [done[0], *done[1], *done[2]]
    emb, rolled = _figure_data(records, rollout_plan(preset, records), done[len(drawn) : len(local)])
    figures += tsne_figures(out, emb.points, emb.labels)
    figures += _rollout_figures(out, rolled)
    if executor is None:
        evals = closed.evals(done[len(local) : n_closed])
        abl_evals = abl.by_dir(done[n_closed:], evals)
        closed_md, closed_figs = closed_loop.write_section(out, evals, closed.n_episodes, closed.seed)
        closed_md += closed_loop.paraphrase_subsection(out, preset, evals, log, jobs, threads)
    else:
        say("closed-loop evaluation ...")
        closed_md, closed_figs = closed_loop.reproduce_section(
            out, preset, records, log=log, jobs=jobs, threads=threads, executor=executor
        )
        abl_evals = abl.by_dir(abl.evaluate_with(executor, threads) if abl.todo else [])
    ablation_md = ablation.write_section(out, preset, abl, abl_evals) if abl.records else ""
    return emb, figures + closed_figs, closed_md, ablation_md


def _rollout_figures(out: Path, rolled: dict[str, list[RolloutSet]]) -> list[tuple[str, str]]:
    area = load_map().ambiguous_area
    zoom = None
    if area is not None:
        x0, y0, x1, y1 = area.rect
        zoom = (x0 - ZOOM_MARGIN, x1 + ZOOM_MARGIN, y0 - ZOOM_MARGIN, y1 + ZOOM_MARGIN)
    return rollout_figures(out, rolled["multi"], rolled["composite"], rolled["ambiguous"], zoom)

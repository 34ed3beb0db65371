"""# The closed-loop part of `lcil reproduce`: DAgger rounds, evaluation, closed_loop.json, section

Here the preset is used up: its DAgger rounds become a `lcil.dagger.DaggerConfig` (and
are trained, on the runs of `Preset.dagger_experiments`), its evaluation size becomes
plain numbers (episodes per behaviour and seed, a step limit) for
`lcil.evaluate.suite.evaluate_run`, and `lcil.report.closed_loop` renders the result.
The paraphrase measurement (`lcil.experiments.paraphrases`: the language learners' Multi
runs on the shipped paraphrases, per unknown-word policy) joins the same pool, is kept in
`paraphrases.json` and rendered as a subsection (`lcil.report.paraphrases`).
Different runs' DAgger rounds and evaluations run in parallel (`lcil.experiments.parallel`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

from lcil.dagger import DaggerConfig, dagger
from lcil.evaluate.paraphrases import load_paraphrases
from lcil.evaluate.suite import EXPERT, RunRef, evaluate_run
from lcil.experiments.paraphrases import paraphrase_calls, paraphrase_json, paraphrase_plan
from lcil.experiments.parallel import parallel_calls, parallel_map
from lcil.experiments.runner import RunRecord
from lcil.files import atomic_write_text
from lcil.presets import Preset
from lcil.registry import ALGORITHMS
from lcil.report.closed_loop import closed_loop_section, summary_json
from lcil.report.paraphrases import paraphrase_section


def _cost(algo: str, seeds: int) -> float:
    """Relative cost of a run's DAgger rounds or episodes (the expert's row: cheapest)."""
    return (ALGORITHMS[algo].cost if algo in ALGORITHMS else 0.01) * seeds


def closed_loop_refs(preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                     log: Callable[[str], None] | None = None, jobs: int = 1, threads: int = 1) -> list[RunRef]:
    """The runs the closed-loop section evaluates: the expert of every training experiment,
    every run of the grid and, with DAgger rounds (None: the preset's), the last round of
    each run of the preset's DAgger experiments (trained here, resuming; `jobs` runs' rounds
    at once)."""
    say = log or (lambda s: None)
    k = preset.dagger_rounds if dagger_rounds is None else int(dagger_rounds)
    refs = [RunRef(EXPERT, e, None) for e in dict.fromkeys(r.spec.train_experiment for r in records)]
    refs += [RunRef(r.spec.algo, r.spec.train_experiment, r.dir) for r in records]
    if k > 0:
        # The learner's episodes get the same step limit as the evaluation's (smoke: short).
        dc = DaggerConfig(rounds=k, max_steps=preset.closed_loop_max_steps)
        only = preset.dagger_experiments
        chosen = [r for r in records if only is None or r.spec.train_experiment in only]
        for r in chosen:
            say(f"DAgger: {k} round(s) of {r.dir.name}")
        # In worker processes the rounds print their own lines (a log callable does not pickle).
        round_log = say if jobs <= 1 else (print if log is not None else None)
        lasts = parallel_map(dagger, [((r.config, r.dir), {"dagger_config": dc, "log": round_log}) for r in chosen],
                             jobs, threads, cost=[_cost(r.spec.algo, r.spec.seeds) for r in chosen])
        refs += [RunRef(r.spec.algo, r.spec.train_experiment, last, dagger_round=k) for r, last in zip(chosen, lasts)]
    return refs


def reproduce_section(out_dir: Path, preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                      seed: int = 0, log: Callable[[str], None] | None = None, jobs: int = 1,
                      threads: int = 1) -> tuple[str, list[tuple[str, str]]]:
    """What `lcil reproduce` adds: optional DAgger rounds on the runs of the grid, the
    closed-loop evaluation of every run (and of the expert) and the paraphrase measurement,
    `closed_loop.json` and `paraphrases.json`, and the report section with its figures.
    `jobs` runs are worked on at once."""
    say = log or (lambda s: None)
    refs = closed_loop_refs(preset, records, dagger_rounds, log=log, jobs=jobs, threads=threads)
    n = preset.closed_loop_episodes
    seeds = {(r.spec.algo, r.spec.train_experiment): r.spec.seeds for r in records}
    for ref in refs:
        say(f"closed loop: {ref.label} ({ref.experiment}), {n} episodes per behaviour and seed")
    calls = [(evaluate_run, (ref, n, seed), {"max_steps": preset.closed_loop_max_steps}) for ref in refs]
    cost = [_cost(ref.algo, seeds.get((ref.algo, ref.experiment), 1)) for ref in refs]
    para_jobs, skipped = paraphrase_plan(preset, refs)
    for j in para_jobs:
        say(f"paraphrases: {j.ref.label} ({j.policy}), {preset.paraphrase_episodes} episode(s) per paraphrase and seed")
    calls += paraphrase_calls(preset, para_jobs)
    # A paraphrase job drives 6 sentences × E starts per behaviour against an evaluation's
    # ≈ 3 × n (test, new-word, swaps).
    cost += [_cost(j.ref.algo, seeds.get((j.ref.algo, j.ref.experiment), 1)) * 2 * preset.paraphrase_episodes / max(n, 1)
             for j in para_jobs]
    results = parallel_calls(calls, jobs, threads, cost=cost)
    evals, para = results[: len(refs)], results[len(refs):]
    atomic_write_text(Path(out_dir) / "closed_loop.json", json.dumps(summary_json(evals), indent=1) + "\n")
    md, figures = closed_loop_section(out_dir, evals, n, seed)
    if para_jobs:
        atomic_write_text(Path(out_dir) / "paraphrases.json", json.dumps(paraphrase_json(para_jobs, para), indent=1) + "\n")
        rows: dict = {}
        for j, r in zip(para_jobs, para):
            rows.setdefault(j.ref.label, {})[j.policy] = r
        md += "\n" + paraphrase_section(evals, rows, preset.paraphrase_episodes, load_paraphrases(), skipped)
    return md, figures

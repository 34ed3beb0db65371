"""# The closed-loop part of `lcil reproduce`: DAgger rounds, evaluation, closed_loop.json, section

Here the preset is used up: its DAgger rounds become a `lcil.dagger.DaggerConfig` (and
are trained, on the runs of `Preset.dagger_experiments`), its evaluation size becomes
plain numbers (episodes per behaviour and seed, a step limit) for
`lcil.evaluate.suite.evaluate_runs`, and `lcil.report.closed_loop` renders the result.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

from lcil.dagger import DaggerConfig, dagger
from lcil.evaluate.suite import EXPERT, RunRef, evaluate_runs
from lcil.experiments.runner import RunRecord
from lcil.files import atomic_write_text
from lcil.presets import Preset
from lcil.report.closed_loop import closed_loop_section, summary_json


def closed_loop_refs(preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                     log: Callable[[str], None] | None = None) -> list[RunRef]:
    """The runs the closed-loop section evaluates: the expert of every training experiment,
    every run of the grid and, with DAgger rounds (None: the preset's), the last round of
    each run of the preset's DAgger experiments (trained here, resuming)."""
    say = log or (lambda s: None)
    k = preset.dagger_rounds if dagger_rounds is None else int(dagger_rounds)
    refs = [RunRef(EXPERT, e, None) for e in dict.fromkeys(r.spec.train_experiment for r in records)]
    refs += [RunRef(r.spec.algo, r.spec.train_experiment, r.dir) for r in records]
    if k > 0:
        # The learner's episodes get the same step limit as the evaluation's (smoke: short).
        dc = DaggerConfig(rounds=k, max_steps=preset.closed_loop_max_steps)
        only = preset.dagger_experiments
        for r in records:
            if only is not None and r.spec.train_experiment not in only:
                continue
            say(f"DAgger: {k} round(s) of {r.dir.name}")
            last = dagger(r.config, r.dir, dagger_config=dc, log=say)
            refs.append(RunRef(r.spec.algo, r.spec.train_experiment, last, dagger_round=k))
    return refs


def reproduce_section(out_dir: Path, preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                      seed: int = 0, log: Callable[[str], None] | None = None) -> tuple[str, list[tuple[str, str]]]:
    """What `lcil reproduce` adds: optional DAgger rounds on the runs of the grid, the
    closed-loop evaluation of every run (and of the expert), `closed_loop.json`, and the
    report section with its figures."""
    say = log or (lambda s: None)
    refs = closed_loop_refs(preset, records, dagger_rounds, log=say)
    n = preset.closed_loop_episodes
    evals = evaluate_runs(refs, n, seed, log=say, max_steps=preset.closed_loop_max_steps)
    atomic_write_text(Path(out_dir) / "closed_loop.json", json.dumps(summary_json(evals), indent=1) + "\n")
    return closed_loop_section(out_dir, evals, n, seed)

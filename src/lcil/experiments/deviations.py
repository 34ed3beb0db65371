"""# How a preset's runs differ from the thesis, row by row of the thesis's record

Printed in the report's "Differences from the thesis" section. Each run of the grid
(`lcil.experiments.grid`) is trained with an actual `TrainConfig`; every read point of it
(the experiment whose columns it fills, at the epoch they are read) is compared with the
shipped record of the thesis's settings (`lcil.thesis`, `scenarios/thesis_settings.toml`).
A row is listed once per distinct (our value, thesis value), with the runs it concerns, with
the thesis's own words and where they stand. Beside the departures, `readings(preset)` lists
every row where the thesis is ambiguous or silent and the runs take the record's reading: the
settings no line of the thesis fixes, whose value is ours even where it is the record's.
"""

from __future__ import annotations

from typing import Any

from lcil.experiments.grid import config_dict, grid, train_config
from lcil.presets import Preset
from lcil.registry import ALGORITHMS, EXPERIMENTS
from lcil.thesis import Difference, ThesisSetting, differences, fixed_differences, thesis_settings

#: Settings only some algorithms read (`lcil.registry`): a run of another one does not depart in them.
_READ_BY = {
    "freeze_after_epochs": lambda a: a.freeze == "epochs",
    "freeze_patience": lambda a: a.freeze == "rises",
    "teacher_forcing": lambda a: a.decodes,
    "sentence_loss": lambda a: a.decodes,
    "sentence_weight": lambda a: a.decodes,
    "world_model_weight": lambda a: a.models_world,
    "behavior_weight": lambda a: a.encodes_words,
    "gru_hidden": lambda a: a.uses_language,
    "word_vector_corpus": lambda a: a.uses_language,
}


def reads(algo: str, setting: str) -> bool:
    """Whether a run of `algo` reads `setting` at all."""
    rule = _READ_BY.get(setting)
    return rule is None or bool(rule(ALGORITHMS[algo]))


def _runs(runs: set[tuple[str, str]], all_runs: set[tuple[str, str]]) -> str:
    """`all runs`, or the algorithms (with their experiments where not all of theirs)."""
    if runs == all_runs:
        return "all runs"
    parts = []
    for algo in ALGORITHMS:
        mine = sorted((e for a, e in runs if a == algo), key=list(EXPERIMENTS).index)
        if not mine:
            continue
        every = {e for a, e in all_runs if a == algo}
        parts.append(algo if set(mine) == every else f"{algo} ({', '.join(EXPERIMENTS[e].label for e in mine)})")
    return ", ".join(parts)


def _fmt(v: Any) -> str:
    return repr(tuple(v)) if isinstance(v, list) else repr(v)


def run_differences(
    config: dict[str, Any], read_experiment: str | None = None, read_epoch: int | None = None, fixed: bool = True
) -> list[Difference]:
    """The record's rows where one run (a config dict), read as `read_experiment` at `read_epoch`, departs."""
    d = dict(config)
    if read_experiment is not None:
        d["experiment"] = read_experiment
    if read_epoch is not None:
        d["epochs"] = read_epoch
    return differences(d, fixed=fixed)


def _words(s: ThesisSetting) -> str:
    """`Table 6.1; §6.2: "the learning rate was set to 3e-5"` (the places alone where the thesis is silent)."""
    return f'{s.where}: "{s.quote}"' if s.quote else s.where


def describe(diff: Difference, runs: str) -> str:
    """One line of the report: `lr: 0.001 (thesis: 3e-05; Table 6.1; §6.2: "…") [all runs]`, plus readings."""
    s = diff.setting
    if not s.field:
        line = f"{s.name}: {diff.ours} (thesis: {s.thesis}; {_words(s)}) [fixed in the code]"
    else:
        line = f"{s.name}: {_fmt(diff.ours)} (thesis: {_fmt(diff.theirs)}; {_words(s)}) [{runs}]"
    if diff.known_alternative:
        line += f"; ours is the record's alternative reading: {diff.known_alternative}"
    if s.reading:
        line += f"; the thesis's reading: {s.reading}"
    return line


def _read_points(preset: Preset) -> list[tuple[str, str, dict[str, Any]]]:
    """(algo, experiment, config as a dict read at that point) for every read point of the grid."""
    out = []
    for spec in grid(preset):
        cfg = config_dict(train_config(spec, preset))
        for rp in spec.serves:
            out.append((spec.algo, rp.experiment, {**cfg, "experiment": rp.experiment, "epochs": rp.epoch}))
    return out


def describe_reading(s: ThesisSetting, runs: str) -> str:
    """One line of the readings: `init: 'thesis-variance' (the thesis is ambiguous; Table 6.1: "…") [all runs]; …`."""
    value = repr(s.value) if s.field and s.by is None else s.package if not s.field else "the record's value"
    line = f"{s.name}: {value} (the thesis is {s.status}; {_words(s)}) [{runs or 'fixed in the code'}]"
    return line + (f"; the reading: {s.reading}" if s.reading else "")


def readings(preset: Preset) -> list[str]:
    """Every row of the record where the thesis is ambiguous or silent and some run of `preset`
    takes the record's reading (a run that departs from it is listed by `deviations`)."""
    points = _read_points(preset)
    all_runs = {(a, e) for a, e, _ in points}
    departed = {(d.setting.name, a, e) for a, e, c in points for d in differences(c, fixed=False)}
    out = []
    for s in thesis_settings():
        if not s.is_reading:
            continue
        if not s.field:
            out.append(describe_reading(s, ""))
            continue
        runs = {(a, e) for a, e, _ in points if reads(a, s.name) and (s.name, a, e) not in departed}
        if runs:
            out.append(describe_reading(s, _runs(runs, all_runs)))
    return out


def deviations(preset: Preset) -> list[str]:
    """Every row of the thesis's record that any run of `preset` departs from, read off the actual configs."""
    specs = grid(preset)
    seen: dict[tuple[str, str, str], tuple[Difference, set[tuple[str, str]]]] = {}
    all_runs: set[tuple[str, str]] = set()
    for spec in specs:
        cfg = config_dict(train_config(spec, preset))
        for rp in spec.serves:
            run = (spec.algo, rp.experiment)
            all_runs.add(run)
            for diff in run_differences(cfg, rp.experiment, rp.epoch, fixed=False):
                if not reads(spec.algo, diff.setting.name):
                    continue
                key = (diff.setting.name, _fmt(diff.ours), _fmt(diff.theirs))
                seen.setdefault(key, (diff, set()))[1].add(run)
    out = []
    for diff, runs in seen.values():
        out.append(describe(diff, _runs(runs, all_runs)))
    return out + [describe(d, "") for d in fixed_differences()]

"""# The grid of training runs of Table 7.1, and the name of each run's folder

Three experiments (`lcil.registry.EXPERIMENTS`), each run by the algorithms the thesis ran
on it and the preset's learners beyond the thesis (`Preset.beyond_thesis`: ST-CIL, on
every experiment), with the seeds and epochs of a preset (`lcil.presets`). A learner
beyond the thesis whose optional extra is not installed is left out by
`without_missing_extras`, with a line saying so, instead of failing the grid. Composite-confusion and
composite-ambiguous train on the same data, so with `Preset.share_composite` one
composite training run serves both: Comp is read at its own epoch count, Amb at the
end. With a constant learning rate and no early stopping this equals two separate runs.

Each training run lives in `OUT/runs/<experiment>__<algo>__<hash>`, the hash being the
first 10 hex digits of the SHA-256 of its full training configuration (device and output
folder excluded: they change where it runs, not what it computes). Runs of different
presets or settings therefore never share a folder, and a folder's `config.json` says
exactly what it holds.

A preset's ablation (`Preset.ablation`) adds runs of its own (`ablation_grid`): the same
learners and sizes under each lever set. They are ordinary run folders, named the same way,
so a lever set that changes nothing shares the grid run's folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any

from lcil.lang import encoder
from lcil.presets import Preset
from lcil.registry import EXPERIMENTS, get_algorithm
from lcil.train import TrainConfig, make_config


@dataclass(frozen=True)
class ReadPoint:
    """Where a column's numbers are read from a training run."""

    experiment: str
    """Experiment whose columns this run serves."""
    epoch: int
    """1-based epoch whose test MSE fills Table 8.1 (curves are drawn up to it)."""


@dataclass(frozen=True)
class RunSpec:
    """One training run of the grid: one algorithm, all its seeds, one dataset."""

    train_experiment: str
    """Experiment id handed to the trainer."""
    algo: str
    """Algorithm id."""
    seeds: int
    """Number of seeds trained together."""
    epochs: int
    """Epochs trained."""
    serves: tuple[ReadPoint, ...]
    """Experiments whose columns read from this run, and at which epoch."""
    levers: str | None = None
    """The lever set of the preset's ablation (`Preset.ablation`) it trains with; None: a run
    of the grid itself."""


def shares_composite(algo: str) -> bool:
    """Whether one composite run can serve both composite experiments for `algo`: not when its
    training reads the experiment's test set (freezing on the test sentences' loss)."""
    return get_algorithm(algo).freeze != "rises"


def _extra_installed(extra: str) -> bool:
    # Through the module, so that a test can pretend the extra is missing.
    return {"encoder": encoder.available}[extra]()


def without_missing_extras(preset: Preset) -> tuple[Preset, list[str]]:
    """`preset` without the learners beyond the thesis whose optional extra is not
    installed, and one line per learner left out saying why."""
    keep, lines = [], []
    for algo in preset.beyond_thesis:
        a = get_algorithm(algo)
        if a.extra is None or _extra_installed(a.extra):
            keep.append(algo)
        else:
            lines.append(
                f"{a.label} skipped: it needs the optional extra `{a.extra}`, which is not installed "
                f"(pip install 'lcil[{a.extra}]')."
            )
    return dataclasses.replace(preset, beyond_thesis=tuple(keep)), lines


def _spec(preset: Preset, experiment: str, algo: str) -> RunSpec | None:
    """The run of `algo` on `experiment` under `preset`; None where a shared composite run
    (the composite-ambiguous one) serves composite-confusion."""
    shared = preset.share_composite and shares_composite(algo)
    epochs = preset.epochs_for(experiment)
    if shared and experiment == "composite-confusion":
        return None
    serves: tuple[ReadPoint, ...] = (ReadPoint(experiment, epochs),)
    if shared and experiment == "composite-ambiguous":
        comp = preset.epochs_for("composite-confusion")
        serves = (ReadPoint("composite-confusion", comp),) + serves
        epochs = max(epochs, comp)
    return RunSpec(experiment, algo, preset.seeds_for(algo), epochs, serves)


def grid(preset: Preset) -> list[RunSpec]:
    """The training runs of Table 7.1 under `preset` (and its learners beyond the thesis on
    every experiment), composite runs shared if it says so."""
    runs: list[RunSpec] = []
    for exp in EXPERIMENTS.values():
        if not preset.trains(exp.id):
            continue  # beyond the thesis: only where the preset asks for it
        for algo in dict.fromkeys(exp.algorithms + tuple(preset.beyond_thesis)):
            spec = _spec(preset, exp.id, algo)
            if spec is not None:  # None: served by the composite-ambiguous run
                runs.append(spec)
    return runs


def ablation_grid(preset: Preset) -> list[RunSpec]:
    """The runs of the preset's ablation: every learner of `Preset.ablation_runs` under every
    lever set of `Preset.ablation`, sized as the grid's run of the same learner and experiment
    (composite-confusion: the shared composite run, where the preset shares it). A run whose
    config equals a grid run's has its folder (`run_dir_name`): `run_grid` trains it once.
    Empty for a preset without an ablation."""
    runs: list[RunSpec] = []
    for exp, algos in preset.ablation_runs.items():
        for algo in algos:
            spec = _spec(preset, exp, algo) or _spec(preset, "composite-ambiguous", algo)
            assert spec is not None  # composite-ambiguous always has a run of its own
            runs += [dataclasses.replace(spec, levers=name) for name in preset.ablation]
    return runs


def train_config(spec: RunSpec, preset: Preset, device: str = "auto") -> TrainConfig:
    """The trainer's `TrainConfig` of one run of the grid (or of its ablation: the lever set's
    overrides over the preset's settings)."""
    levers = preset.ablation[spec.levers] if spec.levers is not None else {}
    return make_config(
        preset,
        **{
            **levers,
            "algo": spec.algo,
            "experiment": spec.train_experiment,
            "seeds": spec.seeds,
            "epochs": spec.epochs,
            "device": device,
        },
    )


# --- configuration hashing ---------------------------------------------------------

_UNHASHED_FIELDS = frozenset({"device", "out_dir", "progress"})
"""Config fields that change where or how visibly a run executes, not what it computes."""
_HASHED_UNLESS_DEFAULT = {"everyday_sentences": 0}
"""Settings added after run folders were first named by this hash, with their defaults: at
the default a setting is left out, so a run trained before it existed keeps its folder."""


def config_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready dict of a (dataclass) training config."""
    is_instance = dataclasses.is_dataclass(config) and not isinstance(config, type)
    d = dataclasses.asdict(config) if is_instance else dict(config)
    return json.loads(json.dumps(d, sort_keys=True, default=str))


def config_hash(config: Any) -> str:
    """First 10 hex digits of the SHA-256 of the config, execution-only fields excluded."""
    d = {
        k: v
        for k, v in config_dict(config).items()
        if k not in _UNHASHED_FIELDS and not (k in _HASHED_UNLESS_DEFAULT and v == _HASHED_UNLESS_DEFAULT[k])
    }
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def run_dir_name(spec: RunSpec, config: Any) -> str:
    """`<experiment>__<algo>__<hash>`."""
    return f"{spec.train_experiment}__{spec.algo}__{config_hash(config)}"

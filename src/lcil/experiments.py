"""# The thesis's experiments (Table 7.1) and their presets

Three experiments, each tested with seen-word sentences (T) and with new-word sentences
(N, "Linguistic Generalisation"), give the six columns of Table 8.1:

| experiment | trains on | tests on | epochs (thesis) | algorithms |
|---|---|---|---|---|
| `multi-confusion` | 6 multi behaviours | the same 6 | 100 | BC, CIL, EL-CIL, L-CIL |
| `composite-confusion` | 2 composite behaviours | the same 2 | 100 | all six |
| `composite-ambiguous` | 2 composite behaviours | the ambiguous one, in its area | 200 | all six |

BC has 5 seeds, every other algorithm 10. Composite-confusion and composite-ambiguous
train on the same data, so one composite training run of 200 epochs serves both when the
trainer evaluates both test sets: Comp is read at epoch 100, Amb at epoch 200. With a
constant learning rate and no early stopping this equals two separate runs.

## Presets

`thesis` is Table 6.1 and Table 7.1 as written. `quick` (the default of `lcil reproduce`)
is sized to finish on a 2-core CPU in about ten minutes; `smoke` runs in seconds for
tests. Every difference from `thesis` is listed by `Preset.deviations()` and printed in
the report.

## Run folders

Each training run lives in `OUT/runs/<experiment>__<algo>__<hash>`, the hash being the
first 10 hex digits of the SHA-256 of its full training configuration (device and output
folder excluded: they change where it runs, not what it computes). Runs of different
presets or settings therefore never share a folder, and a folder's `config.json` says
exactly what it holds. A folder with the trainer's `done` marker is skipped; any other is
handed back to the trainer, which resumes from its last checkpoint.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ALGORITHMS: tuple[str, ...] = ("bc", "cil", "elcil", "lcil", "elcil-f", "lcil-f")
"""Algorithm ids, as `lcil train --algo` spells them, in Table 8.1's row order."""

ALGO_LABELS: Mapping[str, str] = {
    "bc": "BC",
    "cil": "CIL",
    "elcil": "EL-CIL",
    "lcil": "L-CIL",
    "elcil-f": "EL-CIL f",
    "lcil-f": "L-CIL f",
}
"""Names as the thesis prints them."""

LANGUAGE_ALGORITHMS: frozenset[str] = frozenset({"elcil", "lcil", "elcil-f", "lcil-f"})
"""The algorithms whose input is a sentence (only they have new-word columns)."""


class UnknownPresetError(KeyError):
    """A preset name that is not one of `PRESETS`."""


class UnknownExperimentError(KeyError):
    """An experiment id that is not one of `EXPERIMENTS`."""


@dataclass(frozen=True)
class Experiment:
    """One experiment of Table 7.1 (a pair of columns of Table 8.1)."""

    id: str
    """As `lcil train --experiment` spells it."""
    label: str
    """Column label in Table 8.1 ("Multi", "Comp", "Amb")."""
    train_collection: str
    """Behaviour collection trained on ("multi" or "composite")."""
    thesis_epochs: int
    """Epochs at which the thesis reads the result (§8.1.4)."""
    algorithms: tuple[str, ...]
    """Algorithms the thesis ran on it."""


EXPERIMENTS: Mapping[str, Experiment] = {
    e.id: e
    for e in (
        Experiment("multi-confusion", "Multi", "multi", 100, ("bc", "cil", "elcil", "lcil")),
        Experiment("composite-confusion", "Comp", "composite", 100, ALGORITHMS),
        Experiment("composite-ambiguous", "Amb", "composite", 200, ALGORITHMS),
    )
}


@dataclass(frozen=True)
class Column:
    """One column of Table 8.1: an experiment with one kind of test sentence."""

    experiment: str
    """Experiment id."""
    split: str
    """"test" (seen words, T) or "new_word" (Linguistic Generalisation, N)."""

    @property
    def label(self) -> str:
        """"Multi", "Multi LG", ..."""
        base = EXPERIMENTS[self.experiment].label
        return base if self.split == "test" else f"{base} LG"

    def algorithms(self) -> tuple[str, ...]:
        """Rows the thesis fills in this column (new-word columns: language methods only)."""
        algos = EXPERIMENTS[self.experiment].algorithms
        if self.split == "new_word":
            return tuple(a for a in algos if a in LANGUAGE_ALGORITHMS)
        return algos


COLUMNS: tuple[Column, ...] = tuple(
    Column(e, s) for e in EXPERIMENTS for s in ("test", "new_word")
)
"""The six columns of Table 8.1, in its order."""


@dataclass(frozen=True)
class Preset:
    """How big the grid is and how each run is trained."""

    name: str
    """Preset name."""
    train_preset: str
    """The trainer's own preset (`lcil.train`) every run starts from."""
    seeds: int
    """Seeds per algorithm (thesis: 10)."""
    seeds_bc: int
    """Seeds for BC (thesis: 5)."""
    epochs: Mapping[str, int] | None = None
    """Epochs per experiment id (thesis: 100, 200 for composite-ambiguous); None takes the
    trainer preset's (`lcil.presets.PRESETS`)."""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """Fields of the trainer's config changed from its `train_preset` (lr, data size...)."""
    share_composite: bool = True
    """Train composite once for both composite experiments (needs the trainer to
    evaluate both test sets in one run)."""
    rollout_starts: int = 4
    """Test starts per behaviour drawn in the rollout figures (Figs. 15–17)."""
    closed_loop_episodes: int = 20
    """Closed-loop episodes per behaviour and seed (`lcil.evaluate.closed_loop_report`)."""
    closed_loop_max_steps: int | None = None
    """Step limit of those episodes; None: the verifier's time limit (smoke: a few steps)."""
    dagger_rounds: int = 0
    """DAgger rounds added to the runs of the grid (`lcil.dagger`; 0: none; `--dagger`)."""
    dagger_experiments: tuple[str, ...] | None = None
    """Training experiments whose runs get the DAgger rounds (None: all of them)."""
    description: str = ""
    """One line for the report."""

    def with_seeds(self, n: int | None) -> Preset:
        """The same preset with `n` seeds for every algorithm (BC keeps its half, ≥ 1)."""
        if n is None:
            return self
        if n < 1:
            raise ValueError(f"--seeds must be ≥ 1, got {n}")
        ratio = self.seeds_bc / self.seeds
        return dataclasses.replace(self, seeds=n, seeds_bc=max(1, round(n * ratio)))

    def seeds_for(self, algo: str) -> int:
        """Number of seeds `algo` trains with."""
        return self.seeds_bc if algo == "bc" else self.seeds

    def epochs_for(self, experiment: str) -> int:
        """Epochs of `experiment` under this preset."""
        if self.epochs is not None:
            return int(self.epochs[experiment])
        from lcil.presets import get_preset as get_train_preset

        return get_train_preset(self.train_preset).epochs_for(experiment)


THESIS_EPOCHS: Mapping[str, int] = {e.id: e.thesis_epochs for e in EXPERIMENTS.values()}

PRESETS: Mapping[str, Preset] = {
    "thesis": Preset(
        name="thesis",
        train_preset="thesis",
        seeds=10,
        seeds_bc=5,
        epochs=THESIS_EPOCHS,
        rollout_starts=6,
        closed_loop_episodes=50,
        description="Table 6.1 and Table 7.1 as written.",
    ),
    "quick": Preset(
        name="quick",
        train_preset="quick",
        seeds=5,
        seeds_bc=3,
        epochs={"multi-confusion": 50, "composite-confusion": 30, "composite-ambiguous": 40},
        # Plain behavioural cloning leaves the road on most closed-loop episodes at this size;
        # two DAgger rounds show what the conditioning does once the learner stays on it.
        dagger_rounds=2,
        # Multi only: that is where instruction-following is measured at three decision
        # points; DAgger on the long composite runs would double the preset's time.
        dagger_experiments=("multi-confusion",),
        description="Sized for about ten minutes on a 2-core CPU, with 2 DAgger rounds on Multi.",
    ),
    "smoke": Preset(
        name="smoke",
        train_preset="smoke",
        seeds=2,
        seeds_bc=2,
        epochs={"multi-confusion": 2, "composite-confusion": 2, "composite-ambiguous": 3},
        rollout_starts=2,
        closed_loop_episodes=2,
        closed_loop_max_steps=60,
        description="Seconds; for tests only, its numbers mean nothing.",
    ),
}


def get_preset(name: str) -> Preset:
    """The preset called `name`; an unknown name lists the valid ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise UnknownPresetError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}") from None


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


def grid(preset: Preset) -> list[RunSpec]:
    """The training runs of Table 7.1 under `preset`, composite runs shared if it says so."""
    runs: list[RunSpec] = []
    shared = preset.share_composite
    for exp in EXPERIMENTS.values():
        for algo in exp.algorithms:
            epochs = preset.epochs_for(exp.id)
            if shared and exp.id == "composite-confusion":
                continue  # served by the composite-ambiguous run below
            serves = (ReadPoint(exp.id, epochs),)
            if shared and exp.id == "composite-ambiguous":
                comp = preset.epochs_for("composite-confusion")
                serves = (ReadPoint("composite-confusion", comp),) + serves
                epochs = max(epochs, comp)
            runs.append(RunSpec(exp.id, algo, preset.seeds_for(algo), epochs, serves))
    return runs


# --- configuration hashing ---------------------------------------------------------

_UNHASHED_FIELDS = frozenset({"device", "out_dir", "progress"})
"""Config fields that change where or how visibly a run executes, not what it computes."""


def config_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready dict of a (dataclass) training config."""
    d = dataclasses.asdict(config) if dataclasses.is_dataclass(config) else dict(config)
    return json.loads(json.dumps(d, sort_keys=True, default=str))


def config_hash(config: Any) -> str:
    """First 10 hex digits of the SHA-256 of the config, execution-only fields excluded."""
    d = {k: v for k, v in config_dict(config).items() if k not in _UNHASHED_FIELDS}
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def run_dir_name(spec: RunSpec, config: Any) -> str:
    """`<experiment>__<algo>__<hash>`."""
    return f"{spec.train_experiment}__{spec.algo}__{config_hash(config)}"


# --- running the grid --------------------------------------------------------------

DONE_MARKER = "done"
"""File the trainer writes when a run has finished all its epochs (`lcil.train`)."""


def train_config(spec: RunSpec, preset: Preset, device: str = "auto") -> Any:
    """The trainer's `TrainConfig` of one run of the grid."""
    from lcil.train import make_config

    return make_config(
        preset.train_preset,
        algo=spec.algo,
        experiment=spec.train_experiment,
        seeds=spec.seeds,
        epochs=spec.epochs,
        device=device,
        **dict(preset.overrides),
    )


@dataclass
class RunRecord:
    """One run of the grid after `run_grid`."""

    spec: RunSpec
    """What it is."""
    config: Any
    """Its full training config."""
    dir: Path
    """Its run folder."""
    status: str
    """"trained", "resumed" or "skipped (done)"."""


TrainFn = Callable[[Any, Path], Any]


def _print(message: str) -> None:
    print(message, flush=True)  # progress lines must show up at once, also through a pipe


_COST = {"bc": 0.05, "cil": 0.3, "elcil": 0.5, "lcil": 1.0}
"""Rough relative cost of an epoch per model family (measured on the quick preset), used
only to start the longest runs first when several run in parallel."""


def _cost(spec: RunSpec) -> float:
    family = spec.algo.removesuffix("-f")
    return _COST.get(family, 1.0) * spec.epochs * spec.seeds


def default_jobs(device: str = "auto", threads: int | None = None) -> int:
    """Training processes run at once: one per `threads` CPU cores on CPU, one on a GPU."""
    from lcil.device import resolve_device

    if resolve_device(device).type == "cuda":
        return 1
    t = default_threads() if threads is None else max(1, int(threads))
    return max(1, (os.cpu_count() or 1) // t)


def _train_in_worker(config: Any, run_dir: Path, threads: int) -> Path:
    """One run in a worker process (top level, so it pickles)."""
    import torch

    from lcil.train import train

    torch.set_num_threads(threads)
    train(config, run_dir, progress=False)
    return run_dir


def run_grid(
    preset: Preset,
    out_dir: str | Path,
    device: str = "auto",
    train_fn: TrainFn | None = None,
    progress: bool | None = None,
    log: Callable[[str], None] | None = _print,
    jobs: int = 1,
    threads: int | None = None,
) -> list[RunRecord]:
    """Train every run of `grid(preset)` under `out_dir/runs/`, skipping finished ones.

    `train_fn(config, run_dir)` defaults to `lcil.train.train`; a folder holding the
    `done` marker is not handed to it at all. `jobs` > 1 trains that many runs at once in
    worker processes of `threads` torch threads each, longest first (only with the
    default `train_fn`). Records come back in grid order.
    """
    root = Path(out_dir) / "runs"
    records: list[RunRecord] = []
    todo: list[RunRecord] = []
    specs = grid(preset)
    for spec in specs:
        config = train_config(spec, preset, device)
        run_dir = root / run_dir_name(spec, config)
        if (run_dir / DONE_MARKER).exists():
            status = "skipped (done)"
        else:
            status = "resumed" if (run_dir / "metrics.jsonl").exists() else "trained"
        rec = RunRecord(spec, config, run_dir, status)
        records.append(rec)
        if status != "skipped (done)":
            todo.append(rec)
    say = log or (lambda s: None)
    n = len(todo)

    def started(i: int, rec: RunRecord, queued: bool = False) -> None:
        verb = "resuming" if rec.status == "resumed" else "training"
        say(f"[{i}/{n}] {'queued for ' + verb if queued else verb} {rec.dir.name} "
            f"({rec.spec.seeds} seeds, {rec.spec.epochs} epochs)")

    if train_fn is not None or jobs <= 1 or n <= 1:
        if train_fn is None:
            from lcil.train import train as _train

            def train_fn(config, run_dir):  # noqa: E306
                return _train(config, run_dir, progress=progress)

        for i, rec in enumerate(todo, 1):
            started(i, rec)
            train_fn(rec.config, rec.dir)
        return records

    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    t = default_threads() if threads is None else max(1, int(threads))
    order = sorted(todo, key=lambda r: -_cost(r.spec))
    with ProcessPoolExecutor(max_workers=min(jobs, n), mp_context=mp.get_context("spawn")) as pool:
        futures = {}
        for i, rec in enumerate(order, 1):
            started(i, rec, queued=True)
            futures[pool.submit(_train_in_worker, rec.config, rec.dir, t)] = rec
        finished = 0
        for f in as_completed(futures):
            if f.exception() is not None:
                for g in futures:
                    g.cancel()  # runs not yet started; the running ones end their epoch loop
                raise f.exception()
            finished += 1
            say(f"finished {futures[f].dir.name} ({finished}/{n})")
    return records


def deviations(preset: Preset) -> list[str]:
    """How `preset` differs from the thesis, field by field, read off the actual configs."""
    thesis = PRESETS["thesis"]
    out: list[str] = []
    if (preset.seeds, preset.seeds_bc) != (thesis.seeds, thesis.seeds_bc):
        out.append(f"seeds: {preset.seeds} per algorithm, {preset.seeds_bc} for BC "
                   f"(thesis: {thesis.seeds}, {thesis.seeds_bc} for BC)")
    for e in EXPERIMENTS:
        if preset.epochs_for(e) != thesis.epochs_for(e):
            out.append(f"epochs of {e}: {preset.epochs_for(e)} (thesis: {thesis.epochs_for(e)})")
    seen: dict[str, tuple[Any, Any, set[str]]] = {}
    for spec in grid(preset):
        ours = config_dict(train_config(spec, preset))
        base = config_dict(train_config(dataclasses.replace(spec, seeds=thesis.seeds_for(spec.algo)), thesis))
        for k in sorted(set(ours) | set(base)):
            if k in ("epochs", "seeds", "device") or ours.get(k) == base.get(k):
                continue
            key = f"{k}={ours.get(k)!r}/{base.get(k)!r}"
            seen.setdefault(key, (ours.get(k), base.get(k), set()))[2].add(spec.algo)
    only = {"freeze_after_epochs": "elcil-f", "freeze_patience": "lcil-f", "teacher_forcing": "lcil, lcil-f",
            "sentence_loss": "lcil, lcil-f"}
    for key, (v, b, algos) in seen.items():
        field_name = key.split("=", 1)[0]
        who = f" ({only[field_name]} only)" if field_name in only else ""
        if not who and len(algos) < len({s.algo for s in grid(preset)}):
            who = f" ({', '.join(sorted(algos))})"
        out.append(f"{field_name}: {v!r} (thesis: {b!r}){who}")
    return out


# --- reading the runs --------------------------------------------------------------


def metric_curves(run_dir: Path, metric: str, epochs: int | None = None) -> np.ndarray:
    """(seeds, epochs) array of one metric of a run's `metrics.jsonl` (seeds ascending).

    A missing metric raises `KeyError` naming the run and the metrics it has.
    """
    from lcil.train import read_metrics

    rows = read_metrics(run_dir)
    if rows and metric not in rows[0]:
        raise KeyError(f"{run_dir.name}: no metric {metric!r}; it logs {sorted(rows[0])}")
    seeds = sorted({r["seed"] for r in rows})
    last = max((r["epoch"] for r in rows), default=0)
    n = last if epochs is None else min(epochs, last)
    out = np.full((len(seeds), n), np.nan)
    col = {s: i for i, s in enumerate(seeds)}
    for r in rows:
        if r["epoch"] <= n and r.get(metric) is not None:
            out[col[r["seed"]], r["epoch"] - 1] = r[metric]
    return out


def column_metric(spec: RunSpec, column: Column) -> str:
    """The metrics.jsonl key holding `column`'s test MSE in a run of `spec`."""
    if spec.train_experiment == "composite-ambiguous" and column.experiment == "composite-confusion":
        return f"confusion_{column.split}_mse"
    return f"{column.split}_mse"


def read_epoch(spec: RunSpec, experiment: str) -> int | None:
    """Epoch at which `spec`'s run is read for `experiment` (None: it does not serve it)."""
    for point in spec.serves:
        if point.experiment == experiment:
            return point.epoch
    return None


@dataclass
class OfflineResults:
    """The numbers of Table 8.1 and Figures 7–12, read from the run folders."""

    curves: dict[str, dict[str, np.ndarray]]
    """Column label → algo → (seeds, epochs) test MSE, up to the column's read epoch."""
    finals: dict[str, dict[str, np.ndarray]]
    """Column label → algo → (seeds,) test MSE at the read epoch (Table 8.1's numbers)."""
    bleu: dict[str, dict[str, np.ndarray]]
    """L-CIL / L-CIL f of composite-ambiguous → sentence set → (seeds, epochs) BLEU."""


BLEU_SETS: Mapping[str, str] = {
    "train": "composite train sentences",
    "confusion_test": "composite test sentences",
    "test": "ambiguous",
}
"""metrics.jsonl BLEU prefix → legend of Fig. 12 (the ambiguous set keyed "ambiguous")."""


def read_offline(records: Sequence[RunRecord]) -> OfflineResults:
    """Curves, final values and BLEU of every column from finished runs."""
    curves: dict[str, dict[str, np.ndarray]] = {}
    finals: dict[str, dict[str, np.ndarray]] = {}
    for column in COLUMNS:
        for rec in records:
            epoch = read_epoch(rec.spec, column.experiment)
            if epoch is None:
                continue
            c = metric_curves(rec.dir, column_metric(rec.spec, column), epoch)
            curves.setdefault(column.label, {})[rec.spec.algo] = c
            if rec.spec.algo in column.algorithms():
                finals.setdefault(column.label, {})[rec.spec.algo] = c[:, -1]
    bleu: dict[str, dict[str, np.ndarray]] = {}
    for rec in records:
        if rec.spec.algo in ("lcil", "lcil-f") and rec.spec.train_experiment == "composite-ambiguous":
            sets = {}
            for prefix, label in BLEU_SETS.items():
                try:
                    sets["ambiguous" if prefix == "test" else label] = metric_curves(rec.dir, f"{prefix}_bleu")
                except KeyError:
                    pass
            bleu[rec.spec.algo] = sets
    return OfflineResults(curves, finals, bleu)


# --- sentence embeddings (Figs. 13–14) ---------------------------------------------

EMBEDDING_ALGOS: tuple[str, ...] = ("elcil", "lcil", "elcil-f", "lcil-f")
"""The algorithms with a sentence encoder, in Figures 13–14's order."""


@dataclass
class EmbeddingResults:
    """Test-sentence embeddings of the composite-ambiguous runs."""

    points: dict[str, np.ndarray]
    """algo → (N, 2) t-SNE of seed 0's embeddings."""
    labels: dict[str, list[str]]
    """algo → behaviour id of each sentence."""
    distances: dict[str, dict[str, np.ndarray]]
    """algo → training behaviour id → (seeds,) mean distance of the ambiguous sentences to
    that behaviour's centroid (32-d embedding space)."""


def _test_sentences(dataset, seed: int) -> tuple[list[str], list[str]]:
    """Every test sentence (the grammar's 20 per behaviour, however few trajectories the
    preset pairs them with) of the dataset's behaviours, and the behaviour of each."""
    from lcil import lang

    sents, labels = [], []
    for b in dataset.behaviors:
        for sentence in lang.sentences(b, "test", seed=seed):
            sents.append(sentence)
            labels.append(b)
    return sents, labels


def read_embeddings(records: Sequence[RunRecord], ambiguous: str = "ambiguous/second_left") -> EmbeddingResults:
    """Embed the composite test sentences and the ambiguous test sentences with every seed of
    each language-conditioned composite-ambiguous run; t-SNE seed 0's."""
    from lcil.train.data import Dataset
    from lcil.metrics.tsne import centroid_distances, tsne_2d
    from lcil.policy import Policy

    res = EmbeddingResults({}, {}, {})
    for rec in records:
        if rec.spec.algo not in EMBEDDING_ALGOS or rec.spec.train_experiment != "composite-ambiguous":
            continue
        dataset = Dataset.load(rec.dir / "dataset.pt")
        sents, labels = _test_sentences(dataset, int(config_dict(rec.config).get("data_seed", 0)))
        emb = np.asarray(Policy.load_all(rec.dir).embed(sents))  # (S, N, 32)
        res.points[rec.spec.algo] = tsne_2d(emb[0], seed=0)
        res.labels[rec.spec.algo] = labels
        per_seed = [centroid_distances(e, labels, ambiguous) for e in emb]
        res.distances[rec.spec.algo] = {b: np.array([d[b] for d in per_seed]) for b in per_seed[0]}
        if BAG_OF_WORDS not in res.distances:
            bow = _mean_word_vectors(sents, rec.dir)
            if bow is not None:
                d = centroid_distances(bow, labels, ambiguous)
                res.distances[BAG_OF_WORDS] = {b: np.array([v]) for b, v in d.items()}
    if BAG_OF_WORDS in res.distances:  # the reference goes last
        res.distances[BAG_OF_WORDS] = res.distances.pop(BAG_OF_WORDS)
    return res


BAG_OF_WORDS = "w2v mean"
"""Reference 'encoder' of the embedding finding: a sentence as the mean of its word vectors."""


def _mean_word_vectors(sentences: Sequence[str], run_dir: Path) -> np.ndarray | None:
    import torch

    path = run_dir / "vocab.pt"
    if not path.exists():
        return None
    vocab = torch.load(path, map_location="cpu", weights_only=True)
    index = {w: i for i, w in enumerate(vocab["words"])}
    vectors = vocab["vectors"].numpy()
    from lcil.lang import tokenize

    rows = []
    for s in sentences:
        ids = [index[w] for w in tokenize(s) if w in index]
        rows.append(vectors[ids].mean(axis=0) if ids else np.zeros(vectors.shape[1]))
    return np.asarray(rows)


# --- rollouts (Figs. 15–17) ------------------------------------------------------------


def test_starts(dataset, split: str = "test") -> list[tuple[np.ndarray, str, str]]:
    """(start state (4,), sentence, behaviour id) of every trajectory of a split.

    A split stores its trajectories one after another, each with its own sentence, so a
    trajectory starts wherever the sentence (or the behaviour) changes. For the ambiguous
    behaviour, whose split is cut to the ambiguous area, this is where the car enters it.
    """
    s = dataset.splits[split]
    sent = s.sentence.numpy()
    beh = s.behavior.numpy()
    first = np.flatnonzero(np.r_[True, (sent[1:] != sent[:-1]) | (beh[1:] != beh[:-1])])
    states = s.states.numpy()
    return [(states[i].copy(), dataset.sentences[sent[i]], dataset.behaviors[beh[i]]) for i in first]


@dataclass
class RolloutSet:
    """Rollouts of one policy on one behaviour from a few test starts, one instruction."""

    algo: str
    """Algorithm id."""
    behavior: str
    """Behaviour id driven."""
    sentence: str
    """Instruction given (CIL: the behaviour id)."""
    paths: list[np.ndarray]
    """Per car, (T, 4) states."""
    outcomes: list[str]
    """Per car outcome."""
    expert: list[np.ndarray]
    """The expert's paths from the same starts."""


def _rollout_policy(run_dir: Path, algo: str, behavior: str, starts: np.ndarray, sentence: str,
                    max_steps: int | None) -> tuple[list[np.ndarray], list[str]]:
    from lcil.policy import Policy
    from lcil.sim.rollout import rollout

    policy = Policy.load(run_dir, seed=0)
    cue = behavior if algo == "cil" else sentence
    act_rows = policy.instructed([cue])  # the instruction is encoded once, not at every step

    def act(states):
        return act_rows(states, np.zeros(len(states), dtype=np.int64))

    r = rollout(act, starts, behavior, max_steps=max_steps)
    return list(r.states), list(r.outcome)


def rollouts(rec: RunRecord, behaviors: Sequence[str], n_starts: int,
             max_steps: int | None = None) -> list[RolloutSet]:
    """Seed 0 of a run driving each of `behaviors` from its first `n_starts` test starts
    (T, or the composite T of a composite-ambiguous run), cued by the first start's test
    sentence."""
    from lcil.train.data import Dataset
    from lcil.world.expert import Expert
    from lcil.sim.rollout import rollout

    dataset = Dataset.load(rec.dir / "dataset.pt")
    starts = [s for split in ("test", "confusion_test") if split in dataset.splits
              for s in test_starts(dataset, split)]
    out = []
    for b in behaviors:
        mine = [s for s in starts if s[2] == b][:n_starts]
        if not mine:
            continue
        xs = np.stack([s[0] for s in mine])
        paths, outcomes = _rollout_policy(rec.dir, rec.spec.algo, b, xs, mine[0][1], max_steps)
        ex = rollout(Expert(b).act, xs, b, max_steps=max_steps)
        cue = b if rec.spec.algo == "cil" else mine[0][1]
        out.append(RolloutSet(rec.spec.algo, b, cue, paths, outcomes, list(ex.states)))
    return out


# --- the whole thing -----------------------------------------------------------------

AMBIGUOUS = "ambiguous/second_left"
AMBIGUOUS_ROLLOUT_STEPS = 200
"""Steps of the partial ambiguous rollouts (Fig. 17): enough to cross the area (≈ 450 px)."""
ZOOM_MARGIN = 250.0
"""Pixels shown around the ambiguous area in Fig. 17."""


def default_threads() -> int:
    """torch threads for `reproduce`: `OMP_NUM_THREADS` if set, else 1.

    The models are small (batch 128 × seeds, width 128): on a 2-core CPU that anything
    else also uses, torch's default of one thread per core spends its time waiting at
    OpenMP barriers. Measured here with other jobs running: a quick-preset L-CIL epoch
    took 1.7–2.2 s with 1 thread and 13–63 s with 2; a single-state policy step of CIL
    (batch norm) 0.2 ms against 34 ms.
    """
    env = os.environ.get("OMP_NUM_THREADS")
    try:
        return max(1, int(env)) if env else 1
    except ValueError:
        return 1


class torch_threads:
    """Context manager setting torch's intra-op thread count, restoring it on exit."""

    def __init__(self, n: int | None) -> None:
        self.n = default_threads() if n is None else int(n)

    def __enter__(self) -> "torch_threads":
        import torch

        self.old = torch.get_num_threads()
        torch.set_num_threads(self.n)
        return self

    def __exit__(self, *exc) -> None:
        import torch

        torch.set_num_threads(self.old)


def _machine(device: str) -> str:
    import platform

    import torch

    from lcil.device import resolve_device

    dev = resolve_device(device)
    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else f"CPU ({os.cpu_count()} cores)"
    return f"{platform.node() or 'this machine'}, {name}, torch {torch.__version__}"


def _notes(preset: Preset) -> list[str]:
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
    if preset.share_composite:
        notes.insert(1, "Composite-confusion and composite-ambiguous share their training runs (same data): "
                        "the trainer evaluates the composite T and N (`confusion_test_mse`, "
                        "`confusion_new_word_mse`) and the ambiguous T and N in the same run, so Comp is read "
                        "at its epoch of the longer run. With a constant learning rate this equals separate runs.")
    return notes


def reproduce(
    preset: str = "quick",
    out: str | Path | None = None,
    device: str = "auto",
    seeds: int | None = None,
    train_fn: TrainFn | None = None,
    log: Callable[[str], None] | None = _print,
    command: str | None = None,
    threads: int | None = None,
    jobs: int | None = None,
    dagger: int | None = None,
) -> Path:
    """Train the grid of `preset` (resuming), then write `out/report.md` with Table 8.1,
    the findings of chapter 8 and Figures 6–17 beside it. Returns the report's path.

    `threads`: torch intra-op threads per process (None: `default_threads()`); `jobs`:
    training runs at once (None: `default_jobs()`); `dagger`: DAgger rounds on every run
    (None: the preset's `dagger_rounds`)."""
    import time

    t0 = time.perf_counter()
    with torch_threads(threads) as th:
        jobs = default_jobs(device, th.n) if jobs is None else jobs
        return _reproduce(preset, out, device, seeds, train_fn, log, command, t0, th.n, jobs, dagger)


def _reproduce(preset, out, device, seeds, train_fn, log, command, t0, threads, jobs, dagger=None) -> Path:
    import time

    from lcil import report as rp

    p = get_preset(preset).with_seeds(seeds)
    if dagger is not None:
        p = dataclasses.replace(p, dagger_rounds=int(dagger))
    out = Path(out) if out is not None else Path("runs") / p.name
    out.mkdir(parents=True, exist_ok=True)
    say = log or (lambda s: None)
    records = run_grid(p, out, device=device, train_fn=train_fn, log=log, jobs=jobs, threads=threads)

    say("reading metrics ...")
    offline = read_offline(records)
    figures: list[tuple[str, str]] = []

    say("figure 6: map with expert routes ...")
    figures.append(_map_figure(out))
    figures += rp.learning_curve_figures(out, offline.curves)
    figures += rp.bleu_figure(out, offline.bleu)

    say("sentence embeddings and t-SNE ...")
    emb = read_embeddings(records, AMBIGUOUS)
    figures += rp.tsne_figures(out, emb.points, emb.labels)

    say("rollouts ...")
    figures += _rollout_figures(out, p, records)

    say("closed-loop evaluation ...")
    from lcil.evaluate.closed_loop_report import reproduce_section

    closed_md, closed_figs = reproduce_section(out, p, records, log=log)
    figures += closed_figs

    marked = {}
    from lcil.metrics.stats import mark_column

    for col, by_algo in offline.finals.items():
        marked[col] = mark_column(by_algo)
    findings = [
        rp.finding_bc_worst(offline.finals),
        rp.finding_conditional_close(offline.finals),
        rp.finding_cil_fails_ambiguous(offline.finals),
        rp.finding_freezing_helps(offline.finals),
        rp.finding_ambiguous_embeddings(emb.distances),
        rp.finding_bleu(offline.bleu),
    ]
    train_seconds = 0.0
    for rec in records:
        from lcil.train import read_metrics

        per_epoch = {r["epoch"]: r.get("seconds", 0.0) for r in read_metrics(rec.dir)}
        train_seconds += sum(per_epoch.values())
    cmd = command or (f"lcil reproduce --preset {p.name} --out {out}" + (f" --device {device}" if device != "auto" else "")
                      + (f" --seeds {seeds}" if seeds is not None else "")
                      + (f" --dagger {dagger}" if dagger is not None else ""))
    data = rp.ReportData(
        preset=p.name,
        command=cmd,
        columns=[c.label for c in COLUMNS],
        algos=list(ALGORITHMS),
        marked=marked,
        findings=findings,
        figures=figures,
        deviations=deviations(p),
        wall_seconds=time.perf_counter() - t0,
        train_seconds=train_seconds,
        runs=[(r.dir.name, r.status) for r in records],
        notes=_notes(p),
        extra_sections=[("Closed-loop evaluation", closed_md)],
        machine=f"{_machine(device)}; {jobs} training process(es) × {threads} torch thread(s)",
    )
    path = rp.write_report(out, data)
    say(f"wrote {path} ({data.wall_seconds:.0f} s)")
    return path


def _map_figure(out: Path, per_behavior: int = 5, seed: int = 0) -> tuple[str, str]:
    from lcil.world.behaviors import BEHAVIORS
    from lcil.world.expert import demonstrate
    from lcil.viz.map import plot_routes

    trajs = {b: demonstrate(b, per_behavior, seed=seed) for b in BEHAVIORS}
    name = "fig06_map.png"
    plot_routes(trajs, out / name, title=f"Expert demonstrations ({per_behavior} per behaviour, seed {seed})")
    return name, "Fig. 6: the map with expert routes of the nine behaviours"


def _rollout_figures(out: Path, preset: Preset, records: Sequence[RunRecord]) -> list[tuple[str, str]]:
    from lcil import report as rp
    from lcil.world.behaviors import collection_behaviors
    from lcil.sim.mapfile import load_map

    by = {(r.spec.train_experiment, r.spec.algo): r for r in records}
    k = preset.rollout_starts
    multi = composite = ()
    if ("multi-confusion", "lcil") in by:
        multi = rollouts(by[("multi-confusion", "lcil")], [b.id for b in collection_behaviors("multi")], k)
    comp_exp = "composite-ambiguous" if preset.share_composite else "composite-confusion"
    if (comp_exp, "lcil") in by:
        composite = rollouts(by[(comp_exp, "lcil")], [b.id for b in collection_behaviors("composite")], k)
    ambiguous = []
    for algo in ALGORITHMS:
        rec = by.get(("composite-ambiguous", algo))
        if rec is not None:
            ambiguous += rollouts(rec, [AMBIGUOUS], k, max_steps=AMBIGUOUS_ROLLOUT_STEPS)
    area = load_map().ambiguous_area
    zoom = None
    if area is not None:
        x0, y0, x1, y1 = area.rect
        zoom = (x0 - ZOOM_MARGIN, x1 + ZOOM_MARGIN, y0 - ZOOM_MARGIN, y1 + ZOOM_MARGIN)
    return rp.rollout_figures(out, multi, composite, ambiguous, zoom)

"""Training: all seeds of one algorithm as one batched model, resumable, with per-epoch metrics.

```python
from lcil.train import make_config, train
run = train(make_config("smoke", algo="lcil", experiment="multi-confusion", seeds=2), "runs/demo")
```

## One model, S seeds

The `S` seeds of a run are slices of one seed-batched model (`lcil.models`). Seed `s`
has its own initialisation (a `torch.Generator` seeded with its seed), its own batch
order (its own permutation of the training samples each epoch) and its own
teacher-forcing draws (one coin per decoder step per batch). The loss is the *sum* over
seeds of each seed's mean loss, so each seed's gradient is the one it would get alone,
and Adam — elementwise — then updates each slice exactly as a one-seed Adam would. A run
of S seeds therefore equals S one-seed runs up to float rounding (tested).

The last incomplete batch of an epoch is dropped (batch norm needs a full batch; the
order changes every epoch, so no sample is always left out).

## Freezing (the "f" variants)

- `elcil-f`: a seed's encoder is frozen once `freeze_after_epochs` epochs are done.
- `lcil-f`: a seed's encoder is frozen after `freeze_patience` consecutive epochs in which
  the sentence loss of the `test` split's sentences rose. In composite-ambiguous these are
  the ambiguous behaviour's sentences (the thesis's rule); the other experiments have no
  ambiguous behaviour and use their test sentences. The sentence loss is measured by
  free-running decoding (no teacher forcing), so it is deterministic.

Freezing is per seed: the frozen seeds' encoder gradients are zeroed and their encoder
slices restored after each optimiser step, so Adam's momentum cannot move them.

## The run folder

| file | what |
|---|---|
| `config.json` | the full `TrainConfig`; a folder is only resumed with the same config (`epochs` and `device` may differ) |
| `dataset.pt` | the generated dataset, so resuming never regenerates it |
| `vocab.pt`, `word_vectors.npz` | the vocabulary and word vectors the sentences were encoded with |
| `metrics.jsonl` | one JSON line per epoch per seed (see `METRICS`) |
| `checkpoint.pt` | model, optimiser, RNG and freeze state after the last finished epoch, written atomically |
| `done` | written when the configured epochs are finished |

Killing a run and calling `train` again on the same folder resumes from the last
checkpoint and ends with bit-identical numbers (except `seconds`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcil.files import atomic_torch_save, atomic_write_text
from lcil.train.data import (
    DataConfig,
    Dataset,
    SampleSet,
    check_experiment,
    load_or_build_dataset,
    sentence_table,
    train_word_vectors,
)
from lcil.models import ALGOS, HEADINGS, INIT_SCHEMES, SENTENCE_LOSSES, ModelSpec, SeedPolicyNet, SentenceTable, build_model, family

CHECKPOINT_FORMAT = 1
WORD_VECTORS_FILE = "word_vectors.npz"
DEVICES = ("cpu", "cuda", "auto")
#: Config fields that may differ when a run folder is resumed (they do not change the numbers).
RESUMABLE_FIELDS = frozenset({"epochs", "device"})


class ConfigError(ValueError):
    """A training setting with an invalid value (the message names the field and the valid values)."""


class RunConfigMismatchError(ValueError):
    """A run folder holds a run of a different config; it is never resumed with this one."""


class CheckpointError(ValueError):
    """A checkpoint that is corrupt, truncated or from an incompatible version."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run: one algorithm, one experiment, `seeds` seeds trained together."""

    algo: str = "lcil"
    """"bc", "cil", "elcil", "lcil", "elcil-f" or "lcil-f"."""
    experiment: str = "multi-confusion"
    """"multi-confusion", "composite-confusion" or "composite-ambiguous"."""
    seeds: int = 10
    """Number of seeds trained together (thesis: 10, 5 for BC)."""
    first_seed: int = 0
    """The seeds are first_seed, first_seed + 1, ...; seed k is the same network in any run."""
    epochs: int = 100
    """Passes over the training set (thesis: 100, 200 for composite-ambiguous)."""
    lr: float = 3e-5
    """Adam learning rate (Table 6.1)."""
    batch_size: int = 128
    """Samples per batch per seed (Table 6.1)."""
    betas: tuple[float, float] = (0.9, 0.999)
    """Adam's β1, β2 (Table 6.1)."""
    teacher_forcing: float = 0.5
    """L-CIL: probability that a decoder step is fed the true previous word (Table 6.1)."""
    sentence_loss: str = "mse"
    """L-CIL: "mse" on word vectors (eq. 6.4, nearest-word decoding) or "ce" on tokens."""
    init: str = "default"
    """"default" (PyTorch's) or "thesis" (N(0.1, 0.01) weights, zero biases, taken literally)."""
    heading: str = "sincos"
    """How θ enters the networks: "sincos" (sin θ, cos θ: continuous where a car heading north
    crosses θ = ±π) or "angle" (θ / π, the thesis's raw state, which jumps there)."""
    hidden: int = 128
    """Feed-forward width (Table 6.1)."""
    gru_hidden: int = 32
    """GRU hidden size = sentence embedding size (Table 6.1)."""
    freeze_after_epochs: int = 20
    """elcil-f: epochs after which the encoder is frozen (thesis: 20)."""
    freeze_patience: int = 3
    """lcil-f: consecutive rises of the monitored sentence loss that freeze the encoder (thesis: 3)."""
    trajectories: int = 100
    """Demonstrations per behaviour (thesis: 100)."""
    train_fraction: float = 0.8
    """Share of a training behaviour's trajectories used for training (thesis: 0.8)."""
    step_stride: int = 1
    """Keep every k-th step of each trajectory (thesis: 1)."""
    data_seed: int = 0
    """Seed of the demonstrations and the sentence splits (the same for every training seed)."""
    word_vector_corpus: str = "all"
    """word2vec corpus: "all" sentences of the collection or "train" only."""
    device: str = "auto"
    """"cpu", "cuda" or "auto" (cuda when available)."""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"algo: unknown algorithm {self.algo!r}; valid: {', '.join(ALGOS)}")
        try:
            check_experiment(self.experiment)
        except KeyError as e:
            raise ConfigError(f"experiment: {e}") from None
        for name, valid in (("sentence_loss", SENTENCE_LOSSES), ("init", INIT_SCHEMES), ("heading", HEADINGS), ("device", DEVICES)):
            if getattr(self, name) not in valid:
                raise ConfigError(f"{name}: unknown value {getattr(self, name)!r}; valid: {', '.join(valid)}")
        for name in ("seeds", "epochs", "batch_size", "hidden", "gru_hidden", "freeze_patience"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.batch_size < 2:
            raise ConfigError(f"batch_size must be >= 2 (batch norm), got {self.batch_size}")
        if not self.lr > 0:
            raise ConfigError(f"lr must be > 0, got {self.lr}")
        if not 0 <= self.teacher_forcing <= 1:
            raise ConfigError(f"teacher_forcing must be in [0, 1], got {self.teacher_forcing}")
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))
        self.data_config()  # validates the data sizes

    def data_config(self) -> DataConfig:
        try:
            return DataConfig(
                experiment=self.experiment,
                trajectories=self.trajectories,
                train_fraction=self.train_fraction,
                step_stride=self.step_stride,
                seed=self.data_seed,
                word_vector_corpus=self.word_vector_corpus,
            )
        except ValueError as e:
            raise ConfigError(str(e)) from None

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.seeds))

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TrainConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown config field(s) {unknown}; valid: {', '.join(sorted(known))}")
        return cls(**d)


# --- presets ------------------------------------------------------------------------------

#: Overrides of `TrainConfig`'s (thesis) defaults per preset; "epochs" may be per experiment.
PRESETS: dict[str, dict[str, Any]] = {
    # Table 6.1 and §7.2.3 as written.
    "thesis": {"epochs": {"multi-confusion": 100, "composite-confusion": 100, "composite-ambiguous": 200}},
    # Seconds on a CPU, for tests: numbers mean nothing.
    "smoke": {"epochs": 2, "trajectories": 4, "train_fraction": 0.75, "step_stride": 10, "lr": 1e-3,
              "freeze_after_epochs": 1, "freeze_patience": 1},
    # Minutes on a 2-core CPU with every algorithm still learning (used by `lcil reproduce`).
    "quick": {"epochs": {"multi-confusion": 30, "composite-confusion": 30, "composite-ambiguous": 40},
              "trajectories": 20, "step_stride": 4, "lr": 1e-3, "freeze_after_epochs": 6},
}


def make_config(preset: str = "thesis", **overrides: Any) -> TrainConfig:
    """A `TrainConfig` from a preset plus overrides (None values are ignored)."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
    overrides = {k: v for k, v in overrides.items() if v is not None}
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ConfigError(f"unknown setting(s) {unknown}; valid: {', '.join(sorted(known))}")
    values = dict(PRESETS[preset])
    values.update(overrides)
    experiment = values.get("experiment", TrainConfig.experiment)
    if isinstance(values.get("epochs"), Mapping):
        values["epochs"] = values["epochs"].get(experiment, 100)
    return TrainConfig(**values)


# --- metrics ------------------------------------------------------------------------------

METRICS = {
    "epoch": "1-based epoch just finished",
    "seed": "the seed",
    "train_loss": "mean training loss over the epoch's batches (action MSE + sentence loss for L-CIL)",
    "train_action_loss": "mean training action MSE",
    "train_sentence_loss": "L-CIL: mean training sentence loss (teacher-forced as in training)",
    "<split>_mse": "action MSE of the clipped policy output on a split: test (T), new_word (N), "
    "confusion_test / confusion_new_word (composite-ambiguous only: the composite T and N)",
    "<split>_sentence_loss": "L-CIL: mean sentence loss of the split's distinct sentences, free-running decoding "
    "(also for split 'train')",
    "<split>_bleu": "L-CIL: mean BLEU (eq. 8.1) of the decoded vs input sentences (also for split 'train')",
    "frozen": "f variants: encoder frozen at the end of this epoch",
    "frozen_epoch": "f variants: epoch after which the encoder was frozen (null: not yet)",
    "seconds": "wall-clock seconds of this epoch (training and evaluation)",
}


@dataclass
class EpochContext:
    """What an evaluation hook sees at the end of an epoch (model in eval mode)."""

    epoch: int
    config: TrainConfig
    model: SeedPolicyNet
    dataset: Dataset
    table: SentenceTable | None
    seeds: list[int]
    device: torch.device
    run_dir: Path


#: A per-epoch evaluation hook: returns extra metric columns {name: one value per seed}.
EvalHook = Callable[[EpochContext], Mapping[str, Sequence[float]] | None]


def resolve_device(device: str) -> torch.device:
    if device not in DEVICES:
        raise ConfigError(f"device: unknown value {device!r}; valid: {', '.join(DEVICES)}")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device: 'cuda' requested but torch sees no CUDA device")
    return torch.device(device)


def _derived_seed(seed: int, purpose: int) -> int:
    return int(np.random.SeedSequence([seed, purpose]).generate_state(1)[0])


def model_spec(config: TrainConfig, dataset: Dataset, table: SentenceTable | None) -> ModelSpec:
    return ModelSpec(
        algo=family(config.algo),
        n_seeds=config.seeds,
        hidden=config.hidden,
        gru_hidden=config.gru_hidden,
        word_dim=int(table.vectors.shape[-1]) if table is not None else 8,
        n_behaviors=dataset.n_train_behaviors,
        vocab_size=len(table.words) if table is not None else 0,
        sentence_loss=config.sentence_loss,
        heading=config.heading,
        state_shift=tuple(dataset.state_shift),
        state_scale=tuple(dataset.state_scale),
    )


def condition_ids(model: SeedPolicyNet, split: SampleSet) -> torch.Tensor | None:
    """The per-sample conditioning ids a model reads: behaviour, sentence, or none."""
    return {"behavior": split.behavior, "sentence": split.sentence}.get(model.conditioning)


# --- evaluation ---------------------------------------------------------------------------


@torch.no_grad()
def evaluate_split(model: SeedPolicyNet, split: SampleSet, table: SentenceTable | None, chunk: int = 16384) -> torch.Tensor:
    """Action MSE `(S,)` of the clipped outputs on every sample of a split (model in eval mode)."""
    S = model.n_seeds
    n = len(split)
    total = torch.zeros(S, device=split.states.device)
    if model.conditioning == "sentence":
        sent_ids = split.sentence_ids()
        r = model.encode(sent_ids.expand(S, -1), table)
        local = torch.full((table.vectors.shape[0],), -1, dtype=torch.long, device=sent_ids.device)
        local[sent_ids] = torch.arange(len(sent_ids), device=sent_ids.device)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        states = split.states[a:b].expand(S, -1, -1)
        if model.conditioning == "sentence":
            code = r[:, local[split.sentence[a:b]]]
        elif model.conditioning == "behavior":
            code, _ = model.code(split.behavior[a:b].expand(S, -1), None)
        else:
            code = None
        pred = model.act(states, code).clamp(-1.0, 1.0)
        total += (pred - split.actions[a:b]).square().sum((1, 2))
    return total / (n * split.actions.shape[1])


@torch.no_grad()
def decode_sentences(model, sentence_ids: torch.Tensor, table: SentenceTable) -> tuple[torch.Tensor, list[list[list[str]]]]:
    """L-CIL, free-running: per-sentence loss `(S, n)` and the decoded words per seed per sentence."""
    S = model.n_seeds
    ids = sentence_ids.expand(S, -1)
    r = model.encode(ids, table)
    outputs = model.decode(r, ids, table, None)
    losses = model.sentence_losses(outputs, ids, table)
    words = model.decoded_words(outputs, table).cpu().numpy()
    lengths = table.lengths[sentence_ids].cpu().numpy()
    vocab = table.words
    decoded = [[[vocab[w] for w in words[s, j, : lengths[j]]] for j in range(len(lengths))] for s in range(S)]
    return losses, decoded


def _bleu_per_seed(decoded: list[list[list[str]]], references: list[list[str]]) -> list[float]:
    from lcil.metrics.bleu import sentence_bleu

    return [float(np.mean([sentence_bleu(ref, hyp) for ref, hyp in zip(references, per_seed)])) for per_seed in decoded]


def evaluate(model: SeedPolicyNet, dataset: Dataset, splits: Mapping[str, SampleSet], table: SentenceTable | None) -> dict[str, list[float]]:
    """Every per-split metric of `METRICS` for all seeds: {name: [value per seed]}."""
    was_training = model.training
    model.eval()
    out: dict[str, list[float]] = {}
    for name, split in splits.items():
        if name != "train":
            out[f"{name}_mse"] = evaluate_split(model, split, table).tolist()
    if model.has_decoder:
        for name, split in splits.items():
            ids = split.sentence_ids()
            losses, decoded = decode_sentences(model, ids, table)
            out[f"{name}_sentence_loss"] = losses.mean(1).tolist()
            out[f"{name}_bleu"] = _bleu_per_seed(decoded, [dataset.tokens[i] for i in ids.tolist()])
    model.train(was_training)
    return out


# --- the run folder -----------------------------------------------------------------------


def _check_run_config(run_dir: Path, config: TrainConfig) -> None:
    path = run_dir / "config.json"
    new = config.to_dict()
    if path.exists():
        old = json.loads(path.read_text())
        diff = sorted(k for k in set(old) | set(new) if k not in RESUMABLE_FIELDS and old.get(k) != new.get(k))
        if diff:
            details = "; ".join(f"{k}: folder has {old.get(k)!r}, asked {new.get(k)!r}" for k in diff)
            raise RunConfigMismatchError(
                f"{run_dir} holds a run with a different config ({details}); use another --out folder"
            )
    atomic_write_text(path, json.dumps(new, indent=2) + "\n")


def _read_metrics(path: Path, upto_epoch: int) -> list[dict]:
    if not path.exists():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r["epoch"] <= upto_epoch]


def _write_metrics(path: Path, rows: list[dict]) -> None:
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in rows))


def _prepare_data(config: TrainConfig, run_dir: Path, data, cache_dir) -> tuple[Dataset, list[str], np.ndarray, Callable | None]:
    """The dataset and word vectors, from the run folder if cached there, else built and cached.

    Dataset sentences are encoded with `unk="vector"`: with the "train" word-vector corpus
    the held-out words of the new-word sentences have no vector of their own.
    """
    ds_path, vocab_path = run_dir / "dataset.pt", run_dir / "vocab.pt"
    if ds_path.exists() and vocab_path.exists():
        dataset = Dataset.load(ds_path)
        vocab = torch.load(vocab_path, weights_only=True)
        words, vectors = list(vocab["words"]), vocab["vectors"].numpy()
        encode = None
        wv = load_word_vectors(run_dir)
        if wv is not None:
            encode = lambda toks: wv.encode(toks, unk="vector")  # noqa: E731
        return dataset, words, vectors, encode
    if data is not None:  # caller-made data (tests, benchmarks): (dataset, words, vectors)
        dataset, words, vectors = data
        encode = None
    else:
        dataset = load_or_build_dataset(config.data_config(), cache_dir)
        wv = train_word_vectors(config.data_config(), cache_dir)
        wv.save(run_dir / WORD_VECTORS_FILE)
        words, vectors = list(wv.words), np.asarray(wv.vectors, dtype=np.float32)
        encode = lambda toks: wv.encode(toks, unk="vector")  # noqa: E731
    dataset.save(ds_path)
    atomic_torch_save({"words": list(words), "vectors": torch.tensor(np.array(vectors, dtype=np.float32))}, vocab_path)
    return dataset, list(words), np.asarray(vectors, dtype=np.float32), encode


def load_word_vectors(run_dir: str | Path):
    """The run's `lcil.lang.WordVectors` (None for runs on caller-made data)."""
    path = Path(run_dir) / WORD_VECTORS_FILE
    if not path.exists():
        return None
    from lcil.lang.word2vec import WordVectors

    return WordVectors.load(path)


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint with weights-only deserialisation; `CheckpointError` if unusable."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no checkpoint (has the run finished an epoch?)")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(f"{path}: corrupt or truncated checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"{path}: not an lcil checkpoint of format {CHECKPOINT_FORMAT} (found {found!r})")
    missing = [k for k in ("epoch", "config", "spec", "seeds", "model", "behaviors") if k not in ckpt]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing}")
    return ckpt


def restore_model(ckpt: dict, path: str | Path = "checkpoint") -> SeedPolicyNet:
    """Rebuild the seed-batched model of a checkpoint (CPU); `CheckpointError` if incompatible."""
    try:
        model = build_model(ModelSpec.from_dict(ckpt["spec"]))
        model.load_state_dict(ckpt["model"])
    except Exception as e:
        raise CheckpointError(f"{path}: checkpoint does not fit the model ({type(e).__name__}: {e})") from e
    return model


class _Freezer:
    """Per-seed encoder freezing: state, decisions and the masked optimiser step."""

    def __init__(self, config: TrainConfig, model: SeedPolicyNet, device: torch.device) -> None:
        self.mode = {"elcil-f": "epochs", "lcil-f": "rises"}.get(config.algo)
        self.config = config
        S = config.seeds
        self.frozen = torch.zeros(S, dtype=torch.bool)
        self.frozen_epoch = torch.full((S,), -1, dtype=torch.int64)
        self.rises = torch.zeros(S, dtype=torch.int64)
        self.last = torch.full((S,), float("inf"), dtype=torch.float64)
        self.params = model.encoder_parameters()
        self.device = device
        self._index = None

    def state(self) -> dict:
        return {"frozen": self.frozen, "frozen_epoch": self.frozen_epoch, "rises": self.rises, "last": self.last}

    def load(self, state: Mapping[str, torch.Tensor]) -> None:
        self.frozen, self.frozen_epoch = state["frozen"].clone(), state["frozen_epoch"].clone()
        self.rises, self.last = state["rises"].clone(), state["last"].clone()
        self._index = None

    @property
    def index(self) -> torch.Tensor | None:
        if self._index is None and self.frozen.any():
            self._index = torch.nonzero(self.frozen).flatten().to(self.device)
        return self._index

    def step(self, optimizer: torch.optim.Optimizer) -> None:
        idx = self.index
        if idx is None:
            optimizer.step()
            return
        saved = []
        for p in self.params:
            if p.grad is not None:
                p.grad[idx] = 0
            saved.append(p.detach()[idx].clone())
        optimizer.step()
        with torch.no_grad():
            for p, v in zip(self.params, saved):
                p[idx] = v

    def end_of_epoch(self, epoch: int, metrics: Mapping[str, list[float]]) -> None:
        if self.mode is None:
            return
        if self.mode == "epochs":
            new = ~self.frozen & (epoch >= self.config.freeze_after_epochs)
        else:
            loss = torch.tensor(metrics["test_sentence_loss"], dtype=torch.float64)
            self.rises = torch.where(loss > self.last, self.rises + 1, torch.zeros_like(self.rises))
            self.last = loss
            new = ~self.frozen & (self.rises >= self.config.freeze_patience)
        if new.any():
            self.frozen |= new
            self.frozen_epoch[new] = epoch
            self._index = None


def make_optimizer(model: SeedPolicyNet, config: TrainConfig) -> torch.optim.Adam:
    """Adam with the config's lr and betas over every parameter of the (seed-batched) model.

    PyTorch's fused kernel where the device has one: a single pass per tensor instead of a
    dozen small operations. Adam is elementwise either way, so seeds stay independent.
    """
    params = list(model.parameters())
    fused = True if params and params[0].device.type in ("cpu", "cuda") else None
    return torch.optim.Adam(params, lr=config.lr, betas=config.betas, fused=fused)


def train_epoch(
    model: SeedPolicyNet,
    optimizer: torch.optim.Optimizer,
    freezer: "_Freezer",
    train_set: SampleSet,
    train_ids: torch.Tensor | None,
    table: SentenceTable | None,
    perm: torch.Tensor,
    batch_size: int,
    teacher_gens: Sequence[torch.Generator],
    teacher_forcing: float,
    on_batch: Callable[[], None] | None = None,
) -> dict[str, torch.Tensor]:
    """One pass over `perm (S, N)` (each seed's sample order) in batches: the hot loop.

    Returns the sums over batches of each per-seed loss part, `(S,)` tensors (no host sync
    inside the loop).
    """
    model.train()
    S, N = perm.shape
    n_batches = max(1, N // batch_size)
    L_max = table.max_len if table is not None else 1
    device = perm.device
    sums: dict[str, torch.Tensor] = {}
    for i in range(n_batches):
        idx = perm[:, i * batch_size : (i + 1) * batch_size]
        teacher = None
        if model.has_decoder:
            # One coin per decoder step per seed, from that seed's own generator; always
            # L_max of them, so a seed's draws do not depend on which seeds train beside it.
            draws = torch.stack([torch.rand(L_max, generator=g) for g in teacher_gens])
            teacher = (draws < teacher_forcing).to(device)
        ids = train_ids[idx] if train_ids is not None else None
        loss, parts = model.batch_loss(train_set.states[idx], train_set.actions[idx], ids, table, teacher)
        optimizer.zero_grad(set_to_none=True)
        loss.sum().backward()  # sum over seeds: each seed's gradient is its own
        freezer.step(optimizer)
        for k, v in {"train_loss": loss, **{f"train_{k}": p for k, p in parts.items()}}.items():
            sums[k] = sums.get(k, 0) + v.detach()
        if on_batch is not None:
            on_batch()
    return sums


def train(
    config: TrainConfig,
    out_dir: str | Path,
    *,
    eval_hooks: Sequence[EvalHook] = (),
    on_epoch_end: Sequence[Callable[[int], None]] = (),
    progress: bool | None = None,
    data: tuple[Dataset, list[str], np.ndarray] | None = None,
    cache_dir: str | Path | None = None,
    threads: int | None = None,
) -> Path:
    """Train (or resume) the run of `config` in `out_dir`; returns the run folder.

    `eval_hooks` add metric columns at each epoch's end (e.g. closed-loop success);
    `on_epoch_end(epoch)` is called after the epoch's checkpoint is written. `progress`:
    show a tqdm bar (None: only on a terminal). `data`: a ready (dataset, words, vectors)
    to use instead of generating demonstrations (tests, benchmarks). `cache_dir`: keep
    generated datasets and word vectors there too, for other runs of the same data
    (default: the `LCIL_CACHE_DIR` environment variable, else no shared cache).
    `threads`: torch CPU threads while training (restored after; None: leave torch's
    setting). Several runs side by side on a small CPU should use 1 each.
    """
    if threads is None:
        return _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir)
    if threads < 1:
        raise ConfigError(f"threads must be >= 1, got {threads}")
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir)
    finally:
        torch.set_num_threads(before)


def _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir) -> Path:
    run_dir = Path(out_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    _check_run_config(run_dir, config)
    device = resolve_device(config.device)
    ckpt_path, metrics_path = run_dir / "checkpoint.pt", run_dir / "metrics.jsonl"

    cache_dir = cache_dir if cache_dir is not None else os.environ.get("LCIL_CACHE_DIR") or None
    dataset, words, vectors, encode = _prepare_data(config, run_dir, data, cache_dir)
    needs_table = family(config.algo) in ("elcil", "lcil")
    table = sentence_table(dataset.tokens, words, vectors, encode).to(device) if needs_table else None
    seeds = config.seed_list
    spec = model_spec(config, dataset, table)
    model = build_model(spec).initialize(seeds, config.init).to(device)
    optimizer = make_optimizer(model, config)
    batch_gens = [torch.Generator().manual_seed(_derived_seed(s, 1)) for s in seeds]
    teacher_gens = [torch.Generator().manual_seed(_derived_seed(s, 2)) for s in seeds]
    freezer = _Freezer(config, model, device)

    start = 0
    if ckpt_path.exists():
        ckpt = load_checkpoint(ckpt_path)
        if ckpt["seeds"] != seeds:
            raise CheckpointError(f"{ckpt_path}: checkpoint seeds {ckpt['seeds']} differ from the config's {seeds}")
        try:
            model.load_state_dict(ckpt["model"])
            optimizer.load_state_dict(ckpt["optimizer"])
        except Exception as e:
            raise CheckpointError(f"{ckpt_path}: checkpoint does not fit this run ({e})") from e
        for g, st in zip(batch_gens, ckpt["rng"]["batches"]):
            g.set_state(st)
        for g, st in zip(teacher_gens, ckpt["rng"]["teacher"]):
            g.set_state(st)
        freezer.load(ckpt["freeze"])
        start = int(ckpt["epoch"])
    rows = _read_metrics(metrics_path, start)
    if start >= config.epochs:
        atomic_write_text(run_dir / "done", json.dumps({"epochs": start}) + "\n")
        return run_dir
    (run_dir / "done").unlink(missing_ok=True)

    train_set = dataset.splits["train"].to(device)
    eval_sets = {k: v.to(device) for k, v in dataset.splits.items()}
    train_ids = condition_ids(model, train_set)
    N, S = len(train_set), config.seeds
    B = min(config.batch_size, N)
    n_batches = max(1, N // B)

    from tqdm.auto import tqdm

    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=(config.epochs - start) * n_batches, disable=not show,
               desc=f"{config.algo} {config.experiment} ×{S}", unit="batch")
    for epoch in range(start + 1, config.epochs + 1):
        t0 = time.perf_counter()
        model.train()
        perm = torch.stack([torch.randperm(N, generator=g) for g in batch_gens]).to(device)
        sums = train_epoch(model, optimizer, freezer, train_set, train_ids, table, perm, B, teacher_gens,
                           config.teacher_forcing, on_batch=lambda: bar.update(1))
        metrics = {k: (v / n_batches).tolist() for k, v in sums.items()}
        metrics.update(evaluate(model, dataset, eval_sets, table))
        freezer.end_of_epoch(epoch, metrics)
        ctx = EpochContext(epoch, config, model, dataset, table, seeds, device, run_dir)
        model.eval()
        for hook in eval_hooks:
            metrics.update(hook(ctx) or {})
        seconds = time.perf_counter() - t0
        for s, seed in enumerate(seeds):
            row = {"epoch": epoch, "seed": seed, **{k: float(v[s]) for k, v in metrics.items()}}
            if freezer.mode is not None:
                row["frozen"] = bool(freezer.frozen[s])
                fe = int(freezer.frozen_epoch[s])
                row["frozen_epoch"] = fe if fe >= 0 else None
            row["seconds"] = seconds
            rows.append(row)
        _write_metrics(metrics_path, rows)
        atomic_torch_save(
            {
                "format": CHECKPOINT_FORMAT,
                "epoch": epoch,
                "config": config.to_dict(),
                "spec": spec.to_dict(),
                "seeds": seeds,
                "behaviors": list(dataset.behaviors),
                "n_train_behaviors": dataset.n_train_behaviors,
                "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                "optimizer": optimizer.state_dict(),
                "rng": {"batches": [g.get_state() for g in batch_gens], "teacher": [g.get_state() for g in teacher_gens]},
                "freeze": freezer.state(),
            },
            ckpt_path,
        )
        if show:
            test = np.mean(metrics.get("test_mse", [float("nan")]))
            bar.set_postfix(epoch=epoch, loss=f"{np.mean(metrics['train_loss']):.4f}", test_mse=f"{test:.4f}")
        for cb in on_epoch_end:
            cb(epoch)
    bar.close()
    atomic_write_text(run_dir / "done", json.dumps({"epochs": config.epochs}) + "\n")
    return run_dir


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The rows of a run's `metrics.jsonl`."""
    path = Path(run_dir) / "metrics.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def train_cli(algo: str, experiment: str, seeds: int | None, out: str | Path, preset: str = "thesis",
              epochs: int | None = None, lr: float | None = None, trajectories: int | None = None,
              device: str | None = None, threads: int | None = None, dagger: int = 0) -> Path:
    """What `lcil train` does: a config from the preset and overrides, then `train`
    (or `lcil.dagger.dagger` with `dagger` > 0 rounds). Returns the (last) run folder."""
    config = make_config(preset, algo=algo, experiment=experiment, seeds=seeds, epochs=epochs, lr=lr,
                         trajectories=trajectories, device=device)
    if threads is not None:
        if threads < 1:
            raise ConfigError(f"threads must be >= 1, got {threads}")
        torch.set_num_threads(threads)  # the whole command's process, DAgger's rollouts included
    if dagger:
        from lcil.dagger import dagger as run_dagger

        return run_dagger(config, out, rounds=dagger)
    return train(config, out)

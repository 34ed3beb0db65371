'''The training loop: all seeds of one algorithm as one batched model, resumable.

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

Killing a run and calling `train` again on the same folder resumes from the last
checkpoint (`lcil.train.rundir`) and ends with bit-identical numbers (except `seconds`).

## Trust

`train` holds the folder's lock while it trains (a second process on it refuses at once),
verifies the folder's files against their manifest before it reads any, resumes only a
checkpoint of its own config whose metrics hold every earlier epoch × seed, and stops with
`TrainingDivergedError` (naming the epoch and the seeds) at the first epoch whose loss is
not finite: that epoch is not written, and neither is `done`.
'''

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from lcil.device import DeviceError, check_threads, resolve_device, torch_threads
from lcil.models import ModelSpec, SeedPolicyNet, SentenceTable, build_model, model_class
from lcil.registry import get_algorithm
from lcil.train.config import ConfigError, TrainConfig, epoch_lr
from lcil.train.data import Dataset, SampleSet, load_or_build_dataset, sentence_table, train_word_vectors
from lcil.train.embeddings import with_sentence_embeddings
from lcil.train.freezer import Freezer
from lcil.train.offline import evaluate
from lcil.train.rundir import CheckpointError, RunDir


class TrainingDivergedError(RuntimeError):
    """The loss became non-finite (NaN or inf): the run stopped before writing that epoch."""

    def __init__(self, message: str, epoch: int, seeds: Sequence[int]) -> None:
        super().__init__(message)
        self.epoch = epoch
        self.seeds = list(seeds)

    def __reduce__(self):  # it crosses from a `reproduce` worker to its parent
        return type(self), (self.args[0], self.epoch, self.seeds)


def check_finite(epoch: int, seeds: Sequence[int], metrics: Mapping[str, Sequence[float]], run_dir: Path) -> None:
    """`TrainingDivergedError` if a training loss of the epoch is not finite for some seed."""
    bad = sorted({seeds[s] for k, v in metrics.items() if k.startswith("train_")
                  for s, x in enumerate(v) if not np.isfinite(x)})
    if bad:
        kept = f"epochs 1–{epoch - 1} are kept" if epoch > 1 else "no epoch is kept"
        raise TrainingDivergedError(
            f"{run_dir}: training diverged at epoch {epoch}: the loss of seed(s) {seeds_text(bad)} is not finite; "
            f"the run stopped ({kept}, it is not marked done). Lower the learning rate (--lr)"
            + (" and train into another --out folder" if epoch > 1 else ""), epoch, bad)


def seeds_text(seeds: Sequence[int]) -> str:
    return ", ".join(str(s) for s in seeds)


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


def _derived_seed(seed: int, purpose: int) -> int:
    return int(np.random.SeedSequence([seed, purpose]).generate_state(1)[0])


def model_spec(config: TrainConfig, dataset: Dataset, table: SentenceTable | None) -> ModelSpec:
    """The `ModelSpec` of a run: its algorithm's model family, sized by the config and data."""
    return ModelSpec(
        algo=get_algorithm(config.algo).family,
        n_seeds=config.seeds,
        hidden=config.hidden,
        gru_hidden=config.gru_hidden,
        word_dim=int(table.vectors.shape[-1]) if table is not None else 8,
        n_behaviors=dataset.n_train_behaviors,
        vocab_size=len(table.words) if table is not None else 0,
        sentence_loss=config.sentence_loss,
        heading=config.heading,
        # "raw": the state enters as the simulator gives it (§7.1), an identity map.
        state_shift=tuple(dataset.state_shift) if config.state_input == "normalized" else (0.0,) * 4,
        state_scale=tuple(dataset.state_scale) if config.state_input == "normalized" else (1.0,) * 4,
    )


def condition_ids(model: SeedPolicyNet, split: SampleSet) -> torch.Tensor | None:
    """The per-sample conditioning ids a model reads: behaviour, sentence, or none."""
    return {"behavior": split.behavior, "sentence": split.sentence}.get(model.conditioning)


def _prepare_data(config: TrainConfig, rd: RunDir, data, cache_dir) -> tuple[Dataset, list[str], np.ndarray, Callable | None]:
    """The dataset and word vectors, from the run folder if cached there, else built and cached.

    Dataset sentences are encoded with `unk="vector"`: with the "train" word-vector corpus
    the held-out words of the new-word sentences have no vector of their own.
    """
    if rd.has_data:
        dataset = rd.load_dataset()
        words, vectors = rd.load_vocab()
        encode = None
        wv = rd.load_word_vectors()
        if wv is not None:
            encode = lambda toks: wv.encode(toks, unk="vector")  # noqa: E731
        return dataset, words, vectors, encode
    if data is not None:  # caller-made data (tests, benchmarks): (dataset, words, vectors)
        dataset, words, vectors = data
        encode = None
    else:
        dataset = load_or_build_dataset(config.data_config(), cache_dir)
        wv = train_word_vectors(config.data_config(), cache_dir)
        rd.save_word_vectors(wv)
        words, vectors = list(wv.words), np.asarray(wv.vectors, dtype=np.float32)
        encode = lambda toks: wv.encode(toks, unk="vector")  # noqa: E731
    rd.save_dataset(dataset)
    rd.save_vocab(words, vectors)
    return dataset, list(words), np.asarray(vectors, dtype=np.float32), encode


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
    freezer: Freezer,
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
    log: Callable[[str], None] | None = None,
) -> Path:
    """Train (or resume) the run of `config` in `out_dir`; returns the run folder.

    `eval_hooks` add metric columns at each epoch's end (e.g. closed-loop success);
    `on_epoch_end(epoch)` is called after the epoch's checkpoint is written. `progress`:
    show a tqdm bar (None: only on a terminal). `data`: a ready (dataset, words, vectors)
    to use instead of generating demonstrations (tests, benchmarks). `cache_dir`: keep
    generated datasets and word vectors there too, for other runs of the same data
    (default: the `LCIL_CACHE_DIR` environment variable, else no shared cache).
    `threads`: torch CPU threads while training (restored after; None: leave torch's
    setting). Several runs side by side on a small CPU should use 1 each. `log`: where
    no bar is shown (a log file, a pipe, a cluster job), one line per epoch goes to it
    (`epoch_line`: its metrics, the rate and the time left).

    `TrainingDivergedError` if the loss becomes non-finite; `lcil.files.FolderLockedError`
    if another process trains in `out_dir`; `lcil.train.rundir.NotARunDirError` if `out_dir`
    holds files of something else; `RunDirIntegrityError` if its files fail their manifest.
    """
    if threads is None:
        return _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir, log)
    try:
        check_threads(threads)
    except DeviceError as e:
        raise ConfigError(str(e), "threads") from None
    with torch_threads(threads):
        return _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir, log)


def epoch_line(epoch: int, epochs: int, metrics: Mapping[str, Sequence[float]], seconds: float,
               mean_seconds: float) -> str:
    """`epoch 3/50  train_loss 0.0123  test_mse 0.0456  1.2 s/epoch, 56 s left` (seed means)."""
    parts = [f"epoch {epoch}/{epochs}"]
    for name in ("train_loss", "test_mse", "new_word_mse", "test_bleu"):
        if name in metrics:
            parts.append(f"{name} {float(np.mean(metrics[name])):.4f}")
    left = mean_seconds * (epochs - epoch)
    parts.append(f"{seconds:.1f} s/epoch, {left:.0f} s left")
    return "  ".join(parts)


def _train(config, out_dir, eval_hooks, on_epoch_end, progress, data, cache_dir, log=None) -> Path:
    run_dir = Path(out_dir)
    rd = RunDir(run_dir)
    rd.check_usable()  # before anything is written: a foreign folder is never touched
    try:
        device = resolve_device(config.device)
    except DeviceError as e:
        raise ConfigError(str(e), "device") from None
    with rd.lock():
        rd.remove_stale_temps()
        rd.verify()
        rd.check_config(config)
        return _train_locked(config, rd, device, eval_hooks, on_epoch_end, progress, data, cache_dir, log)


def _train_locked(config, rd, device, eval_hooks, on_epoch_end, progress, data, cache_dir, log) -> Path:
    run_dir = rd.path
    cache_dir = cache_dir if cache_dir is not None else os.environ.get("LCIL_CACHE_DIR") or None
    dataset, words, vectors, encode = _prepare_data(config, rd, data, cache_dir)
    needs_table = get_algorithm(config.algo).uses_language
    table = sentence_table(dataset.tokens, words, vectors, encode).to(device) if needs_table else None
    if table is not None and model_class(config.algo).reads_text:  # ST-CIL: embedded once, cached in the run
        table = with_sentence_embeddings(table, dataset.sentences, rd)
    seeds = config.seed_list
    spec = model_spec(config, dataset, table)
    model = build_model(spec).initialize(seeds, config.init).to(device)
    optimizer = make_optimizer(model, config)
    batch_gens = [torch.Generator().manual_seed(_derived_seed(s, 1)) for s in seeds]
    teacher_gens = [torch.Generator().manual_seed(_derived_seed(s, 2)) for s in seeds]
    freezer = Freezer(config, model, device)

    start = 0
    if rd.has_checkpoint:
        ckpt_path = rd.checkpoint
        ckpt = rd.load_checkpoint()
        rd.check_checkpoint_config(ckpt, config)
        if ckpt["seeds"] != seeds:
            raise CheckpointError(f"{ckpt_path}: checkpoint seeds {ckpt['seeds']} differ from the config's {seeds}")
        try:
            model.load_state_dict(ckpt["model"])
            optimizer.load_state_dict(ckpt["optimizer"])
            for g, st in zip(batch_gens, ckpt["rng"]["batches"], strict=True):
                g.set_state(st)
            for g, st in zip(teacher_gens, ckpt["rng"]["teacher"], strict=True):
                g.set_state(st)
            freezer.load(ckpt["freeze"])
            start = int(ckpt["epoch"])
        except Exception as e:
            raise CheckpointError(f"{ckpt_path}: checkpoint does not fit this run ({type(e).__name__}: {e})") from e
    rows = rd.read_metrics(upto_epoch=start)
    rd.check_metrics(rows, start, seeds)  # every earlier epoch × seed, before more are added
    if start >= config.epochs:
        rd.mark_done(start, seeds)
        return run_dir
    rd.clear_done()

    train_set = dataset.splits["train"].to(device)
    eval_sets = {k: v.to(device) for k, v in dataset.splits.items()}
    train_ids = condition_ids(model, train_set)
    N, S = len(train_set), config.seeds
    B = min(config.batch_size, N)
    n_batches = max(1, N // B)

    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=(config.epochs - start) * n_batches, disable=not show,
               desc=f"{config.algo} {config.experiment} ×{S}", unit="batch")
    elapsed = 0.0  # seconds of this invocation's epochs, for the time left
    try:
        for epoch in range(start + 1, config.epochs + 1):
            t0 = time.perf_counter()
            model.train()
            perm = torch.stack([torch.randperm(N, generator=g) for g in batch_gens]).to(device)
            for group in optimizer.param_groups:
                group["lr"] = epoch_lr(config, epoch)
            sums = train_epoch(model, optimizer, freezer, train_set, train_ids, table, perm, B, teacher_gens,
                               config.teacher_forcing, on_batch=lambda: bar.update(1))
            metrics = {k: (v / n_batches).tolist() for k, v in sums.items()}
            check_finite(epoch, seeds, metrics, run_dir)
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
            rd.save_checkpoint(
                {
                    "epoch": epoch,
                    "config": config.to_dict(),
                    "spec": spec.to_dict(),
                    "seeds": seeds,
                    "behaviors": list(dataset.behaviors),
                    "n_train_behaviors": dataset.n_train_behaviors,
                    "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                    "optimizer": optimizer.state_dict(),
                    "rng": {"batches": [g.get_state() for g in batch_gens],
                            "teacher": [g.get_state() for g in teacher_gens]},
                    "freeze": freezer.state(),
                },
                metrics=rows,  # the metrics and the checkpoint: one step of the manifest
            )
            if show:
                test = np.mean(metrics.get("test_mse", [float("nan")]))
                bar.set_postfix(epoch=epoch, loss=f"{np.mean(metrics['train_loss']):.4f}", test_mse=f"{test:.4f}")
            elif log is not None:
                elapsed += seconds
                log(epoch_line(epoch, config.epochs, metrics, seconds, elapsed / (epoch - start)))
            for cb in on_epoch_end:
                cb(epoch)
    finally:
        bar.close()
    rd.mark_done(config.epochs, seeds)
    return run_dir

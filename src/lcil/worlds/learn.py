"""Train a registered learner on any `World` and judge it in closed loop: one run folder.

```python
from lcil.worlds import WorldRunConfig, get_world, train_in_world
world = get_world("babyai", level="BabyAI-GoToRedBallGrey-v0")
summary = train_in_world(world, WorldRunConfig(algo="elcil", demos=1000, seeds=3), "runs/babyai-elcil")
summary["success"]  # the level's own success of each seed on its held-out episodes
```

or `lcil world-train --world babyai --level BabyAI-GoToRedBallGrey-v0 --algo elcil --demos 1000 --out DIR`.

The hot loop is Warsaw's own (`lcil.train.train_epoch`: every seed one slice of one model,
its own initialisation, batch order and teacher-forcing draws); what differs is only what
the world gives: its features, its action space (discrete: the cross-entropy action loss)
and its sentences (one-hot words, `lcil.worlds.samples`). Learners that read a behaviour's
id (CIL) or next states (L-CIL-wm), and the freezing variants, are Warsaw's only for now.
ST-CIL reads each instruction's raw text through the pretrained encoder (the `encoder` extra).

The run folder (not a `lcil.train.RunDir`: `lcil.Policy` does not load it) holds
`config.json` (the settings and the world), `metrics.jsonl` (one line per epoch and seed:
the training loss and its parts), `model.pt` (the model's spec and weights, the words) and
`success.json` (each seed's closed-loop success, its mean and interval over seeds; and, where
the demonstrations' instructions differ, the same told other instructions, "misinstructed").
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcil.device import DEVICES, resolve_device
from lcil.files import LOCK_NAME, FolderLock, atomic_torch_save, atomic_write_json, atomic_write_text, is_temp_name
from lcil.metrics.intervals import rate_seed_interval
from lcil.models import ModelSpec, SeedPolicyNet, build_model
from lcil.registry import Learner, get_algorithm
from lcil.train import Freezer, TrainConfig, train_epoch
from lcil.worlds import stored
from lcil.worlds.acting import Misinstructed, SeedActor, derangement
from lcil.worlds.protocol import World, WorldError, WorldPolicy
from lcil.worlds.samples import instruction_table, sample_set, word_table


@dataclass(frozen=True)
class WorldRunConfig:
    """One training run in a world: one learner, `seeds` seeds trained together."""

    algo: str = "bc"
    """A registered learner that reads nothing or a sentence (`lcil train --algo`'s ids)."""
    task: str = ""
    """The world's task ("": its first; a BabyAI world has one, its level)."""
    demos: int = 1000
    """Expert episodes to train on."""
    data_seed: int = 0
    """Picks the demonstrations."""
    seeds: int = 3
    first_seed: int = 0
    epochs: int = 20
    batch_size: int = 128
    lr: float = 1e-3
    """Adam's learning rate: Table 6.1's 3e-5 is for Warsaw's 100 epochs of a few thousand samples."""
    hidden: int = 128
    gru_hidden: int = 32
    teacher_forcing: float = 0.5
    eval_episodes: int = 512
    """Held-out episodes the judge runs per seed (the BabyAI papers: 512)."""
    eval_seed: int = 0
    """Picks the held-out episodes: the same for every learner and seed."""
    device: str = "auto"
    """Where it trains and acts: cpu, cuda or auto (cuda where torch sees one)."""

    def __post_init__(self) -> None:
        for name in ("demos", "seeds", "epochs", "eval_episodes", "hidden", "gru_hidden"):
            if getattr(self, name) < 1:
                raise WorldError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.batch_size < 2:
            raise WorldError(f"batch_size must be >= 2 (batch norm), got {self.batch_size}")
        check_learner(self.algo)
        if self.device not in DEVICES:
            raise WorldError(f"device: unknown value {self.device!r}; valid: {', '.join(DEVICES)}")


def check_learner(algo: str) -> Learner:
    """The learner `algo` if it can learn in any world, else `WorldError` saying why not."""
    learner = get_algorithm(algo)
    if (
        learner.conditioning == "behavior"
        or set(learner.inputs) - {"teacher", "sentence_embeddings"}
        or learner.freeze
        or learner.models_world
    ):
        raise WorldError(
            f"{algo} reads a behaviour's id or next states, or freezes its encoder: it learns in Warsaw only for now"
        )
    return learner


def world_model_spec(world: World, config: WorldRunConfig, vocab_size: int) -> ModelSpec:
    """The `ModelSpec` of a run in `world`: the world's encoding, its action space, one-hot words."""
    enc = world.encoding
    return ModelSpec(
        algo=get_algorithm(config.algo).family,
        n_seeds=config.seeds,
        state_dim=enc.dim,
        action_dim=world.action_space.size,
        hidden=config.hidden,
        gru_hidden=config.gru_hidden,
        word_dim=vocab_size,
        vocab_size=vocab_size,
        heading=enc.heading,
        state_shift=enc.shift,
        state_scale=enc.scale,
        action_space=world.action_space.kind,
    )


def _seed_generator(seed: int, purpose: int) -> torch.Generator:
    return torch.Generator().manual_seed(int(np.random.SeedSequence([seed, purpose]).generate_state(1)[0]))


def train_model(world: World, config: WorldRunConfig, out: Path | None = None) -> tuple[SeedPolicyNet, list[str]]:
    """The trained seed-batched model and the distinct instructions of its demonstrations; each
    epoch's per-seed losses written to `out/metrics.jsonl`, the demonstrations kept in
    `out/demonstrations.npz` (read back from there when a run is trained again: `lcil.worlds.stored`)."""
    task = config.task or world.tasks[0]
    demos = stored.demonstrations(world, task, config.demos, config.data_seed, out)
    device = resolve_device(config.device)
    samples, sentences = sample_set(world, demos)
    samples = samples.to(device)
    table = instruction_table(world, sentences, get_algorithm(config.algo).reads_text).to(device)
    model = build_model(world_model_spec(world, config, len(word_table(world)[0])))
    seeds = list(range(config.first_seed, config.first_seed + config.seeds))
    model.initialize(seeds, "default")  # on the CPU: the same first weights on any device
    model.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    freezer = Freezer(TrainConfig(algo=config.algo, seeds=config.seeds), model, device)
    order = [_seed_generator(s, 1) for s in seeds]
    teacher = [_seed_generator(s, 2) for s in seeds]
    lines = []
    for epoch in range(1, config.epochs + 1):
        perm = torch.stack([torch.randperm(len(samples), generator=g) for g in order]).to(device)
        sums = train_epoch(
            model, optimizer, freezer, samples, samples.sentence, table, perm,
            config.batch_size, teacher, config.teacher_forcing,
        )  # fmt: skip
        batches = max(1, len(samples) // config.batch_size)
        for s, seed in enumerate(seeds):
            lines.append(
                json.dumps({"epoch": epoch, "seed": seed, **{k: float(v[s]) / batches for k, v in sums.items()}})
            )
    if out is not None:
        atomic_write_text(out / "metrics.jsonl", "\n".join(lines) + "\n")
    return model.eval(), sentences


def judge_model(
    world: World, model: SeedPolicyNet, config: WorldRunConfig, swap: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """Each seed's closed-loop success on the world's held-out episodes, its mean and interval;
    with `swap`, each seed told the instructions `swap` maps the true ones to (`Misinstructed`)."""
    task = config.task or world.tasks[0]
    rates = []
    for row in range(model.n_seeds):
        policy: WorldPolicy = SeedActor(model, world, row)
        if swap is not None:
            policy = Misinstructed(policy, swap)
        rates.append(float(world.judge(task, policy, config.eval_episodes, config.eval_seed).mean()))
    iv = rate_seed_interval(rates)
    return {"success": rates, "mean": iv.estimate, "interval": [iv.low, iv.high]}


def _held_out(world: World) -> tuple[str, ...]:
    words: tuple[str, ...] = getattr(world, "held_out_words", ())
    return words


RUN_FILES = frozenset({"config.json", "metrics.jsonl", "model.pt", "success.json", stored.FILE, LOCK_NAME})
"""What a world run folder holds: anything else is another program's (or a Warsaw run's) folder."""


def check_run_folder(out: str | Path) -> None:
    """`WorldError` unless `out` is new, empty, or a world run's folder: nothing else is written into."""
    folder = Path(out)
    if not folder.exists():
        return
    if not folder.is_dir():
        raise WorldError(f"{folder} is a file; give --out a new or empty folder")
    foreign = sorted(p.name for p in folder.iterdir() if p.name not in RUN_FILES and not is_temp_name(p.name))
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise WorldError(f"{folder} is not a world run's folder (it holds {shown}); give --out a new or empty folder")


def train_in_world(world: World, config: WorldRunConfig, out: str | Path) -> dict[str, Any]:
    """Train `config`'s learner in `world`, judge every seed, write the run folder `out`; the judgement.

    Where the demonstrations hold two distinct instructions or more, each seed is judged again
    told another one (`derangement`: what it reaches without its instruction's information),
    under "misinstructed"; and on each of the world's `splits`, under "splits"."""
    folder = Path(out)
    check_run_folder(folder)  # before the lock file: a foreign folder gets nothing written into it
    with FolderLock(folder, "world run folder"):  # one writer per run folder
        return _train_and_judge(world, config, folder)


def _train_and_judge(world: World, config: WorldRunConfig, folder: Path) -> dict[str, Any]:
    atomic_write_json(
        folder / "config.json",
        {
            "world": world.name,
            "source": world.source,
            "tasks": list(world.tasks),
            **({"splits": list(world.splits), "held_out_words": list(_held_out(world))} if world.splits else {}),
            **dataclasses.asdict(config),
        },
    )
    model, instructions = train_model(world, config, folder)
    words, _ = word_table(world)
    state = {k: v.cpu() for k, v in model.state_dict().items()}  # loads on any machine
    atomic_torch_save({"spec": model.spec.to_dict(), "model": state, "words": words}, folder / "model.pt")
    judgement: dict[str, Any] = {"task": config.task or world.tasks[0], "episodes": config.eval_episodes}
    judgement.update(judge_model(world, model, config))
    if len(instructions) > 1:
        judgement["misinstructed"] = judge_model(world, model, config, derangement(instructions))
    for split in world.splits:  # e.g. BabyAI's held-out words: episodes of trained words only, or of new ones
        judgement.setdefault("splits", {})[split] = judge_model(world, model, dataclasses.replace(config, task=split))
    atomic_write_json(folder / "success.json", judgement)
    return judgement

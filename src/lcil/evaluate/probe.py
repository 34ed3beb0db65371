"""# The in-training closed-loop probe: does the policy drive yet?

`probe_hooks(config)` is the evaluation hook (`lcil.train.EvalHook`) that `lcil train`,
`lcil reproduce` and DAgger pass to `lcil.train.train` when `config.probe_every > 0`.
Every `probe_every` epochs, and at the last, it lets the model being trained — every seed
at once, as a `lcil.Policy` over the live network — drive `probe_episodes` episodes of each
behaviour the run is evaluated on (`lcil.evaluate.suite.experiment_behavior_ids`), with the
instructions `closed_loop` gives by default (test sentences; behaviour ids for CIL) from
the starts of `closed_loop`'s seed `PROBE_SEED`, and logs per seed

- `probe_success`: the share of those episodes that succeeded,
- `probe_following`: the share that took the instructed branch at every decision point,
- `probe_train_success`, `probe_train_following`: the same over the experiment's training
  behaviours only (its `train_collection`), so that a choice made on them (`lcil sweep
  --objective probe_train_success`) never sees a test-only behaviour such as recombination's,
- `probe_seconds`: the probe's wall time (inside the epoch's `seconds`).

So the probe's numbers at an epoch are exactly `closed_loop(Policy.load_all(run), b,
probe_episodes, PROBE_SEED)` pooled over the behaviours, on that epoch's checkpoint
(tested). It reads the network in eval mode and draws no random number of the training's,
so a probed run trains the same numbers as an unprobed one.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from lcil.evaluate.closed_loop import DrivingPolicy, closed_loop
from lcil.policy import Policy
from lcil.train import EpochContext, RunDir, TrainConfig
from lcil.train.data import experiment_behaviors

PROBE_SEED = 0
"""`closed_loop`'s start seed of the probe (the report's evaluation seed)."""


def probe_policy(ctx: EpochContext) -> Policy:
    """The all-seeds `Policy` of the network being trained (shared, not copied)."""
    rd = RunDir(ctx.run_dir)
    vocab = rd.load_vocab()
    words, vectors = vocab if vocab is not None else ([], np.zeros((0, ctx.model.spec.word_dim), np.float32))
    return Policy(
        ctx.model,
        ctx.seeds,
        ctx.config.to_dict(),
        list(ctx.dataset.behaviors),
        ctx.dataset.n_train_behaviors,
        words,
        vectors,
        rd.load_word_vectors(),
        all_seeds=True,
        device=ctx.device,
    )


def probe_rates(
    policy: DrivingPolicy, experiment: str, episodes: int, seed: int = PROBE_SEED
) -> dict[str, list[float]]:
    """{probe_success, probe_following: one rate per seed} over every behaviour of `experiment`,
    and {probe_train_success, probe_train_following} over its training behaviours only."""
    train_ids, test_ids = experiment_behaviors(experiment)
    ids = train_ids + test_ids  # `experiment_behavior_ids`: what the run is evaluated on
    results = {b: closed_loop(policy, b, episodes, seed) for b in ids}

    def pooled(field: str, behaviors: Sequence[str]) -> list[float]:
        return np.concatenate([getattr(results[b], field) for b in behaviors], axis=1).mean(axis=1).tolist()

    return {
        "probe_success": pooled("success", ids),
        "probe_following": pooled("following", ids),
        "probe_train_success": pooled("success", train_ids),
        "probe_train_following": pooled("following", train_ids),
    }


class ClosedLoopProbe:
    """The hook itself (a plain object: it pickles into `lcil reproduce`'s worker processes)."""

    closed_loop_probe = True
    """what `lcil.train.loop.check_probe` looks for"""

    def __init__(self, every: int, episodes: int) -> None:
        self.every, self.episodes = int(every), int(episodes)

    def due(self, epoch: int, epochs: int) -> bool:
        return epoch % self.every == 0 or epoch == epochs

    def __call__(self, ctx: EpochContext) -> dict[str, list[float]] | None:
        if not self.due(ctx.epoch, ctx.config.epochs):
            return None
        t0 = time.perf_counter()
        rates = probe_rates(probe_policy(ctx), ctx.config.experiment, self.episodes)
        # Part of the epoch's `seconds`; logged apart so training time can be told from it.
        return {**rates, "probe_seconds": [time.perf_counter() - t0] * len(ctx.seeds)}


def probe_hooks(config: TrainConfig) -> list[ClosedLoopProbe]:
    """The evaluation hooks `config` asks for: the probe, or none when `probe_every` is 0."""
    if not config.probe_every:
        return []
    return [ClosedLoopProbe(config.probe_every, config.probe_episodes)]


__all__ = ["PROBE_SEED", "ClosedLoopProbe", "probe_hooks", "probe_policy", "probe_rates"]

"""# Closed-loop evaluation: let a policy drive, then ask the route verifier

```python
policy = lcil.Policy.load_all("runs/demo")            # every seed at once
res = lcil.evaluate.closed_loop(policy, "multi/left_at_krucza", n_episodes=50, seed=0)
res.success_rate, res.following_rate, res.failures    # 0.86, 0.94, {"off_road": 7, ...}
```

`closed_loop(policy, behavior, n_episodes, seed, sentences=None)` draws `n_episodes`
starts from the thesis's start distribution (`lcil.world.starts.sample_starts`, a random
stream of its own, so these starts are not the demonstrations' starts), gives each
episode an instruction, drives every episode — and, for an all-seeds policy
(`Policy.load_all`), every seed — in **one** batched `lcil.sim.rollout.rollout`, and
judges each car with `lcil.evaluate.verifier`. Every seed drives the same starts with the
same instructions, so seeds and algorithms are compared on identical episodes.

## Instructions

`sentences=None` picks them from the policy's kind of conditioning:

| policy | what it is given |
|---|---|
| EL-CIL, L-CIL (and f) | the behaviour's sentences of `split` ("test" or "new_word", drawn with \
the run's `data_seed`, so exactly the sentences of its offline T and N sets; each seed its own \
of an independent-data run), cycled over the episodes |
| CIL | the behaviour id (an unseen behaviour gets CIL's unused one-hot slot; one told as a trained \
behaviour, `Behavior.instructed_as`, that behaviour's) |
| BC, the expert, any other policy | nothing it reads (the expert ignores the sentences) |

A hand-written policy can declare `conditioning = "behavior"` (or `"sentence"`) to be
given behaviour ids (or sentences) like CIL (or EL-CIL).

Pass `sentences` (one per episode, one for all, or one such list per seed row) to give other
instructions — for a CIL policy they are behaviour ids. The language-sensitivity check of the report gives each
start another behaviour's instruction this way (`lcil.evaluate.suite`).

## Policies

Anything with `act(states (B, 4), sentences) -> (B, 2)` (a `lcil.Policy` of one seed, the
`lcil.world.expert.Expert`, a hand-written policy), an all-seeds `lcil.Policy`
(`act -> (S, B, 2)`), or a plain function `act(states) -> (B, 2)`.
"""

from __future__ import annotations

import sys
import types
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np

from lcil.device import torch_threads
from lcil.evaluate.verifier import FAILURE_KINDS, EpisodeOutcome, Verifier, VerifierConfig
from lcil.lang import sentences as split_sentences
from lcil.metrics.intervals import Interval, seed_interval, wilson
from lcil.policy import Instructions, per_seed_instructions
from lcil.sim.road import RoadMap
from lcil.sim.rollout import rollout
from lcil.world.behaviors import Behavior, get_behavior
from lcil.world.starts import sample_starts

SENTENCE_KINDS = ("test", "new_word")
"""Sentence splits closed-loop tables report (seen-word test sentences, new-word ones)."""

_EVAL_STREAM = 0xC105ED
"""Third word of the start stream's seed: keeps evaluation starts off the demonstrations'."""


class InstructedPolicy(Protocol):
    """`lcil.Policy`: `instructed(instructions)` encodes each episode's instruction once and
    gives `act_rows(states, rows)`, the actions of states told `instructions[rows[i]]`."""

    def instructed(self, sentences: Instructions | None, /) -> Callable[[np.ndarray, np.ndarray], np.ndarray]: ...


class ActingPolicy(Protocol):
    """A policy with `act(states (B, 4), sentences) -> (B, 2)` (`lcil.world.expert.Expert`, a
    hand-written one)."""

    def act(self, states: np.ndarray, sentences: list[str] | None, /) -> np.ndarray: ...


DrivingPolicy = InstructedPolicy | ActingPolicy | Callable[[np.ndarray], np.ndarray]
"""What `closed_loop` drives with (the module docstring's Policies)."""


class ClosedLoopInputError(ValueError):
    """Bad arguments to `closed_loop` (episode count, sentence count, starts' shape, split)."""


@dataclass
class ClosedLoopResult:
    """What `closed_loop` measured: per seed and episode outcomes, and their summaries."""

    behavior: str
    """behaviour id"""
    seeds: list[int]
    """training seeds of the policy, in row order ([0] for a single policy or the expert)"""
    outcomes: list[list[EpisodeOutcome]]
    """`[seed row][episode]` verdicts of the verifier"""
    starts: np.ndarray
    """(n, 4) float32 start states (the same for every seed)"""
    instructions: list[str] | list[list[str]] | None
    """(n,) what each episode was told (sentences or behaviour ids), or one such list per seed
    row (an independent-data run: each seed its own sentences); None when nothing"""
    split: str | None = None
    """"test" / "new_word" when the sentences came from that split, else None"""
    trajectories: list[list[np.ndarray]] | None = None
    """`[seed row][episode]` (T, 4) states driven, when asked for (`keep_trajectories`)"""
    time_limit: int = 0
    """steps allowed"""

    # -- per episode ----------------------------------------------------------------------
    @property
    def n_episodes(self) -> int:
        return len(self.starts)

    @property
    def success(self) -> np.ndarray:
        """(S, n) bool"""
        return np.array([[o.success for o in row] for row in self.outcomes], dtype=bool).reshape(len(self.seeds), -1)

    @property
    def following(self) -> np.ndarray:
        """(S, n) bool: the instructed branch taken at every decision point"""
        return np.array([[o.followed for o in row] for row in self.outcomes], dtype=bool).reshape(len(self.seeds), -1)

    # -- summaries ------------------------------------------------------------------------
    @property
    def success_rate(self) -> float:
        """Share of all episodes (every seed) that succeeded."""
        return float(self.success.mean()) if self.success.size else float("nan")

    @property
    def following_rate(self) -> float:
        """Share of all episodes (every seed) that followed the instruction."""
        return float(self.following.mean()) if self.following.size else float("nan")

    @property
    def failures(self) -> dict[str, int]:
        """Count of failed episodes by kind (every kind listed, zeros included)."""
        counts = dict.fromkeys(FAILURE_KINDS, 0)
        for row in self.outcomes:
            for o in row:
                if o.failure is not None:
                    counts[o.failure] += 1
        return counts

    def per_seed(self, what: str = "success") -> np.ndarray:
        """(S,) rate of each seed; `what` is "success" or "following"."""
        return {"success": self.success, "following": self.following}[what].mean(axis=1)

    def interval_episodes(self, what: str = "success") -> Interval:
        """Wilson 95% interval over all episodes of all seeds pooled."""
        m = {"success": self.success, "following": self.following}[what]
        return wilson(int(m.sum()), int(m.size))

    def interval_seeds(self, what: str = "success") -> Interval:
        """Student-t 95% interval of the per-seed rates (NaN ends with one seed)."""
        return seed_interval(self.per_seed(what))

    def branch_choice(self, node: str, row: int | None = None) -> Interval:
        """Wilson 95% interval of the share of the episodes that took a branch at decision point
        `node`, having reached it on the route's lane, that took the instructed one (every seed
        pooled, or seed row `row` only)."""
        rows = self.outcomes if row is None else self.outcomes[row : row + 1]
        here = [
            d for r in rows for o in r for d in o.decisions if d.at == node and d.reached and d.executed is not None
        ]
        return wilson(sum(d.followed for d in here), len(here))


# -- the policy as a rollout function ----------------------------------------------------


def policy_conditioning(policy: object) -> str:
    """ "none" | "behavior" | "sentence" | "passthrough" (hand-written policies, the expert)."""
    model = getattr(policy, "model", None)
    cond = getattr(model, "conditioning", None) or getattr(policy, "conditioning", None)
    return cond if cond in ("none", "behavior", "sentence") else "passthrough"


def _seeds(policy: object) -> tuple[list[int], bool]:
    seeds = list(getattr(policy, "seeds", None) or [0])
    return seeds, bool(getattr(policy, "all_seeds", False))


def default_instructions(
    policy: object, behavior: Behavior, n: int, split: str = "test"
) -> tuple[list[str] | list[list[str]] | None, str | None]:
    """The instructions `closed_loop` gives when none are passed, and their split."""
    cond = policy_conditioning(policy)
    if cond == "behavior":
        return [behavior.id] * n, None
    if cond != "sentence":
        return None, None
    if split not in SENTENCE_KINDS:
        raise ClosedLoopInputError(f"split must be one of {SENTENCE_KINDS}, got {split!r}")
    data_seeds = seed_data_seeds(policy)
    pools = {d: list(split_sentences(behavior.id, split, seed=d)) for d in dict.fromkeys(data_seeds)}
    lists = [[pools[d][i % len(pools[d])] for i in range(n)] for d in data_seeds]
    return (lists[0] if len(pools) == 1 else lists), split


def seed_data_seeds(policy: object) -> list[int]:
    """The data seed of each seed row of `policy` (its sentence splits): one for a policy of one
    seed or of shared data, one per seed for all seeds of an independent-data run."""
    seeds = getattr(policy, "data_seeds", None)
    if seeds is None:
        return [int(getattr(policy, "config", {}).get("data_seed", 0))]
    return list(seeds) if getattr(policy, "all_seeds", False) else list(seeds)[:1]


def _act_fn(
    policy: DrivingPolicy, instructions: list[str] | list[list[str]] | None, n: int, all_seeds: bool
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """act(states, ids) for `rollout(pass_ids=True)`: car id = seed row * n + episode."""
    cond = policy_conditioning(policy)
    if hasattr(policy, "instructed"):  # lcil.Policy: each episode's instruction encoded once
        act_rows: Callable[[np.ndarray, np.ndarray], np.ndarray] = policy.instructed(
            instructions if cond != "none" else None
        )
    elif hasattr(policy, "act"):
        instr = np.asarray(instructions, dtype=object) if instructions is not None else None
        act_rows = lambda s, rows: policy.act(s, None if instr is None else list(instr[rows]))  # noqa: E731
    else:  # a plain function of the states
        act_rows = lambda s, rows: policy(s)  # noqa: E731

    def fn(states: np.ndarray, ids: np.ndarray) -> np.ndarray:
        out = np.asarray(act_rows(states, ids % n))
        if all_seeds:  # (S, B, 2): each car reads its own seed's row
            return out[ids // n, np.arange(len(ids))]
        return out

    return fn


def episode_starts(behavior: Behavior | str, n_episodes: int, seed: int, roadmap: RoadMap | None = None) -> np.ndarray:
    """(n, 4) float32: the starts `closed_loop` draws for `seed` (thesis distribution, own stream)."""
    b = get_behavior(behavior)
    if int(n_episodes) < 1:
        raise ClosedLoopInputError(f"n_episodes must be >= 1, got {n_episodes}")
    rng = np.random.default_rng([int(seed), zlib.crc32(b.id.encode()), _EVAL_STREAM])
    return sample_starts(b, int(n_episodes), rng, roadmap)


def closed_loop(
    policy: DrivingPolicy,
    behavior: Behavior | str,
    n_episodes: int,
    seed: int,
    sentences: Instructions | str | None = None,
    *,
    split: str = "test",
    starts: np.ndarray | None = None,
    max_steps: int | None = None,
    roadmap: RoadMap | None = None,
    config: VerifierConfig = VerifierConfig(),
    keep_trajectories: bool = False,
) -> ClosedLoopResult:
    """Drive `n_episodes` episodes of `behavior` with `policy` (every seed) and verify them.

    `seed` picks the starts (or pass `starts`, (n, 4)); `sentences` the instructions (see
    the module docstring); `split` which sentences the default draws. `max_steps`
    defaults to the verifier's time limit. `keep_trajectories` keeps each car's states
    for figures.
    """
    b = get_behavior(behavior)
    if starts is None:
        starts = episode_starts(b, n_episodes, seed, roadmap)
    starts = np.asarray(starts, dtype=np.float32)
    if starts.ndim != 2 or starts.shape[1] != 4 or len(starts) < 1:
        raise ClosedLoopInputError(f"starts must have shape (n >= 1, 4), got {starts.shape}")
    n = len(starts)
    used_split: str | None = None
    instructions: list[str] | list[list[str]] | None
    if sentences is None:
        instructions, used_split = default_instructions(policy, b, n, split)
    elif isinstance(sentences, str):
        instructions = [sentences] * n
    else:
        # as given: one per episode or one list per seed row (the rows are not copied)
        instructions = cast("list[str] | list[list[str]]", list(sentences))
        # one per episode, or (per seed: an independent-data run's own sentences) one such list per seed
        for row in instructions if per_seed_instructions(instructions) else [instructions]:
            if len(row) != n:
                raise ClosedLoopInputError(
                    f"{len(row)} sentences for {n} episodes: pass one per episode or one for all"
                )
    seeds, all_seeds = _seeds(policy)
    rows = len(seeds) if all_seeds else 1
    if not all_seeds:
        seeds = seeds[:1]
    verifier = Verifier(b, roadmap, config)
    limit = verifier.time_limit if max_steps is None else int(max_steps)
    # One torch thread while policies act on small per-step batches (restored after): a step is
    # a few hundred states through a 128-wide network, and torch's default of one thread per
    # core spends it at OpenMP barriers (`lcil.device.default_threads`: 0.2 ms against 34 ms
    # per CIL step). A process without torch is left alone.
    with torch_threads(1, only_if_loaded=True):
        res = rollout(
            _act_fn(policy, instructions, n, all_seeds),
            np.tile(starts, (rows, 1)),
            verifier.path,
            max_steps=limit,
            pass_ids=True,
        )
    verdicts = verifier.verify(res)
    outcomes = [verdicts[r * n : (r + 1) * n] for r in range(rows)]
    trajectories = [res.states[r * n : (r + 1) * n] for r in range(rows)] if keep_trajectories else None
    return ClosedLoopResult(b.id, seeds, outcomes, starts, instructions, used_split, trajectories, limit)


class _CallableModule(types.ModuleType):
    """`lcil.evaluate.closed_loop(...)` works even where the name is bound to this module.

    Importing the submodule `lcil.evaluate.closed_loop` binds that name on the package to
    the module, shadowing the function the issue's API names; calling the module calls
    the function.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> ClosedLoopResult:
        return closed_loop(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

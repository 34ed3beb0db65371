"""BabyAI as a `World`: a level of Chevalier-Boisvert et al. (ICLR 2019), its bot and its own success.

Needs the `babyai` extra (`pip install 'lcil[babyai]'`: minigrid, whose `minigrid.envs.babyai`
holds the levels and `minigrid.utils.baby_ai_bot` the bot that solves them).

- **Observations**: the agent's 7×7×3 symbolic view (object type, colour, door state of each
  cell in front of it), as the BabyAI baselines read it; the instruction is the level's mission.
- **Encoder**: each cell's three symbols one-hot (11 object types + 6 colours + 3 states = 20
  per cell), flattened to 980 numbers for the learners' own MLPs. The symbols are categories
  (a colour's index 3 is not "more" than 1), so one-hot rather than the raw indices; and a
  flattened MLP rather than the baselines' CNN so that every thesis learner runs on BabyAI
  unchanged (its seed-batched layers, `lcil.models.layers`, have no convolution). BabyAI 1.1
  (Hui et al. 2020) likewise found that a per-symbol embedding, not the raw indices, is what
  made its small models learn fast.
- **Actions**: the level's seven discrete actions; the learners' head emits their logits and
  trains with the cross-entropy (`lcil.models.base.ModelSpec.action_space` "discrete").
- **Episodes**: a demonstration seed `s` and index `i` reset the level with seed
  `2 (s · 1 000 003 + i)`, the judge's with that number plus one: demonstrations and held-out
  episodes never share a level layout. An episode the bot fails (rare) is left out and the
  next seed taken, as BabyAI's own demonstration script does.
- **Judge**: the level's own success (its mission verified before the time limit; reward > 0).
- **Held-out words** (the thesis's new-word test): with `held_out_words` (e.g. a colour), no
  demonstration's mission uses one (such episodes are left out like the bot's failures); the
  level's own protocol still judges every held-out episode, and the two splits
  `"LEVEL seen-words"` and `"LEVEL new-words"` judge only those whose missions use no held-out
  word, or one: the first held-out seeds whose missions fall in the split.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import io
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from lcil.worlds.protocol import (
    ActionSpace,
    Episodes,
    Language,
    ObservationEncoding,
    ObservationSpace,
    WorldError,
    WorldPolicy,
)

EXTRA = "babyai"
"""The optional extra that installs minigrid."""
PUBLISHED = Path(__file__).with_name("babyai_published.json")
"""The BabyAI papers' imitation-learning numbers, each with its paper, version, table and where it was read."""
VIEW = ObservationSpace((7, 7, 3), "the agent's 7×7 symbolic view: object type, colour and door state of each cell")
ACTIONS = ActionSpace("discrete", 7, ("left", "right", "forward", "pickup", "drop", "toggle", "done"))
SYMBOLS = (11, 6, 3)
"""How many values each of a cell's three symbols takes (minigrid's OBJECT_TO_IDX, COLOR_TO_IDX, STATE_TO_IDX)."""
FEATURES = 7 * 7 * sum(SYMBOLS)
VOCABULARY = tuple(
    sorted(
        [
            "go",
            "to",
            "the",
            "a",
            "pick",
            "up",
            "put",
            "next",
            "open",
            "then",
            "after",
            "you",
            "and",
            ",",
            "red",
            "green",
            "blue",
            "purple",
            "yellow",
            "grey",
            "ball",
            "box",
            "key",
            "door",
            "object",
            "on",
            "your",
            "left",
            "right",
            "in",
            "front",
            "of",
            "behind",
        ]
    )
)
"""The Baby Language's words (Chevalier-Boisvert et al. 2019, Fig. 2)."""
_MAX_TRIES = 2
"""An episode count the bot cannot reach within this many times as many seeds is an error."""
SPLITS = ("seen-words", "new-words")
"""A held-out-word world's splits, after the level's id: missions with no held-out word, with one."""
_SPLIT_TRIES = 100
"""A split whose episode count is not reached within this many times as many held-out seeds is an error."""


class WorldUnavailableError(RuntimeError):
    """A world whose optional extra is not installed (the message names the extra)."""


def _gym() -> Any:
    try:
        importlib.import_module("minigrid")  # registers the BabyAI levels with gymnasium
    except ImportError:
        raise WorldUnavailableError(
            f"the BabyAI world needs minigrid: pip install 'lcil[{EXTRA}]' (or pip install 'minigrid>=3.2')"
        ) from None
    return importlib.import_module("gymnasium")


def level_ids() -> tuple[str, ...]:
    """Every BabyAI level id gymnasium knows (the extra installed)."""
    gym = _gym()
    return tuple(sorted(k for k in gym.registry if k.startswith("BabyAI-")))


def episode_seed(seed: int, index: int, held_out: bool) -> int:
    """The level seed of episode `index` of demonstration (or judge, `held_out`) seed `seed`."""
    return 2 * (int(seed) * 1_000_003 + int(index)) + int(held_out)


def _reset(env: Any, seed: int) -> dict[str, Any]:
    """The level's first observation for `seed`; minigrid prints each layout it rejects while it draws one."""
    with contextlib.redirect_stdout(io.StringIO()):
        obs, _ = env.reset(seed=seed)
    return cast("dict[str, Any]", obs)


def symbolic_features(images: np.ndarray) -> np.ndarray:
    """`(N, 980)` float32: each cell's three symbols of `images (N, 7, 7, 3)` one-hot (see the module docstring)."""
    images = np.asarray(images).reshape(-1, 7, 7, 3).astype(np.int64)
    parts = [np.eye(n, dtype=np.float32)[np.clip(images[..., k], 0, n - 1)] for k, n in enumerate(SYMBOLS)]
    return np.concatenate(parts, -1).reshape(len(images), FEATURES)


class BabyAIWorld:
    """One BabyAI level (`level`, e.g. "BabyAI-GoToRedBallGrey-v0"); its only task is the level."""

    name = "babyai"
    observation_space = VIEW
    action_space = ACTIONS
    language = Language(VOCABULARY)
    encoding = ObservationEncoding(FEATURES, (0.0,) * FEATURES, (1.0,) * FEATURES)

    def __init__(self, level: str = "BabyAI-GoToRedBallGrey-v0", held_out_words: tuple[str, ...] = ()) -> None:
        self._gym = _gym()
        if level not in self._gym.registry or not level.startswith("BabyAI-"):
            raise WorldError(f"unknown BabyAI level {level!r}; levels: {', '.join(level_ids())}")
        unknown = sorted(set(held_out_words) - set(VOCABULARY))
        if unknown:
            raise WorldError(f"held-out words {unknown} are not words of the Baby Language: {', '.join(VOCABULARY)}")
        self.level = level
        self.held_out_words = tuple(held_out_words)
        self.source = f"minigrid {importlib.metadata.version('minigrid')}"
        self.tasks: tuple[str, ...] = (level,)
        self.splits: tuple[str, ...] = tuple(f"{level} {s}" for s in SPLITS) if held_out_words else ()

    def features(self, observations: np.ndarray) -> np.ndarray:
        return symbolic_features(observations)

    def _check(self, task: str, count: int, splits: bool = False) -> None:
        if task != self.level and not (splits and task in self.splits):
            raise WorldError(f"this BabyAI world is the level {self.level}, not {task!r}")
        if int(count) < 1:
            raise WorldError(f"need at least one episode, got {count}")

    def uses_held_out_word(self, mission: str) -> bool:
        """Whether `mission` says one of the held-out words."""
        return not set(self.language.tokens(mission)).isdisjoint(self.held_out_words)

    def _judged(self, task: str, n_episodes: int, seed: int) -> list[tuple[Any, dict[str, Any]]]:
        """The environments and first observations of `task`'s held-out episodes: the first
        `n_episodes` seeds, or for a split the first that fall in it."""
        if task == self.level:
            envs = [self._env() for _ in range(n_episodes)]
            return [(e, _reset(e, episode_seed(seed, i, held_out=True))) for i, e in enumerate(envs)]
        new_words = task.endswith(SPLITS[1])
        kept: list[tuple[Any, dict[str, Any]]] = []
        env = self._env()
        for i in range(_SPLIT_TRIES * n_episodes):
            obs = _reset(env, episode_seed(seed, i, held_out=True))
            if self.uses_held_out_word(obs["mission"]) == new_words:
                kept.append((env, obs))
                if len(kept) == n_episodes:
                    return kept
                env = self._env()
        tried = _SPLIT_TRIES * n_episodes
        raise WorldError(f"only {len(kept)} of {tried} held-out episodes of {self.level} fall in {task!r}")

    def _env(self) -> Any:
        return self._gym.make(self.level)

    def _bot(self, env: Any) -> Any:
        return importlib.import_module("minigrid.utils.baby_ai_bot").BabyAIBot(env.unwrapped)

    def demonstrations(self, task: str, count: int, seed: int) -> Episodes:
        self._check(task, count)
        parts = [
            _episode([o["image"] for o in ep.observations[:-1]], ep.actions, ep.mission)
            for ep in self.bot_episodes(count, seed)
        ]
        return Episodes.concatenate(parts)

    def bot_episodes(self, count: int, seed: int) -> Iterator[BotEpisode]:
        """The bot's first `count` solved episodes of demonstration seed `seed`, each whole (every
        observation, the last one too, with its actions and rewards), in order; episodes whose
        mission says a held-out word are left out as the bot's failures are."""
        env, index, solved = self._env(), 0, 0
        while solved < count:
            if index >= _MAX_TRIES * count:
                raise WorldError(f"the bot solved only {solved} of {index} episodes of {self.level}")
            level_seed = episode_seed(seed, index, held_out=False)
            obs = _reset(env, level_seed)
            index += 1
            if self.held_out_words and self.uses_held_out_word(obs["mission"]):
                continue
            bot, ep = self._bot(env), BotEpisode(level_seed, obs["mission"], [obs], [], [], [], [])
            done = False
            while not done:
                action = int(bot.replan())
                obs, reward, terminated, truncated, _ = env.step(action)
                ep.observations.append(obs)
                ep.actions.append(action)
                ep.rewards.append(float(reward))
                ep.terminations.append(bool(terminated))
                ep.truncations.append(bool(truncated))
                done = terminated or truncated
            if ep.rewards[-1] > 0:
                solved += 1
                yield ep

    def expert_labels(self, task: str, policy: WorldPolicy, n_episodes: int, seed: int) -> Episodes:
        self._check(task, n_episodes)
        env = self._env()
        parts: list[Episodes] = []
        for i in range(n_episodes):
            obs = _reset(env, episode_seed(seed, i, held_out=False))
            bot, taken, images, labels, done = self._bot(env), None, [], [], False
            while not done:
                labels.append(int(bot.replan(taken)))  # the bot advises on the state the learner drove to
                images.append(obs["image"])
                taken = int(np.asarray(policy.act(obs["image"][None], [obs["mission"]])).reshape(-1)[0])
                obs, _, terminated, truncated, _ = env.step(taken)
                done = terminated or truncated
            parts.append(_episode(images, labels, obs["mission"]))
        return Episodes.concatenate(parts)

    def judge(self, task: str, policy: WorldPolicy, n_episodes: int, seed: int) -> np.ndarray:
        """Every episode steps in lockstep, the policy acting on all that still run at once; `task`
        the level (its own protocol) or one of its `splits`."""
        self._check(task, n_episodes, splits=True)
        judged = self._judged(task, n_episodes, seed)
        envs, obs = [e for e, _ in judged], [o for _, o in judged]
        missions = [o["mission"] for o in obs]
        running, success = list(range(n_episodes)), np.zeros(n_episodes, dtype=bool)
        while running:
            views = np.stack([obs[i]["image"] for i in running])
            actions = np.asarray(policy.act(views, [missions[i] for i in running])).reshape(-1)
            still = []
            for i, a in zip(running, actions):
                obs[i], reward, terminated, truncated, _ = envs[i].step(int(a))
                if terminated or truncated:
                    success[i] = reward > 0
                else:
                    still.append(i)
            running = still
        return success


@dataclass
class BotEpisode:
    """One episode the bot drove: its level seed, its mission, and every step as the env gave it."""

    seed: int
    mission: str
    observations: list[dict[str, Any]]
    """The T + 1 observations (image, direction, mission), the first after the reset."""
    actions: list[int]
    rewards: list[float]
    terminations: list[bool]
    truncations: list[bool]


def _episode(images: list[np.ndarray], actions: list[int], mission: str) -> Episodes:
    return Episodes(
        np.stack(images).astype(np.uint8),
        np.asarray(actions, dtype=np.int64),
        (mission,),
        np.array([0, len(images)], dtype=np.int64),
    )

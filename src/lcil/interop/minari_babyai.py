"""The BabyAI bot's demonstrations of a level as a Minari dataset (`lcil export --world babyai`).

`export_babyai_minari(dataset_id, level, n, seed)` writes the bot's first `n` solved episodes of
demonstration seed `seed` (`lcil.worlds.babyai.BabyAIWorld.bot_episodes`): the very episodes an
`lcil train --world babyai --demos n --data-seed seed` run trains on, each whole as the level's
env gave it (T + 1 observations: the 7×7×3 view, the direction and the mission; the T bot
actions, rewards, terminations and truncations). Its `recover_environment()` is the level.

The mission is recorded as a gymnasium `Text` (minigrid's own `MissionSpace` is not one Minari
can store), over the Baby Language's letters.
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from lcil.interop.minari_dataset import ExportError, check_dataset_id, load_minari, write_dataset
from lcil.worlds.babyai import BabyAIWorld, BotEpisode

if TYPE_CHECKING:  # Minari ships no type information: these read as Any
    from minari import MinariDataset
    from minari.data_collector import EpisodeBuffer

MISSION_CHARSET = " ',abcdefghijklmnopqrstuvwxyz"
"""Every character of a Baby Language mission."""
MISSION_LENGTH = 256


def observation_space(level_env: gym.Env) -> gym.spaces.Dict:
    """The level's observation space with its mission as a `Text` Minari can store."""
    space = level_env.observation_space
    assert isinstance(space, gym.spaces.Dict)
    return gym.spaces.Dict(
        {
            "direction": space["direction"],
            "image": space["image"],
            "mission": gym.spaces.Text(max_length=MISSION_LENGTH, charset=MISSION_CHARSET),
        }
    )


def export_babyai_minari(
    dataset_id: str,
    level: str = "BabyAI-GoToRedBallGrey-v0",
    n: int = 10,
    seed: int = 0,
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
) -> MinariDataset:
    """Write the bot's first `n` solved episodes of `level` (demonstration seed `seed`) as the
    Minari dataset `dataset_id`; return it. `ExportError` for a bad or taken id (unless
    `overwrite`) or a bad count; `lcil.worlds.WorldError` for an unknown level."""
    world = BabyAIWorld(level)
    minari = load_minari()
    check_dataset_id(minari, dataset_id, overwrite)
    if int(n) < 1:
        raise ExportError(f"n must be >= 1, got {n}")
    env = gym.make(level)
    try:

        def buffers() -> list[EpisodeBuffer]:
            made = [_buffer(minari, k, ep) for k, ep in enumerate(world.bot_episodes(int(n), int(seed)))]
            if log is not None:
                log(f"{level}: {len(made)} bot episodes, {sum(len(b.actions) for b in made)} steps")
            return made

        return write_dataset(
            dataset_id,
            buffers,
            env=level,
            eval_env=level,
            observation_space=observation_space(env),
            action_space=env.action_space,
            algorithm_name="the BabyAI bot (minigrid.utils.baby_ai_bot.BabyAIBot)",
            description=(
                f"The BabyAI bot's first {n} solved episodes of {level} (lcil's demonstration seed {seed}, "
                f"{world.source}), each with its mission: the demonstrations lcil's learners train on."
            ),
        )
    finally:
        env.close()


def _buffer(minari: ModuleType, k: int, ep: BotEpisode) -> EpisodeBuffer:
    obs = ep.observations
    return minari.data_collector.EpisodeBuffer(
        id=k,
        seed=ep.seed,
        observations={
            "direction": np.asarray([o["direction"] for o in obs], dtype=np.int64),
            "image": np.stack([o["image"] for o in obs]).astype(np.uint8),
            "mission": [o["mission"] for o in obs],
        },
        actions=np.asarray(ep.actions, dtype=np.int64),
        rewards=np.asarray(ep.rewards, dtype=np.float64),
        terminations=np.asarray(ep.terminations),
        truncations=np.asarray(ep.truncations),
        infos={},
    )

"""A demonstration replayed through the env: the (T + 1)-observation layout of Minari and
`imitation`.

`lcil.world.expert.demonstrate` gives T states and T actions per demonstration (the state
before each action). Offline-RL and imitation libraries want each episode as T + 1
observations (the final one too), T actions, rewards, terminations, truncations and infos.
`replay(env, behavior, trajectory, seed)` steps the demonstration's actions through an
`lcil/Warsaw-v0` env (wrapped or not) from its first state (`reset(options={"start": ...})`)
and returns them, checking step for step that the env's car follows the demonstration (the
env and the batched rollout that made it simulate the same car).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, cast

import gymnasium as gym
import numpy as np

from lcil.world.expert import Trajectory


class SimulatedCar(Protocol):
    """What `replay` reads of the unwrapped env (`lcil/Warsaw-v0`): the raw car state."""

    @property
    def car_state(self) -> np.ndarray: ...


@dataclass
class Episode:
    """One replayed demonstration: T + 1 observations, T of everything else."""

    observations: list[Any]
    """T + 1 observations of the env (as its observation space gives them)"""
    actions: np.ndarray
    """(T, 2) float32"""
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    infos: list[dict[str, Any]]
    """T + 1 infos (reset's, then each step's)"""
    seed: int
    options: dict[str, Any]


def replay(env: gym.Env, behavior: str, trajectory: Trajectory, seed: int) -> Episode:
    """Step `trajectory`'s actions through `env` from its first state; `RuntimeError` if the
    car leaves the demonstration or the episode does not end in success there."""
    base = cast(SimulatedCar, env.unwrapped)
    options = {"behavior": behavior, "start": np.asarray(trajectory.states[0], np.float32)}
    obs, info = env.reset(seed=int(seed), options=options)
    observations, infos, rewards, terms, truncs = [obs], [info], [], [], []
    terminated = False
    for t, action in enumerate(trajectory.actions):
        if terminated or not np.array_equal(base.car_state, trajectory.states[t]):  # a simulator bug
            raise RuntimeError(f"{behavior}: the env left the demonstration at step {t}")
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        infos.append(info)
        rewards.append(reward)
        terms.append(terminated)
        truncs.append(truncated)
    if not (terminated and info["success"]):
        raise RuntimeError(f"{behavior}: the replayed demonstration did not end in success ({info['outcome']})")
    return Episode(
        observations,
        np.asarray(trajectory.actions, np.float32),
        np.asarray(rewards, np.float64),
        np.asarray(terms, bool),
        np.asarray(truncs, bool),
        infos,
        int(seed),
        options,
    )


__all__ = ["Episode", "replay"]

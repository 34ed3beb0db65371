"""Behaviour cloning with `imitation` on lcil's expert demonstrations (a recipe).

`imitation` 1.0.1 needs gymnasium ~0.29 and stable-baselines3 ~2.2, so install it in its
own venv beside lcil (README, "Other tools: imitation"):

    python -m venv .venv-imitation
    .venv-imitation/bin/pip install torch --index-url https://download.pytorch.org/whl/cpu
    .venv-imitation/bin/pip install -e . "gymnasium==0.29.1" imitation
    .venv-imitation/bin/python examples/imitation_bc.py

Each demonstration is replayed through `lcil/Warsaw-v0` from its first state
(`lcil.interop.replay`) to get imitation's T + 1 observations; the observation is the state and the behaviour one-hot
(`lcil.envs.wrappers.BehaviorOneHotObservation`, flattened): a CIL-like command, since
imitation's policies read no text.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import torch
from imitation.algorithms import bc
from imitation.data.types import Trajectory

import lcil  # noqa: F401  (registers lcil/Warsaw-v0)
from lcil.envs.wrappers import BehaviorOneHotObservation
from lcil.interop.replay import replay
from lcil.world.behaviors import BEHAVIORS
from lcil.world.expert import demonstrate

N, SEED, EPOCHS = 10, 0, 5


def make_env() -> gym.Env:
    return gym.wrappers.FlattenObservation(BehaviorOneHotObservation(gym.make("lcil/Warsaw-v0")))


def to_trajectories(env: gym.Env, n: int, seed: int) -> list[Trajectory]:
    """lcil's demonstrations as imitation's Trajectory (T + 1 observations, T actions)."""
    out = []
    for bid in BEHAVIORS:
        for demo in demonstrate(bid, n, seed):
            ep = replay(env, bid, demo, seed)  # the env's T + 1 observations of the demonstration
            out.append(Trajectory(obs=np.array(ep.observations), acts=ep.actions, infos=None, terminal=True))
    return out


def success_rate(policy, env: gym.Env, episodes: int) -> float:
    wins = 0
    for k in range(episodes):
        obs, _ = env.reset(seed=1000 + k)
        while True:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                wins += info["success"]
                break
    return wins / episodes


if __name__ == "__main__":
    torch.manual_seed(SEED)  # the policy's initial weights
    env = make_env()
    t0 = time.perf_counter()
    trajectories = to_trajectories(env, N, SEED)
    t1 = time.perf_counter()
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=trajectories,
        rng=np.random.default_rng(SEED),
        device="cpu",
    )
    trainer.train(n_epochs=EPOCHS, progress_bar=False, log_interval=10**9)
    t2 = time.perf_counter()
    rate = success_rate(trainer.policy, env, 18)
    t3 = time.perf_counter()
    steps = sum(len(t.acts) for t in trajectories)
    print(
        f"{len(trajectories)} demonstrations ({steps} steps) converted in {t1 - t0:.1f} s; "
        f"BC {EPOCHS} epochs in {t2 - t1:.1f} s; closed-loop success {rate:.2f} on 18 episodes ({t3 - t2:.1f} s)"
    )

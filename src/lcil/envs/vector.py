"""Vector envs of `lcil/Warsaw-v0` that keep the instruction.

Gymnasium's `AsyncVectorEnv` with its default `shared_memory=True` returns Text
observations read once at construction (blank padding) instead of each step's; lcil's
instruction space refuses it with an error (`lcil.envs.warsaw.InstructionSpace`).
`make_vec` is `gymnasium.make_vec` with `shared_memory=False` for async vectors, the
documented way round it:

    envs = lcil.envs.make_vec(4, vectorization_mode="async", features="beams")
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym

ENV_ID = "lcil/Warsaw-v0"


def make_vec(
    num_envs: int,
    vectorization_mode: str = "sync",
    vector_kwargs: dict | None = None,
    wrappers: Sequence[Callable[[gym.Env], gym.Wrapper]] | None = None,
    env_id: str = ENV_ID,
    **env_kwargs: Any,
) -> gym.vector.VectorEnv:
    """`gymnasium.make_vec(env_id, num_envs, ...)` whose async vectors keep the instruction."""
    vk = dict(vector_kwargs or {})
    if vectorization_mode == "async":
        if vk.get("shared_memory", False):
            raise ValueError("shared_memory=True loses the instruction in Gymnasium's async vector env; leave it out")
        vk["shared_memory"] = False
    return gym.make_vec(
        env_id,
        num_envs,
        vectorization_mode=vectorization_mode,
        vector_kwargs=vk,
        wrappers=list(wrappers or []),
        **env_kwargs,
    )

"""lcil — language-conditional imitation learning on a Monicar-style car in Warsaw.

`import lcil` registers the Gymnasium environment `lcil/Warsaw-v0`. Heavier parts
(`lcil.BEHAVIORS`, `lcil.Policy`) load on first use so that importing the package stays
cheap (no torch import until a model is needed). A learner of another package declares
itself with `lcil.register_learner(lcil.Learner(...))` (see `lcil.registry`).
"""

from __future__ import annotations

from typing import Any

import gymnasium

from lcil.registry import Learner, discover_learners, register_learner

__all__ = ["Learner", "discover_learners", "register_learner"]

__version__ = "0.1.0"


def _register_envs() -> None:
    if "lcil/Warsaw-v0" not in gymnasium.registry:
        gymnasium.register(id="lcil/Warsaw-v0", entry_point="lcil.envs.warsaw:WarsawEnv")


_register_envs()


def __getattr__(name: str) -> Any:
    if name == "BEHAVIORS":
        from lcil.world.behaviors import BEHAVIORS  # lazily: it parses the map and the behaviours

        return BEHAVIORS
    if name == "Policy":
        from lcil.policy import Policy  # lazily: it loads torch

        return Policy
    raise AttributeError(f"module 'lcil' has no attribute {name!r}")

"""Gymnasium environments. `import lcil` registers them (by entry-point string, so that
importing lcil does not import them); importing this package loads them.

| id | class |
|---|---|
| `lcil/Warsaw-v0` | `lcil.envs.warsaw.WarsawEnv` |

`make_vec` (`vector.py`) builds vector envs that keep the instruction (Gymnasium's async
shared memory loses Text observations); `wrappers.py` turns the instruction into numbers
for numeric-only libraries such as Stable-Baselines3.
"""

from __future__ import annotations

from lcil.envs.vector import make_vec
from lcil.envs.warsaw import WarsawEnv

__all__ = ["WarsawEnv", "make_vec"]

"""Gymnasium environments. `import lcil` registers them (by entry-point string, so that
importing lcil does not import them); importing this package loads them.

| id | class |
|---|---|
| `lcil/Warsaw-v0` | `lcil.envs.warsaw.WarsawEnv` |
"""

from __future__ import annotations

from lcil.envs.warsaw import WarsawEnv

__all__ = ["WarsawEnv"]

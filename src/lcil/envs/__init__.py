"""Gymnasium environments. `import lcil` registers them; the classes load on first use.

| id | class |
|---|---|
| `lcil/Warsaw-v0` | `lcil.envs.warsaw.WarsawEnv` |
"""

from __future__ import annotations


def __getattr__(name: str):
    if name == "WarsawEnv":
        from lcil.envs.warsaw import WarsawEnv

        return WarsawEnv
    raise AttributeError(f"module 'lcil.envs' has no attribute {name!r}")


__all__ = ["WarsawEnv"]

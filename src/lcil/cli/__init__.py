"""The interface: the `lcil` command (`app`) and the options it generates from config dataclasses.

| module | what |
|---|---|
| `commands` | the commands (`app`); each parses its options and calls one function of the package |
| `options` | typer options generated from a dataclass's fields and their docstrings |
| `sweep` | `lcil sweep` (registered on `app` when imported) |
| `recombination` | `lcil recombination` and `lcil transfer`: the two splits' checks and tables (registered so too) |
| `world_run` | one run in another world (`lcil world-train`, `lcil train --world babyai`) |
| `worlds` | `lcil world-train`: a learner trained and judged in another world, e.g. BabyAI (registered so too) |
"""

from lcil.cli import recombination as _recombination  # noqa: F401  (registers `lcil recombination`, `lcil transfer`)
from lcil.cli import sweep as _sweep  # noqa: F401  (registers `lcil sweep` on the app)
from lcil.cli import worlds as _worlds  # noqa: F401  (registers `lcil world-train` on the app)
from lcil.cli.commands import app

__all__ = ["app"]

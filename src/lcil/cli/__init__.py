"""The interface: the `lcil` command (`app`) and the options it generates from config dataclasses.

| module | what |
|---|---|
| `commands` | the commands (`app`); each parses its options and calls one function of the package |
| `options` | typer options generated from a dataclass's fields and their docstrings |
"""

from lcil.cli.commands import app

__all__ = ["app"]

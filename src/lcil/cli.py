"""The `lcil` command.

Each subcommand parses its options here and calls one function of the package; the work
itself lives in the modules (this file holds no logic of its own).
"""

from __future__ import annotations

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Language-conditional imitation learning on a Monicar-style car in central Warsaw.",
)


@app.callback()
def main() -> None:
    """Language-conditional imitation learning on a Monicar-style car in central Warsaw."""


if __name__ == "__main__":  # pragma: no cover
    app()

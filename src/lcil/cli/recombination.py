"""`lcil recombination`: issue 15's checks, printed as the report prints them
(`lcil.experiments.recombination`).

Registered on the `lcil` app by importing this module (`lcil.cli`).
"""

from __future__ import annotations

from pathlib import Path

import typer

from lcil.cli.commands import app
from lcil.experiments.recombination import ambiguity_check, branch_choice, recombination_section


@app.command("recombination")
def recombination(
    runs: list[str] = typer.Argument(None, help="Run folders trained on --experiment recombination: their "
                                     "closed-loop success, following and branch choice on the test behaviour."),
    n: int = typer.Option(100, min=5, help="Expert demonstrations per behaviour in the ambiguity check."),
    episodes: int = typer.Option(100, min=1, help="Closed-loop episodes per seed (and per decision point)."),
    seed: int = typer.Option(0, min=0, help="Seed of the demonstrations, the classifiers' folds and the starts."),
) -> None:
    """Print issue 15's checks: per decision point of the recombined test behaviour, classifier accuracy on
    the state before it (at chance?), and each run's closed-loop branch choice there."""
    for r in runs or ():
        if not (Path(r) / "config.json").is_file():
            raise typer.BadParameter(f"{r!r} is not a run folder (no config.json)", param_hint="RUNS")
    done = [(Path(r).name, branch_choice(r, episodes, seed)) for r in runs or ()]
    typer.echo(recombination_section(ambiguity_check(n=n, seed=seed), done))

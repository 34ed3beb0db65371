"""`lcil recombination` and `lcil transfer`: the two splits' checks of their data and their runs'
tables, printed as the report prints them (`lcil.experiments.recombination`).

Registered on the `lcil` app by importing this module (`lcil.cli`).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from lcil.cli.commands import app
from lcil.experiments.recombination import (
    RECOMBINATION,
    TRANSFER,
    ambiguity_check,
    recombination_row,
    recombination_section,
    transfer_section,
)


def _check_run(r: str, experiment: str = RECOMBINATION) -> None:
    cfg = Path(r) / "config.json"
    if not cfg.is_file():
        raise typer.BadParameter(f"{r!r} is not a run folder (no config.json)", param_hint="RUNS")
    exp = json.loads(cfg.read_text()).get("experiment")
    if exp != experiment:
        raise typer.BadParameter(f"{r!r} was trained on --experiment {exp}, not {experiment}", param_hint="RUNS")


_EPISODES_HELP = "Closed-loop episodes per seed (and per decision point and instructed branch)."
_SEED_HELP = "Seed of the demonstrations, the classifiers' folds and the starts."


@app.command("recombination")
def recombination(
    runs: list[str] = typer.Argument(
        None,
        help="Run folders trained on --experiment recombination: their "
        "table row (offline MSE, closed-loop success and following, the instruction "
        "swap), branch choice and swap per decision point on the test behaviour.",
    ),
    n: int = typer.Option(100, min=5, help="Expert demonstrations per behaviour in the ambiguity check."),
    episodes: int = typer.Option(100, min=1, help=_EPISODES_HELP),
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
) -> None:
    """Print whether the state alone tells the recombination split's branches apart: per decision point of
    the recombined test behaviour, classifier accuracy on the state before it (at chance?); then each run's
    row of the split's table, its closed-loop branch choice and the instruction swap there (a learner that
    ignores the instruction scores exactly 50%)."""
    for r in runs or ():
        _check_run(r)
    rows = [recombination_row(r, episodes, seed) for r in runs or ()]
    typer.echo(recombination_section(ambiguity_check(n=n, seed=seed), rows))


@app.command("transfer")
def transfer(
    runs: list[str] = typer.Argument(
        None,
        help="Run folders trained on --experiment transfer: their table row "
        "(offline MSE, closed-loop success and following, the instruction swap), branch "
        "choice and swap at the test behaviour's junction.",
    ),
    episodes: int = typer.Option(100, min=1, help=_EPISODES_HELP),
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
) -> None:
    """Print where the transfer split's test behaviour takes a branch its junction never trained (the
    training behaviours only go straight through it; the right turn is trained at another junction), then
    each run's row of the split's table, its closed-loop branch choice there and the instruction swap."""
    for r in runs or ():
        _check_run(r, TRANSFER)
    typer.echo(transfer_section([recombination_row(r, episodes, seed) for r in runs or ()]))

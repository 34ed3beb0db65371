"""`lcil sweep`: the Optuna search of one algorithm's settings (`lcil.experiments.sweep`).

Registered on the `lcil` app by importing this module (`lcil.cli`); kept apart from
`commands` so the search's options stay in one place.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer

from lcil.cli.commands import _check_device, _check_out, app, ray_executor, run_errors
from lcil.experiments.sweep import (
    DIRECTIONS,
    OptunaMissingError,
    SweepConfig,
    SweepError,
    objective_named,
    require_optuna,
    run_sweep,
    search_space,
)


@app.command("sweep")
def sweep(
    algo: str = typer.Option(..., help="The algorithm whose settings are searched (as lcil train --algo)."),
    experiment: str = typer.Option(..., help="The experiment it trains on (as lcil train --experiment)."),
    trials: int = typer.Option(
        ...,
        help="Finished (complete or pruned) trials the study should hold; a rerun "
        "on the same --out continues up to this many in all.",
    ),
    out: str = typer.Option(
        ...,
        help="Sweep folder: study.db (the Optuna study, SQLite) and runs/ (every "
        "trial's run folder); re-running it resumes.",
    ),
    preset: str = typer.Option("quick", help="The preset every trial starts from (as lcil train --preset)."),
    seeds: int = typer.Option(None, help="Seeds per trial (default: the preset's)."),
    epochs: int = typer.Option(None, help="Epochs per trial (default: the preset's for the experiment)."),
    objective: str = typer.Option(
        "test_mse",
        help="The metric column scored, averaged over seeds, at every epoch "
        "(pruning) and the last (the trial's value): test_mse, new_word_mse, or any "
        "column the trainer writes (a closed-loop probe's).",
    ),
    direction: str = typer.Option(
        "auto", help="minimize, maximize, or auto (*_mse and *_loss minimised, others maximised)."
    ),
    prune: bool = typer.Option(
        True, "--prune/--no-prune", help="Stop trials behind the median at an epoch (Optuna's median pruner)."
    ),
    seed: int = typer.Option(0, min=0, help="Seed of the sampler (TPE)."),
    threads: int = typer.Option(1, min=1, help="torch CPU threads per trial."),
    device: str = typer.Option(None, help="cpu, cuda or auto (default: the preset's)."),
    executor: str = typer.Option(
        "local",
        help="local (this process; per-epoch pruning) or ray (a Ray cluster, "
        "--parallel trials at a time; the `ray` extra).",
    ),
    probe_every: int = typer.Option(
        0,
        min=0,
        help="The closed-loop probe every K epochs and at the last (as lcil "
        "train --probe-every; 0: off): its columns probe_success, probe_following and, on "
        "the training behaviours only, probe_train_success, probe_train_following can "
        "then be the --objective.",
    ),
    probe_episodes: int = typer.Option(
        None, min=1, help="Probe episodes per behaviour and seed (as lcil train --probe-episodes)."
    ),
    freezing: bool = typer.Option(
        False,
        "--search-freezing",
        help="Also search the freezing rule: the algorithm "
        "or its variant under another rule (lcil or lcil-f, elcil or elcil-f).",
    ),
    parallel: int = typer.Option(2, min=1, help="--executor ray: trials trained at once."),
    address: str = typer.Option(None, help="--executor ray: the cluster's address (default: start a local one)."),
) -> None:
    """Search learning rate, widths, teacher forcing, sentence-loss weight and freezing rule of one
    algorithm on one experiment (Optuna); print the best trial as `lcil train` flags."""
    if trials < 1:
        raise typer.BadParameter(f"must be >= 1, got {trials}", param_hint="--trials")
    if direction != "auto" and direction not in DIRECTIONS:
        raise typer.BadParameter(
            f"unknown direction {direction!r}; valid: auto, {', '.join(DIRECTIONS)}", param_hint="--direction"
        )
    if executor not in ("local", "ray"):
        raise typer.BadParameter(f"unknown executor {executor!r}; valid: local, ray", param_hint="--executor")
    _check_out(out)
    if device is not None:
        _check_device(device)
    try:
        cfg = SweepConfig(
            algo=algo,
            experiment=experiment,
            trials=trials,
            out=Path(out),
            preset=preset,
            seeds=seeds,
            epochs=epochs,
            device=device,
            threads=threads,
            seed=seed,
            prune=prune,
            parallel=parallel,
            search_freezing=freezing,
            probe_every=probe_every,
            probe_episodes=probe_episodes,
            objective=objective_named(objective, direction),
        )
    except SweepError as e:
        raise typer.BadParameter(str(e), param_hint=e.option) from None
    try:
        require_optuna()
    except OptunaMissingError as e:  # the extra is this command's own requirement
        raise typer.BadParameter(str(e), param_hint="lcil sweep") from None
    runner = ray_executor(executor, address)
    searched = {d.name: None for a in cfg.algorithms() for d in search_space(a)}
    typer.echo(
        f"searching {', '.join(searched)} of {' / '.join(cfg.algorithms())} on {experiment} "
        f"({cfg.objective.direction} {cfg.objective.metric})"
    )
    with run_errors(), runner or contextlib.nullcontext():  # the executor's cluster shut down on every exit
        try:
            result = run_sweep(cfg, say=typer.echo, executor=runner)
        except SweepError as e:
            raise typer.BadParameter(str(e), param_hint=e.option) from None
    typer.echo(f"study: {Path(out) / 'study.db'} ({result.finished} finished trials)")
    if result.best_config is None:
        typer.echo("no trial completed (all pruned or diverged)")
        return
    typer.echo(
        f"best: trial {result.best_number}, {cfg.objective.metric} {result.best_value:.6g}, run {result.best_run}"
    )
    typer.echo(f"train it: {result.command()} --out RUN_FOLDER")

"""`lcil world-train`: a learner trained and judged in another world than Warsaw (`lcil.worlds`).

Registered on the `lcil` app by importing this module (`lcil.cli`). Every option of a world's
run is here; `lcil train --world babyai --level L --algo A --demos N` is the same run
(`train_world_run`, called by both), and `lcil reproduce --preset babyai` the same grid with
its report (`lcil.experiments.worlds`). `--preset` here trains a grid's runs alone, straight
under `--out`, as the documentation's collector reads them.
"""

from __future__ import annotations

from pathlib import Path

import typer

from lcil.cli.commands import _check_out, app, run_errors
from lcil.cli.world_run import train_world_run, world_grid
from lcil.device import DeviceError, resolve_device
from lcil.experiments.worlds import run_settings, runnable, train_world_grid
from lcil.worlds import WORLDS
from lcil.worlds.grids import GRIDS


@app.command("world-train")
def world_train(
    world: str = typer.Option(
        "babyai", help=f"The world: {', '.join(WORLDS)} (babyai needs the optional extra babyai)."
    ),
    level: str = typer.Option("BabyAI-GoToRedBallGrey-v0", help="babyai: the level (a gymnasium id BabyAI-...)."),
    collection: str = typer.Option("multi", help="warsaw: the language collection whose behaviours it learns."),
    held_out_words: str = typer.Option(
        "",
        help="babyai: words (comma-separated, e.g. purple) no demonstrated mission uses; every seed is judged "
        "on the level's own episodes and, apart, on those whose missions use only trained words or a held-out one.",
    ),
    task: str = typer.Option("", help="warsaw: the behaviour demonstrated and judged (default: the first)."),
    algo: str = typer.Option("", help="The learner (as lcil train --algo): bc, elcil, lcil, film-cil, st-cil."),
    preset: str = typer.Option(
        "",
        help=f"Train a whole grid instead ({', '.join(GRIDS)}: its levels, learners, demonstration counts and "
        "settings, one folder each under --out; finished ones are skipped; `lcil reproduce --preset` adds its report).",
    ),
    demos: int = typer.Option(1000, help="Expert episodes to train on (the world's expert: BabyAI's bot)."),
    seeds: int = typer.Option(None, help="Seeds trained together (default 3, or the grid's)."),
    epochs: int = typer.Option(None, help="Passes over the demonstrations (default 20, or the grid's)."),
    lr: float = typer.Option(1e-3, help="Adam's learning rate."),
    eval_episodes: int = typer.Option(
        None, help="Held-out episodes judged per seed (default 512, the BabyAI papers', or the grid's)."
    ),
    data_seed: int = typer.Option(0, help="Picks the demonstrations."),
    eval_seed: int = typer.Option(0, help="Picks the held-out episodes (the same for every learner)."),
    jobs: int = typer.Option(1, min=1, help="--preset: runs trained at once (one per CPU core at most helps)."),
    device: str = typer.Option("auto", help="cpu, cuda or auto (cuda where torch sees one)."),
    out: str = typer.Option(..., help="Run folder: config.json, metrics.jsonl, model.pt, success.json."),
) -> None:
    """Train one learner in a world from its expert's demonstrations and judge every seed by the
    world's own success on held-out episodes."""
    _check_out(out)
    if preset:
        if algo:
            raise typer.BadParameter("a preset names its own learners: leave --algo out", param_hint="--algo")
        grid = world_grid(preset, "--preset")
        given = {"seeds": seeds, "epochs": epochs, "eval_episodes": eval_episodes}
        settings: dict[str, float] = {**run_settings(grid), **{k: v for k, v in given.items() if v is not None}}
        settings |= {"lr": lr, "data_seed": data_seed, "eval_seed": eval_seed}
        try:
            resolve_device(device)
        except DeviceError as e:
            raise typer.BadParameter(str(e), param_hint="--device") from None
        runs, left_out = runnable(grid)
        for line in left_out:
            typer.echo(line)
        with run_errors():
            train_world_grid(runs, Path(out), {**settings, "device": device}, jobs, typer.echo)
        typer.echo(f"grid: {out}")
        return
    with run_errors():
        train_world_run(
            world=world, level=level, collection=collection, held_out_words=held_out_words, task=task, algo=algo,
            demos=demos, seeds=3 if seeds is None else seeds, epochs=20 if epochs is None else epochs, lr=lr,
            eval_episodes=512 if eval_episodes is None else eval_episodes, data_seed=data_seed, eval_seed=eval_seed,
            device=device, out=out,
        )  # fmt: skip

"""One run in another world than Warsaw, from the command line: `lcil world-train` and
`lcil train --world babyai` both train it here, so that both check their settings alike."""

from __future__ import annotations

import typer

from lcil.device import DeviceError, resolve_device
from lcil.lang.encoder import INSTALL_HINT
from lcil.lang.encoder import available as encoder_available
from lcil.registry import UnknownAlgorithmError, get_algorithm
from lcil.worlds import WORLDS, WorldError, WorldRunConfig, WorldUnavailableError, get_world, train_in_world
from lcil.worlds.grids import WorldGrid, get_grid
from lcil.worlds.learn import check_run_folder


def train_world_run(
    *,
    world: str,
    level: str,
    algo: str,
    demos: int,
    out: str,
    collection: str = "multi",
    held_out_words: str = "",
    task: str = "",
    seeds: int = 3,
    epochs: int = 20,
    lr: float = 1e-3,
    eval_episodes: int = 512,
    data_seed: int = 0,
    eval_seed: int = 0,
    device: str = "auto",
) -> None:
    """One learner trained and judged in `world` into `out`, its success said; bad settings are usage errors."""
    if not algo:
        raise typer.BadParameter("name a learner (--algo) or a grid (--preset)", param_hint="--algo")
    if not out.strip():
        raise typer.BadParameter(
            "an empty folder name; give the folder to write (e.g. runs/gotolocal)", param_hint="--out"
        )
    try:
        check_run_folder(out)
    except WorldError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None
    try:
        words = tuple(w.strip() for w in held_out_words.split(",") if w.strip())
        made = get_world(world, level=level, collection=collection, held_out_words=words)
    except WorldUnavailableError as e:
        raise typer.BadParameter(str(e), param_hint="--world") from None
    except WorldError as e:
        hint = "--world" if world not in WORLDS else "--held-out-words" if "held-out" in str(e) else "--level"
        raise typer.BadParameter(str(e), param_hint=hint) from None
    try:
        resolve_device(device)
    except DeviceError as e:
        raise typer.BadParameter(str(e), param_hint="--device") from None
    try:
        config = WorldRunConfig(
            algo=algo, task=task, demos=demos, seeds=seeds, epochs=epochs, lr=lr,
            eval_episodes=eval_episodes, data_seed=data_seed, eval_seed=eval_seed, device=device,
        )  # fmt: skip
    except UnknownAlgorithmError as e:
        raise typer.BadParameter(str(e), param_hint="--algo") from None
    except WorldError as e:
        raise typer.BadParameter(str(e)) from None
    if get_algorithm(algo).reads_text and not encoder_available():
        raise typer.BadParameter(f"{algo} reads the pretrained encoder: {INSTALL_HINT}", param_hint="--algo")
    if task and task not in made.tasks:
        raise typer.BadParameter(
            f"{task!r} is not a task of {world}; tasks: {', '.join(made.tasks)}", param_hint="--task"
        )
    judged = train_in_world(made, config, out)
    rates = ", ".join(f"{r:.3f}" for r in judged["success"])
    typer.echo(
        f"{judged['task']}: success {judged['mean']:.3f} over {seeds} seeds ({rates}), {eval_episodes} episodes each"
    )
    if "misinstructed" in judged:
        typer.echo(f"told other instructions: success {judged['misinstructed']['mean']:.3f}")
    for split, part in judged.get("splits", {}).items():
        typer.echo(f"{split}: success {part['mean']:.3f}")
    typer.echo(f"run: {out}")


def world_grid(name: str, option: str) -> WorldGrid:
    """The grid `name`, with BabyAI installed; a usage error on `option` naming what is wrong."""
    try:
        grid = get_grid(name)
        get_world("babyai", level=grid.runs[0].level)  # the extra, checked before anything is written
    except (WorldUnavailableError, WorldError) as e:
        raise typer.BadParameter(str(e), param_hint=option) from None
    return grid

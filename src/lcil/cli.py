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


@app.command()
def reproduce(
    preset: str = typer.Option("quick", help="quick (default, ~10 min on 2 CPU cores), thesis, or smoke."),
    out: str = typer.Option(None, help="Output folder (default runs/<preset>); re-running resumes."),
    device: str = typer.Option("auto", help="cpu, cuda or auto."),
    seeds: int = typer.Option(None, help="Override the preset's seeds per algorithm (BC gets half)."),
) -> None:
    """Train the thesis's experiment grid, then write Table 8.1, Figures 6–17 and report.md."""
    from lcil.experiments import reproduce as _reproduce

    path = _reproduce(preset=preset, out=out, device=device, seeds=seeds)
    typer.echo(f"report: {path}")


@app.command("lang-stats")
def lang_stats(
    json: bool = typer.Option(False, "--json", help="Print the statistics as JSON."),
    seed: int = typer.Option(0, help="Sentence-split seed of the BLEU statistic."),
    grammar: str = typer.Option(None, help="Grammar file (default: the shipped warsaw.bnf)."),
) -> None:
    """Print the instruction language's statistics beside the thesis's (§7.2.2, §9.2)."""
    from lcil.lang.stats import lang_stats_report

    typer.echo(lang_stats_report(as_json=json, seed=seed, grammar=grammar))


@app.command()
def world(
    out: str = typer.Option(..., help="Output folder: <collection>/<name>.npz per behaviour, and map.png."),
    n: int = typer.Option(100, min=1, help="Demonstrations per behaviour (the thesis: 100)."),
    seed: int = typer.Option(0, help="Seed of the starts; the same seed gives the same files."),
) -> None:
    """Generate the thesis's demonstration set (9 behaviours × n) and draw the map with the expert's routes."""
    from lcil.expert import write_world

    write_world(out, n=n, seed=seed, log=typer.echo)


if __name__ == "__main__":  # pragma: no cover
    app()

"""The counts that help texts state are the code's counts."""

from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.world.behaviors import BEHAVIORS

THESIS_COLLECTIONS = ("multi", "composite", "ambiguous")


def _help(command: str) -> str:
    result = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return " ".join(result.output.replace("│", " ").split())  # the panels' borders and wrapping undone


@pytest.mark.parametrize(
    ("command", "pattern"),
    [
        ("export", r"default: all (\d+) \(the thesis's (\d+), the recombination and transfer splits' (\d+)\)"),
        ("world", r"\((\d+) behaviours × n: the thesis's (\d+), the recombination and transfer splits' (\d+)\)"),
    ],
)
def test_the_behaviour_counts_in_help_are_the_behaviours_written(command: str, pattern: str) -> None:
    found = re.search(pattern, _help(command))
    assert found, _help(command)
    total, thesis, splits = (int(g) for g in found.groups())
    in_thesis = sum(b.collection in THESIS_COLLECTIONS for b in BEHAVIORS.values())
    assert (total, thesis, splits) == (len(BEHAVIORS), in_thesis, len(BEHAVIORS) - in_thesis)

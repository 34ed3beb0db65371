"""Every `--help` of the `lcil` command speaks of the domain, not of the project's history."""

from __future__ import annotations

import re

from typer.testing import CliRunner

from lcil.cli import app


def _helps() -> dict[str, str]:
    runner = CliRunner()
    top = runner.invoke(app, ["--help"], terminal_width=200)  # wide: one command a line
    assert top.exit_code == 0, top.output
    names = re.findall(r"^│ ([a-z][a-z-]+) ", top.output, flags=re.MULTILINE)
    assert {"reproduce", "train", "recombination", "transfer"} <= set(names), names
    out = {"lcil": top.output}
    for name in names:
        res = runner.invoke(app, [name, "--help"], terminal_width=200)
        assert res.exit_code == 0, res.output
        out[name] = res.output
    # one line of words: a phrase wrapped across lines of the help's box reads whole
    return {k: " ".join(v.replace("│", " ").split()) for k, v in out.items()}


def test_no_help_text_names_an_issue_number():
    for name, text in _helps().items():
        assert not re.search(r"issue ?[0-9]+", text, flags=re.IGNORECASE), (name, text)


def test_the_splits_commands_say_what_they_print():
    flat = _helps()
    assert "whether the state alone tells the recombination split's branches apart" in flat["recombination"]
    assert "where the transfer split's test behaviour takes a branch its junction never trained" in flat["transfer"]

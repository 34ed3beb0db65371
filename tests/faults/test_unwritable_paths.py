"""Paths lcil cannot write are usage errors, never tracebacks: `lcil drive --out` naming a
folder, an `--out` in a read-only folder or under a regular file, and a run folder holding a
file where `--log tensorboard` keeps its folder. Each cell: exit 2 naming the option, no
traceback, nothing written."""

import json
import os
import shutil
import stat
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lcil.cli.commands import app
from lcil.train import RunDir

pytestmark = pytest.mark.usefixtures("one_torch_thread")
ASSET = Path(__file__).parent.parent / "assets" / "legacy_run"
SENTENCE = "turn right at krucza street and drive straight"
TRAIN = ["train", "--algo", "bc", "--experiment", "multi-confusion", "--preset", "smoke", "--epochs", "1"]


def _plain(text: str) -> str:
    return " ".join(text.replace("│", " ").replace("╭", " ").replace("╰", " ").split())


def _usage_error(args: list[str], option: str) -> str:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)  # no traceback
    text = _plain(result.output)
    assert option in text, text
    return text


def _read_only_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    if os.access(folder, os.W_OK):  # root: permissions do not bite
        folder.chmod(stat.S_IRWXU)
        pytest.skip("this user writes into a read-only folder (root); the path-under-a-file cells stand in")
    return folder


#: The commands with an --out, and what their --out is (a folder, or drive's animation file).
OUT_COMMANDS = {
    "train": lambda out: [*TRAIN, "--out", str(out)],
    "reproduce": lambda out: ["reproduce", "--preset", "smoke", "--out", str(out)],
    "drive": lambda out: ["drive", SENTENCE, "--run", str(ASSET), "--out", str(out / "drive.gif")],
    "world": lambda out: ["world", "--n", "1", "--out", str(out)],
}


@pytest.mark.parametrize("command", OUT_COMMANDS)
def test_an_out_under_a_regular_file_is_a_usage_error(tmp_path, command):
    (tmp_path / "a-file").write_text("mine")
    text = _usage_error(OUT_COMMANDS[command](tmp_path / "a-file" / "out"), "--out")
    assert "is a file, not a folder" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"] and (tmp_path / "a-file").read_text() == "mine"


@pytest.mark.parametrize("command", OUT_COMMANDS)
def test_an_out_in_a_read_only_folder_is_a_usage_error(tmp_path, command):
    folder = _read_only_folder(tmp_path)
    try:
        text = _usage_error(OUT_COMMANDS[command](folder / "out"), "--out")
        assert "read-only or not writable" in text and list(folder.iterdir()) == []
    finally:
        folder.chmod(stat.S_IRWXU)


def test_drive_out_naming_an_existing_folder_is_a_usage_error(tmp_path):
    (tmp_path / "gifs").mkdir()
    text = _usage_error(["drive", SENTENCE, "--run", str(ASSET), "--out", str(tmp_path / "gifs")], "--out")
    assert "is a folder" in text and list((tmp_path / "gifs").iterdir()) == []


def test_a_file_where_tensorboard_keeps_its_folder_is_a_usage_error(tmp_path):
    run = shutil.copytree(ASSET, tmp_path / "run")
    (run / RunDir.TENSORBOARD).write_text("my notes on tensorboard")
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    args = ["train", "--algo", "lcil", "--experiment", "multi-confusion", "--preset", "smoke", "--seeds", "1"]
    text = _usage_error([*args, "--epochs", "2", "--log", "tensorboard", "--out", str(run)], "--out")
    assert "tensorboard is a file" in text
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    assert json.loads((run / "done").read_text()) == {"epochs": 1}  # not resumed

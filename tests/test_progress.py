"""Progress lines: one per finished unit where no bar is drawn, with elapsed and time left."""

import re

import pytest

from lcil.progress import Progress, duration


def test_one_line_per_unit_with_elapsed_and_time_left():
    lines = []
    with Progress(3, "runs", log=lines.append, bar=False, total_weight=4.0) as p:
        p.step("finished a", weight=1.0)
        p.step("finished b", weight=2.0)
        p.step("finished c", weight=1.0)
    assert [re.sub(r"\(.*\)", "()", line) for line in lines] == [
        "[1/3] finished a ()",
        "[2/3] finished b ()",
        "[3/3] finished c ()",
    ]
    assert all("elapsed" in line for line in lines)
    assert "left" in lines[0] and "left" in lines[1] and "left" not in lines[2]  # nothing is left at the end


def test_time_left_follows_the_weight_done():
    p = Progress(2, "runs", log=None, bar=False, total_weight=4.0)
    assert p.left() is None
    p.t0 -= 10.0  # as if 10 s had passed when the first quarter of the weight was done
    p.step("a", weight=1.0)
    assert 29.0 < p.left() < 31.5  # 10 s per unit of weight, 3 to go


def test_quiet_writes_nothing_and_durations_read_well():
    p = Progress(1, "runs", log=None)
    p.step("x")
    assert p.bar is None
    assert [duration(s) for s in (4.4, 65, 7260)] == ["4 s", "1 min 05 s", "2 h 01 min"]


# --- the commands: one line per unit through a pipe, nothing with --quiet -------------------

import subprocess  # noqa: E402
import sys  # noqa: E402

from typer.testing import CliRunner  # noqa: E402

from lcil.cli import app  # noqa: E402
from lcil.world.behaviors import BEHAVIORS  # noqa: E402


def _lcil(*args: str) -> subprocess.CompletedProcess:
    """`lcil ...` in a child process whose stdout and stderr are pipes (no terminal: no bar)."""
    return subprocess.run([sys.executable, "-m", "lcil", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # `lcil world` in a child process
def test_world_through_a_pipe_prints_one_line_per_behaviour(tmp_path):
    res = _lcil("world", "--out", str(tmp_path / "w"), "--n", "1")
    assert res.returncode == 0, res.stderr
    steps = [line for line in res.stdout.splitlines() if re.match(r"\[\d+/\d+\] ", line)]
    assert [s.split("]")[0] for s in steps] == [f"[{i}/{len(BEHAVIORS)}" for i in range(1, len(BEHAVIORS) + 1)]
    assert all(b in s for b, s in zip(BEHAVIORS, steps))
    assert "\r" not in res.stdout + res.stderr  # no bar redrawn


@pytest.mark.slow  # `lcil world` in a child process
def test_world_quiet_prints_only_the_map(tmp_path):
    res = _lcil("world", "--out", str(tmp_path / "w"), "--n", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [f"map: {tmp_path / 'w' / 'map.png'}"] and res.stderr == ""
    assert len(list((tmp_path / "w").rglob("*.npz"))) == len(BEHAVIORS)


@pytest.mark.slow  # two training runs of 3 epochs
def test_train_prints_one_line_per_epoch_and_quiet_only_the_run(tmp_path):
    args = ["train", "--algo", "bc", "--experiment", "multi-confusion", "--preset", "smoke", "--epochs", "3"]
    loud = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "a")])
    assert loud.exit_code == 0, loud.output
    assert [line.split("  ")[0] for line in loud.output.splitlines() if line.startswith("epoch ")] == [
        "epoch 1/3",
        "epoch 2/3",
        "epoch 3/3",
    ]
    quiet = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "b"), "--quiet"])
    assert quiet.exit_code == 0, quiet.output
    assert quiet.output.splitlines() == [f"run: {tmp_path / 'b'}"]

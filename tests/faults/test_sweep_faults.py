"""`lcil sweep` after a kill and on a damaged study file: a resumed sweep never repeats a
finished trial's settings, and a study file that is not a readable Optuna study is a usage
error naming it and saying how to start over, never a traceback."""

import json
import re

import pytest
from typer.testing import CliRunner

optuna = pytest.importorskip("optuna")

from lcil.cli import app  # noqa: E402
from lcil.experiments import sweep as sweep_module  # noqa: E402
from lcil.experiments.sweep import SweepConfig, run_sweep  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")
SWEEP = ["sweep", "--algo", "bc", "--experiment", "multi-confusion", "--preset", "smoke", "--epochs", "1"]


def _finished_trials(out):
    study = optuna.load_study(study_name="lcil-sweep", storage=f"sqlite:///{out / 'study.db'}")
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return [t for t in study.get_trials() if t.state in done]


@pytest.mark.slow  # three smoke trainings of one epoch
def test_a_resumed_sweep_never_repeats_a_finished_trials_settings(tmp_path, monkeypatch):
    cfg = SweepConfig(
        algo="bc", experiment="multi-confusion", trials=3, out=tmp_path / "s", preset="smoke", epochs=1, seeds=1
    )
    trained = []

    def stopped_in_the_second_trial(config, run_dir, **kwargs):
        trained.append(run_dir)
        if len(trained) == 2:  # leaves the trial running in the study, as a SIGKILL of the sweep does
            raise KeyboardInterrupt
        return real(config, run_dir, **kwargs)

    real = sweep_module.train
    monkeypatch.setattr(sweep_module, "train", stopped_in_the_second_trial)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(cfg)
    monkeypatch.setattr(sweep_module, "train", real)
    lines = []
    run_sweep(cfg, say=lines.append)
    assert "trial 1 was interrupted: retrying its settings (its run folder resumes)" in lines
    finished = _finished_trials(cfg.out)
    settings = [json.dumps(t.params, sort_keys=True) for t in finished]
    assert len(finished) == 3 and len(set(settings)) == 3, settings


def _truncated(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _garbage(data: bytes) -> bytes:
    return bytes(range(256)) * (len(data) // 256 + 1)


def _flipped(data: bytes) -> bytes:
    """Every byte of the second page (the first table's b-tree root) inverted."""
    page = int.from_bytes(data[16:18], "big")
    page = 65536 if page == 1 else page
    return data[:page] + bytes(b ^ 0xFF for b in data[page : 2 * page]) + data[2 * page :]


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """The study file of a sweep of one trial (bytes)."""
    out = tmp_path_factory.mktemp("sweep") / "s"
    cfg = SweepConfig(algo="bc", experiment="multi-confusion", trials=1, out=out, preset="smoke", epochs=1, seeds=1)
    run_sweep(cfg)
    return (out / "study.db").read_bytes()


@pytest.mark.slow  # a smoke training of one epoch, once
@pytest.mark.parametrize("damage", [_truncated, _garbage, _flipped], ids=["truncated", "garbage", "flipped"])
def test_a_damaged_study_file_is_a_usage_error_naming_it(tmp_path, study_file, damage):
    out = tmp_path / "s"
    out.mkdir()
    db = out / "study.db"
    db.write_bytes(damage(study_file))
    res = CliRunner().invoke(app, [*SWEEP, "--trials", "2", "--seeds", "1", "--out", str(out)])
    squashed = "".join(re.sub(r"[│╭╮╰╯─]", " ", res.output).split())  # rich wraps long lines
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and "--out" in squashed, res.output
    assert "".join(f"the study file {db} is damaged".split()) in squashed, res.output
    assert "tostartthesweepover,moveitaway" in squashed, res.output
    assert db.read_bytes() == damage(study_file)  # refused, not rewritten

"""Foreign folders that look like lcil's: a user's folder holding files of a run folder's names
(its own config.json and dataset.pt, its own checkpoint and metrics, TensorBoard or MLflow
logs, some other manifest.json) or of a report folder's (TensorBoard's `runs/`, its own
report.md), and lcil folders of the other kind. Every cell (look-alike × what lcil is asked to
do with it) ends in `NotARunDirError` (a usage error at the command line, no traceback) with
every file as it was: lcil writes into, and empties, only folders its marker says are its own
(or, from before the marker, that its content proves are).

The folders lcil wrote keep working: an old run folder (no marker, no manifest), a run folder
from before the marker (a manifest, no marker), a report folder from before the marker
(`runs/` of lcil run folders)."""

import json
import shutil
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from lcil.cli.commands import app
from lcil.experiments import run_grid
from lcil.experiments.report_folder import check_out_dir
from lcil.presets import get_preset
from lcil.train import NotARunDirError, RunDir, TrainConfig, train
from lcil.train.data import synthetic_dataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")
ASSET = Path(__file__).parent.parent / "assets" / "legacy_run"
MARKER = "lcil.json"


def _plain(text: str) -> str:
    return " ".join(text.replace("│", " ").replace("╭", " ").replace("╰", " ").split())


def _own_config_and_dataset(folder: Path) -> None:
    (folder / "config.json").write_text(json.dumps({"model": "my transformer", "lr": 3e-4}))
    torch.save({"x": torch.arange(10.0), "y": torch.ones(10)}, folder / "dataset.pt")


def _own_checkpoint_and_metrics(folder: Path) -> None:
    (folder / "config.json").write_text(json.dumps({"model": "my transformer"}))
    torch.save({"model": {"w": torch.zeros(3)}, "epoch": 4}, folder / "checkpoint.pt")
    (folder / "metrics.jsonl").write_text('{"epoch": 1, "seed": 0, "loss": 0.5}\n')


def _tensorboard_logs(folder: Path) -> None:
    (folder / "tensorboard").mkdir()
    (folder / "tensorboard" / "events.out.tfevents.1700000000.host").write_bytes(b"\x00tensorboard events")


def _mlflow_store(folder: Path) -> None:
    (folder / "mlruns" / "0").mkdir(parents=True)
    (folder / "mlruns" / "0" / "meta.yaml").write_text("name: Default\n")


def _other_manifest(folder: Path) -> None:
    (folder / "manifest.json").write_text(json.dumps({"name": "my web app", "version": 1, "files": {}}))
    (folder / "done").write_text("yes\n")


def _lcil_report_folder(folder: Path) -> None:
    (folder / MARKER).write_text(json.dumps({"format": 1, "lcil": "report folder"}))
    (folder / "report.md").write_text("# a report lcil wrote\n")


RUN_LOOKALIKES = {
    "own-config-and-dataset": _own_config_and_dataset,
    "own-checkpoint-and-metrics": _own_checkpoint_and_metrics,
    "tensorboard-logs": _tensorboard_logs,
    "mlflow-store": _mlflow_store,
    "other-manifest": _other_manifest,
    "lcil-report-folder": _lcil_report_folder,
}


def _tensorboard_runs(folder: Path) -> None:
    (folder / "runs" / "Dec21_10-00-00_host").mkdir(parents=True)
    (folder / "runs" / "Dec21_10-00-00_host" / "events.out.tfevents.1700000000.host").write_bytes(b"\x00events")
    (folder / "report.md").write_text("# my own report\n")


def _own_report(folder: Path) -> None:
    (folder / "report.md").write_text("# my own report\n")


def _runs_of_foreign_folders(folder: Path) -> None:
    (folder / "runs" / "exp1").mkdir(parents=True)
    _own_config_and_dataset(folder / "runs" / "exp1")


def _lcil_run_folder(folder: Path) -> None:
    shutil.copytree(ASSET, folder, dirs_exist_ok=True)
    (folder / MARKER).write_text(json.dumps({"format": 1, "lcil": "run folder", "manifest": False}))


REPORT_LOOKALIKES = {
    "tensorboard-runs": _tensorboard_runs,
    "own-report": _own_report,
    "runs-of-foreign-folders": _runs_of_foreign_folders,
    "lcil-run-folder": _lcil_run_folder,
}

RUN_ACTIONS = ("train", "cli-train", "reset")
REPORT_ACTIONS = ("check", "cli-reproduce", "run-grid")
RUN_CELLS = [(shape, action) for shape in RUN_LOOKALIKES for action in RUN_ACTIONS]
REPORT_CELLS = [(shape, action) for shape in REPORT_LOOKALIKES for action in REPORT_ACTIONS]


def test_the_matrix_has_every_cell():
    assert len(RUN_CELLS) == 18 and len(REPORT_CELLS) == 12


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under `folder` with its bytes (None: a folder)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def _tiny_config() -> TrainConfig:
    return TrainConfig(algo="bc", seeds=1, epochs=1, batch_size=32, trajectories=5, train_fraction=0.8, device="cpu")


def _refused_by_the_cli(result) -> str:
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)  # no traceback
    return _plain(result.output)


@pytest.mark.parametrize("shape,action", RUN_CELLS, ids=["-".join(c) for c in RUN_CELLS])
def test_a_folder_that_looks_like_a_run_folder_is_refused_untouched(tmp_path, shape, action):
    folder = tmp_path / "mine"
    folder.mkdir()
    RUN_LOOKALIKES[shape](folder)
    before = _snapshot(folder)
    if action == "train":
        data = synthetic_dataset(n_behaviors=3, trajectories=5, samples_per_trajectory=16)
        with pytest.raises(NotARunDirError, match=r"not an lcil run folder|not a run folder"):
            train(_tiny_config(), folder, data=data, progress=False)
    elif action == "cli-train":
        args = ["train", "--algo", "bc", "--experiment", "multi-confusion", "--preset", "smoke", "--epochs", "1"]
        result = CliRunner().invoke(app, [*args, "--out", str(folder)])
        text = _refused_by_the_cli(result)
        assert "--out" in text and ("not an lcil run folder" in text or "not a run folder" in text)
    else:
        with pytest.raises(NotARunDirError):
            RunDir(folder).reset()
    assert _snapshot(folder) == before


def _fake_train(config, run_dir):
    rd = RunDir(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    rd.check_config(config)
    rd.write_metrics([{"epoch": e, "seed": s} for e in range(1, config.epochs + 1) for s in config.seed_list])
    rd.mark_done(config.epochs, config.seed_list)


@pytest.mark.parametrize("shape,action", REPORT_CELLS, ids=["-".join(c) for c in REPORT_CELLS])
def test_a_folder_that_looks_like_a_report_folder_is_refused_untouched(tmp_path, shape, action):
    folder = tmp_path / "mine"
    folder.mkdir()
    REPORT_LOOKALIKES[shape](folder)
    before = _snapshot(folder)
    if action == "check":
        with pytest.raises(NotARunDirError, match=r"not a folder lcil reproduce wrote|not a report folder"):
            check_out_dir(folder)
    elif action == "cli-reproduce":
        result = CliRunner().invoke(app, ["reproduce", "--preset", "smoke", "--out", str(folder)])
        assert "--out" in _refused_by_the_cli(result)
    else:
        with pytest.raises(NotARunDirError):
            run_grid(get_preset("smoke"), folder, train_fn=_fake_train, log=None)
    assert _snapshot(folder) == before


# --- lcil's own folders keep working ----------------------------------------------------


def test_an_old_run_folder_without_marker_or_manifest_is_still_a_run_folder(tmp_path):
    run = shutil.copytree(ASSET, tmp_path / "old")
    RunDir(run).check_usable()
    shutil.copytree(ASSET, tmp_path / "report" / "runs" / "old")
    check_out_dir(tmp_path / "report")  # a report folder from before the marker: runs/ of lcil runs


def test_a_run_folder_from_before_the_marker_is_still_a_run_folder(tmp_path, pristine):
    run = shutil.copytree(pristine["finished"], tmp_path / "run", ignore=shutil.ignore_patterns("lock"))
    (run / MARKER).unlink()
    RunDir(run).check_usable()
    assert RunDir(run).verify()


def test_a_new_run_folder_is_marked_and_a_marked_one_is_accepted(tmp_path, pristine):
    marker = json.loads((pristine["finished"] / MARKER).read_text())
    assert marker == {"format": 1, "lcil": "run folder", "manifest": True}
    RunDir(pristine["finished"]).check_usable()


def test_a_report_folder_lcil_made_is_marked_and_accepted_again(tmp_path):
    run_grid(get_preset("smoke"), tmp_path / "report", train_fn=_fake_train, log=None)
    assert json.loads((tmp_path / "report" / MARKER).read_text()) == {"format": 1, "lcil": "report folder"}
    check_out_dir(tmp_path / "report")
    (tmp_path / "report" / "my-notes.md").write_text("an lcil report folder may hold the user's notes")
    run_grid(get_preset("smoke"), tmp_path / "report", train_fn=_fake_train, log=None)


def test_an_empty_folder_or_one_with_a_lock_alone_is_new(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / "lock").write_text("{}")
    for name in ("empty", "locked"):
        RunDir(tmp_path / name).check_usable()
        check_out_dir(tmp_path / name)

"""`lcil train --log mlflow`: every per-epoch metric of metrics.jsonl and the config, read back
through MLflow's client API from a local store (by default an SQLite database in the run
folder); stores that are not local are refused."""

from __future__ import annotations

import json
import os
import sys

import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.interop.tracking import MLFLOW_EXPERIMENT, RUN_DIR_TAG, TrackingError, make_tracker
from lcil.train.rundir import RunDir

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def client_at(monkeypatch):
    """MLflow's client of a store (skips without the mlflow extra); lcil's own opt-in to file
    stores (MLFLOW_ALLOW_FILE_STORE) is undone after the test."""
    tracking = pytest.importorskip("mlflow.tracking")
    monkeypatch.delenv("MLFLOW_ALLOW_FILE_STORE", raising=False)
    # Anything that fell back on MLflow's global store would write ./mlruns: make that fail loudly.
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://localhost:9")
    return lambda uri: tracking.MlflowClient(tracking_uri=uri)


def _train(out, log, *extra, code=0):
    args = [
        "train",
        "--algo",
        "bc",
        "--experiment",
        "multi-confusion",
        "--preset",
        "smoke",
        "--seeds",
        "2",
        "--out",
        str(out),
        "--device",
        "cpu",
        "--log",
        log,
        *extra,
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == code, result.output
    return result


def _runs(client, view="ACTIVE_ONLY"):
    from mlflow.entities import ViewType

    experiment = client.get_experiment_by_name(MLFLOW_EXPERIMENT)
    return client.search_runs([experiment.experiment_id], run_view_type=getattr(ViewType, view))


@pytest.mark.slow  # MLflow, and a training run resumed
def test_every_metric_and_the_config_read_back_and_a_resumed_run_is_one_mlflow_run(tmp_path, client_at):
    out = tmp_path / "run"
    _train(out, "mlflow", "--epochs", "1")
    result = _train(out, "mlflow", "--epochs", "2")  # resumes: the MLflow run rebuilt from metrics.jsonl
    run = RunDir(out)
    # The default store is an SQLite database in the run folder: no file store, no opt-in needed.
    assert "MLFLOW_ALLOW_FILE_STORE" not in os.environ
    assert (out / "mlruns" / "mlflow.db").is_file()
    uri = f"sqlite:///{(out / 'mlruns' / 'mlflow.db').resolve()}"
    assert f"--backend-store-uri {uri}" in result.output
    client = client_at(uri)
    [logged] = _runs(client)
    assert logged.data.tags[RUN_DIR_TAG] == str(out.resolve()) and logged.info.status == "FINISHED"
    assert f"mlflow: run {logged.info.run_id}" in result.output
    assert len(_runs(client, "DELETED_ONLY")) == 1  # the first invocation's
    rows = run.read_metrics()
    assert sorted({r["epoch"] for r in rows}) == [1, 2]
    expected = set()
    for row in rows:
        for name, value in row.items():
            if name in ("epoch", "seed") or not isinstance(value, float):
                continue
            key = f"{name}/seed_{row['seed']}"
            expected.add(key)
            history = client.get_metric_history(logged.info.run_id, key)
            assert [m.value for m in history if m.step == row["epoch"]] == [value], key
    assert set(logged.data.metrics) == expected and {k.rsplit("_", 1)[1] for k in expected} == {"0", "1"}
    config = json.loads(run.config.read_text())
    # Every field a parameter: strings as they are, the rest as JSON (null, numbers, lists).
    assert logged.data.params == {k: v if isinstance(v, str) else json.dumps(v) for k, v in config.items()}
    from mlflow.artifacts import load_dict

    assert load_dict(f"{logged.info.artifact_uri}/config.json") == config
    assert logged.info.artifact_uri.startswith((out / "mlruns" / "artifacts").resolve().as_uri())


@pytest.mark.slow  # MLflow beside TensorBoard, a training run
def test_a_store_of_ones_own_beside_tensorboard_and_network_stores_refused(tmp_path, client_at):
    store = tmp_path / "store"
    _train(tmp_path / "a", f"tensorboard,mlflow={store}")
    _train(tmp_path / "b", f"mlflow={store}")
    assert (tmp_path / "a" / "tensorboard").is_dir() and not (tmp_path / "a" / "mlruns").exists()
    runs = _runs(client_at(store.resolve().as_uri()))
    assert sorted(r.data.tags[RUN_DIR_TAG] for r in runs) == [str((tmp_path / n).resolve()) for n in "ab"]
    for log, message in [
        ("mlflow=http://localhost:5000", "not a local store"),
        ("mlflow=databricks://profile", "not a local store"),
        ("mlflow,mlflow", "given twice"),
        ("tensorboard=x", "takes no store"),
        ("mlflow,wandb", "unknown tracker 'wandb'"),
    ]:
        result = _train(tmp_path / "c", log, code=2)
        assert message in result.output and "--log" in result.output, (log, result.output)
        assert not (tmp_path / "c").exists()


def test_without_mlflow_the_tracker_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mlflow", None)  # import mlflow now raises ImportError
    with pytest.raises(TrackingError, match=r'pip install "lcil\[mlflow\]"'):
        make_tracker("mlflow", tmp_path / "run")

"""`lcil reproduce`: resuming the grid, and the smoke preset end to end."""

import dataclasses
import json

from lcil.experiments import get_preset, grid, run_grid


def _fake_train(calls):
    def train(config, run_dir):
        calls.append(run_dir.name)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.json").write_text(json.dumps(config.to_dict()))
        (run_dir / "metrics.jsonl").write_text("")
        (run_dir / "done").write_text("{}")
        return run_dir

    return train


def test_resume_skips_finished_runs(tmp_path):
    preset = get_preset("smoke")
    calls = []
    first = run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    n = len(grid(preset))
    assert len(calls) == n and len(set(calls)) == n  # one folder per run
    assert all(r.status == "trained" for r in first)

    calls.clear()
    again = run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    assert calls == [] and all(r.status == "skipped (done)" for r in again)

    # An interrupted run (no done marker, metrics present) is handed back to the trainer.
    (first[0].dir / "done").unlink()
    run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    assert calls == [first[0].dir.name]
    cfg = json.loads((first[0].dir / "config.json").read_text())
    assert cfg["algo"] == first[0].spec.algo and cfg["epochs"] == first[0].spec.epochs


def test_different_settings_never_share_a_folder(tmp_path):
    smoke = get_preset("smoke")
    calls = []
    run_grid(smoke, tmp_path, train_fn=_fake_train(calls), log=None)
    calls.clear()
    other = dataclasses.replace(smoke, overrides={"lr": 5e-4})
    run_grid(other, tmp_path, train_fn=_fake_train(calls), log=None)
    assert len(calls) == len(grid(other))  # nothing reused
    calls.clear()
    run_grid(smoke.with_seeds(3), tmp_path, train_fn=_fake_train(calls), log=None)
    assert len(calls) == len(grid(smoke))
    # device changes where a run executes, not what it computes: same folders
    calls.clear()
    run_grid(smoke, tmp_path, device="cpu", train_fn=_fake_train(calls), log=None)
    assert calls == []

"""The in-training closed-loop probe: its rates are `closed_loop`'s on the same checkpoint and starts."""

import numpy as np
import pytest

from lcil.evaluate.closed_loop import closed_loop
from lcil.evaluate.probe import PROBE_SEED, probe_hooks
from lcil.evaluate.suite import experiment_behavior_ids
from lcil.policy import Policy
from lcil.train import ConfigError, make_config, read_metrics, train
from lcil.train.loop import epoch_line


@pytest.mark.slow  # trains with the probe, then drives the closed loop
@pytest.mark.parametrize("algo", ["cil", pytest.param("elcil", marks=pytest.mark.slow)])
def test_probe_equals_closed_loop_on_the_same_checkpoint(tmp_path, algo, one_torch_thread):
    config = make_config(
        "smoke",
        algo=algo,
        experiment="multi-confusion",
        seeds=2,
        epochs=2,
        device="cpu",
        probe_every=2,
        probe_episodes=2,
    )
    run = train(config, tmp_path / "run", eval_hooks=probe_hooks(config))
    rows = read_metrics(run)
    last = [r for r in sorted(rows, key=lambda r: r["seed"]) if r["epoch"] == 2]
    assert all("probe_success" not in r for r in rows if r["epoch"] == 1)  # probed every 2 epochs only
    policy = Policy.load_all(run)
    results = [closed_loop(policy, b, 2, PROBE_SEED) for b in experiment_behavior_ids("multi-confusion")]
    success = np.concatenate([r.success for r in results], axis=1).mean(axis=1)
    following = np.concatenate([r.following for r in results], axis=1).mean(axis=1)
    assert [r["probe_success"] for r in last] == pytest.approx(success.tolist(), abs=0)
    assert [r["probe_following"] for r in last] == pytest.approx(following.tolist(), abs=0)


def test_the_training_columns_leave_the_test_only_behaviour_out(monkeypatch):
    from types import SimpleNamespace

    from lcil.evaluate import probe

    driven = []

    def fake_closed_loop(policy, behavior, episodes, seed):  # 2 seeds; only the test behaviour succeeds
        driven.append(behavior)
        ok = np.full((2, episodes), float(behavior.startswith("recombined/")))
        return SimpleNamespace(success=ok, following=ok)

    monkeypatch.setattr(probe, "closed_loop", fake_closed_loop)
    rates = probe.probe_rates(None, "recombination", 3)
    assert sorted(driven) == sorted(experiment_behavior_ids("recombination")) and len(driven) == 4  # each once
    assert rates["probe_success"] == [0.25, 0.25] and rates["probe_following"] == [0.25, 0.25]
    assert rates["probe_train_success"] == [0.0, 0.0] and rates["probe_train_following"] == [0.0, 0.0]


def test_probe_changes_no_training_number(tmp_path, one_torch_thread):
    base = make_config("smoke", algo="cil", experiment="multi-confusion", seeds=1, epochs=2, device="cpu")
    probed = make_config(
        "smoke",
        algo="cil",
        experiment="multi-confusion",
        seeds=1,
        epochs=2,
        device="cpu",
        probe_every=2,
        probe_episodes=1,
    )
    a = read_metrics(train(base, tmp_path / "a"))
    b = read_metrics(train(probed, tmp_path / "b", eval_hooks=probe_hooks(probed)))
    assert [("probe_success" in r) for r in b] == [False, True]
    for ra, rb in zip(a, b, strict=True):
        assert {k: v for k, v in ra.items() if k != "seconds"} == {
            k: v for k, v in rb.items() if k != "seconds" and not k.startswith("probe_")
        }


def test_probe_without_its_hook_is_refused(tmp_path):
    config = make_config("smoke", algo="bc", experiment="multi-confusion", seeds=1, probe_every=1)
    with pytest.raises(ConfigError, match="probe_every"):
        train(config, tmp_path / "run")
    assert probe_hooks(make_config("smoke", algo="bc")) == []


def test_probe_rates_in_the_epoch_line():
    line = epoch_line(
        3, 10, {"train_loss": [0.1], "probe_success": [0.25, 0.75], "probe_following": [1.0, 0.5]}, 1.0, 1.0
    )
    assert "probe_success 50%" in line and "probe_following 75%" in line
    with pytest.raises(ConfigError, match="probe_every"):
        make_config("smoke", probe_every=-1)


def test_probe_figure_draws_the_probed_epochs(tmp_path):
    from lcil.report.figures import figure_probe, probe_curves

    rows = [
        {"epoch": e, "seed": s, "test_mse": 0.1 / e, **({"probe_success": 0.1 * e + s} if e % 2 == 0 else {})}
        for e in range(1, 5)
        for s in (0, 1)
    ]
    epochs, values = probe_curves(rows, "probe_success")
    assert epochs == [2, 4] and values.tolist() == [[0.2, 0.4], [1.2, 1.4]]
    path = figure_probe(tmp_path / "probe.png", {"cil": rows})
    assert path.stat().st_size > 0

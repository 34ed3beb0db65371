"""`lcil export --format minari`: the expert's demonstrations as a Minari dataset that
`minari.load_dataset` reads back with equal observations, actions and instructions."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.envs.warsaw import RUNNING_OUTCOME, WarsawEnv
from lcil.world.behaviors import BEHAVIORS
from lcil.world.expert import demonstrate

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")
from lcil.interop.minari_dataset import ExportError, episode_seed, export_minari  # noqa: E402

CHOSEN = ["multi/left_at_krucza", "composite/second_right"]


@pytest.fixture(autouse=True)
def minari_home(tmp_path, monkeypatch):
    """Minari's data under a temp folder, never ~/.minari."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def test_export_reloads_with_equal_observations_actions_and_instructions(minari_home):
    export_minari("lcil/test-expert-v0", behaviors=CHOSEN, n=2, seed=3)
    assert (minari_home / "lcil" / "test-expert-v0").is_dir()
    ds = minari.load_dataset("lcil/test-expert-v0")
    assert ds.total_episodes == 4
    episodes = list(ds.iterate_episodes())
    k = 0
    for bid in CHOSEN:
        for traj in demonstrate(bid, 2, 3):
            ep = episodes[k]
            T = len(traj)
            assert ep.actions.shape == (T, 2) and len(ep.observations["state"]) == T + 1
            np.testing.assert_array_equal(ep.actions, traj.actions)
            np.testing.assert_array_equal(ep.observations["state"][:T], traj.states)
            # The instruction: what the env draws for this episode's seed, at every step.
            env = WarsawEnv()
            obs, _ = env.reset(seed=episode_seed(3, k), options={"behavior": bid, "start": traj.states[0]})
            assert list(ep.observations["instruction"]) == [obs["instruction"]] * (T + 1)
            assert ep.terminations[-1] and not ep.terminations[:-1].any() and not ep.truncations.any()
            outcomes = [o.decode() if isinstance(o, bytes) else o for o in ep.infos["outcome"]]
            assert outcomes == [RUNNING_OUTCOME] * T + ["success"]
            assert ep.infos["route_progress"].dtype == np.float64 and ep.infos["on_road"].dtype == bool
            k += 1
    env = ds.recover_environment()
    assert env.spec.id == "lcil/Warsaw-v0" and isinstance(env.unwrapped, WarsawEnv)


@pytest.mark.slow  # drives and exports every behaviour
def test_default_exports_all_nine_behaviours():
    ds = export_minari("lcil/all-v0", n=1)
    got = []
    for ep in ds.iterate_episodes():
        b = ep.infos["behavior"][0]
        got.append(b.decode() if isinstance(b, bytes) else b)
    assert got == list(BEHAVIORS)


def test_an_existing_dataset_is_not_overwritten_silently():
    export_minari("lcil/twice-v0", behaviors=CHOSEN[:1], n=1)
    with pytest.raises(ExportError, match="exists"):
        export_minari("lcil/twice-v0", behaviors=CHOSEN[:1], n=1)
    again = export_minari("lcil/twice-v0", behaviors=CHOSEN, n=1, overwrite=True)
    assert again.total_episodes == 2


def test_cli_export_and_its_usage_errors():
    runner = CliRunner()
    r = runner.invoke(
        app, ["export", "--format", "minari", "--out", "lcil/cli-v0", "--n", "1", "--behavior", "multi/uturn_at_krucza"]
    )
    assert r.exit_code == 0, r.output
    assert "1 episodes" in r.output and minari.load_dataset("lcil/cli-v0").total_episodes == 1
    for args, hint in [
        (["--format", "parquet"], "--format"),
        (["--behavior", "nope"], "--behavior"),
        (["--features", "lidar"], "--features"),
        (["--out", "lcil/cli-v0"], "--out"),
        (["--out", "bad id"], "--out"),
        (["--out", ""], "--out"),
    ]:
        r = runner.invoke(app, ["export", "--n", "1", *args])
        assert r.exit_code == 2 and hint in r.output, (args, r.output)

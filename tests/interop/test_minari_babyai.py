"""BabyAI's bot demonstrations exported to Minari are the episodes lcil trains on."""

from __future__ import annotations

import numpy as np
import pytest

LEVEL = "BabyAI-GoToLocal-v0"


def test_the_exported_episodes_are_the_worlds_demonstrations(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from lcil.interop.minari_babyai import export_babyai_minari
    from lcil.worlds import get_world

    dataset = export_babyai_minari("lcil/babyai-gotolocal-v0", LEVEL, n=3, seed=4)
    demos = get_world("babyai", level=LEVEL).demonstrations(LEVEL, 3, seed=4)
    episodes = list(dataset.iterate_episodes())
    assert len(episodes) == 3
    for e, ep in enumerate(episodes):
        lo, hi = demos.bounds[e], demos.bounds[e + 1]
        assert np.array_equal(ep.actions, demos.actions[lo:hi])
        assert np.array_equal(ep.observations["image"][:-1], demos.observations[lo:hi])
        assert set(ep.observations["mission"]) == {demos.instructions[e]}
        assert ep.terminations[-1] and ep.rewards[-1] > 0


def test_an_existing_dataset_is_not_overwritten(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from lcil.interop.minari_babyai import export_babyai_minari
    from lcil.interop.minari_dataset import ExportError

    export_babyai_minari("lcil/babyai-grey-v0", "BabyAI-GoToRedBallGrey-v0", n=1)
    with pytest.raises(ExportError, match="exists"):
        export_babyai_minari("lcil/babyai-grey-v0", "BabyAI-GoToRedBallGrey-v0", n=1)


def test_an_export_with_overwrite_replaces_the_dataset(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from lcil.interop.minari_babyai import export_babyai_minari

    export_babyai_minari("lcil/babyai-grey-v0", "BabyAI-GoToRedBallGrey-v0", n=1)
    again = export_babyai_minari("lcil/babyai-grey-v0", "BabyAI-GoToRedBallGrey-v0", n=3, overwrite=True)
    assert again.total_episodes == 3


def test_lcil_export_in_babyai_writes_the_levels_dataset_under_its_default_id(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from typer.testing import CliRunner

    from lcil.cli import app

    result = CliRunner().invoke(app, ["export", "--world", "babyai", "--level", LEVEL, "--n", "2"])
    assert result.exit_code == 0, result.output
    dataset = minari.load_dataset("lcil/babyai-gotolocal-v0")
    assert dataset.total_episodes == 2 and dataset.recover_environment().spec.id == LEVEL


@pytest.mark.parametrize(
    "extra,says",
    [
        (["--behavior", "multi/left_at_krucza"], "--behavior and --features are Warsaw's"),
        (["--level", "BabyAI-NoSuchLevel-v0"], "unknown BabyAI level"),
    ],
)
def test_a_bad_babyai_export_is_a_usage_error(tmp_path, monkeypatch, extra, says):
    pytest.importorskip("minigrid")
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from typer.testing import CliRunner

    from lcil.cli import app

    result = CliRunner().invoke(app, ["export", "--world", "babyai", *extra])
    assert result.exit_code == 2, result.output
    assert says in " ".join(result.output.replace("│", " ").split())

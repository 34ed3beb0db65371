"""`lcil export --overwrite` writes the new Minari dataset beside the old one and swaps it
in at the end: interrupted while it replays the demonstrations or while Minari writes
them, the old dataset is there, whole, and no half-written one is left beside it."""

import pytest

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")
from lcil.interop import minari_dataset  # noqa: E402
from lcil.interop.minari_dataset import export_minari  # noqa: E402

BEHAVIOR = "multi/left_at_krucza"
DATASET = "lcil/swap-v0"


@pytest.fixture(autouse=True)
def minari_home(tmp_path, monkeypatch):
    """Minari's data under a temp folder, never ~/.minari."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def _interrupt_replaying(patch):
    """Ctrl-C while the second demonstration is replayed."""
    real, replayed = minari_dataset._episode_buffer, []

    def replay_then_interrupt(*args, **kwargs):
        replayed.append(1)
        if len(replayed) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    patch.setattr(minari_dataset, "_episode_buffer", replay_then_interrupt)


def _interrupt_writing(patch):
    """Ctrl-C the moment Minari has written the new dataset."""
    real = minari.create_dataset_from_buffers

    def write_then_interrupt(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    patch.setattr(minari, "create_dataset_from_buffers", write_then_interrupt)


@pytest.mark.parametrize("interrupt", [_interrupt_replaying, _interrupt_writing], ids=["replaying", "writing"])
def test_an_interrupted_overwrite_leaves_the_old_dataset(minari_home, interrupt):
    export_minari(DATASET, behaviors=[BEHAVIOR], n=1)
    with pytest.MonkeyPatch.context() as patch, pytest.raises(KeyboardInterrupt):
        interrupt(patch)
        export_minari(DATASET, behaviors=[BEHAVIOR], n=3, overwrite=True)
    assert minari.load_dataset(DATASET).total_episodes == 1  # the old one, whole
    assert list(minari.list_local_datasets()) == [DATASET]
    assert sorted(p.name for p in minari_home.iterdir()) == ["lcil"]  # nothing of the new one left


def test_an_overwrite_swaps_the_new_dataset_in(minari_home):
    export_minari(DATASET, behaviors=[BEHAVIOR], n=1)
    assert export_minari(DATASET, behaviors=[BEHAVIOR], n=2, overwrite=True).total_episodes == 2
    assert minari.load_dataset(DATASET).total_episodes == 2
    assert sorted(p.name for p in minari_home.iterdir()) == ["lcil"]
    assert sorted(p.name for p in (minari_home / "lcil").iterdir()) == ["namespace_metadata.json", "swap-v0"]

"""The grid of Table 7.1, presets and run-folder hashing."""

import dataclasses

import pytest

from lcil.experiments import config_hash, grid
from lcil.experiments.grid import without_missing_extras
from lcil.presets import UnknownPresetError, get_preset
from lcil.registry import ALGORITHM_IDS, COLUMNS, EXPERIMENTS


def test_six_columns_of_table_81():
    assert [c.label for c in COLUMNS] == ["Multi", "Multi LG", "Comp", "Comp LG", "Amb", "Amb LG"]
    lg = {c.label: c.algorithms() for c in COLUMNS}
    assert lg["Multi"] == ("bc", "cil", "elcil", "lcil")
    assert lg["Multi LG"] == ("elcil", "lcil")
    assert lg["Amb"] == ALGORITHM_IDS
    assert set(lg["Amb LG"]) == {"elcil", "lcil", "elcil-f", "lcil-f"}


def test_thesis_grid_unshared_is_table_71():
    p = dataclasses.replace(get_preset("thesis"), share_composite=False)
    runs = grid(p)
    by = {(r.train_experiment, r.algo): r for r in runs}
    assert len(runs) == 4 + 6 + 6
    assert all(r.seeds == (5 if r.algo == "bc" else 10) for r in runs)
    assert by[("multi-confusion", "lcil")].epochs == 100
    assert by[("composite-confusion", "cil")].epochs == 100
    assert by[("composite-ambiguous", "cil")].epochs == 200
    assert ("multi-confusion", "elcil-f") not in by  # frozen variants only on composite
    assert sum(r.seeds for r in runs) == 35 + 55 + 55


def test_shared_composite_runs_serve_both_experiments():
    runs = grid(get_preset("thesis"))
    comp = [r for r in runs if r.train_experiment != "multi-confusion"]
    shared = [r for r in comp if r.algo != "lcil-f"]
    assert len(shared) == 5 and all(r.train_experiment == "composite-ambiguous" for r in shared)
    for r in shared:
        assert r.epochs == 200
        assert [(s.experiment, s.epoch) for s in r.serves] == [
            ("composite-confusion", 100),
            ("composite-ambiguous", 200),
        ]
    # L-CIL f freezes on its experiment's test sentences: one run per composite experiment.
    own = sorted(
        (r.train_experiment, r.epochs, [(s.experiment, s.epoch) for s in r.serves]) for r in comp if r.algo == "lcil-f"
    )
    assert own == [
        ("composite-ambiguous", 200, [("composite-ambiguous", 200)]),
        ("composite-confusion", 100, [("composite-confusion", 100)]),
    ]


def test_presets_and_seed_override():
    assert get_preset("quick").seeds < get_preset("thesis").seeds
    p = get_preset("thesis").with_seeds(4)
    assert p.seeds == 4 and p.seeds_bc == 2
    assert get_preset("smoke").with_seeds(1).seeds_bc == 1
    with pytest.raises(UnknownPresetError, match="quick"):
        get_preset("fast")
    with pytest.raises(ValueError):
        get_preset("quick").with_seeds(0)
    assert all(get_preset("quick").epochs_for(e) >= 1 for e in EXPERIMENTS)


@dataclasses.dataclass
class _Cfg:
    algo: str = "lcil"
    lr: float = 3e-5
    device: str = "cpu"


def test_config_hash_changes_with_settings_not_device():
    base = config_hash(_Cfg())
    assert base == config_hash(_Cfg())
    assert base == config_hash(_Cfg(device="cuda"))
    assert base != config_hash(_Cfg(lr=1e-3))
    assert base != config_hash(_Cfg(algo="elcil"))
    assert len(base) == 10


def test_a_setting_added_later_leaves_the_name_of_a_run_trained_before_it_at_its_default():
    from lcil.train import make_config

    config = make_config("quick", algo="elcil", experiment="multi-confusion")
    assert config.everyday_sentences == 0
    before = {k: v for k, v in dataclasses.asdict(config).items() if k != "everyday_sentences"}
    assert config_hash(config) == config_hash(before)
    assert config_hash(before | {"everyday_sentences": 2}) != config_hash(before)


def test_learners_beyond_the_thesis_run_beside_it_except_in_the_thesis_preset():
    thesis = {(r.train_experiment, r.algo) for r in grid(get_preset("thesis"))}
    quick = {(r.train_experiment, r.algo) for r in grid(get_preset("quick"))}
    assert not any(a == "st-cil" for _, a in thesis)  # the thesis preset stays the thesis
    assert quick - thesis == {
        (exp, algo) for exp in ("multi-confusion", "composite-ambiguous") for algo in ("st-cil", "st-cil-adapter")
    }
    st = next(r for r in grid(get_preset("quick")) if r.algo == "st-cil" and r.train_experiment != "multi-confusion")
    assert [s.experiment for s in st.serves] == ["composite-confusion", "composite-ambiguous"]  # shared like EL-CIL
    # Its cells: every column whose sentences it reads, none where the thesis's rows are.
    assert all(c.fills("st-cil") for c in COLUMNS)
    assert [c.label for c in COLUMNS if c.fills("cil")] == ["Multi", "Comp", "Amb"]
    assert "st-cil" not in ALGORITHM_IDS and all("st-cil" not in e.algorithms for e in EXPERIMENTS.values())


def test_a_learner_whose_extra_is_missing_leaves_the_grid_with_a_line(monkeypatch):
    from lcil.lang import encoder

    quick = get_preset("quick")
    if encoder.available():
        assert without_missing_extras(quick) == (quick, [])
    monkeypatch.setattr(encoder, "available", lambda: False)
    left, lines = without_missing_extras(quick)
    assert left.beyond_thesis == () and len(lines) == 2
    assert lines[0].startswith("ST-CIL skipped") and lines[1].startswith("ST-CIL adapter skipped")
    assert all("encoder" in line for line in lines)
    assert {(r.train_experiment, r.algo) for r in grid(left)} == {
        (r.train_experiment, r.algo) for r in grid(quick) if r.algo not in ("st-cil", "st-cil-adapter")
    }

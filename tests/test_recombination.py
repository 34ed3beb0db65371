"""The recombination split: behaviours, sentences, the ambiguity check, the plumbing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from lcil import lang
from lcil.cli import app
from lcil.dagger import DaggerConfig, dagger
from lcil.evaluate.rates import matrix_rate
from lcil.evaluate.swap import InstructionSwap, SwapDecision
from lcil.experiments.grid import grid, run_dir_name, train_config
from lcil.experiments.recombination import BranchChoice, ambiguity_check, branch_choice, dagger_round_of, run_label
from lcil.experiments.runner import RunRecord
from lcil.experiments.studies import Reproduction, merge_sections, run_studies
from lcil.metrics.intervals import wilson
from lcil.presets import get_preset
from lcil.registry import COLUMNS, EXPERIMENTS, get_experiment
from lcil.report.ambiguity import ambiguity_markdown, branch_choice_markdown
from lcil.report.recombination import RecombinationRow, recombination_table
from lcil.sim.mapfile import load_map
from lcil.train import RunDir, make_config, train
from lcil.train.data import DECISION_RADIUS, build_dataset, experiment_behaviors
from lcil.world.ambiguity import DecisionAmbiguity, NoDivergenceError, decision_ambiguity, diverging_behaviors
from lcil.world.behaviors import collection_behaviors, get_behavior

TEST = "recombined/left_then_right"


def test_the_test_behaviour_recombines_manoeuvres_the_training_behaviours_make_separately():
    train_ids, test_ids = experiment_behaviors("recombination")
    assert test_ids == [TEST] and len(train_ids) == 3
    training = collection_behaviors("recombination")
    test = get_behavior(TEST)
    for dec in test.decisions:  # at each decision, one training behaviour takes the test's branch, another does not
        found = diverging_behaviors(dec, training)
        branches = {d.branch for _, d in found}
        assert dec.branch in branches and len(branches) >= 2
    # its route is no training route
    assert all(b.route != test.route for b in training)
    with pytest.raises(NoDivergenceError):  # a decision no two training behaviours part at
        diverging_behaviors(get_behavior("recombination/straight_then_straight").decisions[1], training)


def test_recombination_sentences_and_held_out_words():
    held = set(lang.held_out_words("recombination"))
    assert len(held) == 5
    seen = {}
    for b in experiment_behaviors("recombination")[0] + [TEST]:
        tr, te, nw = (set(lang.sentences(b, s, seed=0)) for s in ("train", "test", "new_word"))
        assert len(tr) == 80 and len(te) == 20 and len(nw) == 20 and not (tr & te)
        for s in tr | te:
            assert not held & set(lang.tokenize(s))
        for s in nw:
            assert held & set(lang.tokenize(s))
        seen[b] = tr | te
    # the test behaviour's sentences are none of the training behaviours'
    assert not seen[TEST] & set().union(*(v for k, v in seen.items() if k != TEST))


@pytest.mark.slow
def test_every_decision_of_the_test_behaviour_is_at_chance_and_the_check_can_fail():
    checks = ambiguity_check("recombination", n=100, seed=0)
    assert [c.at for c in checks] == [d.at for d in get_behavior(TEST).decisions]
    for c in checks:
        assert c.chance == 0.5 and c.n == 200
        assert c.at_chance, (c.at, c.accuracy_logistic, c.accuracy_knn)
        for k in ("logistic", "knn"):
            iv = c.interval(k)
            assert iv.low <= 0.5 <= iv.high
    # 40 px before the Alley x Krucza box the right turn has begun: the state tells it.
    late = decision_ambiguity(TEST, experiment_behaviors("recombination")[0], n=30, seed=0, distance=40.0)
    assert not late[1].at_chance and late[1].accuracy_logistic > 0.8


def test_ambiguity_markdown_marks_a_decision_off_chance():
    ok = DecisionAmbiguity(TEST, "a", "left", "l:W", 100.0, ("x/p", "x/q"), ("left", "straight"), 200, 0.5, 0.52, 0.5)
    bad = dataclasses.replace(ok, at="b", accuracy_knn=0.9)
    md = ambiguity_markdown([ok, bad])
    rows = [r for r in md.splitlines() if r.startswith(f"| {TEST.split('/')[1]}")]
    assert len(rows) == 2 and rows[0].endswith("| yes |") and rows[1].endswith("| **no** |")
    # 100 and 104 of 200 against 1/2: exact two-sided p 1 and 0.621; 180 of 200: far below 0.001
    assert "| p = 1.000; p = 0.621 | yes |" in rows[0] and "| p = 1.000; p < 0.001 | **no** |" in rows[1]
    assert ok.at_chance and not bad.at_chance


def test_recombination_is_an_opt_in_experiment_of_the_grid():
    assert "recombination" in EXPERIMENTS and not get_experiment("recombination").thesis
    assert all(c.experiment != "recombination" for c in COLUMNS)
    quick = get_preset("quick")
    assert all(r.train_experiment != "recombination" for r in grid(quick))
    extra = dataclasses.replace(quick, extra_experiments=("recombination",))
    runs = [r for r in grid(extra) if r.train_experiment == "recombination"]
    assert {r.algo for r in runs} >= {"bc", "cil", "elcil", "lcil", "film-cil"}
    assert all(r.epochs == quick.epochs_for("recombination") for r in runs)


def test_generalise_trains_every_method_on_both_splits_beside_quicks_grid():
    quick, gen = get_preset("quick"), get_preset("generalise")
    runs = grid(gen)
    for exp in ("recombination", "transfer"):
        mine = [r for r in runs if r.train_experiment == exp]
        assert {r.algo for r in mine} == set(get_experiment(exp).algorithms) | set(quick.beyond_thesis)
        assert {r.seeds for r in mine} == {5}  # BC too: 5 seeds per method
    observation = {r.train_experiment: train_config(r, gen).observation for r in runs}
    assert observation.pop("transfer") == "local" and set(observation.values()) == {"ego"}

    # The thesis's experiments are quick's runs (the same folders), BC apart (5 seeds, not 3).
    def dirs(p):
        return {
            (r.train_experiment, r.algo): run_dir_name(r, train_config(r, p))
            for r in grid(p)
            if get_experiment(r.train_experiment).thesis
        }

    same = {k for k, v in dirs(gen).items() if dirs(quick).get(k) == v}
    assert same == {k for k in dirs(quick) if k[1] != "bc"}


@pytest.mark.slow
def test_recombination_dataset_trains_and_drives(tmp_path):
    """Smoke plumbing: the dataset (test behaviour cut to its decision points), BC trains on
    it, and the closed-loop branch choice comes back per decision point and renders."""
    cfg = make_config("smoke", algo="bc", experiment="recombination", seeds=2)
    data = build_dataset(cfg.data_config())
    assert set(data.splits) == {"train", "test", "new_word", "confusion_test", "confusion_new_word"}
    centres = np.array([load_map().junctions[d.at].at for d in get_behavior(TEST).decisions])
    xy = data.splits["test"].states[:, :2].numpy()
    near = np.abs(xy[:, None] - centres[None]).max(axis=2).min(axis=1)
    assert near.max() <= DECISION_RADIUS and (near < 150).any()  # both ends: kept near, the rest cut
    assert data.behaviors[data.n_train_behaviors :] == [TEST]
    run = train(cfg, tmp_path / "bc", progress=False)
    choices = branch_choice(run, n_episodes=3, seed=0, max_steps=60)
    assert [(c.behavior, c.split) for c in choices] == [(TEST, "test")]
    assert [at for at, _, _ in choices[0].decisions] == ["swietokrzyska_krucza", "alley_krucza"]
    assert choices[0].success.n == 6  # 3 episodes × 2 seeds
    md = branch_choice_markdown([("BC", choices)])
    assert "alley_krucza right" in md and "| BC | left_then_right | test |" in md


def test_lcil_recombination_refuses_a_folder_that_is_no_run(tmp_path):
    res = CliRunner().invoke(app, ["recombination", str(tmp_path)])
    flat = "".join(c for c in res.output if c not in "│ \n")  # the error box wraps long paths
    assert res.exit_code == 2 and "isnotarunfolder(noconfig.json)" in flat


def _choice(split, success, swap_hits=None):
    """A BranchChoice with `success` (S, n) bool and a one-decision swap of (2, S, n) hits."""

    success = np.asarray(success, dtype=bool)
    swap = None
    if swap_hits is not None:
        h = np.asarray(swap_hits, dtype=bool)
        swap = InstructionSwap(
            TEST, split, (SwapDecision("alley_krucza", ("right", "straight"), (TEST, "x/y"), h, np.ones_like(h)),)
        )
    return BranchChoice(
        TEST,
        split,
        wilson(int(success.sum()), success.size),
        wilson(0, success.size),
        (),
        (),
        matrix_rate(success),
        matrix_rate(np.zeros_like(success)),
        swap,
    )


def test_recombination_table_rows_marks_and_empty_cells():

    ok = [[1, 1, 0, 1], [1, 1, 1, 1]]
    blind = [[[1, 1, 1, 1], [1, 1, 1, 1]], [[0, 0, 0, 0], [0, 0, 0, 0]]]  # 100 % / 0 %: exactly 50 %
    follows = np.ones((2, 2, 4))
    rows = [
        RecombinationRow(
            "BC",
            "bc",
            {"test": np.array([0.05, 0.0505]), "new_word": np.array([0.05, 0.0505])},
            [_choice("test", ok, blind)],
        ),
        RecombinationRow(
            "L-CIL",
            "lcil",
            {"test": np.array([0.02, 0.022]), "new_word": np.array([0.03, 0.032])},
            [_choice("test", ok, follows), _choice("new_word", ok, blind)],
        ),
        RecombinationRow("FiLM-CIL", "film-cil", {"test": np.array([0.01, 0.011])}, [_choice("test", ok)], beside=True),
    ]
    md = recombination_table(rows)
    lines = {
        ln.split(" | ")[0][2:]: ln.split(" | ") for ln in md.splitlines() if ln.startswith("| ") and " | 2 | " in ln
    }
    bc, lcil, film = lines["BC"], lines["L-CIL"], lines["FiLM-CIL †"]
    assert bc[2].startswith("0.050*") and bc[3] == "–"  # BC: worse than the best (Welch), no new-word cell
    assert lcil[2].startswith("**0.021") and lcil[3].startswith("**0.031")  # best of the thesis's rows
    assert not film[2].startswith("**")  # beside: never bold, though lower
    # seeds 3/4 and 4/4: mean 87.5, t half-width t(.975, 1) · 0.125 = 12.706 · 0.125 = 1.588; Wilson on 7 of 8
    assert bc[4] == "88 ± 159 (pooled 53–98)"
    # the blind policy: 50 % in both seeds (8 of 16 pooled, Wilson 28–72), every start counted, so no penalty
    assert bc[8] == "50 ± 0 (pooled 28–72); 100% counted; crash-penalised 50 ± 0 (pooled 28–72)"
    assert lcil[8].startswith("100 ± 0 (pooled ") and lcil[9].startswith("50 ± 0 (pooled ")
    # its own branch (right at alley_krucza): the blind policy commits to it, the follower takes it
    assert bc[10] == "right 100 ± 0" and lcil[10] == "right 100 ± 0" and lcil[11].rstrip(" |") == "right 100 ± 0"
    assert bc[9] == "–" and bc[11].rstrip(" |") == "–"
    assert film[8] == film[9] == film[10] == "–" and film[11].rstrip(" |") == "–"
    with pytest.raises(ValueError, match="unique"):
        recombination_table(rows + rows[:1])


@pytest.mark.slow
def test_the_report_gets_the_recombination_table_at_smoke_scale(tmp_path):
    """A preset with `extra_experiments=("recombination",)`: the report's section holds the
    experiment's table for its runs (BC and EL-CIL here, trained at smoke scale), and BC's
    swap drives the same cars whatever it is told."""

    p = dataclasses.replace(get_preset("smoke"), extra_experiments=("recombination",))
    specs = [s for s in grid(p) if s.train_experiment == "recombination" and s.algo in ("bc", "elcil")]
    records = []
    for s in specs:
        cfg = train_config(s, p)
        records.append(RunRecord(s, cfg, train(cfg, tmp_path / s.algo, progress=False), "trained"))
    # EL-CIL's run has DAgger rounds (as the generalise preset's closed loop gives them): its last is a row too.
    dagger(records[1].config, records[1].dir, dagger_config=DaggerConfig(rounds=2, max_steps=20), progress=False)
    # The split's studies on these runs: no transfer runs, so no transfer section.
    parts = run_studies(Reproduction(p, tmp_path, trained=records, jobs=2), ["ambiguity", "recombination", "transfer"])
    ((title, md),) = merge_sections(parts)
    assert "Recombination" in title and "| test behaviour | decision point |" in md  # the ambiguity check first
    assert md.index("| test behaviour | decision point |") < md.index("| method | seeds |")
    assert "Recombination" in title and "| method | seeds | MSE T | MSE N |" in md
    assert "| BC | 2 | " in md and "| EL-CIL | 2 | " in md and "| EL-CIL + DAgger 2 † | 2 | " in md
    assert "DAgger 1" not in md
    assert md.count("| EL-CIL | new_word | ") >= 2  # its swap per decision, new words too
    (bc,) = branch_choice(records[0].dir, n_episodes=3, seed=0)
    for d in bc.swap.decisions:  # told either branch, BC's cars are the same cars
        assert (d.counted[0] == d.counted[1]).all() and ((d.hits[0] | d.hits[1]) == d.counted[0]).all()
        # the floor, exactly: each seed's crash-penalised share is half the share of its starts that count
        assert np.array_equal(d.penalised_per_seed(), d.paired.mean(axis=1) / 2)
    counted = [d for d in bc.swap.decisions if d.paired.any()]
    assert counted, "BC's cars took no compared branch at any decision: the swap's floor went unchecked"
    for d in counted:  # every seed that counted a start scores the floor, 50 %, exactly
        mine = d.per_seed()[d.paired.any(axis=1)]
        assert mine.size and np.all(mine == 0.5)


def test_lcil_recombination_refuses_a_run_of_another_experiment(tmp_path):
    (tmp_path / "config.json").write_text('{"algo": "bc", "experiment": "multi-confusion"}')
    res = CliRunner().invoke(app, ["recombination", str(tmp_path)])
    flat = "".join(c for c in res.output if c not in "│ \n")
    assert res.exit_code == 2 and "wastrainedon--experimentmulti-confusion,notrecombination" in flat


def test_run_label_names_the_levers_and_puts_them_beside_the_marking():
    assert run_label({"algo": "lcil", "observation": "state", "dart_noise": 0.0}) == ("L-CIL", False)
    assert run_label({"algo": "cil", "observation": "ego", "dart_noise": 0.3}) == ("CIL (ego, DART 0.3)", True)
    assert run_label({"algo": "film-cil"}) == ("FiLM-CIL", True)
    assert run_label({"algo": "lcil", "observation": "state"}, dagger_round=4) == ("L-CIL + DAgger 4", True)


def test_a_dagger_round_is_known_by_its_place_in_its_run(tmp_path):
    run = RunDir(tmp_path / "run")
    for k in (1, 2):
        run.dagger_round(k).path.mkdir(parents=True)
    assert [dagger_round_of(run.dagger_round(k)) for k in (1, 2)] == [1, 2]
    assert dagger_round_of(run) is None
    (tmp_path / "run" / "dagger_x").mkdir()
    assert dagger_round_of(tmp_path / "run" / "dagger_x") is None

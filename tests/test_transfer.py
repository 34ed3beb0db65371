"""The transfer split: a right turn trained at one junction, tested at another."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from lcil import lang
from lcil.cli import app
from lcil.evaluate.closed_loop import closed_loop
from lcil.experiments.grid import grid
from lcil.experiments.recombination import TRANSFER, new_branches, recombination_row, transfer_section
from lcil.policy import Policy
from lcil.presets import get_preset
from lcil.registry import COLUMNS, get_experiment
from lcil.sim.features import observation_features
from lcil.sim.mapfile import load_map
from lcil.thesis import get_setting
from lcil.train import make_config, train
from lcil.train.data import DECISION_RADIUS, build_dataset, experiment_behaviors
from lcil.world.behaviors import get_behavior
from lcil.world.expert import Expert, demonstrate

TEST = "transferred/right_at_alley"
RIGHT = "transfer/right_at_marszalkowska"
TRAIN = [RIGHT, "transfer/straight_at_marszalkowska", "transfer/straight_at_alley"]
STREET_WORDS = {"krucza", "swietokrzyska", "marszalkowska", "alley", "independence"}


def test_the_split_and_its_registration():
    assert experiment_behaviors(TRANSFER) == (TRAIN, [TEST])
    e = get_experiment(TRANSFER)
    assert not e.thesis and e.test_area == "decisions" and {"bc", "cil", "lcil"} <= set(e.algorithms)
    assert all(c.experiment != TRANSFER for c in COLUMNS)
    quick = get_preset("quick")
    assert all(r.train_experiment != TRANSFER for r in grid(quick))  # opt-in, like recombination
    runs = [
        r for r in grid(dataclasses.replace(quick, extra_experiments=(TRANSFER,))) if r.train_experiment == TRANSFER
    ]
    assert {r.algo for r in runs} >= {"bc", "cil", "lcil"} and all(r.epochs == 30 for r in runs)


def test_the_test_branch_is_trained_only_at_the_other_junction():
    [(b, d, there)] = new_branches(TRANSFER)
    assert (b, d.at, d.lane_in, d.branch) == (TEST, "alley_krucza", "krucza_centre:S", "right")
    assert there == ("straight",)  # the training behaviours arriving there only go straight
    training = [get_behavior(t) for t in TRAIN]
    assert not [t.id for t in training for x in t.decisions if x.at == d.at and x.branch == "right"]
    (right,) = get_behavior(RIGHT).decisions  # the right turn is trained at A, from an approach alike
    assert right.branch == "right" and right.at == "swietokrzyska_marszalkowska"
    lanes = load_map().lanes
    length = {lane: float(np.hypot(*(lanes[lane].end - lanes[lane].start))) for lane in (right.lane_in, d.lane_in)}
    assert length[right.lane_in] == pytest.approx(length[d.lane_in])
    # the new-branch check is not vacuous: in the recombination split the same turn is trained there
    assert next(t for _, x, t in new_branches("recombination") if x.at == "alley_krucza") != ("right",)


def test_local_features_see_the_two_approaches_alike_and_ego_features_do_not():
    """300 px before each junction box, on the lane centre at cruise speed: the local features
    (no x, y, θ) of A's and B's approaches agree, the ego ones (which keep the pose) do not."""
    roadmap = load_map()
    feats = {obs: observation_features(obs) for obs in ("ego", "local")}
    at = {}
    for lane_id in ("swietokrzyska_centre:W", "krucza_centre:S"):
        lane = roadmap.lanes[lane_id]
        xy = lane.end - 300.0 * lane.direction
        theta = np.arctan2(lane.direction[0], lane.direction[1])  # θ = 0 points down the screen
        at[lane_id] = np.array([[xy[0], xy[1], theta, 5.0]], dtype=np.float32)
    a, b = at.values()
    ego_a, ego_b, loc_a, loc_b = (feats[o](s, roadmap)[0] for o in ("ego", "local") for s in (a, b))
    np.testing.assert_array_equal(loc_a[:3], 0.0)
    np.testing.assert_array_equal(loc_a[3:], ego_a[3:])  # the rest is ego's
    np.testing.assert_allclose(loc_a, loc_b, atol=1e-3)
    assert np.abs(ego_a[:3] - ego_b[:3]).max() > 500  # the pose tells the junctions apart
    assert (
        get_setting("observation")
        and make_config("smoke", algo="cil", experiment=TRANSFER, observation="local").observation == "local"
    )


@pytest.mark.parametrize("bid", TRAIN + [TEST])
def test_the_expert_drives_every_route(bid):
    trajs = demonstrate(bid, 10, seed=0)  # ExpertFailure on a start it cannot drive
    assert len(trajs) == 10 and all(t.success for t in trajs)
    res = closed_loop(Expert(bid), bid, 5, seed=0)
    assert res.success_rate == 1.0 and res.following_rate == 1.0
    (dec,) = get_behavior(bid).decisions
    assert res.branch_choice(dec.at).estimate == 1.0  # it takes the behaviour's branch there


def test_the_test_behaviour_is_said_as_the_training_right_turn():
    g = lang.load_grammar()
    keys = {b: g.language(b).keys for b in TRAIN + [TEST]}
    np.testing.assert_array_equal(keys[TEST], keys[RIGHT])  # one language: the junction is not in it
    np.testing.assert_array_equal(keys[TRAIN[1]], keys[TRAIN[2]])
    held = set(lang.held_out_words(TRANSFER))
    assert len(held) == 5
    right, straight = (
        set(map(tuple, (lang.tokenize(s) for s in lang.sentences(b, "train", seed=0)))) for b in TRAIN[:2]
    )
    assert not right & straight  # the manoeuvre words tell them apart
    for b in TRAIN + [TEST]:
        tr, te, nw = (set(lang.sentences(b, s, seed=0)) for s in ("train", "test", "new_word"))
        assert len(tr) == 80 and len(te) == 20 and len(nw) == 20 and not tr & te
        assert all(not held & set(lang.tokenize(s)) for s in tr | te)
        assert all(held & set(lang.tokenize(s)) for s in nw)
        assert not STREET_WORDS & {w for s in tr | te | nw for w in lang.tokenize(s)}
    assert g.generates(TEST, lang.tokenize("turn right at the next intersection"))
    assert g.generates(TRAIN[2], lang.tokenize("go straight through the next intersection"))
    assert not g.generates(TEST, lang.tokenize("go straight through the next intersection"))


def test_lcil_transfer_prints_where_the_branch_is_new_and_refuses_other_runs(tmp_path):
    r = CliRunner().invoke(app, ["transfer"])
    assert r.exit_code == 0, r.output
    assert "| transferred/right_at_alley | alley_krucza | krucza_centre:S | right | straight |" in r.output
    assert "transfer/right_at_marszalkowska (at swietokrzyska_marszalkowska)" in r.output
    other = tmp_path / "recomb"
    other.mkdir()
    (other / "config.json").write_text(json.dumps({"experiment": "recombination", "algo": "bc"}))
    r = CliRunner().invoke(app, ["transfer", str(other)])
    assert r.exit_code == 2 and "not transfer" in r.output


@pytest.mark.slow  # trains, then drives the closed loop
def test_cil_trains_on_transfer_and_is_told_the_training_right_turn(tmp_path):
    """Smoke plumbing: the dataset (the test behaviour cut to its junction, stored under the
    training right turn's index), CIL trains, its closed loop gives the right turn's one-hot,
    and the table, the branch choice and the swap at the junction (and, the control, at the
    training junction) come back and render."""
    cfg = make_config("smoke", algo="cil", experiment=TRANSFER, seeds=2)
    data = build_dataset(cfg.data_config())
    assert data.behaviors == TRAIN + [TEST] and data.n_train_behaviors == 3
    test = data.splits["test"]
    assert set(test.behavior.tolist()) == {TRAIN.index(RIGHT)}  # CIL's offline test reads the right turn's code
    centre = np.array(load_map().junctions["alley_krucza"].at)
    assert np.abs(test.states[:, :2].numpy() - centre).max(axis=1).max() <= DECISION_RADIUS
    run = train(cfg, tmp_path / "cil", progress=False)
    policy = Policy.load_all(run)
    assert policy._behavior_slots([TEST, RIGHT, TRAIN[2], "recombined/left_then_right"]).tolist() == [0, 0, 2, 3]
    row = recombination_row(run, n_episodes=3, seed=0, max_steps=60)
    (choice,) = row.choices
    assert (choice.behavior, choice.split, choice.success.n) == (TEST, "test", 6)
    assert [(at, br) for at, br, _ in choice.decisions] == [("alley_krucza", "right")]
    (swap,) = choice.swap.decisions
    assert swap.branches == ("right", "straight") and swap.sources == (TEST, "transfer/straight_at_alley")
    (control,) = row.control  # the same closed loop where the right turn was trained
    assert control.behavior == RIGHT and [at for at, _, _ in control.decisions] == ["swietokrzyska_marszalkowska"]
    assert control.swap.decisions[0].sources == (RIGHT, "transfer/straight_at_marszalkowska")
    md = transfer_section([row])
    assert "| CIL | right_at_marszalkowska | test |" in md and "| CIL | test | swietokrzyska_marszalkowska |" in md
    assert "| CIL | 2 |" in md and "alley_krucza right" in md and "`transferred/right_at_alley`" in md

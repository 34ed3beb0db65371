"""The BabyAI world: its encoder, its missing extra, a smoke training and judgement, and the
misinstructed judgement of a learner that ignores its instruction."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from lcil.cli import app
from lcil.models import ModelSpec, build_model
from lcil.worlds import WorldRunConfig, WorldUnavailableError, get_world, train_in_world
from lcil.worlds import babyai as babyai_world
from lcil.worlds.acting import Misinstructed, SeedActor, derangement
from lcil.worlds.learn import train_model

LEVEL = "BabyAI-GoToLocal-v0"  # its missions name one of several objects: the instruction matters


def _no_minigrid(monkeypatch):
    monkeypatch.setitem(sys.modules, "minigrid", None)  # an import of it raises ImportError


def test_without_minigrid_the_world_names_the_extra(monkeypatch):
    _no_minigrid(monkeypatch)
    with pytest.raises(WorldUnavailableError, match=r"lcil\[babyai\]"):
        get_world("babyai")


def test_without_minigrid_the_command_is_a_usage_error_naming_the_extra(monkeypatch, tmp_path):
    _no_minigrid(monkeypatch)
    res = CliRunner().invoke(app, ["world-train", "--algo", "bc", "--out", str(tmp_path / "run")])
    assert res.exit_code == 2, res.output
    assert "lcil[babyai]" in res.output and "minigrid" in res.output
    assert not (tmp_path / "run").exists()


def test_each_cell_is_its_three_symbols_one_hot():
    view = np.zeros((1, 7, 7, 3), dtype=np.uint8)
    view[0, 0, 0] = (6, 0, 0)  # a red ball (minigrid: ball 6, red 0), state 0
    view[0, 6, 6] = (4, 5, 2)  # a grey locked door (door 4, grey 5, locked 2)
    feats = babyai_world.symbolic_features(view)
    assert feats.shape == (1, 980)
    assert feats.sum() == 49 * 3  # one value of each of a cell's three symbols
    first = feats[0, :20]  # cell (0, 0): 11 object types, 6 colours, 3 states
    assert np.flatnonzero(first).tolist() == [6, 11, 17]
    last = feats[0, 960:]  # cell (6, 6)
    assert np.flatnonzero(last).tolist() == [4, 11 + 5, 17 + 2]


def test_demonstrations_and_held_out_episodes_never_share_a_layout():
    demo = {babyai_world.episode_seed(s, i, held_out=False) for s in range(3) for i in range(2000)}
    judged = {babyai_world.episode_seed(s, i, held_out=True) for s in range(3) for i in range(2000)}
    assert not demo & judged and len(demo) == len(judged) == 6000


def test_the_cross_entropy_is_the_discrete_action_loss():
    spec = ModelSpec(algo="bc", n_seeds=1, state_dim=3, action_dim=2, heading="angle", action_space="discrete")
    model = build_model(spec)
    logits = torch.tensor([[[0.0, 0.0], [2.0, 0.0]]])  # (S, B, actions)
    actions = torch.tensor([[[1.0], [0.0]]])  # the expert's indices
    expected = (np.log(2.0) + np.log(1.0 + np.exp(-2.0))) / 2  # −log softmax of the expert's action, by hand
    assert float(model.action_loss(logits, actions)[0]) == pytest.approx(expected, rel=1e-6)


def test_a_continuous_spec_is_saved_as_before_the_action_space_existed():
    assert "action_space" not in ModelSpec(algo="bc", n_seeds=1).to_dict()
    assert ModelSpec.from_dict(ModelSpec(algo="bc", n_seeds=1).to_dict()).action_space == "continuous"
    with pytest.raises(ValueError, match="action_space"):
        ModelSpec(algo="bc", n_seeds=1, action_space="hybrid")


@pytest.fixture(scope="module")
def level():
    pytest.importorskip("minigrid")
    return get_world("babyai", level=LEVEL)


def test_a_smoke_run_trains_judges_and_writes_its_folder(level, tmp_path, one_torch_thread):
    config = WorldRunConfig(algo="lcil", demos=30, seeds=2, epochs=2, eval_episodes=8, batch_size=32)
    judged = train_in_world(level, config, tmp_path)
    assert len(judged["success"]) == 2 and all(0.0 <= r <= 1.0 for r in judged["success"])
    assert len(judged["misinstructed"]["success"]) == 2
    assert json.loads((tmp_path / "success.json").read_text()) == judged
    lines = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [(x["epoch"], x["seed"]) for x in lines] == [(1, 0), (1, 1), (2, 0), (2, 1)]
    assert all(np.isfinite(x["train_action_loss"]) and x["train_sentence_loss"] > 0 for x in lines)
    saved = torch.load(tmp_path / "model.pt")
    spec = ModelSpec.from_dict(saved["spec"])
    assert spec.action_space == "discrete" and spec.action_dim == 7 and spec.state_dim == 980
    build_model(spec).load_state_dict(saved["model"])


def test_a_learner_that_ignores_its_instruction_scores_the_same_told_another(level, one_torch_thread):
    config = WorldRunConfig(algo="bc", demos=30, seeds=1, epochs=2, eval_episodes=16, batch_size=32)
    model, instructions = train_model(level, config)
    swap = derangement(instructions)
    assert all(swap[s] != s for s in swap)
    told = level.judge(LEVEL, SeedActor(model, level, 0), 16, seed=0)
    misinstructed = level.judge(LEVEL, Misinstructed(SeedActor(model, level, 0), swap), 16, seed=0)
    assert np.array_equal(told, misinstructed)


def test_a_sentence_learner_acts_on_its_instruction(level, one_torch_thread):
    config = WorldRunConfig(algo="elcil", demos=30, seeds=1, epochs=2, eval_episodes=4, batch_size=32)
    model, instructions = train_model(level, config)
    views = level.demonstrations(LEVEL, 3, seed=5).observations
    actor = SeedActor(model, level, 0)
    logits = [
        model.act(
            torch.from_numpy(level.features(views))[None],
            actor._code([s] * len(views), torch.device("cpu")),
        )
        for s in instructions[:2]
    ]
    assert not torch.allclose(logits[0], logits[1])


@pytest.mark.slow  # loads the pretrained encoder
def test_st_cil_reads_the_missions_raw_text_through_the_pretrained_encoder(level, one_torch_thread):
    pytest.importorskip("sentence_transformers")
    config = WorldRunConfig(algo="st-cil", demos=12, seeds=1, epochs=1, eval_episodes=4, batch_size=16)
    model, instructions = train_model(level, config)
    actor = SeedActor(model, level, 0)
    codes = actor._code(instructions[:2], torch.device("cpu"))
    assert codes is not None and not torch.allclose(codes[0, 0], codes[0, 1])  # two missions, two codes
    assert level.judge(LEVEL, actor, 4, seed=0).shape == (4,)


class Recorder:
    """Turns left on the spot and keeps each mission it was told at an episode's first step."""

    def __init__(self) -> None:
        self.missions: list[str] = []

    def act(self, observations: np.ndarray, instructions: list[str]) -> np.ndarray:
        if not self.missions:
            self.missions = list(instructions)  # the first step: every episode still runs
        return np.zeros(len(observations), dtype=np.int64)


def test_held_out_words_are_never_demonstrated_and_judged_apart(level):
    world = get_world("babyai", level=LEVEL, held_out_words=("purple",))
    assert not any("purple" in m for m in world.demonstrations(LEVEL, 20, seed=0).instructions)
    seen, new = world.splits
    for split, says_it in ((seen, False), (new, True)):
        told = Recorder()
        assert world.judge(split, told, 6, seed=0).shape == (6,)
        assert len(told.missions) == 6 and all(("purple" in m) == says_it for m in told.missions)
    own, plain = Recorder(), Recorder()  # the level's own protocol: the same episodes as without held-out words
    world.judge(LEVEL, own, 40, seed=0)
    level.judge(LEVEL, plain, 40, seed=0)
    assert own.missions == plain.missions and any("purple" in m for m in own.missions)


def test_a_held_out_word_outside_the_baby_language_is_named(level):
    with pytest.raises(ValueError, match="magenta"):
        get_world("babyai", level=LEVEL, held_out_words=("magenta",))


def test_a_run_with_held_out_words_is_judged_on_each_split_too(level, tmp_path, one_torch_thread):
    world = get_world("babyai", level=LEVEL, held_out_words=("purple",))
    config = WorldRunConfig(algo="elcil", demos=16, seeds=2, epochs=1, eval_episodes=4, batch_size=16)
    judged = train_in_world(world, config, tmp_path)
    assert sorted(judged["splits"]) == sorted(world.splits)
    assert all(len(part["success"]) == 2 for part in judged["splits"].values())
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["held_out_words"] == ["purple"] and saved["splits"] == list(world.splits)


def test_a_run_keeps_its_demonstrations_and_reads_them_back_when_trained_again(
    level, tmp_path, monkeypatch, one_torch_thread
):
    config = WorldRunConfig(algo="bc", demos=6, seeds=1, epochs=1, eval_episodes=2, batch_size=16)
    train_model(level, config, tmp_path)
    drawn = level.demonstrations(LEVEL, 6, seed=0)
    with np.load(tmp_path / "demonstrations.npz") as z:
        assert np.array_equal(z["observations"], drawn.observations) and np.array_equal(z["actions"], drawn.actions)
    before = (tmp_path / "metrics.jsonl").read_text()

    def no_bot(*args, **kwargs):
        raise AssertionError("the bot was asked again")

    monkeypatch.setattr(level, "demonstrations", no_bot)
    train_model(level, config, tmp_path)
    assert (tmp_path / "metrics.jsonl").read_text() == before


def test_demonstrations_drawn_for_another_run_or_unreadable_are_refused_by_name(level, tmp_path):
    from lcil.worlds import WorldError, stored

    stored.demonstrations(level, LEVEL, 3, 0, tmp_path)
    with pytest.raises(WorldError, match=r"demonstrations\.npz holds demonstrations drawn for"):
        stored.demonstrations(level, LEVEL, 4, 0, tmp_path)
    (tmp_path / "demonstrations.npz").write_bytes(b"not a zip")
    with pytest.raises(WorldError, match="not a readable demonstrations file"):
        stored.demonstrations(level, LEVEL, 3, 0, tmp_path)

"""`lcil train --demos`: demonstrations read back into training — a Minari dataset written by
`lcil export --format minari` (its instructions as the sentences) or `lcil world`'s files —
give the training tensors of the same demonstrations generated directly, the run records
the dataset and its content hash, and bad input is a usage error naming the problem."""

from __future__ import annotations

import dataclasses
import json
import re

import gymnasium as gym
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from lcil.cli import app
from lcil.train import RunDir, TrainConfig, train
from lcil.train.data import DataConfig, build_dataset, experiment_behaviors
from lcil.train.demos import DemosError, load_demos
from lcil.world.demonstrations import write_world
from lcil.world.expert import demonstrate

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")
from lcil.interop.minari_dataset import episode_seed, export_minari  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")

MULTI, _ = experiment_behaviors("multi-confusion")
COMPOSITE, AMBIGUOUS = experiment_behaviors("composite-ambiguous")
#: The smoke preset's data sizes, so a dataset of 4 episodes per behaviour is all a run takes.
SMOKE = DataConfig(trajectories=4, train_fraction=0.75, step_stride=10, seed=0)
DATASET = "lcil/demos-test-v0"


@pytest.fixture(scope="module")
def minari_home(tmp_path_factory):
    """Minari's data under a temp folder (never ~/.minari), with one export of the multi behaviours."""
    home = tmp_path_factory.mktemp("minari")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MINARI_DATASETS_PATH", str(home))
        export_minari(DATASET, behaviors=MULTI, n=4, seed=0)
        export_minari("lcil/demos-composite-v0", behaviors=COMPOSITE + AMBIGUOUS, n=4, seed=0)
        yield home


def _train(out, *extra, algo="lcil"):
    args = [
        "train",
        "--algo",
        algo,
        "--experiment",
        "multi-confusion",
        "--preset",
        "smoke",
        "--seeds",
        "2",
        "--device",
        "cpu",
        "--out",
        str(out),
        *extra,
    ]
    return CliRunner().invoke(app, args)


def _plain(text: str) -> str:
    """CLI output without the boxes and the line wrapping."""
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", text).split())


def _metrics(run: RunDir) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in run.read_metrics()]


@pytest.mark.slow  # a Minari export of every behaviour, then training
def test_a_minari_export_gives_the_tensors_of_the_same_demonstrations_and_its_instructions(minari_home):
    demos = load_demos(DATASET)
    generated, read = build_dataset(SMOKE), build_dataset(SMOKE, demos)
    assert list(read.splits) == list(generated.splits) == ["train", "test", "new_word"]
    for name in generated.splits:
        for field in ("states", "actions", "behavior"):
            assert torch.equal(getattr(read.splits[name], field), getattr(generated.splits[name], field)), (name, field)
    assert read.behaviors == generated.behaviors and read.n_train_behaviors == generated.n_train_behaviors
    # D and T: each episode's recorded instruction (what the env drew for its seed); N: the grammar's new words.
    episodes = list(minari.load_dataset(DATASET).iterate_episodes())
    n_train = SMOKE.n_train
    for split, picked in (("train", range(n_train)), ("test", range(n_train, SMOKE.trajectories))):
        want = [
            episodes[b * SMOKE.trajectories + j].observations["instruction"][0]
            for b in range(len(MULTI))
            for j in picked
        ]
        got = [read.sentences[i] for i in torch.unique_consecutive(read.splits[split].sentence).tolist()]
        assert got == want, split
    new_word = lambda ds: [ds.sentences[i] for i in ds.splits["new_word"].sentence.tolist()]  # noqa: E731
    assert new_word(read) == new_word(generated)
    env = gym.make("lcil/Warsaw-v0")
    start = demonstrate(MULTI[0], SMOKE.trajectories, SMOKE.seed)[0].states[0]
    obs, _ = env.reset(seed=episode_seed(0, 0), options={"behavior": MULTI[0], "start": start})
    assert read.sentences[0] == obs["instruction"]
    assert read.config["demos"] == DATASET and read.config["demos_sha256"] == demos.sha256


def test_the_ambiguous_experiment_reads_its_test_only_behaviour_from_the_dataset(minari_home):
    config = DataConfig(**{**SMOKE.__dict__, "experiment": "composite-ambiguous"})
    demos = load_demos("lcil/demos-composite-v0")
    generated, read = build_dataset(config), build_dataset(config, demos)
    assert list(read.splits) == list(generated.splits) and "confusion_test" in read.splits
    for name in generated.splits:
        for field in ("states", "actions", "behavior"):
            assert torch.equal(getattr(read.splits[name], field), getattr(generated.splits[name], field)), (name, field)
    recorded = {d.instruction for d in demos.by_behavior[AMBIGUOUS[0]]}
    assert {read.sentences[i] for i in read.splits["test"].sentence.tolist()} == recorded


def test_one_instruction_for_two_behaviours_is_refused(minari_home):
    demos = load_demos(DATASET)
    same = {
        b: [dataclasses.replace(d, instruction="Drive on") if b in MULTI[:2] else d for d in episodes]
        for b, episodes in demos.by_behavior.items()
    }
    with pytest.raises(DemosError, match=f"'Drive on' is recorded for episodes of {MULTI[0]} and of {MULTI[1]}"):
        build_dataset(SMOKE, dataclasses.replace(demos, by_behavior=same))


@pytest.mark.slow  # two training runs: ≈ 30 s on 2 busy cores
def test_lcil_world_files_train_exactly_the_generated_run(tmp_path, minari_home):
    write_world(tmp_path / "world", n=4, seed=0, plot=False)
    from_files = _train(tmp_path / "files", "--demos", str(tmp_path / "world"))
    generated = _train(tmp_path / "generated")
    assert from_files.exit_code == 0 and generated.exit_code == 0, from_files.output + generated.output
    assert "demos: " in from_files.output and "(lcil): 4 episodes of each of the 6 behaviours" in from_files.output
    rows = _metrics(RunDir(tmp_path / "files"))
    assert rows and rows == _metrics(RunDir(tmp_path / "generated"))


@pytest.mark.slow  # three training runs and two exports: ≈ 45 s on 2 busy cores
def test_a_run_records_its_dataset_and_is_never_resumed_on_changed_demonstrations(tmp_path, minari_home):
    out = tmp_path / "run"
    r = _train(out, "--demos", DATASET, "--epochs", "1", algo="bc")
    assert r.exit_code == 0, r.output
    run = RunDir(out)
    config = json.loads(run.config.read_text())
    assert config["demos"] == DATASET and config["demos_sha256"] == load_demos(DATASET).sha256
    assert config["trajectories"] == 4  # left out: all the dataset has
    run.verify()  # config.json, with the hash, is in the manifest
    assert _train(out, "--demos", DATASET, "--epochs", "2", algo="bc").exit_code == 0  # same content: resumes
    assert sorted({r["epoch"] for r in run.read_metrics()}) == [1, 2]
    export_minari(DATASET, behaviors=MULTI, n=4, seed=1, overwrite=True)  # other starts, same id
    try:
        r = _train(out, "--demos", DATASET, "--epochs", "3", algo="bc")
        assert r.exit_code == 1 and "different config (demos_sha256: folder has" in r.output, r.output
        assert sorted({r["epoch"] for r in run.read_metrics()}) == [1, 2]
        # The config of a run (as its folder or a report holds it) names the content it was trained on.
        with pytest.raises(DemosError, match="changed since the run started"):
            train(TrainConfig.from_dict(config), tmp_path / "again")
    finally:
        export_minari(DATASET, behaviors=MULTI, n=4, seed=0, overwrite=True)


def _one_episode_dataset(dataset_id: str, env: gym.Env, observations, actions, infos, **spaces) -> None:
    """A Minari dataset of one short episode, written from a buffer (no jax needed)."""
    T = len(actions)
    buffer = minari.data_collector.EpisodeBuffer(
        id=0,
        observations=observations,
        actions=actions,
        rewards=np.zeros(T),
        infos=infos,
        terminations=np.arange(T) == T - 1,
        truncations=np.zeros(T, bool),
    )
    minari.create_dataset_from_buffers(
        dataset_id,
        [buffer],
        env=env,
        eval_env=env,
        algorithm_name="test",
        author="lcil",
        code_permalink="none",
        author_email="none@example.org",
        description="a test dataset",
        **spaces,
    )


def _dataset_without_instructions(dataset_id: str) -> None:
    """An lcil/Warsaw-v0 dataset whose observations hold the state only."""
    env = gym.make("lcil/Warsaw-v0")
    obs, _ = env.reset(seed=0, options={"behavior": MULTI[0]})
    states, actions = [obs["state"]], np.zeros((3, 2), np.float32)
    for a in actions:
        states.append(env.step(a)[0]["state"])
    _one_episode_dataset(
        dataset_id,
        env,
        {"state": np.stack(states)},
        actions,
        {"behavior": [MULTI[0]] * 4},
        observation_space=gym.spaces.Dict({"state": env.observation_space["state"]}),
    )


def _dataset_of_another_env(dataset_id: str) -> None:
    env = gym.make("CartPole-v1")
    obs = [env.reset(seed=0)[0]]
    for _ in range(3):
        obs.append(env.step(0)[0])
    _one_episode_dataset(dataset_id, env, np.stack(obs), np.zeros(3, np.int64), {})


def test_bad_demonstrations_are_usage_errors_naming_the_problem(tmp_path, minari_home):
    export_minari("lcil/one-behaviour-v0", behaviors=MULTI[:1], n=4)
    _dataset_without_instructions("lcil/no-instructions-v0")
    _dataset_of_another_env("test/cartpole-v0")
    (tmp_path / "empty").mkdir()
    for demos, extra, message in [
        ("lcil/missing-v0", [], "no Minari dataset 'lcil/missing-v0'"),
        (str(tmp_path / "nowhere"), [], "no such file or folder"),
        (str(tmp_path / "empty"), [], "neither a Minari dataset folder"),
        ("test/cartpole-v0", [], "a dataset of the env 'CartPole-v1'"),
        ("lcil/no-instructions-v0", [], "has no instruction"),
        ("lcil/one-behaviour-v0", [], f"0 episodes of {MULTI[1]}"),
        (DATASET, ["--trajectories", "5"], f"4 episodes of {MULTI[0]}, the run needs 5"),
    ]:
        out = tmp_path / "runs" / demos.replace("/", "_")
        r = _train(out, "--demos", demos, *extra)
        assert r.exit_code == 2 and "--demos" in r.output, (demos, r.output)
        assert message in _plain(r.output), (demos, r.output)
        assert not out.exists(), demos  # nothing written
        with pytest.raises(DemosError):
            build_dataset(DataConfig(**{**SMOKE.__dict__, "trajectories": 5}), load_demos(demos))

"""The trainer: batched seeds = sequential seeds, resume = uninterrupted, freezing, config checks."""

import hashlib
import json
from pathlib import Path

import pytest
import torch

import lcil.train.rundir as rundir_module
from lcil.models import build_model
from lcil.presets import Preset
from lcil.train import (
    ConfigError,
    Freezer,
    RunConfigMismatchError,
    RunDir,
    TrainConfig,
    load_checkpoint,
    make_config,
    model_spec,
    read_metrics,
    train,
)
from lcil.train.config import epoch_lr
from lcil.train.data import sentence_table, synthetic_dataset
from lcil.train.integrity import RESUMABLE_FIELDS

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def data():
    return synthetic_dataset(n_behaviors=3, trajectories=5, samples_per_trajectory=16)


def _cfg(algo, **kw):
    base = {
        "algo": algo,
        "seeds": 3,
        "epochs": 2,
        "lr": 1e-3,
        "batch_size": 32,
        "trajectories": 5,
        "train_fraction": 0.8,
        "device": "cpu",
        "freeze_after_epochs": 1,
        "freeze_patience": 1,
    }
    base.update(kw)
    return TrainConfig(**base)


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


@pytest.mark.parametrize("algo", ["cil", "lcil"])
def test_batched_seeds_equal_sequential_seeds(tmp_path, data, algo):
    together = train(_cfg(algo), tmp_path / "all", data=data, progress=False)
    rows_all = _strip(read_metrics(together))
    params_all = load_checkpoint(together / "checkpoint.pt")["model"]
    for s in range(3):
        alone = train(_cfg(algo, seeds=1, first_seed=s), tmp_path / f"s{s}", data=data, progress=False)
        rows = _strip(read_metrics(alone))
        mine = [r for r in rows_all if r["seed"] == s]
        assert [r["epoch"] for r in rows] == [r["epoch"] for r in mine] == [1, 2]
        for a, b in zip(rows, mine):
            assert a.keys() == b.keys()
            for k in a:
                assert a[k] == pytest.approx(b[k], abs=1e-5), k
        for k, v in load_checkpoint(alone / "checkpoint.pt")["model"].items():
            if k.startswith("state_"):
                continue
            assert torch.allclose(v[0], params_all[k][s], atol=1e-5), k


def test_resume_equals_uninterrupted(tmp_path, data, monkeypatch):
    cfg = _cfg("lcil-f", epochs=3, seeds=2)
    straight = read_metrics(train(cfg, tmp_path / "straight", data=data, progress=False))

    # Extend: 2 epochs, then the same folder asked for 3.
    train(_cfg("lcil-f", epochs=2, seeds=2), tmp_path / "extended", data=data, progress=False)
    extended = read_metrics(train(cfg, tmp_path / "extended", progress=False))

    # Kill: the process dies in epoch 3's write, after the metrics reached their place and before
    # the checkpoint did (so the metrics hold an epoch the checkpoint does not).
    class Killed(Exception):
        pass

    real_commit = rundir_module.commit
    checkpoints = []

    def commit_or_die(tmp, path):
        if Path(path).name == "checkpoint.pt":
            checkpoints.append(path)
            if len(checkpoints) == 3:
                raise Killed
        real_commit(tmp, path)

    monkeypatch.setattr(rundir_module, "commit", commit_or_die)
    with pytest.raises(Killed):
        train(cfg, tmp_path / "killed", data=data, progress=False)
    monkeypatch.setattr(rundir_module, "commit", real_commit)
    assert max(r["epoch"] for r in RunDir(tmp_path / "killed").read_metrics()) == 3
    assert load_checkpoint(tmp_path / "killed" / "checkpoint.pt")["epoch"] == 2
    killed = read_metrics(train(cfg, tmp_path / "killed", progress=False))

    assert _strip(straight) == _strip(extended) == _strip(killed)  # bit-identical, not approximate
    assert len(straight) == 6 and (tmp_path / "killed" / "done").exists()
    a = load_checkpoint(tmp_path / "straight" / "checkpoint.pt")["model"]
    b = load_checkpoint(tmp_path / "killed" / "checkpoint.pt")["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_folder_of_another_config_is_refused(tmp_path, data):
    train(_cfg("cil", epochs=1), tmp_path, data=data, progress=False)
    with pytest.raises(RunConfigMismatchError, match="lr"):
        train(_cfg("cil", epochs=1, lr=1e-2), tmp_path, data=data, progress=False)


def test_freezing_keeps_encoder_weights_while_the_rest_trains(data):
    ds, words, vectors = data
    table = sentence_table(ds.tokens, words, vectors)
    cfg = _cfg("lcil-f", seeds=2)
    model = build_model(model_spec(cfg, ds, table)).initialize([0, 1], "default")
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    fr = Freezer(cfg, model, torch.device("cpu"))
    split = ds.splits["train"]
    idx = torch.arange(32).expand(2, 32)

    def steps(n):
        for _ in range(n):
            loss, _ = model.batch_loss(
                split.states[idx],
                split.actions[idx],
                split.sentence[idx],
                table,
                torch.zeros(2, table.max_len, dtype=torch.bool),
            )
            opt.zero_grad()
            loss.sum().backward()
            fr.step(opt)

    steps(3)  # build up Adam momentum on the encoder first
    enc0 = [p.detach().clone() for p in model.encoder.parameters()]
    rest0 = [p.detach().clone() for p in model.mlp.parameters()] + [
        p.detach().clone() for p in model.decoder.parameters()
    ]
    # Seed 0's sentence loss "rises" once (patience 1): only seed 0 freezes.
    fr.last = torch.tensor([0.0, 10.0], dtype=torch.float64)
    fr.end_of_epoch(1, {"test_sentence_loss": [1.0, 1.0]})
    assert fr.frozen.tolist() == [True, False] and fr.frozen_epoch.tolist() == [1, -1]
    steps(5)
    for p, p0 in zip(model.encoder.parameters(), enc0):
        assert torch.equal(p[0], p0[0])  # frozen seed: not one bit moved
        assert not torch.equal(p[1], p0[1])  # other seed still trains its encoder
    rest = list(model.mlp.parameters()) + list(model.decoder.parameters())
    assert all(not torch.equal(p[0], p0[0]) for p, p0 in zip(rest, rest0))


def test_elcil_f_freezes_after_its_epochs(tmp_path, data):
    run = train(_cfg("elcil-f", epochs=3, seeds=2), tmp_path, data=data, progress=False)
    rows = read_metrics(run)
    assert [r["frozen"] for r in rows] == [True] * 6 and {r["frozen_epoch"] for r in rows} == {1}


def test_metrics_have_every_column(tmp_path, data):
    seen = []

    def hook(ctx):  # e.g. a closed-loop evaluation: one value per seed
        seen.append((ctx.epoch, ctx.model.training, ctx.seeds))
        return {"closed_loop_success": [0.25 * (s + 1) for s in range(len(ctx.seeds))]}

    rows = read_metrics(train(_cfg("lcil", epochs=1, seeds=2), tmp_path, data=data, progress=False, eval_hooks=[hook]))
    assert seen == [(1, False, [0, 1])]
    assert [r["closed_loop_success"] for r in rows] == [0.25, 0.5]
    assert len(rows) == 2
    for key in (
        "train_loss",
        "train_action_loss",
        "train_sentence_loss",
        "test_mse",
        "new_word_mse",
        "test_sentence_loss",
        "test_bleu",
        "new_word_bleu",
        "train_bleu",
        "seconds",
    ):
        assert key in rows[0]
    assert 0 <= rows[0]["test_bleu"] <= 1


def test_presets_and_bad_settings():
    thesis = make_config("thesis", algo="bc", experiment="composite-ambiguous")
    assert (thesis.epochs, thesis.lr, thesis.batch_size, thesis.betas) == (200, 3e-5, 128, (0.9, 0.999))
    assert make_config("thesis", experiment="multi-confusion").epochs == 100
    assert make_config("smoke", epochs=5).epochs == 5
    # The one preset table (lcil.presets): its train overrides and its epochs per experiment.
    quick = make_config("quick", algo="lcil", experiment="multi-confusion")
    assert (quick.epochs, quick.trajectories, quick.step_stride, quick.lr, quick.lr_schedule) == (
        50,
        20,
        4,
        1e-3,
        "constant",
    )
    comp = make_config("quick", experiment="composite-ambiguous")
    assert (comp.epochs, comp.trajectories, comp.step_stride, comp.lr_schedule, comp.freeze_after_epochs) == (
        40,
        20,
        4,
        "constant",
        6,
    )
    drive = make_config("drive", algo="lcil", experiment="composite-confusion")  # quick's sizes, and the levers
    assert (drive.epochs, drive.trajectories, drive.observation, drive.dart_noise) == (30, 20, "ego", 0.3)
    assert make_config("smoke", experiment="composite-ambiguous").epochs == 3
    assert make_config("smoke", experiment="multi-confusion").epochs == 2
    with pytest.raises(ConfigError, match="valid: bc, cil"):
        make_config("smoke", algo="gail")
    with pytest.raises(ConfigError, match="valid: multi-confusion"):
        make_config("smoke", experiment="nope")
    with pytest.raises(ConfigError, match="valid presets: thesis, tuned, quick, drive, generalise, smoke") as bad:
        make_config("huge")
    assert bad.value.field == "preset"
    with pytest.raises(ConfigError, match="device") as bad:
        make_config("smoke", device="tpu")
    assert bad.value.field == "device"
    with pytest.raises(ConfigError, match="trajectories") as bad:
        make_config("smoke", trajectories=1)
    assert bad.value.field == "trajectories"
    with pytest.raises(ConfigError, match="train_fraction") as bad:
        make_config("smoke", trajectories=4, train_fraction=0.1)
    assert bad.value.field == "trajectories"  # the data-size message names trajectories first
    with pytest.raises(ConfigError, match="everyday_sentences: elcil reads words through the grammar's") as bad:
        make_config("smoke", algo="elcil", everyday_sentences=1)
    assert bad.value.field == "everyday_sentences" and "st-cil-adapter" in str(bad.value)
    with pytest.raises(ConfigError, match="everyday_sentences must be >= 0") as bad:
        make_config("smoke", algo="st-cil-adapter", everyday_sentences=-1)
    assert bad.value.field == "everyday_sentences"
    assert make_config("smoke", algo="st-cil-adapter", everyday_sentences=2).data_config().everyday_sentences == 2


def test_cosine_schedule_sets_each_epochs_rate(tmp_path, data):
    cfg = _cfg("cil", epochs=2, lr_schedule="cosine")
    assert [epoch_lr(cfg, e) for e in (1, 2)] == pytest.approx([1e-3, 0.5e-3])
    ckpt = load_checkpoint(train(cfg, tmp_path / "cos", data=data, progress=False) / "checkpoint.pt")
    assert [g["lr"] for g in ckpt["optimizer"]["param_groups"]] == pytest.approx([0.5e-3])
    const = load_checkpoint(
        train(_cfg("cil", epochs=2), tmp_path / "const", data=data, progress=False) / "checkpoint.pt"
    )
    assert [g["lr"] for g in const["optimizer"]["param_groups"]] == pytest.approx([1e-3])
    with pytest.raises(ConfigError, match="lr_schedule: unknown value 'linear'") as bad:
        _cfg("cil", lr_schedule="linear")
    assert bad.value.field == "lr_schedule"


def test_a_preset_can_set_one_experiments_training_only():
    p = Preset(
        "mine",
        1,
        1,
        {"multi-confusion": 3, "composite-ambiguous": 4},
        train={"trajectories": 8, "lr": 1e-3},
        train_by_experiment={"multi-confusion": {"trajectories": 12}},
    )
    multi, comp = (make_config(p, experiment=e) for e in ("multi-confusion", "composite-ambiguous"))
    assert (multi.trajectories, multi.lr, multi.epochs) == (12, 1e-3, 3)
    assert (comp.trajectories, comp.lr, comp.epochs) == (8, 1e-3, 4)
    assert make_config(p, experiment="multi-confusion", trajectories=16).trajectories == 16  # overrides win


def test_a_checkpoint_from_before_a_field_existed_still_resumes(tmp_path):
    cfg = _cfg("cil")
    old = {k: v for k, v in cfg.to_dict().items() if k != "lr_schedule"}  # as saved before the field
    blob = json.dumps(
        {k: v for k, v in old.items() if k not in RESUMABLE_FIELDS}, sort_keys=True, separators=(",", ":")
    )
    ckpt = {"config": old, "config_hash": hashlib.sha256(blob.encode()).hexdigest()}
    rd = RunDir(tmp_path)
    rd.check_checkpoint_config(ckpt, cfg)  # the field's default is what that run trained with
    with pytest.raises(RunConfigMismatchError, match="lr_schedule: checkpoint has 'constant', asked 'cosine'"):
        rd.check_checkpoint_config(ckpt, _cfg("cil", lr_schedule="cosine"))

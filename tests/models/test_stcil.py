"""ST-CIL: a frozen pretrained sentence encoder, cached per run; any word reaches it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sentence_transformers", reason="ST-CIL needs the optional extra `encoder`")

from lcil import Policy
from lcil.train import RunDir, make_config, train

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def st_run(tmp_path_factory):
    config = make_config("smoke", algo="st-cil", experiment="multi-confusion", seeds=2)
    return train(config, tmp_path_factory.mktemp("stcil") / "run", progress=False)


def _cos(a, b):
    return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))


def test_paraphrases_of_one_behaviour_embed_nearer_each_other(st_run):
    policy = Policy.load_all(st_run)
    u1, u2 = "turn around at krucza and come back", "make a u-turn at the krucza junction and drive back"
    other = "take the second exit at the roundabout"
    r = policy.embed([u1, u2, other])  # (S, 3, 32)
    assert r.shape == (2, 3, 32)
    for s in range(2):
        near = _cos(r[s, 0], r[s, 1])
        assert near > _cos(r[s, 0], r[s, 2]) and near > _cos(r[s, 1], r[s, 2])


def test_an_unknown_word_never_raises_and_embeddings_are_cached(st_run):
    policy = Policy.load(st_run, seed=1)
    assert policy.rewrite(["zigzag wildly past the flamingo"])[0].changes == ()
    a = policy.act(np.zeros((2, 4)) + [2300, 1950, -1.57, 0], ["zigzag wildly past the flamingo", "?? turn left !!"])
    assert a.shape == (2, 2) and np.all(np.isfinite(a))
    cached = RunDir(st_run).load_sentence_embeddings()
    ds = RunDir(st_run).load_dataset()
    assert set(ds.sentences) <= set(cached) and next(iter(cached.values())).shape == (384,)

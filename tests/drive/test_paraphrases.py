"""The shipped paraphrases lie outside the grammar; success on them is counted honestly."""

from __future__ import annotations

import pytest

from lcil import Policy
from lcil.evaluate.paraphrases import ParaphraseResult, load_paraphrases, paraphrase_success
from lcil.lang import collection_vocabulary, generates, tokenize
from lcil.report.paraphrases import paraphrase_table
from lcil.sim.mapfile import MapFileError
from lcil.train import make_config, train
from lcil.world.behaviors import collection_behaviors

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_every_multi_behaviour_has_paraphrases_outside_its_grammar():
    table = load_paraphrases()
    assert set(table) >= {b.id for b in collection_behaviors("multi")}
    vocab = set(collection_vocabulary("multi"))
    with_new_words = 0
    for bid, items in table.items():
        assert len(items) >= 5 and len(set(items)) == len(items)
        for s in items:
            assert not generates(bid, s), (bid, s)
            with_new_words += bool(set(tokenize(s)) - vocab)
    assert with_new_words >= 0.8 * sum(map(len, table.values()))


def test_a_bad_paraphrase_file_is_named(tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text('[[behavior]]\nid = "multi/nowhere"\nparaphrases = ["go"]\n')
    with pytest.raises(MapFileError, match="unknown behaviour 'multi/nowhere'"):
        load_paraphrases(bad)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    config = make_config("smoke", algo="elcil", experiment="multi-confusion", seeds=2)
    return train(config, tmp_path_factory.mktemp("para") / "elcil", progress=False)


def test_refused_paraphrases_fail_and_dropping_words_drives_them(smoke_run):
    table = {"multi/uturn_at_krucza": ["please do a u-turn", "do a u-turn"]}
    refusing = Policy.load_all(smoke_run, unknown="refuse")
    refuse = paraphrase_success(refusing, episodes=2, paraphrases=table, max_steps=20)
    assert refuse.total[1] == 8 and refuse.total[0] <= 4  # the refused one fails its 4 episodes
    assert refuse.refused == {"multi/uturn_at_krucza": 1}
    assert refuse.following.n == 8 and refuse.following.k <= 4  # nor does it follow anything
    drop = paraphrase_success(Policy.load_all(smoke_run, unknown="drop"), episodes=2, paraphrases=table, max_steps=20)
    assert drop.refused == {"multi/uturn_at_krucza": 0} and drop.total[1] == 8
    assert 0 <= drop.interval.low <= drop.interval.high <= 1
    md = paraphrase_table({"EL-CIL": {"refuse": refuse, "drop": drop}})
    assert md.splitlines()[0] == "| learner | refuse | drop |" and "1 refused" in md


def test_following_is_counted_per_seed_over_every_episode_refused_ones_included():
    r = ParaphraseResult("drop", seeds=[0, 1])
    r.episodes_per_seed = {"a": 4, "b": 6}  # 10 episodes per seed
    r.per_seed = {"a": [1, 2], "b": [0, 3]}
    r.per_seed_following = {"a": [2, 4], "b": [1, 5]}
    assert list(r.following.per_seed) == [0.3, 0.9] and (r.following.k, r.following.n) == (12, 20)
    assert list(r.rate.per_seed) == [0.1, 0.5]

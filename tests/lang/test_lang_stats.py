"""Language statistics and the `lcil lang-stats` command."""

import json

from typer.testing import CliRunner

from lcil import lang
from lcil.cli import app
from lcil.lang.stats import language_statistics


def test_statistics_agree_with_the_api():
    s = language_statistics()
    for coll in ("multi", "composite"):
        c = s["collections"][coll]
        assert c["sentences"] == lang.count_sentences(coll)
        assert c["held_out"] == lang.held_out_words(coll)
        assert c["vocabulary"] == len(lang.collection_vocabulary(coll))
        for b, v in c["behaviors"].items():
            assert v["sentences"] == len(lang.all_sentences(b))
            assert v["without_held_out"] + v["with_held_out"] == v["sentences"]
            assert sum(v["length"]["histogram"].values()) == v["sentences"]
    assert s["vocabulary"]["main"] == len(lang.collection_vocabulary())
    cats = s["vocabulary"]["categories"]
    for coll in ("multi", "composite"):
        by_cat = lang.vocabulary_by_category(coll)
        assert {c: v[coll] for c, v in cats.items() if c in by_cat} == {c: len(ws) for c, ws in by_cat.items()}
    six = ("object", "adjective", "proper", "navigation", "place", "preposition")
    assert (
        s["vocabulary"]["in_thesis_categories"]
        == sum(cats[c]["ours"] for c in six)
        == sum(len(lang.vocabulary_by_category()[c]) for c in six)
    )
    assert {c: cats[c]["thesis"] for c in six} == {
        "object": 20,
        "adjective": 22,
        "proper": 5,
        "navigation": 12,
        "place": 18,
        "preposition": 12,
    }
    assert s["length"]["min"] <= s["length"]["mean"] <= s["length"]["max"]
    bleu = s["bleu_ambiguous_vs"]
    # the thesis's finding: ambiguous sentences read like the u-shape behaviour's
    for kind in ("paired", "multi_reference"):
        assert bleu["composite/u_shape"][kind] > bleu["composite/second_right"][kind]


def test_cli_prints_tables_and_json():
    runner = CliRunner()
    text = runner.invoke(app, ["lang-stats"])
    assert text.exit_code == 0, text.output
    assert "composite sentences" in text.output and "thesis" in text.output
    js = runner.invoke(app, ["lang-stats", "--json"])
    assert js.exit_code == 0
    assert json.loads(js.output)["collections"]["multi"]["sentences"] == lang.count_sentences("multi")

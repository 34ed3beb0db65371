"""The shipped grammar: Table 7.2, exact counts, vocabulary; and the file parser's errors."""

from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pytest

from lcil import lang
from lcil.lang.grammar import GrammarError, MissingGrammarError, load_grammar, parse_grammar

# Thesis Table 7.2, verbatim (training samples, then testing samples), with the behaviour
# each one describes. The two sentences that name neither Krucza nor Swietokrzyska (go
# straight, turn left onto Marszalkowska, drive to the roundabout) are the ambiguous
# behaviour's (printed in italics in the thesis); see the notes in warsaw.bnf.
TABLE_7_2 = [
    (
        "multi/straight_to_roundabout",
        "Go straight past the junction with Krucza street until you reach the traffic circle",
    ),
    (
        "composite/second_right",
        "Go straight ahead past the crossing with Krucza street until you reach the crossroads "
        "with Marszalkowska street, and make a right turn",
    ),
    ("multi/uturn_at_krucza", "Pull a one eighty when you reach the junction with Krucza street and go straight"),
    ("multi/roundabout_first_exit", "Turn right on the roundabout and drive forwards"),
    ("multi/roundabout_first_exit", "When you reach the roundabout leave it through the first exit and go forwards"),
    ("multi/roundabout_second_exit", "Leave the roundabout through the second exit"),
    (
        "composite/u_shape",
        "Go straight, turn left to Swietokrzyska street, go straight, make a left turn to "
        "Marszalkowska street, and go straight ahead till you arrive at the roundabout",
    ),
    (
        "ambiguous/second_left",
        "Head straight, do a left turn to Marszalkowska street, and drive straight until you approach the rotary",
    ),
    (
        "multi/straight_to_roundabout",
        "Go straight ahead through the intersection with Krucza street till you arrive at the rotary",
    ),
    (
        "multi/right_at_krucza",
        "Do a right turn to Krucza street and drive forwards until you get to an intersection "
        "with Swietokrzyska street",
    ),
    ("multi/left_at_krucza", "Once you reach the crossing with Krucza street, do a left turn and drive straight"),
    ("multi/uturn_at_krucza", "Do a u-ey as soon as you reach the crossing with Krucza street and go forwards"),
    ("multi/uturn_at_krucza", "Do a u-turn and go straight"),
    ("multi/roundabout_first_exit", "Once you arrive at the roundabout exit it at the first exit, and drive forwards"),
    ("multi/roundabout_first_exit", "Turn right at the rotonda and drive straight"),
    ("multi/roundabout_second_exit", "Head forwards and when you reach the rotonda take the second exit on it"),
    (
        "composite/u_shape",
        "Head straight, make a left turn to Swietokrzyska street, head forwards, complete a left "
        "turn to Marszalkowska street, and go straight ahead until you arrive at the rotary",
    ),
    (
        "ambiguous/second_left",
        "Go forwards, go left to Marszalkowska street, and drive forwards until you get to the roundabout",
    ),
]
TRAINING_SAMPLES = TABLE_7_2[:8]

BEHAVIORS = [
    "multi/straight_to_roundabout",
    "multi/right_at_krucza",
    "multi/left_at_krucza",
    "multi/uturn_at_krucza",
    "multi/roundabout_first_exit",
    "multi/roundabout_second_exit",
    "composite/u_shape",
    "composite/second_right",
    "ambiguous/second_left",
    "recombination/left_then_straight",
    "recombination/straight_then_straight",
    "recombination/straight_then_right",
    "recombined/left_then_right",
    "transfer/right_at_marszalkowska",
    "transfer/straight_at_marszalkowska",
    "transfer/straight_at_alley",
    "transferred/right_at_alley",
]


@pytest.fixture(scope="session")
def grammar():
    return load_grammar()


def _collection(g, behavior):
    return g.behavior(behavior).collection


@pytest.mark.parametrize("behavior,sentence", TABLE_7_2)
def test_table_7_2_sentence_is_generated_by_its_behaviour_only(grammar, behavior, sentence):
    tokens = lang.tokenize(sentence)
    assert grammar.generates(behavior, tokens)
    assert [b for b in BEHAVIORS if grammar.generates(b, tokens)] == [behavior]
    held = lang.held_out_words(_collection(grammar, behavior))
    # the sentence is in the new-word pool iff it has a held-out word, else the seen pool
    keys = grammar.language(behavior).keys
    row = np.full(keys.shape[1], 0x7FFF, dtype=np.uint16)
    row[: len(tokens)] = grammar.encode_words(tokens)
    (i,) = np.flatnonzero((keys == row).all(axis=1))
    from lcil.lang.splits import _pools

    seen, new = _pools(grammar.digest, None, behavior, tuple(held))
    assert (i in new) == bool(set(held) & set(tokens))
    assert (i in seen) != (i in new)


def test_table_7_2_training_samples_have_no_held_out_word(grammar):
    for behavior, sentence in TRAINING_SAMPLES:
        held = set(lang.held_out_words(_collection(grammar, behavior)))
        assert not held & set(lang.tokenize(sentence)), sentence


def test_every_behaviour_has_a_grammar_and_collections_match(grammar):
    assert list(grammar.behaviors) == BEHAVIORS
    assert grammar.collection_behaviors("multi") == BEHAVIORS[:6]
    assert grammar.collection_behaviors("composite") == BEHAVIORS[6:9]
    assert grammar.collection_behaviors("recombination") == BEHAVIORS[9:13]
    assert grammar.collection_behaviors("transfer") == BEHAVIORS[13:]


def test_grammar_ids_match_the_behaviour_file(grammar):
    from lcil.world.behaviors import BEHAVIORS  # the package's own module: a failure to import is a failure

    assert set(grammar.behaviors) == set(BEHAVIORS)
    # the thesis's nine (6 multi, 2 composite, the ambiguous one) are among them
    assert {b.split("/", 1)[0] for b in BEHAVIORS} >= {"multi", "composite", "ambiguous"}
    assert (
        sum(b.startswith("multi/") for b in BEHAVIORS) == 6 and sum(b.startswith("composite/") for b in BEHAVIORS) == 2
    )


def test_counts_exceed_the_thesis_and_are_exact(grammar):
    assert lang.count_sentences("multi") > 32_000
    assert lang.count_sentences("composite") > 600_000
    for b in BEHAVIORS:
        L = grammar.language(b)
        # rows are distinct word sequences (count = distinct strings, not derivations)
        void = np.ascontiguousarray(L.keys).view(np.dtype((np.void, 2 * L.keys.shape[1])))
        assert len(np.unique(void)) == len(L) <= L.derivations


def test_behaviours_share_no_sentence(grammar):
    # ... unless they share a start symbol: the transfer split's right turns (and its two
    # straight behaviours) are one manoeuvre at two junctions, said alike
    by_start = {}
    for b in BEHAVIORS:
        by_start.setdefault(grammar.behavior(b).start, []).append(b)
    assert [v for v in by_start.values() if len(v) > 1] == [
        ["transfer/right_at_marszalkowska", "transferred/right_at_alley"],
        ["transfer/straight_at_marszalkowska", "transfer/straight_at_alley"],
    ]
    distinct = [v[0] for v in by_start.values()]
    width = max(grammar.language(b).keys.shape[1] for b in distinct)
    rows = []
    for b in distinct:
        k = grammar.language(b).keys
        pad = np.full((len(k), width), 0x7FFF, dtype=np.uint16)
        pad[:, : k.shape[1]] = k
        rows.append(pad)
    allrows = np.concatenate(rows)
    void = allrows.view(np.dtype((np.void, 2 * width))).ravel()
    assert len(np.unique(void)) == len(allrows)


def test_small_language_matches_brute_force_enumeration():
    # a grammar whose two derivations of one string, and comma-only differences, must
    # count once
    text = """
    %category w a b c
    %behavior multi/x multi <S>
    <S> ::= <A> <B> | 'a' 'b' 'c' | 'a' ',' 'b' 'c'
    <A> ::= 'a' | 'a b' | ε
    <B> ::= 'b c' | 'c' | 'b'
    """
    g = parse_grammar(textwrap.dedent(text))
    strings = set()
    for a, b in itertools.product(["a", "a b", ""], ["b c", "c", "b"]):
        strings.add(tuple(f"{a} {b}".split()))
    strings.add(("a", "b", "c"))
    L = g.language("multi/x")
    assert {tuple(g.key_words(r)) for r in L.keys} == strings
    assert len(L) == len(strings) < L.derivations


def test_comma_is_shown_but_not_a_token():
    g = parse_grammar(
        textwrap.dedent("""
    %category w go left now
    %behavior multi/x multi <S>
    <S> ::= <A> ',' 'now'
    <A> ::= 'go' | 'go left'
    """)
    )
    L = g.language("multi/x")
    shown = sorted(g.render(r) for r in L.display)
    assert shown == ["Go left, now", "Go, now"]
    assert sorted(" ".join(g.key_words(r)) for r in L.keys) == ["go left now", "go now"]


def test_vocabulary_near_the_thesis(grammar):
    cats = lang.vocabulary_by_category()
    main = lang.collection_vocabulary()
    assert len(main) == sum(len(v) for v in cats.values()) == len(set(main))
    multi, comp = lang.collection_vocabulary("multi"), lang.collection_vocabulary("composite")
    assert set(multi) | set(comp) == set(main)  # every declared word is used
    # thesis §7.2.2: main 89, composite + ambiguous 71
    assert 84 <= len(main) <= 95
    assert 66 <= len(comp) <= 77
    # thesis: multi 43, but Table 7.2's multi sentences alone use more words than that;
    # the multi sub-vocabulary holds them and not many more
    table_multi = {w for b, s in TABLE_7_2 if b.startswith("multi/") for w in lang.tokenize(s)}
    assert len(table_multi) > 43
    assert table_multi <= set(multi) and len(multi) <= len(table_multi) + 20
    # the thesis's six categories, near its sizes (object 20, adjective 22, proper 5,
    # navigation 12, place 18, preposition 12); see the grammar file's header for why
    # object is lower and navigation higher
    assert set(cats) >= {"object", "adjective", "proper", "navigation", "place", "preposition"}
    assert set(cats["proper"]) == {"krucza", "swietokrzyska", "marszalkowska", "alley", "independence"}
    assert 19 <= len(cats["adjective"]) <= 25
    assert 15 <= len(cats["place"]) <= 21
    assert 10 <= len(cats["preposition"]) <= 14
    assert 10 <= len(cats["object"]) <= 22
    assert 12 <= len(cats["navigation"]) <= 20
    # words outside the six stay few, and the six hold nearly the thesis's 89
    others = set(cats) - {"object", "adjective", "proper", "navigation", "place", "preposition"}
    assert sum(len(cats[c]) for c in others) <= 6
    assert 80 <= len(main) - sum(len(cats[c]) for c in others) <= 95
    # the synonyms are all there
    for w in [
        "roundabout",
        "rotary",
        "rotonda",
        "traffic",
        "circle",
        "island",
        "intersection",
        "crossing",
        "junction",
        "interchange",
        "crossroads",
        "straight",
        "forwards",
        "ahead",
        "u-turn",
        "u-ey",
        "one",
        "eighty",
        "pull",
    ]:
        assert w in main
    # streets and where roads meet are places; roundabouts are things you go round
    assert {"street", "intersection", "crossing", "junction", "corner"} <= set(cats["place"])
    assert {"roundabout", "rotary", "island", "u-turn"} <= set(cats["object"])


def test_held_out_words_are_object_words_or_adjectives_with_a_seen_synonym(grammar):
    # a held-out word can be learnt from its context only if some seen word (or leaving
    # the word out) says the same there: swap it in a new-word sentence and the
    # behaviour's grammar still generates the result
    for coll in ("multi", "composite"):
        held = lang.held_out_words(coll)
        assert len(held) == 5
        assert {grammar.category_of[w] for w in held} <= {"object", "adjective"}
        for w in held:
            swaps = [[v] for v in grammar.categories[grammar.category_of[w]] if v not in held] + [[]]
            found = False
            for b in grammar.collection_behaviors(coll):
                for key in grammar.language(b).keys[::997]:
                    words = grammar.key_words(key)
                    if w not in words or len(set(words) & set(held)) > 1:
                        continue
                    i = words.index(w)
                    found = any(grammar.generates(b, words[:i] + v + words[i + 1 :]) for v in swaps)
                    break
                if found:
                    break
            assert found, (coll, w)


def test_sentences_are_at_most_31_words(grammar):
    # thesis §7.2.2: "The length of the sentences varied between 11 and 31" (its own
    # Table 7.2 has shorter ones, so only the maximum is kept)
    for b in BEHAVIORS:
        assert int(grammar.language(b).lengths.max()) <= 31, b


def test_composite_count_stays_in_check():
    # enough sentences (thesis: over 600 000) but not an explosion: enumeration is exact
    assert 600_000 < lang.count_sentences("composite") < 2_000_000
    assert 32_000 < lang.count_sentences("multi") < 100_000


# Phrasings beyond Table 7.2, each true of its route on the map and of no other
INSTRUCTOR_PHRASINGS = [
    (
        "composite/u_shape",
        "Head north on Krucza street, turn left onto Swietokrzyska street, then turn left onto "
        "Marszalkowska street, and drive south to the roundabout",
    ),
    (
        "composite/u_shape",
        "Turn left at the third intersection, then make a left turn again at the next corner, "
        "and continue down the avenue to the big traffic circle",
    ),
    ("composite/u_shape", "Take the second left, then the first left, and go all the way to the roundabout"),
    (
        "composite/second_right",
        "Drive west on Swietokrzyska street, go straight past Krucza street, and turn right "
        "onto Marszalkowska street, then head north",
    ),
    ("composite/second_right", "Take the second right onto Marszalkowska street"),
    ("composite/second_right", "Turn right at the end of the second block onto Marszalkowska street and drive north"),
    (
        "ambiguous/second_left",
        "Go straight, then take a left onto Marszalkowska street, and head down the road to the rotary",
    ),
    ("ambiguous/second_left", "Turn left at the second corner, and drive south to the rotary"),
    ("ambiguous/second_left", "Take the second turning on the left, and go south to the big rotary"),
]
# ... and the same phrasings made false for every route (wrong compass point, count or side)
FALSE_PHRASINGS = [
    "Head south on Krucza street, turn left onto Swietokrzyska street, then turn left onto "
    "Marszalkowska street, and drive south to the roundabout",
    "Turn left at the second intersection, then make a left turn again at the next corner, "
    "and continue down the avenue to the big traffic circle",
    "Take the first left, then the first left, and go all the way to the roundabout",
    "Take the second left onto Marszalkowska street",
    "Turn left at the second corner, and drive north to the rotary",
    "Turn left at the second corner, and drive south to the following roundabout",
]


@pytest.mark.parametrize("behavior,sentence", INSTRUCTOR_PHRASINGS)
def test_instructor_phrasings_are_generated_by_their_behaviour_only(grammar, behavior, sentence):
    tokens = lang.tokenize(sentence)
    assert [b for b in BEHAVIORS if grammar.generates(b, tokens)] == [behavior]


@pytest.mark.parametrize("sentence", FALSE_PHRASINGS)
def test_false_phrasings_are_generated_by_no_behaviour(grammar, sentence):
    tokens = lang.tokenize(sentence)
    assert not [b for b in BEHAVIORS if grammar.generates(b, tokens)]


def test_synonym_phrases_are_generated(grammar):
    assert grammar.generates("multi/uturn_at_krucza", lang.tokenize("make a u-turn"))
    assert grammar.generates("multi/uturn_at_krucza", lang.tokenize("pull a one eighty"))
    assert grammar.generates("multi/uturn_at_krucza", lang.tokenize("do a u-ey and go straight"))
    for until in ["until you reach", "till you arrive at", "until you approach"]:
        for once in ["as soon as you", "once you", "when you"]:
            s = f"{once} reach the junction with Krucza street, turn left and go straight"
            assert grammar.generates("multi/left_at_krucza", lang.tokenize(s))
        s = f"go straight along the Alley of the Independence {until} the rotonda"
        assert grammar.generates("multi/straight_to_roundabout", lang.tokenize(s))


@pytest.mark.parametrize(
    "text,message",
    [
        ("<S> ::= 'a'\n%behavior multi/x multi <S>", "in no %category"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= <T>", "<T> is used but never defined"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= 'a' <S>", "recursive"),
        ("%category w a b\n%behavior multi/x multi <S>\n<S> ::= 'a'", "no rule uses it"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= 'a'\n<S> ::= 'a'", "defined twice"),
        ("%category w a\n%behavior multi/x other <S>\n<S> ::= 'a'", "collection 'other'"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= 'a' |", "empty alternative"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= a", "single quotes"),
        ("%category w a\n%behavior multi/x multi <S>\n<S> ::= 'a'\n<U> ::= 'a'", "not reachable"),
        ("%category w a\n%held_out multi b\n%behavior multi/x multi <S>\n<S> ::= 'a'", "not in the multi vocabulary"),
        ("%category w a\n%oops\n%behavior multi/x multi <S>\n<S> ::= 'a'", "unknown directive"),
    ],
)
def test_malformed_grammar_names_file_line_and_problem(text, message):
    with pytest.raises(GrammarError, match=message) as e:
        parse_grammar(text, path="mine.bnf")
    assert "mine.bnf" in str(e.value)


def test_unknown_behaviour_lists_known_ones(grammar):
    with pytest.raises(MissingGrammarError) as e:
        lang.sentences("multi/fly", "train")
    assert "multi/fly" in str(e.value) and "multi/uturn_at_krucza" in str(e.value)
    assert isinstance(e.value, KeyError)
    with pytest.raises(lang.UnknownCollectionError, match="composite"):
        lang.held_out_words("multy")


def test_user_grammar_file_is_used(tmp_path):
    path = tmp_path / "tiny.bnf"
    path.write_text(
        "%category w go left right now\n%held_out multi now\n"
        "%behavior multi/x multi <S>\n<S> ::= 'go' <D> <T>\n"
        "<D> ::= 'left' | 'right'\n<T> ::= ε | 'now'\n"
    )
    cfg = lang.LanguageConfig(grammar=str(path), n_train=1, n_test=1, n_new_word=2)
    assert lang.count_sentences("multi", cfg) == 4
    assert sorted(lang.sentences("multi/x", "new_word", config=cfg)) == ["Go left now", "Go right now"]
    assert lang.held_out_words("multi", cfg) == ["now"]

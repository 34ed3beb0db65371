"""# Language statistics (thesis §7.2.2 and §9.2), side by side with the thesis

`language_statistics()` returns a JSON-able dict; `format_statistics()` prints it as the
tables `lcil lang-stats` shows.

- **Sentences**: exact distinct-sentence counts per behaviour and collection (with the
  number of derivations, equal when the grammar is unambiguous), and how many contain no
  held-out word (the pool of train and test sentences) or at least one (new-word pool).
- **Length** in words (tokens), over all distinct sentences: min, mean, max, histogram.
- **Vocabulary**: main vocabulary and per-collection sub-vocabularies, per category
  (the grammar file's `%category` lines; its header says which word goes where). The
  thesis gives sizes for six categories only; a grammar's other categories (ours:
  `function`) are shown with no thesis figure, and `in_thesis_categories` counts the
  main-vocabulary words of the six alone.
- **BLEU** of the ambiguous behaviour's sentences against each composite behaviour's
  (§9.2: 0.28 against the u-shape behaviour, 0.04 against the other). The thesis does not
  say how it paired them, so two readings are given, both `corpus_bleu` (4-grams, brevity
  penalty, no smoothing), with the 100 ambiguous sentences (its train + test splits) as
  hypotheses:
  - `paired`: hypothesis *i* against the *i*-th of the behaviour's 100 train + test
    sentences, one reference each;
  - `multi_reference`: every hypothesis against all 80 of the behaviour's train
    sentences (a much easier test: each n-gram only has to occur in one of 80).
"""

from __future__ import annotations

import json
from typing import TypedDict

import numpy as np

from lcil.lang.grammar import load_grammar
from lcil.lang.splits import LanguageConfig, _pools, held_out_words, sentences
from lcil.lang.tokenizer import tokenize
from lcil.metrics.bleu import corpus_bleu


class ThesisFigures(TypedDict):
    """The thesis's language figures (§7.2.2, §9.2), as it states them."""

    sentences: dict[str, str]
    vocabulary: dict[str, int]
    categories: dict[str, int]
    length: str
    bleu: dict[str, float]


class LengthStats(TypedDict):
    """Sentence lengths in words: min, mean, max and {length: sentences}."""

    min: int
    mean: float
    max: int
    histogram: dict[int, int]


class AllLengthStats(LengthStats):
    """`LengthStats` over every collection, with the thesis's range beside."""

    thesis: str


class BehaviorStats(TypedDict):
    """One behaviour's sentences: distinct, derivations, without / with a held-out word, lengths."""

    sentences: int
    derivations: int
    without_held_out: int
    with_held_out: int
    length: LengthStats


class CollectionStats(TypedDict):
    """One collection's sentences, lengths, vocabulary and held-out words, with the thesis's figures."""

    sentences: int
    thesis_sentences: str | None
    behaviors: dict[str, BehaviorStats]
    length: LengthStats
    vocabulary: int
    thesis_vocabulary: int | None
    categories: dict[str, int]
    held_out: list[str]


class BleuStats(TypedDict):
    """Corpus BLEU of the ambiguous sentences against one behaviour's, in both readings."""

    paired: float
    multi_reference: float
    thesis: float | None


class VocabularyStats(TypedDict):
    """Main-vocabulary sizes; `categories` maps a category to {"ours", "thesis", collection: words}."""

    main: int
    thesis_main: int
    in_thesis_categories: int
    categories: dict[str, dict[str, int | None]]


class LanguageStatistics(TypedDict):
    """What `language_statistics` returns (JSON-able)."""

    grammar: str
    collections: dict[str, CollectionStats]
    vocabulary: VocabularyStats
    length: AllLengthStats
    bleu_ambiguous_vs: dict[str, BleuStats]
    seed: int


THESIS: ThesisFigures = {
    "sentences": {"multi": "> 32 000", "composite": "> 600 000"},
    "vocabulary": {"main": 89, "multi": 43, "composite": 71},
    "categories": {"object": 20, "adjective": 22, "proper": 5, "navigation": 12, "place": 18, "preposition": 12},
    "length": "11 to 31",
    "bleu": {"composite/u_shape": 0.28, "composite/second_right": 0.04},
}
AMBIGUOUS = "ambiguous/second_left"


def _length_stats(lengths: np.ndarray) -> LengthStats:
    hist = np.bincount(lengths)
    return {
        "min": int(lengths.min()),
        "mean": round(float(lengths.mean()), 2),
        "max": int(lengths.max()),
        "histogram": {int(k): int(v) for k, v in enumerate(hist) if v},
    }


def ambiguity_bleu(seed: int = 0, config: LanguageConfig | None = None) -> dict[str, BleuStats]:
    """Corpus BLEU of the ambiguous sentences against each composite behaviour's."""
    cfg = config or LanguageConfig()
    g = load_grammar(cfg.grammar)
    if AMBIGUOUS not in g.behaviors:
        return {}
    hyps = [
        tokenize(s)
        for s in sentences(AMBIGUOUS, "train", seed, config=cfg) + sentences(AMBIGUOUS, "test", seed, config=cfg)
    ]
    out: dict[str, BleuStats] = {}
    for b in g.collection_behaviors(g.behavior(AMBIGUOUS).collection):
        if b == AMBIGUOUS:
            continue
        train = [tokenize(s) for s in sentences(b, "train", seed, config=cfg)]
        test = [tokenize(s) for s in sentences(b, "test", seed, config=cfg)]
        paired_refs = [[r] for r in (train + test)[: len(hyps)]]
        out[b] = {
            "paired": round(corpus_bleu(hyps[: len(paired_refs)], paired_refs), 3),
            "multi_reference": round(corpus_bleu(hyps, [train] * len(hyps)), 3),
            "thesis": THESIS["bleu"].get(b),
        }
    return out


def language_statistics(seed: int = 0, config: LanguageConfig | None = None) -> LanguageStatistics:
    """Every language statistic of the thesis's §7.2.2 and §9.2, with the thesis's numbers beside ours."""
    cfg = config or LanguageConfig()
    g = load_grammar(cfg.grammar)
    collections: dict[str, CollectionStats] = {}
    all_lengths: list[np.ndarray] = []
    for coll in g.collections:
        held = held_out_words(coll, cfg)
        per_b: dict[str, BehaviorStats] = {}
        behavior_lengths: list[np.ndarray] = []
        for b in g.collection_behaviors(coll):
            lang = g.language(b)
            seen, new = _pools(g.digest, cfg.grammar, b, tuple(held))
            per_b[b] = {
                "sentences": len(lang),
                "derivations": lang.derivations,
                "without_held_out": len(seen),
                "with_held_out": len(new),
                "length": _length_stats(lang.lengths),
            }
            behavior_lengths.append(lang.lengths)
        lengths = np.concatenate(behavior_lengths)
        all_lengths.append(lengths)
        vocab = g.vocabulary(g.collection_behaviors(coll))
        collections[coll] = {
            "sentences": int(sum(v["sentences"] for v in per_b.values())),
            "thesis_sentences": THESIS["sentences"].get(coll),
            "behaviors": per_b,
            "length": _length_stats(lengths),
            "vocabulary": len(vocab),
            "thesis_vocabulary": THESIS["vocabulary"].get(coll),
            "categories": {c: sum(w in set(vocab) for w in ws) for c, ws in g.categories.items()},
            "held_out": held,
        }
    ours = {c: len(ws) for c, ws in g.categories.items()}
    cats: dict[str, dict[str, int | None]] = {
        c: {"ours": n, "thesis": THESIS["categories"].get(c)} for c, n in ours.items()
    }
    for c, n in THESIS["categories"].items():
        cats.setdefault(c, {"ours": 0, "thesis": n})
    for row in cats.values():
        row.update(dict.fromkeys(collections, 0))
    for coll, v in collections.items():
        for c, n in v["categories"].items():
            cats[c][coll] = n
    return {
        "grammar": g.path,
        "collections": collections,
        "vocabulary": {
            "main": len(g.words),
            "thesis_main": THESIS["vocabulary"]["main"],
            "in_thesis_categories": sum(ours.get(c, 0) for c in THESIS["categories"]),
            "categories": cats,
        },
        "length": {**_length_stats(np.concatenate(all_lengths)), "thesis": THESIS["length"]},
        "bleu_ambiguous_vs": ambiguity_bleu(seed, cfg),
        "seed": seed,
    }


def format_statistics(stats: LanguageStatistics) -> str:
    """The statistics as plain-text tables (ours beside the thesis's)."""
    lines = [f"grammar: {stats['grammar']}", ""]
    lines.append(
        f"{'behaviour':32s} {'sentences':>10s} {'derivations':>11s} {'no held-out':>11s} {'held-out':>9s} {'words':>9s}"
    )
    for c in stats["collections"].values():
        for b, s in c["behaviors"].items():
            L = s["length"]
            lines.append(
                f"{b:32s} {s['sentences']:10,d} {s['derivations']:11,d} "
                f"{s['without_held_out']:11,d} {s['with_held_out']:9,d} "
                f"{L['min']:>3d}-{L['max']:<3d}  "
            )
    lines.append("")
    lines.append(f"{'':22s} {'ours':>12s}   thesis")
    for coll, c in stats["collections"].items():
        lines.append(f"{coll + ' sentences':22s} {c['sentences']:12,d}   {c['thesis_sentences']}")
    for coll, c in stats["collections"].items():
        L = c["length"]
        lines.append(
            f"{coll + ' length (words)':22s} {L['min']:>4d} / {L['mean']:5.1f} / {L['max']:<3d} (min / mean / max)"
        )
    L = stats["length"]
    lines.append(f"{'all lengths':22s} {L['min']:>4d} / {L['mean']:5.1f} / {L['max']:<3d}   {L['thesis']}")
    v = stats["vocabulary"]
    lines.append(f"{'main vocabulary':22s} {v['main']:12d}   {v['thesis_main']}")
    six = sum(THESIS["categories"].values())
    lines.append(f"{'  in the six':22s} {v['in_thesis_categories']:12d}   {six} (words in the thesis's six categories)")
    for coll, c in stats["collections"].items():
        lines.append(f"{coll + ' vocabulary':22s} {c['vocabulary']:12d}   {c['thesis_vocabulary']}")
    lines.append("")
    colls = list(stats["collections"])
    lines.append(f"{'words per category':22s} {'main':>6s} " + " ".join(f"{c:>9s}" for c in colls) + "   thesis (main)")
    for cat, n in v["categories"].items():
        thesis = "-" if n["thesis"] is None else n["thesis"]
        lines.append(
            f"{'  ' + cat:22s} {n['ours']:6d} " + " ".join(f"{n.get(c, 0):9d}" for c in colls) + f"   {thesis}"
        )
    lines.append("")
    for coll, c in stats["collections"].items():
        lines.append(f"held-out words ({coll}): {', '.join(c['held_out'])}")
    if stats["bleu_ambiguous_vs"]:
        lines.append("")
        lines.append(f"corpus BLEU, ambiguous vs   {'paired':>8s} {'80 refs':>8s}   thesis (seed {stats['seed']})")
        for b, bleu in stats["bleu_ambiguous_vs"].items():
            lines.append(f"  {b:26s} {bleu['paired']:8.3f} {bleu['multi_reference']:8.3f}   {bleu['thesis']}")
    return "\n".join(lines)


def lang_stats_report(as_json: bool = False, seed: int = 0, grammar: str | None = None) -> str:
    """What `lcil lang-stats` prints: the tables, or the dict as JSON."""
    stats = language_statistics(seed, LanguageConfig(grammar=grammar))
    return json.dumps(stats, indent=2) if as_json else format_statistics(stats)

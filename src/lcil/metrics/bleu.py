"""# BLEU

Two scores, both on token lists (use `lcil.lang.tokenize` for text):

## `sentence_bleu(reference, hypothesis)` — the thesis's eq. 8.1

L-CIL decodes a sentence of *n* words into exactly *n* words (§8.1.5), so the thesis
drops the brevity penalty and scores one pair as the geometric mean of the 1- to 4-gram
precisions:

    BLEU(s, s') = prod_{i=1..4} (M(i) / H(i)) ** (1/4)

with H(i) the number of i-grams of the sentence and M(i) the number of them matched in
the other, each i-gram matched at most as often as it occurs in the reference (clipped
counts, as in Papineni et al. 2002, which the thesis cites). Both lists must have the
same length (`ValueError` otherwise).

*Zero counts.* If some M(i) = 0 the product is 0: the score is 0.0, with no smoothing,
as eq. 8.1 is written. A sentence shorter than 4 words has no i-grams for i > n; those
orders are left out and the mean is taken over i = 1..n (exponent 1/n), so a perfect
2-word decoding scores 1.0, not an undefined 0/0.

## `corpus_bleu(hypotheses, references)` — standard multi-reference BLEU

Papineni et al. (2002): clipped i-gram counts (each against the maximum count over the
hypothesis's references) summed over the corpus, p_i = matched / total for i = 1..4,
geometric mean with equal weights, times the brevity penalty BP = exp(1 - r/c) when the
total hypothesis length c is below the effective reference length r (for each
hypothesis, the length of the reference closest to it, the shorter on ties), else 1.

*Smoothing.* `smoothing="none"` (default): any p_i = 0 gives 0.0. `smoothing="epsilon"`
adds `epsilon` (default 0.1) to the matched count of an order with no match (Chen &
Cherry 2014, "method 1"; NLTK's `SmoothingFunction().method1`). Corpus-level zero counts
only happen on tiny corpora, so the default is no smoothing.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

MAX_ORDER = 4


def _ngrams(tokens: Sequence[str], n: int) -> Counter[tuple[str, ...]]:
    return Counter(tuple(tokens[i : i + n]) for i in range(len(tokens) - n + 1))


def sentence_bleu(reference: Sequence[str], hypothesis: Sequence[str], max_order: int = MAX_ORDER) -> float:
    """Eq. 8.1: geometric mean of the clipped 1..4-gram precisions of two sentences of
    the same length (no brevity penalty; 0.0 when an order has no match)."""
    ref, hyp = list(reference), list(hypothesis)
    if len(ref) != len(hyp):
        raise ValueError(
            f"eq. 8.1 compares sentences of the same length; got {len(ref)} reference and "
            f"{len(hyp)} hypothesis tokens (use corpus_bleu for different lengths)"
        )
    if not hyp:
        raise ValueError("cannot score empty sentences")
    orders = min(max_order, len(hyp))
    log_sum = 0.0
    for n in range(1, orders + 1):
        h = _ngrams(hyp, n)
        r = _ngrams(ref, n)
        matched = sum(min(c, r[g]) for g, c in h.items())
        if matched == 0:
            return 0.0
        log_sum += math.log(matched / sum(h.values()))
    return math.exp(log_sum / orders)


def corpus_bleu(
    hypotheses: Sequence[Sequence[str]],
    references: Sequence[Sequence[Sequence[str]]],
    max_order: int = MAX_ORDER,
    smoothing: str = "none",
    epsilon: float = 0.1,
) -> float:
    """Corpus BLEU (Papineni 2002) of token-list hypotheses, each against its own list of
    token-list references; brevity penalty; `smoothing` "none" or "epsilon"."""
    if len(hypotheses) != len(references):
        raise ValueError(f"{len(hypotheses)} hypotheses but {len(references)} reference lists")
    if not hypotheses:
        raise ValueError("corpus_bleu needs at least one hypothesis")
    if smoothing not in ("none", "epsilon"):
        raise ValueError(f"smoothing must be 'none' or 'epsilon', got {smoothing!r}")
    matched = [0] * max_order
    total = [0] * max_order
    hyp_len = ref_len = 0
    max_counts: dict[int, list[Counter[tuple[str, ...]]]] = {}  # id(reference list) -> per order
    ref_lens: dict[int, list[int]] = {}
    for hyp, refs in zip(hypotheses, references):
        if len(refs) == 0:
            raise ValueError("every hypothesis needs at least one reference")
        key = id(refs)  # a reference list shared by many hypotheses is counted once
        if key not in max_counts:
            per_order = []
            for n in range(1, max_order + 1):
                m: Counter[tuple[str, ...]] = Counter()
                for r in refs:
                    m |= _ngrams(list(r), n)  # element-wise maximum
                per_order.append(m)
            max_counts[key] = per_order
            ref_lens[key] = [len(r) for r in refs]
        hyp = list(hyp)
        hyp_len += len(hyp)
        ref_len += min(ref_lens[key], key=lambda L: (abs(L - len(hyp)), L))
        for n in range(1, max_order + 1):
            h = _ngrams(hyp, n)
            m = max_counts[key][n - 1]
            matched[n - 1] += sum(min(c, m[g]) for g, c in h.items())
            total[n - 1] += sum(h.values())
    log_sum = 0.0
    for n in range(max_order):
        if total[n] == 0:
            return 0.0
        num: float = matched[n]
        if num == 0:
            if smoothing == "none":
                return 0.0
            num = epsilon
        log_sum += math.log(num / total[n])
    bp = 1.0 if hyp_len >= ref_len else math.exp(1.0 - ref_len / hyp_len)
    return bp * math.exp(log_sum / max_order)

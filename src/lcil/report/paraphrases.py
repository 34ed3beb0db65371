"""# The report's paraphrase section: closed-loop success on instructions in the user's own words

`paraphrase_table(results, reference)` renders `lcil.evaluate.paraphrases.ParaphraseResult`s
as learner × unknown-word policy cells `mean ± h (pooled lo–hi)` in % (mean over seeds ± the
95% Student-t half-width, then, labelled pooled, the 95% Wilson interval of every episode: the
closed-loop tables' cells, `lcil.evaluate.rates.Rate.cell`), with the refused paraphrases
counted; `reference` adds the same runs' success on the grammar's test and new-word
sentences. `paraphrase_section` is the Markdown `lcil reproduce` shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from lcil.evaluate.paraphrases import ParaphraseResult
from lcil.evaluate.rates import Rate, experiment_behaviors, rate
from lcil.evaluate.suite import RunEval

REFERENCE_COLUMNS = {"test": "test sentences", "new_word": "new-word sentences"}
"""Closed-loop kinds shown beside the paraphrases, and their headers."""

_NO_RATE = Rate(np.zeros(0), 0, 0)  # its cell is "–"


def paraphrase_table(
    results: Mapping[str, Mapping[str, ParaphraseResult]], reference: Mapping[str, Mapping[str, Rate]] | None = None
) -> str:
    """Markdown: one row per learner label; the `reference` columns (kind → rate), then one
    column per unknown-word policy: its cell, and how many paraphrases it refused."""
    policies = list(dict.fromkeys(p for row in results.values() for p in row))
    kinds = list(dict.fromkeys(k for row in (reference or {}).values() for k in row))
    heads = [REFERENCE_COLUMNS.get(k, k) for k in kinds] + policies
    lines = ["| learner | " + " | ".join(heads) + " |", "|---" * (len(heads) + 1) + "|"]
    for label, row in results.items():
        cells = [(reference or {}).get(label, {}).get(k, _NO_RATE).cell() for k in kinds]
        for p in policies:
            r = row.get(p)
            if r is None:
                cells.append("–")
                continue
            refused = sum(r.refused.values())
            cells.append(r.rate.cell() + (f"; {refused} refused" if refused else ""))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paraphrase_section(
    evals: Sequence[RunEval],
    results: Mapping[str, Mapping[str, ParaphraseResult]],
    episodes: int,
    paraphrases: Mapping[str, Sequence[str]],
    skipped: Sequence[str] = (),
) -> str:
    """The "Paraphrases" subsection of the closed-loop section ("" without results)."""
    if not results:
        return "\n".join(f"- {s}" for s in skipped)
    by_label = {ev.ref.label: ev for ev in evals if set(ev.behaviors) & set(paraphrases)}  # the Multi runs
    reference = {}
    for label in results:
        ev = by_label.get(label)
        if ev is not None:
            bids = [b for lab, bs in experiment_behaviors(ev) for b in bs if b in paraphrases]
            reference[label] = {k: rate(ev, bids, k) for k in REFERENCE_COLUMNS if k in ev.kinds}
    n_para = sum(len(v) for v in paraphrases.values())
    md = [
        "### Paraphrases: instructions in the user's own words",
        "",
        f"The {n_para} shipped paraphrases of the {len(paraphrases)} Multi behaviours (`scenarios/paraphrases.toml`, "
        "written by hand outside the grammar: new verbs, prepositions, word orders, street names with and "
        f'without "street"), each driven from **{episodes} start(s) per seed** (the same starts for every '
        "paraphrase of a behaviour, every learner and every policy), judged by the verifier like the tables "
        "above. Each learner's Multi run drives them as the closed-loop section ends with it (its last DAgger "
        "round where the preset has DAgger rounds). The thesis's learners read only the grammar's words, so "
        "each drives once per unknown-word policy (`lcil.lang.unknown`: refuse, drop, nearest spelling, "
        "nearest word by the pretrained encoder's vector, nearest training sentence by the pretrained "
        "encoder); a refused paraphrase fails all of its episodes. The default policy, `auto`, is the encoder's "
        "nearest training sentence where the encoder is installed, else the spelling policy, which respells "
        "only misspellings (words no English dictionary holds) and drops other unknown words. ST-CIL (beyond "
        "the thesis) reads every word through its pretrained encoder: one column, the sentences as typed. Cells "
        "as above: `mean ± h (pooled lo–hi)` in %, the per-seed interval the headline; the first columns are "
        "the same policies' success on the grammar's test and "
        "new-word sentences of the same behaviours.",
        "",
        paraphrase_table(results, reference),
        "",
    ]
    md += [f"- {s}" for s in skipped]
    return "\n".join(md)

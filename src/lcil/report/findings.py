"""# The findings of chapter 8, each checked by a decision rule stated before the numbers

A `Finding` holds the thesis's claim, the rule that decides it (`test`), our numbers and
the verdict: `REPRODUCED`, `PARTLY`, `NOT_REPRODUCED` or `NOT_MEASURED` (no runs for
it). Each `finding_*` function takes numbers already read from the runs (Table 8.1's
per-seed finals, BLEU curves, embedding distances) and applies its rule.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as st

from lcil.metrics.stats import welch_pvalue
from lcil.registry import ALGORITHMS, labels
from lcil.report.table import fmt_value
from lcil.viz.style import short_behavior

REPRODUCED = "reproduced"
PARTLY = "partly reproduced"
NOT_REPRODUCED = "not reproduced"
NOT_MEASURED = "not measured"


@dataclass
class Finding:
    """One claim of chapter 8, checked against our runs."""

    title: str
    """Short name of the claim."""
    thesis: str
    """What the thesis says (with its numbers)."""
    status: str
    """`REPRODUCED`, `PARTLY`, `NOT_REPRODUCED` or `NOT_MEASURED`."""
    evidence: str
    """Our numbers and the test that decided the status (Markdown)."""
    test: str = ""
    """The decision rule, stated before looking at the numbers."""


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "p = n/a"
    return "p < 0.001" if p < 1e-3 else f"p = {p:.3f}"


def _mean(x: Any) -> float:
    return float(np.mean(np.asarray(x, dtype=np.float64)))


def _paired_p(a: Any, b: Any) -> float:
    """Two-sided paired t-test p-value (seed i of `a` with seed i of `b`)."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    d = a - b
    if d.size < 2:
        return float("nan")
    if np.all(d == d[0]):
        return 1.0 if d[0] == 0 else 0.0
    return float(st.ttest_rel(a, b).pvalue)


def finding_bc_worst(finals: Mapping[str, Mapping[str, np.ndarray]]) -> Finding:
    """BC has the highest Multi MSE and differs from every conditional method (Welch)."""
    f = Finding(
        "BC worst on Multi-confusion",
        "BC cannot tell the six multi behaviours apart and has the highest error, beyond the "
        "other methods' intervals (Multi: BC 0.062 against 0.017–0.029).",
        NOT_MEASURED,
        "",
        "BC's mean is the highest of the Multi column and Welch's test against each "
        "conditional method gives p < 0.05 (all: reproduced; highest but not all "
        "significant: partly).",
    )
    col = finals.get("Multi", {})
    if "bc" not in col or len(col) < 2:
        f.evidence = "No BC or no conditional runs in the Multi column."
        return f
    bc = col["bc"]
    others = {a: v for a, v in col.items() if a != "bc"}
    ps = {a: welch_pvalue(bc, v) for a, v in others.items()}
    highest = all(_mean(bc) > _mean(v) for v in others.values())
    sig = all(p < 0.05 for p in ps.values())
    f.status = REPRODUCED if highest and sig else PARTLY if highest else NOT_REPRODUCED
    parts = ", ".join(f"{ALGORITHMS[a].label} {fmt_value(_mean(v))} ({_p(ps[a])})" for a, v in others.items())
    f.evidence = f"Multi: BC {fmt_value(_mean(bc))} against {parts} (Welch, BC vs each)."
    return f


#: Table 8.1's own spread of the conditional methods' means (largest over smallest) in each
#: confusion column: Multi 0.029 / 0.017, Comp 0.016 / 0.008. The thesis calls these "similar";
#: a spread wider than the thesis's own in a column is further apart than anything it called close.
THESIS_CONDITIONAL_SPREAD = {"Multi": 0.029 / 0.017, "Comp": 0.016 / 0.008}


def finding_conditional_close(
    finals: Mapping[str, Mapping[str, np.ndarray]], max_ratio: Mapping[str, float] | None = None
) -> Finding:
    """The conditional methods' means lie within the thesis's own spread of each other on Multi
    and Comp (`THESIS_CONDITIONAL_SPREAD`, or `max_ratio` per column)."""
    limits = dict(THESIS_CONDITIONAL_SPREAD if max_ratio is None else max_ratio)
    f = Finding(
        "Conditional methods close to one another",
        "CIL, EL-CIL and L-CIL (and the frozen variants) perform similarly on the confusion "
        "experiments; L-CIL's curve lies largely inside CIL's interval (Multi 0.017–0.029, "
        "1.7×; Comp 0.008–0.016, 2.0×).",
        NOT_MEASURED,
        "",
        "In each of Multi and Comp, the largest conditional mean is at most the thesis's own spread "
        "in that column times the smallest ("
        + ", ".join(f"{c} {r:.2f}×" for c, r in limits.items())
        + ": Table 8.1's largest over smallest, which the thesis calls similar; a wider spread is further "
        "apart than anything it called close). Both columns: reproduced; one: partly; measured in one "
        "column only: partly at best.",
    )
    lines = []
    oks = []
    for c in ("Multi", "Comp"):
        col = {a: v for a, v in finals.get(c, {}).items() if a != "bc"}
        if len(col) < 2:
            continue
        means = {a: _mean(v) for a, v in col.items()}
        lo, hi = min(means.values()), max(means.values())
        ratio = hi / lo if lo > 0 else float("inf")
        oks.append(ratio <= limits[c])
        lines.append(
            f"{c}: "
            + ", ".join(f"{ALGORITHMS[a].label} {fmt_value(m)}" for a, m in means.items())
            + f" → spread {ratio:.2f}× (limit {limits[c]:.2f}×: {'within' if oks[-1] else 'beyond'})"
        )
    if not oks:
        f.evidence = "No conditional runs in Multi or Comp."
        return f
    f.status = REPRODUCED if all(oks) and len(oks) == 2 else PARTLY if any(oks) else NOT_REPRODUCED
    f.evidence = "; ".join(lines) + "."
    return f


def finding_cil_fails_ambiguous(finals: Mapping[str, Mapping[str, np.ndarray]]) -> Finding:
    """CIL has the highest Amb MSE, significantly above the best (Welch)."""
    f = Finding(
        "CIL fails on the ambiguous behaviour",
        "CIL conditions on an unused one-hot slot for the unseen behaviour and diverges: "
        "Amb 1.064 against 0.028–0.101 for the others.",
        NOT_MEASURED,
        "",
        "CIL's Amb mean is the highest of the column and Welch's test against the column's "
        "best gives p < 0.05 (highest but not significant: partly).",
    )
    col = finals.get("Amb", {})
    if "cil" not in col or len(col) < 2:
        f.evidence = "No CIL or no other runs in the Amb column."
        return f
    means = {a: _mean(v) for a, v in col.items()}
    best = min(means, key=lambda a: means[a])
    highest = max(means, key=lambda a: means[a]) == "cil"
    p = welch_pvalue(col["cil"], col[best])
    f.status = REPRODUCED if highest and p < 0.05 else PARTLY if highest else NOT_REPRODUCED
    others = ", ".join(f"{ALGORITHMS[a].label} {fmt_value(m)}" for a, m in means.items() if a != "cil")
    f.evidence = (
        f"Amb: CIL {fmt_value(means['cil'])} ({means['cil'] / means[best]:.1f}× the best, "
        f"{ALGORITHMS[best].label}; Welch {_p(p)}); others: {others}."
    )
    return f


def finding_freezing_helps(finals: Mapping[str, Mapping[str, np.ndarray]]) -> Finding:
    """Frozen variants have lower MSE than their unfrozen versions on Comp LG, Amb, Amb LG."""
    f = Finding(
        "Freezing the encoder helps",
        "EL-CIL f and L-CIL f reach lower error than EL-CIL and L-CIL on Comp LG, Amb and "
        "Amb LG (e.g. Amb: L-CIL 0.057 → L-CIL f 0.033; EL-CIL 0.101 → EL-CIL f 0.034).",
        NOT_MEASURED,
        "",
        "Six comparisons (EL-CIL f vs EL-CIL and L-CIL f vs L-CIL on Comp LG, Amb, Amb LG): "
        "reproduced when the frozen mean is lower in all six and Welch p < 0.05 in at least "
        "three; partly when it is lower in at least four.",
    )
    rows = []
    lower = sig = 0
    for c in ("Comp LG", "Amb", "Amb LG"):
        col = finals.get(c, {})
        for frozen, base in (("elcil-f", "elcil"), ("lcil-f", "lcil")):
            if frozen not in col or base not in col:
                continue
            mf, mb = _mean(col[frozen]), _mean(col[base])
            p = welch_pvalue(col[frozen], col[base])
            lower += mf < mb
            sig += (mf < mb) and p < 0.05
            rows.append(
                f"{c}: {ALGORITHMS[base].label} {fmt_value(mb)} → {ALGORITHMS[frozen].label} {fmt_value(mf)} ({_p(p)})"
            )
    if not rows:
        f.evidence = "No frozen/unfrozen pairs were run."
        return f
    n = len(rows)
    f.status = REPRODUCED if lower == n and sig >= n / 2 else PARTLY if lower >= 2 * n / 3 else NOT_REPRODUCED
    f.evidence = f"Frozen lower in {lower}/{n}, significantly in {sig}/{n}. " + "; ".join(rows) + "."
    return f


def finding_ambiguous_embeddings(
    distances: Mapping[str, Mapping[str, np.ndarray]],
    near: str = "composite/u_shape",
    far: str = "composite/second_right",
) -> Finding:
    """L-CIL's ambiguous-sentence embeddings lie nearer the u-shape centroid (paired t), and
    relatively nearer than EL-CIL's (Welch on the per-seed ratios)."""
    f = Finding(
        "L-CIL places ambiguous sentences nearer the u-shape behaviour",
        "In the t-SNE of Fig. 13, L-CIL's embeddings of the ambiguous sentences resemble those "
        "of the behaviour that turns left at the ambiguous area (u-shape); EL-CIL's are "
        "independent of both.",
        NOT_MEASURED,
        "",
        "Per seed, the mean distance (embedding space) of the ambiguous test sentences to the "
        f"centroid of `{short_behavior(near)}`'s test sentences (d_u) and to `{short_behavior(far)}`'s "
        "(d_r). (a) L-CIL: d_u < d_r, paired t-test p < 0.05; (b) the contrast with EL-CIL: "
        "L-CIL's ratio d_u/d_r is below EL-CIL's, Welch p < 0.05. Both: reproduced; (a) only: "
        "partly. `w2v mean` (each sentence as the mean of its word2vec vectors, no training) "
        "shows how much of it the words alone give.",
    )
    rows = {}
    for algo, d in distances.items():
        if near not in d or far not in d:
            continue
        dn, df = np.asarray(d[near], dtype=np.float64), np.asarray(d[far], dtype=np.float64)
        rows[algo] = (dn, df, _paired_p(dn, df))
    if not rows:
        f.evidence = "No sentence embeddings were measured."
        return f

    def name(a: str) -> str:
        return labels().get(a, a)

    text = [
        f"{name(a)}: d_u {_mean(dn):.3f}, d_r {_mean(df):.3f} (ratio {_mean(dn / df):.2f}"
        + (f"; nearer u-shape in {np.mean(dn < df):.0%} of {dn.size} seeds; paired {_p(p)})" if dn.size > 1 else ")")
        for a, (dn, df, p) in rows.items()
    ]
    if "lcil" in rows:
        dn, df, p = rows["lcil"]
        a_ok = _mean(dn) < _mean(df) and p < 0.05
        b_ok = False
        if "elcil" in rows:
            en, ef, _ = rows["elcil"]
            pb = welch_pvalue(dn / df, en / ef)
            b_ok = _mean(dn / df) < _mean(en / ef) and pb < 0.05
            text.append(
                f"contrast: L-CIL ratio {_mean(dn / df):.2f} against EL-CIL {_mean(en / ef):.2f} (Welch {_p(pb)})"
            )
        f.status = REPRODUCED if a_ok and b_ok else PARTLY if a_ok else NOT_REPRODUCED
    f.evidence = "; ".join(text) + "."
    return f


def finding_bleu(
    bleu: Mapping[str, Mapping[str, np.ndarray]],
    ambiguous: str = "ambiguous",
    train_key: str = "composite train sentences",
) -> Finding:
    """Fig. 12's BLEU trends: train-sentence BLEU rises, ambiguous BLEU barely; L-CIL f higher."""
    f = Finding(
        "BLEU trends (Fig. 12)",
        "L-CIL's BLEU on the training behaviours' sentences clearly increases over training "
        "while the ambiguous behaviour's improves only slightly; L-CIL f's BLEU is higher "
        "overall but likewise static.",
        NOT_MEASURED,
        "",
        "(a) L-CIL's BLEU on the training behaviours rises from the first to the last epoch "
        "(paired t over seeds, p < 0.05); (b) L-CIL's ambiguous BLEU rises less than its "
        "training-behaviour BLEU (paired t on the per-seed rises, p < 0.05); (c) L-CIL f's "
        "mean BLEU over epochs exceeds L-CIL's (Welch, p < 0.05). All three: reproduced; "
        "one or two: partly.",
    )

    def groups(algo: str) -> tuple[Any, Any]:
        d = bleu.get(algo, {})
        if train_key in d:
            train_mean: Any = np.asarray(d[train_key], dtype=np.float64)  # (seeds, epochs)
        else:
            train = [np.asarray(v, dtype=np.float64) for k, v in d.items() if k != ambiguous]
            train_mean = np.mean(train, axis=0) if train else None
        amb = d.get(ambiguous)
        return train_mean, None if amb is None else np.asarray(amb, dtype=np.float64)

    tr, amb = groups("lcil")
    if tr is None:
        f.evidence = "No L-CIL BLEU was logged."
        return f
    checks = []
    rise_tr = tr[:, -1] - tr[:, 0]
    pa = _paired_p(tr[:, -1], tr[:, 0])
    a_ok = _mean(rise_tr) > 0 and pa < 0.05
    checks.append(a_ok)
    lines = [f"(a) L-CIL training-behaviour BLEU {_mean(tr[:, 0]):.3f} → {_mean(tr[:, -1]):.3f} ({_p(pa)})"]
    if amb is not None:
        rise_amb = amb[:, -1] - amb[:, 0]
        pb = _paired_p(rise_amb, rise_tr)
        checks.append(_mean(rise_amb) < _mean(rise_tr) and pb < 0.05)
        lines.append(
            f"(b) ambiguous BLEU {_mean(amb[:, 0]):.3f} → {_mean(amb[:, -1]):.3f}, rise "
            f"{_mean(rise_amb):+.3f} against {_mean(rise_tr):+.3f} ({_p(pb)})"
        )
    trf, ambf = groups("lcil-f")
    if trf is not None:
        allf = trf if ambf is None else (trf + ambf) / 2
        all_ = tr if amb is None else (tr + amb) / 2
        n_ep = min(allf.shape[1], all_.shape[1])
        mf, m = allf[:, :n_ep].mean(axis=1), all_[:, :n_ep].mean(axis=1)
        pc = welch_pvalue(mf, m)
        checks.append(_mean(mf) > _mean(m) and pc < 0.05)
        lines.append(f"(c) mean BLEU over epochs: L-CIL f {_mean(mf):.3f} against L-CIL {_mean(m):.3f} ({_p(pc)})")
        if ambf is not None:
            lines.append(f"L-CIL f ambiguous BLEU {_mean(ambf[:, 0]):.3f} → {_mean(ambf[:, -1]):.3f}")
    f.status = REPRODUCED if all(checks) and len(checks) == 3 else PARTLY if any(checks) else NOT_REPRODUCED
    f.evidence = "; ".join(lines) + "."
    return f

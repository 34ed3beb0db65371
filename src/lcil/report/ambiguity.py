"""Markdown of the recombination experiment's checks, computed in
`lcil.experiments.recombination`: the state-ambiguity check at each decision point of the
test behaviour, and the closed-loop branch choice of trained runs there."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lcil.metrics.intervals import binomial_pvalue, seed_interval
from lcil.world.ambiguity import DecisionAmbiguity


def _short(bid: str) -> str:
    return bid.split("/", 1)[-1]


def _p(p: float) -> str:
    return "–" if not np.isfinite(p) else "p < 0.001" if p < 1e-3 else f"p = {p:.3f}"


def ambiguity_markdown(checks: Sequence[DecisionAmbiguity]) -> str:
    """One row per decision point: who is compared, both classifiers' accuracy with its
    Wilson 95% interval, chance, and whether chance lies inside both intervals."""
    if not checks:
        return "No test-only behaviour to check."
    c0 = checks[0]
    lines = [
        f"Can the state tell the branch? At each decision point of the test behaviour, the training "
        f"behaviours that arrive on the same lane and part there are classified from the state "
        f"⟨x, y, θ, v⟩ {c0.distance:g} px before the junction box (5-fold cross-validated logistic "
        f"regression and 15-nearest-neighbours, {c0.n // len(c0.behaviors)} expert demonstrations each; "
        f"Wilson 95% intervals over the states). At chance, the state carries no hint of the branch: "
        f"a learner that takes the test behaviour's branches there reads them from the sentence. "
        f"*At chance*: chance lies inside both intervals; beside it, each classifier's correct states "
        f"tested against chance (SciPy's exact two-sided binomial test, the states taken as independent).",
        "",
        "| test behaviour | decision point | its branch | compared (branch) | logistic | 15-NN | chance "
        "| binomial p (logistic; 15-NN) | at chance |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        compared = ", ".join(f"{_short(b)} ({br})" for b, br in zip(c.behaviors, c.branches))
        ps = "; ".join(
            _p(binomial_pvalue(round(acc * c.n), c.n, c.chance)) for acc in (c.accuracy_logistic, c.accuracy_knn)
        )
        lines.append(
            f"| {_short(c.behavior)} | {c.at} | {c.branch} | {compared} | {c.interval('logistic').fmt()} | "
            f"{c.interval('knn').fmt()} | {100 * c.chance:.0f}% | {ps} | {'yes' if c.at_chance else '**no**'} |"
        )
    return "\n".join(lines)


def _seed_headline(per_seed: Sequence[Any], pooled: Any) -> str:
    """`67 ± 44 (pooled 57–75)` from one interval per seed (its estimate) and the pooled Wilson
    interval: the mean over the seeds that had episodes with its t half-width, the pooled beside it."""
    est = np.array([s.estimate for s in per_seed if s.n > 0], dtype=float)
    if est.size == 0:
        return f"– (pooled {pooled.fmt()})" if pooled.n else "–"
    t = seed_interval(est)
    half = (t.high - t.low) / 2
    head = f"{100 * t.estimate:.0f} ± {100 * half:.0f}" if np.isfinite(half) else f"{100 * t.estimate:.0f} (1 seed;"
    sep = " (" if np.isfinite(half) else " "
    return f"{head}{sep}pooled {100 * pooled.low:.0f}–{100 * pooled.high:.0f})"


def branch_choice_markdown(runs: Sequence[tuple[str, Sequence[Any]]]) -> str:
    """`runs`: (label, [BranchChoice]) pairs: success, following and the instructed branch's
    share at each decision point (of the cars that took a branch there): the mean over seeds
    ± t half-width, the headline, and beside it the Wilson 95% interval of every seed pooled."""
    lines = [
        "Closed loop on the test behaviour. Success and following: whole-route episodes "
        "from the thesis's start distribution. Branches: episodes started on the expert's states "
        "250 px before each decision point; the share of the cars that took a branch there (n, every seed) "
        "that took the instructed one. Each: mean over seeds ± 95% t half-width (pooled: the Wilson 95% "
        "interval of every seed's episodes together, narrower than the seeds justify), in %.",
        "",
        "| run | behaviour | sentences | success | following | branches |",
        "|---|---|---|---|---|---|",
    ]
    for label, choices in runs:
        for bc in choices:
            seeds = bc.per_seed or [()] * len(bc.decisions)
            branches = "; ".join(
                f"{at} {br}: {_seed_headline(ps, iv)} (n={iv.n}; per seed "
                f"{'/'.join('–' if s.n == 0 else f'{100 * s.estimate:.0f}' for s in ps)})"
                for (at, br, iv), ps in zip(bc.decisions, seeds)
            )
            success = bc.success_rate.cell() if bc.success_rate is not None else f"pooled {bc.success.fmt()}"
            following = bc.following_rate.cell() if bc.following_rate is not None else f"pooled {bc.following.fmt()}"
            lines.append(f"| {label} | {_short(bc.behavior)} | {bc.split} | {success} | {following} | {branches} |")
    return "\n".join(lines)

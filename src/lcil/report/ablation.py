"""# The report's "Ablation" section: each lever of a preset on and off

A preset that declares an ablation (`lcil.presets.Preset.ablation`: lever set → training
overrides) trains some of its learners once more under every lever set
(`lcil.experiments.ablation`). This module renders their evaluated runs
(`lcil.evaluate.suite.RunEval`), one row per column (Multi, Comp, Amb), learner and lever
set: the offline test MSE at the run's last epoch (mean ± 95 % t half-width over seeds),
closed-loop success and following with the test sentences and success with the new-word
sentences (`lcil.evaluate.rates.Rate.cell`: mean ± t over seeds, then, labelled pooled, the
Wilson interval over the pooled episodes) and the failure kinds of the test episodes. It drives no car.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lcil.evaluate.rates import (
    OUTCOMES,
    experiment_behaviors,
    offline_mse,
    outcome_counts,
    rate,
)
from lcil.evaluate.suite import ROW_ORDER, RunEval
from lcil.metrics.intervals import seed_interval
from lcil.report.table import fmt_value

HEADER = (
    "| column | learner | levers | seeds | test MSE | success | following | new-word success | failure kinds (test) |"
)


def mse_cell(ev: RunEval, label: str, kind: str = "test") -> str:
    """The column's offline MSE at the run's last epoch: mean ± 95 % t half-width over seeds."""
    v = offline_mse(ev, label, kind)
    if v is None or not np.isfinite(v).any():
        return "–"
    iv = seed_interval(v[np.isfinite(v)])
    half = (iv.high - iv.low) / 2
    return fmt_value(iv.estimate) + (f" ± {fmt_value(half)}" if np.isfinite(half) else "")


def failure_cell(ev: RunEval, behaviors: Sequence[str]) -> str:
    """The test episodes' outcomes other than success, as shares of all of them ("none")."""
    counts, n = outcome_counts(ev, behaviors, "test")
    share = lambda k: f"{100 * counts[k] / n:.0f}%" if 100 * counts[k] / n >= 0.5 else "<1%"  # noqa: E731
    parts = [f"{k.replace('_', ' ')} {share(k)}" for k in OUTCOMES[1:] if n and counts[k]]
    return ", ".join(parts) or "none"


def ablation_rows(runs: Sequence[tuple[str, RunEval]], lever_sets: Sequence[str]) -> list[str]:
    """One Markdown table row per (column, learner, lever set) of `runs` ((lever set, evaluated
    run) pairs): columns in order of appearance, learners in the tables' row order, lever sets
    in `lever_sets`' order."""
    order = {name: i for i, name in enumerate(lever_sets)}
    cells: dict[str, list[tuple[tuple[int, int, int], str]]] = {}
    for levers, ev in runs:
        for label, bids in experiment_behaviors(ev):
            new_word = rate(ev, bids, "new_word").cell() if "new_word" in ev.kinds else "–"
            row = (
                f"| {label} | {ev.ref.label} | {levers} | {len(ev.seeds)} | {mse_cell(ev, label)} | "
                f"{rate(ev, bids, 'test').cell()} | {rate(ev, bids, 'test', 'following').cell()} | {new_word} | "
                f"{failure_cell(ev, bids)} |"
            )
            algo = ROW_ORDER.index(ev.ref.algo) if ev.ref.algo in ROW_ORDER else len(ROW_ORDER)
            cells.setdefault(label, []).append(((algo, ev.ref.dagger_round, order.get(levers, len(order))), row))
    return [row for label in cells for _, row in sorted(cells[label], key=lambda c: c[0])]


def ablation_table(runs: Sequence[tuple[str, RunEval]], lever_sets: Sequence[str]) -> str:
    """The ablation table of `ablation_rows`, with its header."""
    return "\n".join([HEADER, "|---|---|---|---|---|---|---|---|---|", *ablation_rows(runs, lever_sets)])


def _overrides(values: Mapping[str, Any]) -> str:
    return ", ".join(f"`{k}={v}`" for k, v in values.items()) or "the preset's own settings"


def ablation_section(
    runs: Sequence[tuple[str, RunEval]], ablation: Mapping[str, Mapping[str, Any]], n_episodes: int, seed: int = 0
) -> str:
    """The Markdown body of the "Ablation" section: what each lever set changes, then the table."""
    md = [
        "Each lever set trains the learners below once more, over the preset's own settings "
        "(`Preset.ablation`); a lever set that changes nothing is the grid's own run, not a second one:",
        "",
    ]
    md += [f"- **{name}**: {_overrides(values)}" for name, values in ablation.items()]
    md += [
        "",
        f"Every seed drives **{n_episodes} episodes per behaviour** from the closed-loop section's starts "
        f"(start stream seed {seed}), judged as there. Test MSE: the column's offline test action MSE at the "
        "run's last epoch (the closed-loop policy's; for a shared composite run the longer run's end), mean "
        "± 95% t half-width over seeds. Success, following (test sentences) and new-word success: `mean ± h "
        "(pooled lo–hi)` in %, the headline the mean over seeds ± the 95% t half-width, then, labelled pooled, "
        "the 95% Wilson interval of all seeds' episodes pooled (narrower than the seeds justify). Failure kinds: "
        "shares of the test episodes, all seeds pooled.",
        "",
        ablation_table(runs, list(ablation)),
    ]
    return "\n".join(md)

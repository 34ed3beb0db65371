"""# The recombination and transfer experiments' table and instruction swap, Table 8.1's way

`recombination_table(rows, experiment)`: one row per run trained on `--experiment recombination`
(or `transfer`): the offline test MSE on the test-only behaviour (seen and new words; mean ± 95%
t half-width over seeds, Table 8.1's bold and asterisks, `lcil.report.table.cell_markdown`),
its closed-loop success and following on the whole route and the instruction swap
(`lcil.evaluate.swap`) with its coverage, its crash-penalised share and the test behaviour's
own branch per decision, each rate as `lcil.evaluate.rates.Rate.cell` prints it: mean over
seeds ± t half-width (pooled: the Wilson interval of the pooled episodes). `swap_markdown(rows)`: the
swap per decision point and instructed branch. The numbers are computed in
`lcil.experiments.recombination`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lcil.metrics.stats import mark_with_beside
from lcil.registry import ALGORITHMS
from lcil.report.table import BEYOND_MARK, cell_markdown
from lcil.train.data import experiment_behaviors

SPLITS = ("test", "new_word")
"""Seen-word (T) and new-word (N) sentences."""


@dataclass(frozen=True)
class RecombinationRow:
    """One run's numbers on the recombination experiment."""

    label: str
    """row label (unique in a table)"""
    algo: str
    """algorithm id"""
    mse: Mapping[str, np.ndarray]
    """split → (S,) offline test MSE on the recombined behaviour at the run's last epoch"""
    choices: Sequence
    """one `lcil.experiments.recombination.BranchChoice` per sentence split it reads"""
    beside: bool = False
    """shown beside the column's marking (a learner beyond the thesis, other inputs): never bold"""
    control: Sequence = ()
    """the same closed loop on the training behaviour the test one is told as (transfer), or none"""

    @property
    def seeds(self) -> int:
        return len(self.mse.get("test", ()))


def _fills(row: RecombinationRow, split: str) -> bool:
    """New-word cells only for the learners that read sentences (the thesis leaves BC's and CIL's empty)."""
    return split in row.mse and (split == "test" or ALGORITHMS[row.algo].uses_language)


def _mse_cells(rows: Sequence[RecombinationRow]) -> dict[str, dict]:
    marked = {}
    for split in SPLITS:
        own = {r.label: r.mse[split] for r in rows if _fills(r, split) and not r.beside}
        beside = {r.label: r.mse[split] for r in rows if _fills(r, split) and r.beside}
        if own or beside:
            marked[split] = mark_with_beside(own, beside)
    return marked


def _rate_cell(choice: Any, what: str) -> str:
    if choice is None:
        return "–"
    if what == "swap":
        if choice.swap is None:
            return "–"
        sw = choice.swap
        return f"{sw.rate().cell()}; {_pct(sw.coverage)}% counted; crash-penalised {sw.penalised_rate().cell()}"
    if what == "own":
        if choice.swap is None:
            return "–"
        return "; ".join(f"{br} {_mean_pm(r)}" for _at, br, r in choice.swap.own_branch_rates())
    r = getattr(choice, f"{what}_rate", None)
    return r.cell() if r is not None else "–"


def _mean_pm(r: Any) -> str:
    """`95 ± 9`: a rate's per-seed mean and t half-width alone (its cell's pooled part left to the swap table)."""
    if r.n == 0:
        return "–"
    return r.cell().split(" (", 1)[0]


def recombination_table(rows: Sequence[RecombinationRow], experiment: str = "recombination") -> str:
    """The experiment's table: MSE, success, following and the swap, seen (T) and new (N) words
    (`experiment`: "recombination" or "transfer", whose behaviours the caption names)."""
    if not rows:
        return f"No run trained on the {experiment} experiment."
    labels = [r.label for r in rows]
    if len(set(labels)) != len(labels):
        raise ValueError(f"recombination_table: row labels must be unique, got {labels}")
    marked = _mse_cells(rows)
    train_ids, test_ids = experiment_behaviors(experiment)
    lines = [
        f"Trained on {', '.join(f'`{b}`' for b in train_ids)}, tested on {', '.join(f'`{b}`' for b in test_ids)} "
        "(T: seen-word test sentences, N: sentences with the held-out words). Test MSE: offline, on the test "
        "behaviour's states near its decision points, at the last epoch; mean ± 95% t half-width over seeds, "
        "lowest mean bold and * where Welch's p < 0.05 against it (rows marked " + BEYOND_MARK + " are beside that "
        "marking). Success and following: whole-route closed-loop episodes from the thesis's start "
        "distribution. Swap: the instruction swap — at each decision point the same approach starts "
        "driven once per branch there, told the sentence that asks for it; over the starts whose car took "
        "one of those branches under every instruction (the share of the starts that did: `counted`), the "
        "share of instructed branches taken, balanced over the branches. 50% is the metric's floor, not "
        "evidence: any policy that ignores its instruction and keeps the road scores exactly 50%, whatever "
        "the split; only the margin above it measures following. Crash-penalised: the same share over every "
        "start, a start that fails under any instruction counting as a failed swap. Own branch: at each "
        "decision, the share of the counted starts told the test behaviour's own sentence whose car took its "
        "branch (the balanced swap averages it with the training sentences' branches). Rates: mean over "
        "seeds ± 95% t half-width, the headline; in brackets, labelled pooled, the Wilson 95% interval of "
        "all episodes (or starts) of all seeds pooled, which treats them as independent and is narrower than "
        "the seeds justify; in %.",
        "",
        "| method | seeds | MSE T | MSE N | success T | success N | following T | following N | swap T | swap N "
        "| own branch T | own branch N |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        by = {c.split: c for c in r.choices}
        mark = f" {BEYOND_MARK}" if r.beside else ""
        cells = [cell_markdown(marked.get(s, {}).get(r.label)) for s in SPLITS]
        for what in ("success", "following", "swap", "own"):
            cells += [_rate_cell(by.get(s), what) for s in SPLITS]
        lines.append(f"| {r.label}{mark} | {r.seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f}"


def swap_markdown(rows: Sequence[RecombinationRow]) -> str:
    """The instruction swap per decision point: each instructed branch's share (who asked
    for it), the balanced share with its intervals, each seed's, and the coverage."""
    lines = [
        "Instruction swap per decision point: the approach starts (250 px before it) driven once per "
        "branch, told the sentence (CIL: the behaviour id) of the behaviour in brackets. Per instructed "
        "branch, the share of the counted starts (those whose car took one of the compared branches under "
        "every instruction) whose car took it; balanced: "
        "their mean (50%, the floor any instruction-blind policy scores); coverage: the share of the starts "
        "(every seed) that count; crash-penalised: the balanced share over every start, a start that fails "
        "under any instruction a failed swap. Rates: mean over seeds ± 95% t half-width (pooled: Wilson over "
        "every seed's starts together).",
        "",
        "| run | sentences | decision | instructed branch: share taken | balanced | per seed | coverage "
        "| crash-penalised |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for c in [*r.choices, *r.control]:
            if c.swap is None:
                continue
            for d in c.swap.decisions:
                shares = "; ".join(
                    f"{br} ({src.split('/', 1)[-1]}): {d.branch_rate(i).cell()}"
                    for i, (br, src) in enumerate(zip(d.branches, d.sources))
                )
                lines.append(
                    f"| {r.label} | {c.split} | {d.at} | {shares} | {d.rate().cell()} | "
                    f"{'/'.join(_pct(x) for x in d.per_seed())} | {_pct(d.coverage)}% | "
                    f"{d.penalised_rate().cell()} |"
                )
    return "\n".join(lines)

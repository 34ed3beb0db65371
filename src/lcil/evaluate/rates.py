"""# The numbers of the closed-loop evaluation, computed from a suite's episodes

Each rate carries two intervals (`Rate.cell`): the headline, the mean over seeds with the
half-width of the 95% Student-t interval across seeds, then, labelled "pooled", the 95% Wilson
interval over all episodes of all seeds pooled (narrower than the seeds justify: episodes of
one seed share its policy; `lcil.metrics.intervals`). Besides success and instruction-following rates, this module
counts outcomes, builds the instructed × executed manoeuvre counts at a start group's
decision point, the language-sensitivity check (`Sensitivity`, with its chance level
1/k) and the offline-against-online points. It renders nothing (`lcil.report.closed_loop`
does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lcil.evaluate.suite import EXPERT, ROW_ORDER, RunEval, group_node
from lcil.evaluate.verifier import FAILURE_KINDS, NONE_BRANCH, EpisodeOutcome
from lcil.metrics.intervals import seed_interval, wilson
from lcil.registry import EXPERIMENTS
from lcil.world.behaviors import get_behavior

OUTCOMES: tuple[str, ...] = ("success",) + FAILURE_KINDS
"""Every outcome of an episode, in the tables' order."""


@dataclass(frozen=True)
class Rate:
    """A rate with its two intervals."""

    per_seed: np.ndarray
    """(S,) rate of each seed"""
    k: int
    """successes over all seeds"""
    n: int
    """episodes over all seeds"""

    @property
    def mean(self) -> float:
        return float(np.mean(self.per_seed)) if self.per_seed.size else float("nan")

    def cell(self) -> str:
        """`67 ± 44 (pooled 57–75)`: the per-seed mean ± t half-width, then the pooled Wilson
        interval; with one seed, `67 (1 seed; pooled 57–75)`, the pooled never alone."""
        if self.n == 0:
            return "–"
        t = seed_interval(self.per_seed)
        w = wilson(self.k, self.n)
        half = (t.high - t.low) / 2
        pm = f" ± {100 * half:.0f}" if np.isfinite(half) else ""
        seeds = "" if np.isfinite(half) else f"{self.per_seed.size} seed; "
        return f"{100 * self.mean:.0f}{pm} ({seeds}pooled {100 * w.low:.0f}–{100 * w.high:.0f})"


def rate(ev: RunEval, behaviors: Sequence[str], kind: str, what: str = "success") -> Rate:
    """Rate over several behaviours: per seed the mean over all their episodes of `kind`."""
    mats = [ev.episodes[b].select(kind, what) for b in behaviors if b in ev.episodes]
    mats = [m for m in mats if m.size]
    if not mats:
        return Rate(np.zeros(0), 0, 0)
    m = np.concatenate(mats, axis=1)
    return Rate(m.mean(axis=1), int(m.sum()), int(m.size))


def matrix_rate(m: np.ndarray, valid: np.ndarray | None = None) -> Rate:
    """Rate of a (S, n) bool matrix, optionally over the `valid` entries only (per seed)."""
    if valid is None:
        valid = np.ones_like(m, dtype=bool)
    k, n = (m & valid).sum(axis=1), valid.sum(axis=1)
    per_seed = (k / np.maximum(n, 1))[n > 0]
    return Rate(per_seed.astype(float), int(k.sum()), int(n.sum()))


def experiment_behaviors(ev: RunEval) -> list[tuple[str, list[str]]]:
    """(column label, behaviours) the run serves: Multi; or Comp and Amb for a shared run."""
    bids = ev.behaviors
    train = [b for b in bids if get_behavior(b).collection != "ambiguous"]
    amb = [b for b in bids if get_behavior(b).collection == "ambiguous"]
    if ev.ref.experiment == "composite-ambiguous":
        return [("Comp", train), ("Amb", amb)] if amb else [("Comp", train)]
    label = EXPERIMENTS[ev.ref.experiment].label if ev.ref.experiment in EXPERIMENTS else ev.ref.experiment
    return [(label, bids)]


def in_row_order(evals: Sequence[RunEval]) -> list[RunEval]:
    """The runs in the tables' row order: `ROW_ORDER`, then DAgger rounds after their run."""
    return sorted(
        evals, key=lambda e: (ROW_ORDER.index(e.ref.algo) if e.ref.algo in ROW_ORDER else 99, e.ref.dagger_round)
    )


def outcome_counts(ev: RunEval, behaviors: Sequence[str], kind: str = "test") -> tuple[dict[str, int], int]:
    """({outcome: episodes}, episodes) over the behaviours' episodes of `kind`, all seeds pooled."""
    counts = dict.fromkeys(OUTCOMES, 0)
    n = 0
    for b in behaviors:
        e = ev.episodes[b]
        for row in e.result.outcomes:
            for o, k in zip(row, e.kind):
                if k == kind:
                    counts[o.failure or "success"] += 1
                    n += 1
    return counts, n


def instructed_branch(behavior: str, node: str) -> str:
    """The branch `behavior`'s route takes at decision point `node`."""
    return next(d.branch for d in get_behavior(behavior).decisions if d.at == node)


def confusion(ev: RunEval, group: Sequence[str], kind: str = "test") -> tuple[str, list[str], dict]:
    """(node, executed labels, {behaviour: {executed: count}}) at the group's decision point."""
    node = group_node(group)
    counts: dict[str, dict[str, int]] = {}
    for b in group:
        e = ev.episodes[b]
        c = counts.setdefault(b, {})
        for row in e.result.outcomes:
            for o, k in zip(row, e.kind):
                if k != kind:
                    continue
                ex = next((d.executed for d in o.decisions if d.at == node), None)
                ex = ex if ex is not None else NONE_BRANCH
                c[ex] = c.get(ex, 0) + 1
    inst = [instructed_branch(b, node) for b in group]
    labels = list(dict.fromkeys(inst + sorted({x for c in counts.values() for x in c} - set(inst) - {NONE_BRANCH})))
    return node, labels + [NONE_BRANCH], counts


# -- language sensitivity -----------------------------------------------------------------

SENSITIVITY_FIELDS = ("following", "accuracy", "follows_swapped", "changed")


@dataclass(frozen=True)
class Sensitivity:
    """Instruction-following at one start group's decision point, and the swap check.

    Each field is a (hits, counted) pair of (S, n) bool matrices (`rate(name)` summarises):
    `following` — test episodes whose instructed branches were all taken (verifier's
    `followed`); `accuracy` — of the test episodes that took some branch at `node`, the
    instructed one; `follows_swapped` — swap episodes (a start told another member's
    instruction) following the new one; `changed` — swap episodes whose branch at `node`
    differs from the one taken from the same start with the original instruction.
    """

    group: tuple[str, ...]
    """behaviours that start on the same lane"""
    node: str
    """where they part ways"""
    mats: dict
    """field → (hits (S, n) bool, counted (S, n) bool)"""

    def rate(self, name: str) -> Rate:
        return matrix_rate(*self.mats[name])

    @property
    def chance(self) -> float:
        """1/k: a policy blind to its instruction scores at most this on `following` and
        `follows_swapped`, and exactly this in expectation on `accuracy`."""
        return 1.0 / len(self.group)


def _executed(outcome: EpisodeOutcome, node: str) -> str | None:
    return next((d.executed for d in outcome.decisions if d.at == node), None)


def sensitivity(ev: RunEval) -> list[Sensitivity]:
    """One `Sensitivity` per start group of a run."""
    out = []
    S = len(ev.seeds)
    for g in ev.groups:
        node = group_node(g)
        fol, dec, cor, sw_f, chg = [], [], [], [], []
        for b in g:
            e = ev.episodes[b]
            inst = instructed_branch(b, node)
            test = np.flatnonzero(e.kind == "test")
            fol.append(e.result.following[:, test])
            ex = np.array([[_executed(e.result.outcomes[s][i], node) for i in test] for s in range(S)], dtype=object)
            dec.append(ex != None)  # noqa: E711 - elementwise on an object array
            cor.append(ex == inst)
            sw = np.flatnonzero(e.kind == "swap")
            if len(sw) == 0:
                continue
            sw_f.append(e.result.following[:, sw])
            ch = np.zeros((S, len(sw)), bool)
            for c, i in enumerate(sw):
                src = ev.episodes[e.source[i]]
                j = np.flatnonzero(src.kind == "test")[e.source_index[i]]
                for s in range(S):
                    ch[s, c] = _executed(src.result.outcomes[s][j], node) != _executed(e.result.outcomes[s][i], node)
            chg.append(ch)
        cat = lambda xs: np.concatenate(xs, axis=1) if xs else np.zeros((S, 0), bool)  # noqa: E731
        ones = lambda m: np.ones_like(m, dtype=bool)  # noqa: E731
        mats = {
            "following": (cat(fol), ones(cat(fol))),
            "accuracy": (cat(cor), cat(dec)),
            "follows_swapped": (cat(sw_f), ones(cat(sw_f))),
            "changed": (cat(chg), ones(cat(chg))),
        }
        out.append(Sensitivity(tuple(g), node, mats))
    return out


def pooled_rate(sens: Sequence[Sensitivity], name: str) -> Rate:
    """One field's rate over several start groups, their episodes pooled."""
    hits = np.concatenate([s.mats[name][0] for s in sens], axis=1)
    counted = np.concatenate([s.mats[name][1] for s in sens], axis=1)
    return matrix_rate(hits, counted)


# -- offline against online -----------------------------------------------------------------


def offline_mse(ev: RunEval, label: str, kind: str = "test") -> np.ndarray | None:
    """(S,) offline action MSE of column `label` (of `experiment_behaviors`) with `kind`'s
    sentences at the run's last epoch; None if the run did not log it. A shared composite
    run logs Comp's as `confusion_*` beside Amb's."""
    shared = "confusion_test_mse" in ev.offline
    split = ("confusion_" if shared and label == "Comp" else "") + kind
    return ev.offline.get(f"{split}_mse")


def offline_online(evals: Sequence[RunEval]) -> dict[str, list[tuple[str, float, float]]]:
    """Column → [(run label, offline MSE, closed-loop success)] per seed of every run."""
    out: dict[str, list[tuple[str, float, float]]] = {}
    for ev in in_row_order(evals):
        if ev.ref.algo == EXPERT:
            continue
        for label, bids in experiment_behaviors(ev):
            for k in ev.kinds:
                mse = offline_mse(ev, label, k)
                if mse is None:
                    continue
                succ = rate(ev, bids, k).per_seed
                col = label if k == "test" else f"{label} LG"
                out.setdefault(col, []).extend((ev.ref.label, float(m), float(s)) for m, s in zip(mse, succ))
    return out

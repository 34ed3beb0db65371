"""# The closed-loop evaluation suite of trained runs

`evaluate_run(ref, n_episodes, seed)` drives a run (one algorithm, all its seeds) on every
behaviour it knows and keeps each episode tagged by purpose:

- **test** (and, for the language models, **new_word**): the behaviour's own instruction;
- **swap** (language sensitivity): every test start of a behaviour is driven once more with
  the instruction of another behaviour that starts on the same lane (a *start group*), and
  the verifier judges it against that other behaviour.

Every seed of a run drives the same starts (`closed_loop`'s start stream, seed `seed`),
so algorithms are compared on identical episodes. The numbers made of these episodes are
in `lcil.evaluate.rates`; the tables and figures in `lcil.report.closed_loop`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from lcil.evaluate.closed_loop import (
    ClosedLoopResult,
    DrivingPolicy,
    closed_loop,
    episode_starts,
    policy_conditioning,
    seed_data_seeds,
)
from lcil.lang import sentences
from lcil.policy import Policy
from lcil.registry import ALGORITHMS, get_experiment, labels
from lcil.train import read_metrics
from lcil.world.behaviors import collection_behaviors, get_behavior
from lcil.world.expert import Expert

EXPERT = "expert"
"""`RunRef.algo` of the reference row: each behaviour driven by its own expert."""

ROW_ORDER: tuple[str, ...] = (EXPERT,) + tuple(ALGORITHMS)
"""Order of the rows of every closed-loop table: the expert, then the registry's algorithms
(the thesis's learners first, then those beyond the thesis)."""


@dataclass(frozen=True)
class RunRef:
    """One trained run (one algorithm, all its seeds) to evaluate."""

    algo: str
    """Algorithm id ("bc", ..., or `EXPERT` for the reference row)."""
    experiment: str
    """Training experiment id (the run's `--experiment`)."""
    dir: Path | None
    """Run folder (None for the expert)."""
    dagger_round: int = 0
    """0: the ordinary run; k: its k-th DAgger round."""

    @property
    def label(self) -> str:
        base = "Expert" if self.algo == EXPERT else labels().get(self.algo, self.algo)
        return base + (f" + DAgger {self.dagger_round}" if self.dagger_round else "")


@dataclass
class BehaviorEpisodes:
    """All closed-loop episodes of one behaviour for one run, tagged by purpose."""

    behavior: str
    result: ClosedLoopResult
    """every episode (all seeds)"""
    kind: np.ndarray
    """(n,) "test" | "new_word" | "swap" (a start of `source` told this behaviour's instruction)"""
    source: np.ndarray
    """(n,) swap episodes: the behaviour whose test start they reuse ("" otherwise)"""
    source_index: np.ndarray
    """(n,) swap episodes: that start's index among the source's test episodes (-1 otherwise)"""

    def select(self, kind: str, what: str = "success") -> np.ndarray:
        """(S, m) bool of the episodes of one kind."""
        m = {"success": self.result.success, "following": self.result.following}[what]
        return m[:, self.kind == kind]


@dataclass
class RunEval:
    """A run's closed-loop episodes on every behaviour it knows."""

    ref: RunRef
    conditioning: str
    seeds: list[int]
    kinds: list[str]
    """sentence kinds it was evaluated with ("test", and "new_word" for language models)"""
    episodes: dict[str, BehaviorEpisodes]
    groups: list[list[str]]
    """behaviours sharing a start lane (two or more), used for the sensitivity check"""
    offline: dict[str, np.ndarray] = field(default_factory=dict)
    """metric → (S,) value at the run's last logged epoch"""
    epochs: int = 0
    """the run's last logged epoch (0: not a trained run)"""

    @property
    def behaviors(self) -> list[str]:
        return list(self.episodes)


# -- start groups ---------------------------------------------------------------------------


def start_groups(behaviors: Sequence[str]) -> list[list[str]]:
    """Behaviours whose routes start on the same lane (groups of two or more), in order."""
    by: dict[str, list[str]] = {}
    for b in behaviors:
        by.setdefault(get_behavior(b).route[0], []).append(b)
    return [g for g in by.values() if len(g) >= 2]


def group_node(group: Sequence[str]) -> str:
    """The first decision point where the group's behaviours take different branches."""
    branches = [{d.at: d.branch for d in get_behavior(b).decisions} for b in group]
    for d in get_behavior(group[0]).decisions:
        seen = {br.get(d.at) for br in branches}
        if len(seen) > 1:
            return d.at
    return get_behavior(group[0]).decisions[-1].at


def experiment_behavior_ids(experiment: str) -> list[str]:
    """Behaviours a run of `experiment` is evaluated on: its training and test-only ones."""
    e = get_experiment(experiment)
    return [b.id for c in (e.train_collection, e.test_collection) if c for b in collection_behaviors(c)]


# -- one run --------------------------------------------------------------------------------


def _instructions(cond: str, behavior: str, kind: str, idx: np.ndarray, data_seed: int) -> list[str]:
    if cond == "behavior":
        return [behavior] * len(idx)
    if cond != "sentence":
        return [""] * len(idx)
    pool = sentences(behavior, "test" if kind == "swap" else kind, seed=data_seed)
    return [pool[int(i) % len(pool)] for i in idx]


def _seed_instructions(
    cond: str, behavior: str, kind: str, idx: np.ndarray, data_seeds: list[int]
) -> list[str] | list[list[str]]:
    """`_instructions` of each seed row's sentence splits: one list for all seeds where they share
    one data seed, one list per seed of an independent-data run (its own test sentences)."""
    if cond != "sentence" or len(set(data_seeds)) == 1:
        return _instructions(cond, behavior, kind, idx, data_seeds[0])
    return [_instructions(cond, behavior, kind, idx, d) for d in data_seeds]


def _add_instructions(parts: list[Any], more: list[str] | list[list[str]], per_seed: bool) -> None:
    """Append `more` to `parts`, both one list for all seeds or (`per_seed`) one list per seed row."""
    if per_seed:
        for row, m in zip(parts, more):
            row += m
    else:
        parts.extend(more)


def _load(ref: RunRef) -> Policy | None:
    if ref.algo == EXPERT:
        return None
    return Policy.load_all(cast(Path, ref.dir))  # a trained run: only the expert's row has no folder


def _behaviors_of(ref: RunRef, policy: object) -> list[str]:
    known = getattr(policy, "behaviors", None)
    return list(known) if known else experiment_behavior_ids(ref.experiment)


def _offline(ref: RunRef) -> dict[str, np.ndarray]:
    if ref.dir is None:
        return {}
    rows = read_metrics(ref.dir)
    if not rows:
        return {}
    last = max(r["epoch"] for r in rows)
    rows = sorted((r for r in rows if r["epoch"] == last), key=lambda r: r["seed"])
    keys = [k for k in rows[0] if k.endswith("_mse")]
    out = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k in keys}
    out["epoch"] = np.full(len(rows), float(last))
    return out


def evaluate_run(
    ref: RunRef,
    n_episodes: int,
    seed: int = 0,
    behaviors: Sequence[str] | None = None,
    keep_trajectories: bool = True,
    max_steps: int | None = None,
    policy: DrivingPolicy | None = None,
) -> RunEval:
    """Closed-loop episodes of a run: per behaviour, its test (and new-word) episodes and the
    language-sensitivity swaps, in one batched `closed_loop` call per behaviour.

    `policy` drives instead of the run folder's (a hand-written one, say); the expert row
    (`ref.algo == EXPERT`) drives each behaviour's own expert."""
    if policy is None:
        policy = _load(ref)
    cond = "passthrough" if policy is None else policy_conditioning(policy)
    data_seeds = seed_data_seeds(policy) if policy is not None else [0]
    per_seed = cond == "sentence" and len(set(data_seeds)) > 1
    kinds = ["test", "new_word"] if cond == "sentence" else ["test"]
    bids = list(behaviors) if behaviors is not None else _behaviors_of(ref, policy)
    starts = {b: episode_starts(b, n_episodes, seed) for b in bids}
    groups = [] if policy is None else start_groups(bids)
    # Swap plan: test start j of A is told the instruction of the (j mod (k-1))-th other member.
    swaps: dict[str, list[tuple[str, int]]] = {b: [] for b in bids}
    for g in groups:
        for a in g:
            others = [b for b in g if b != a]
            for j in range(n_episodes):
                swaps[others[j % len(others)]].append((a, j))
    out: dict[str, BehaviorEpisodes] = {}
    for b in bids:
        idx = np.arange(n_episodes)
        parts_s: list[np.ndarray] = []
        kind: list[str] = []
        src: list[str] = []
        src_i: list[int] = []
        parts_i: list[Any] = [[] for _ in data_seeds] if per_seed else []
        for k in kinds:
            parts_s.append(starts[b])
            _add_instructions(parts_i, _seed_instructions(cond, b, k, idx, data_seeds), per_seed)
            kind += [k] * n_episodes
            src += [""] * n_episodes
            src_i += [-1] * n_episodes
        if swaps[b]:
            parts_s.append(np.stack([starts[a][j] for a, j in swaps[b]]))
            swapped = _seed_instructions(cond, b, "swap", np.array([j for _, j in swaps[b]]), data_seeds)
            _add_instructions(parts_i, swapped, per_seed)
            kind += ["swap"] * len(swaps[b])
            src += [a for a, _ in swaps[b]]
            src_i += [j for _, j in swaps[b]]
        st = np.concatenate(parts_s)
        pol: DrivingPolicy = Expert(b) if policy is None else policy
        res = closed_loop(
            pol,
            b,
            len(st),
            seed,
            sentences=None if cond in ("none", "passthrough") else parts_i,
            starts=st,
            keep_trajectories=keep_trajectories,
            max_steps=max_steps,
        )
        out[b] = BehaviorEpisodes(b, res, np.array(kind), np.array(src, dtype=object), np.array(src_i))
    seeds = next(iter(out.values())).result.seeds if out else [0]
    offline = _offline(ref)
    epochs = int(offline.pop("epoch", np.zeros(1))[0]) if offline else 0
    return RunEval(ref, cond, seeds, kinds, out, groups, offline, epochs)

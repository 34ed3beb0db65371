"""# Closed-loop tables and figures of the report

`closed_loop_section(out_dir, runs)` evaluates trained runs in closed loop and returns the
report's "Closed-loop evaluation" section (Markdown) and its figures:

1. **success and instruction-following** per algorithm × behaviour × sentence kind
   (test / new-word), each as `mean ± t-half-width (Wilson low–high)`: the mean over
   seeds with the half-width of the 95% Student-t interval across seeds, then the 95%
   Wilson interval over all episodes of all seeds pooled;
2. **failure kinds** (`lcil.evaluate.verifier`);
3. **instructed × executed manoeuvre** at each decision point where behaviours that share
   a start part ways (the Krucza junction, the roundabout, Marszalkowska);
4. **language sensitivity**: every test start of a behaviour is driven once more with the
   instruction of another behaviour that starts on the same lane (the same collection),
   and the verifier judges it against that other behaviour. A policy that ignores its
   instruction drives the same way whatever it is told, so it follows the new instruction
   on at most 1/k of the starts of a group of k behaviours: the **chance level**. We also
   report how often the branch taken *changed* when only the instruction changed (a
   policy blind to language: 0%);
5. **offline against online**: per seed of every run, the offline action MSE logged at its
   last epoch against its closed-loop success (test sentences), with Spearman's ρ;
6. **DAgger**: success without and with DAgger side by side, when runs have DAgger rounds;
7. a figure of closed-loop trajectories on the map, coloured by outcome, per experiment.

Every seed of a run drives the same starts (`closed_loop`'s start stream, seed
`seed`), so algorithms are compared on identical episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lcil.world.behaviors import get_behavior
from lcil.evaluate.closed_loop import ClosedLoopResult, closed_loop, episode_starts, policy_conditioning
from lcil.metrics.intervals import seed_interval, spearman, wilson
from lcil.evaluate.verifier import FAILURE_KINDS, NONE_BRANCH

OUTCOME_COLORS = {
    "success": "#1a9850",
    "wrong_branch": "#f46d43",
    "off_road": "#d73027",
    "stalled": "#762a83",
    "timeout": "#878787",
}
"""Colours of the closed-loop figure, by outcome."""

ALGO_ORDER = ("expert", "bc", "cil", "elcil", "lcil", "elcil-f", "lcil-f")


@dataclass(frozen=True)
class RunRef:
    """One trained run (one algorithm, all its seeds) to evaluate."""

    algo: str
    """Algorithm id ("bc", ..., or "expert" for the reference row)."""
    experiment: str
    """Training experiment id (the run's `--experiment`)."""
    dir: Path | None
    """Run folder (None for the expert)."""
    dagger_round: int = 0
    """0: the ordinary run; k: its k-th DAgger round."""

    @property
    def label(self) -> str:
        from lcil.experiments import ALGO_LABELS

        base = "Expert" if self.algo == "expert" else ALGO_LABELS.get(self.algo, self.algo)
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


# -- evaluation -----------------------------------------------------------------------------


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


def _instructions(cond: str, behavior: str, kind: str, idx: np.ndarray, data_seed: int):
    if cond == "behavior":
        return [behavior] * len(idx)
    if cond != "sentence":
        return [""] * len(idx)
    from lcil.lang import sentences

    pool = sentences(behavior, "test" if kind == "swap" else kind, seed=data_seed)
    return [pool[int(i) % len(pool)] for i in idx]


def _load(ref: RunRef):
    if ref.algo == "expert":
        return None
    from lcil.policy import Policy

    return Policy.load_all(ref.dir)


def experiment_behavior_ids(experiment: str) -> list[str]:
    """Behaviours a run of `experiment` is evaluated on: its training and test-only ones."""
    from lcil.world.behaviors import collection_behaviors
    from lcil.train.data import EXPERIMENTS

    train, test = EXPERIMENTS[experiment]
    return [b.id for c in (train, test) if c for b in collection_behaviors(c)]


def _behaviors_of(ref: RunRef, policy) -> list[str]:
    known = getattr(policy, "behaviors", None)
    return list(known) if known else experiment_behavior_ids(ref.experiment)


def _offline(ref: RunRef) -> dict[str, np.ndarray]:
    if ref.dir is None:
        return {}
    from lcil.train import read_metrics

    rows = read_metrics(ref.dir)
    if not rows:
        return {}
    last = max(r["epoch"] for r in rows)
    rows = sorted((r for r in rows if r["epoch"] == last), key=lambda r: r["seed"])
    keys = [k for k in rows[0] if k.endswith("_mse")]
    out = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k in keys}
    out["epoch"] = np.full(len(rows), float(last))
    return out


def evaluate_run(ref: RunRef, n_episodes: int, seed: int = 0, behaviors: Sequence[str] | None = None,
                 keep_trajectories: bool = True, max_steps: int | None = None, policy=None) -> RunEval:
    """Closed-loop episodes of a run: per behaviour, its test (and new-word) episodes and the
    language-sensitivity swaps, in one batched `closed_loop` call per behaviour.

    `policy` drives instead of the run folder's (a hand-written one, say); the expert row
    (`ref.algo == "expert"`) drives each behaviour's own expert."""
    from lcil.world.expert import Expert

    if policy is None:
        policy = _load(ref)
    cond = "passthrough" if policy is None else policy_conditioning(policy)
    data_seed = int(getattr(policy, "config", {}).get("data_seed", 0)) if policy is not None else 0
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
        parts_s, parts_i, kind, src, src_i = [], [], [], [], []
        for k in kinds:
            parts_s.append(starts[b])
            parts_i += _instructions(cond, b, k, idx, data_seed)
            kind += [k] * n_episodes
            src += [""] * n_episodes
            src_i += [-1] * n_episodes
        if swaps[b]:
            parts_s.append(np.stack([starts[a][j] for a, j in swaps[b]]))
            parts_i += _instructions(cond, b, "swap", np.array([j for _, j in swaps[b]]), data_seed)
            kind += ["swap"] * len(swaps[b])
            src += [a for a, _ in swaps[b]]
            src_i += [j for _, j in swaps[b]]
        st = np.concatenate(parts_s)
        pol = Expert(b) if policy is None else policy
        res = closed_loop(pol, b, len(st), seed, sentences=None if cond in ("none", "passthrough") else parts_i,
                          starts=st, keep_trajectories=keep_trajectories, max_steps=max_steps)
        out[b] = BehaviorEpisodes(b, res, np.array(kind), np.array(src, dtype=object), np.array(src_i))
    seeds = next(iter(out.values())).result.seeds if out else [0]
    offline = _offline(ref)
    epochs = int(offline.pop("epoch", np.zeros(1))[0]) if offline else 0
    return RunEval(ref, cond, seeds, kinds, out, groups, offline, epochs)


# -- numbers ----------------------------------------------------------------------------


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
        if self.n == 0:
            return "–"
        t = seed_interval(self.per_seed)
        w = wilson(self.k, self.n)
        half = (t.high - t.low) / 2
        pm = f" ± {100 * half:.0f}" if np.isfinite(half) else ""
        return f"{100 * self.mean:.0f}{pm} ({100 * w.low:.0f}–{100 * w.high:.0f})"


def rate(ev: RunEval, behaviors: Sequence[str], kind: str, what: str = "success") -> Rate:
    """Rate over several behaviours: per seed the mean over all their episodes of `kind`."""
    mats = [ev.episodes[b].select(kind, what) for b in behaviors if b in ev.episodes]
    mats = [m for m in mats if m.size]
    if not mats:
        return Rate(np.zeros(0), 0, 0)
    m = np.concatenate(mats, axis=1)
    return Rate(m.mean(axis=1), int(m.sum()), int(m.size))


def experiment_behaviors(ev: RunEval) -> list[tuple[str, list[str]]]:
    """(column label, behaviours) the run serves: Multi; or Comp and Amb for a shared run."""
    from lcil.experiments import EXPERIMENTS

    bids = ev.behaviors
    train = [b for b in bids if get_behavior(b).collection != "ambiguous"]
    amb = [b for b in bids if get_behavior(b).collection == "ambiguous"]
    if ev.ref.experiment == "composite-ambiguous":
        return [("Comp", train), ("Amb", amb)] if amb else [("Comp", train)]
    label = EXPERIMENTS[ev.ref.experiment].label if ev.ref.experiment in EXPERIMENTS else ev.ref.experiment
    return [(label, bids)]


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f}%"


def _short(b: str) -> str:
    return b.split("/", 1)[-1]


def _sorted(evals: Sequence[RunEval]) -> list[RunEval]:
    return sorted(evals, key=lambda e: (ALGO_ORDER.index(e.ref.algo) if e.ref.algo in ALGO_ORDER else 99,
                                        e.ref.dagger_round))


def summary_table(evals: Sequence[RunEval]) -> str:
    """Algorithm × (column, kind): success and following over the column's behaviours."""
    cols: list[str] = []
    for ev in evals:
        for label, _ in experiment_behaviors(ev):
            for k in ("test", "new_word"):
                c = label if k == "test" else f"{label} LG"
                if c not in cols:
                    cols.append(c)
    rows = {}
    for ev in _sorted(evals):
        if ev.ref.algo == "expert":
            continue
        for label, bids in experiment_behaviors(ev):
            for k in ev.kinds:
                c = label if k == "test" else f"{label} LG"
                s, f = rate(ev, bids, k, "success"), rate(ev, bids, k, "following")
                rows.setdefault(ev.ref.label, {})[c] = f"{s.cell()} / {f.cell()}"
    out = ["| algorithm | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for name, cells in rows.items():
        out.append(f"| {name} | " + " | ".join(cells.get(c, "–") for c in cols) + " |")
    return "\n".join(out)


def behavior_table(evals: Sequence[RunEval], label: str, what: str) -> str:
    """One column's behaviours: rows algorithm (× kind), cells success or following."""
    sel = [(ev, bids) for ev in _sorted(evals) for lab, bids in experiment_behaviors(ev) if lab == label]
    if not sel:
        return ""
    bids = list(dict.fromkeys(b for _, bs in sel for b in bs))
    out = ["| algorithm | sentences | " + " | ".join(f"`{_short(b)}`" for b in bids) + " | all |",
           "|---|---|" + "---|" * (len(bids) + 1)]
    for ev, mine in sel:
        for k in ev.kinds:
            kind = {"test": "test", "new_word": "new-word"}[k]
            if ev.conditioning == "behavior":
                kind = "(id)"
            elif ev.conditioning in ("none", "passthrough"):
                kind = "(none)"
            cells = [rate(ev, [b], k, what).cell() if b in mine else "–" for b in bids]
            out.append(f"| {ev.ref.label} | {kind} | " + " | ".join(cells) + f" | {rate(ev, mine, k, what).cell()} |")
    return "\n".join(out)


def failure_table(evals: Sequence[RunEval]) -> str:
    """Share of test episodes by outcome, per algorithm and column (all seeds pooled)."""
    kinds = ("success",) + FAILURE_KINDS
    out = ["| algorithm | column | episodes | " + " | ".join(kinds) + " |", "|---|---|---|" + "---|" * len(kinds)]
    for ev in _sorted(evals):
        for label, bids in experiment_behaviors(ev):
            counts = dict.fromkeys(kinds, 0)
            n = 0
            for b in bids:
                e = ev.episodes[b]
                for row in e.result.outcomes:
                    for o, k in zip(row, e.kind):
                        if k == "test":
                            counts[o.failure or "success"] += 1
                            n += 1
            out.append(f"| {ev.ref.label} | {label} | {n} | " + " | ".join(_pct(counts[k] / n if n else np.nan)
                                                                      for k in kinds) + " |")
    return "\n".join(out)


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
    inst = [next(d.branch for d in get_behavior(b).decisions if d.at == node) for b in group]
    labels = list(dict.fromkeys(inst + sorted({x for c in counts.values() for x in c} - set(inst) - {NONE_BRANCH})))
    return node, labels + [NONE_BRANCH], counts


def confusion_tables(evals: Sequence[RunEval]) -> str:
    """Instructed × executed manoeuvre per decision point and algorithm (test sentences)."""
    from lcil.sim.mapfile import load_map

    roadmap = load_map()
    out = []
    for ev in _sorted(evals):
        if ev.ref.algo == "expert" or ev.ref.dagger_round:
            continue
        for g in ev.groups:
            node, labels, counts = confusion(ev, g)
            name = roadmap.junctions[node].name if node in roadmap.junctions else "the roundabout"
            out += [f"**{ev.ref.label}, {name}** (row: instructed behaviour and branch; % of its episodes)", "",
                    "| instructed | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
            for b in g:
                inst = next(d.branch for d in get_behavior(b).decisions if d.at == node)
                tot = sum(counts[b].values())
                cells = [_pct(counts[b].get(x, 0) / tot) if tot else "–" for x in labels]
                cells = [f"**{c}**" if x == inst else c for c, x in zip(cells, labels)]
                out.append(f"| `{_short(b)}` ({inst}) | " + " | ".join(cells) + " |")
            out.append("")
    return "\n".join(out)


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
        return _mrate(*self.mats[name])

    @property
    def chance(self) -> float:
        """1/k: a policy blind to its instruction scores at most this on `following` and
        `follows_swapped`, and exactly this in expectation on `accuracy`."""
        return 1.0 / len(self.group)


def _executed(outcome, node: str):
    return next((d.executed for d in outcome.decisions if d.at == node), None)


def _mrate(m: np.ndarray, valid: np.ndarray | None = None) -> Rate:
    """Rate of a (S, n) bool matrix, optionally over the `valid` entries only (per seed)."""
    if valid is None:
        valid = np.ones_like(m, dtype=bool)
    k, n = (m & valid).sum(axis=1), valid.sum(axis=1)
    per_seed = (k / np.maximum(n, 1))[n > 0]
    return Rate(per_seed.astype(float), int(k.sum()), int(n.sum()))


def sensitivity(ev: RunEval) -> list[Sensitivity]:
    """One `Sensitivity` per start group of a run."""
    out = []
    S = len(ev.seeds)
    for g in ev.groups:
        node = group_node(g)
        fol, dec, cor, sw_f, chg = [], [], [], [], []
        for b in g:
            e = ev.episodes[b]
            inst = next(d.branch for d in get_behavior(b).decisions if d.at == node)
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
        mats = {"following": (cat(fol), ones(cat(fol))), "accuracy": (cat(cor), cat(dec)),
                "follows_swapped": (cat(sw_f), ones(cat(sw_f))), "changed": (cat(chg), ones(cat(chg)))}
        out.append(Sensitivity(tuple(g), node, mats))
    return out


def _pooled(sens: Sequence[Sensitivity], name: str) -> Rate:
    hits = np.concatenate([s.mats[name][0] for s in sens], axis=1)
    counted = np.concatenate([s.mats[name][1] for s in sens], axis=1)
    return _mrate(hits, counted)


def sensitivity_table(evals: Sequence[RunEval]) -> str:
    """Per algorithm and start group: following, branch accuracy and the swap check, with chance."""
    out = ["| algorithm | run | behaviours sharing a start | chance | following | right branch, of those that took "
           "one | new instruction followed (swap) | branch changed (swap) |", "|---|---|---|---|---|---|---|---|"]
    for ev in _sorted(evals):
        if ev.ref.algo == "expert":
            continue
        sens = sensitivity(ev)
        run = "/".join(lab for lab, _ in experiment_behaviors(ev))
        for s in sens:
            names = ", ".join(f"`{_short(b)}`" for b in s.group)
            cells = [s.rate(f).cell() for f in SENSITIVITY_FIELDS]
            out.append(f"| {ev.ref.label} | {run} | {names} | {_pct(s.chance)} | " + " | ".join(cells) + " |")
        if len(sens) > 1:
            n = sum(s.rate("following").n for s in sens)
            chance = sum(s.rate("following").n * s.chance for s in sens) / n if n else float("nan")
            cells = [_pooled(sens, f).cell() for f in SENSITIVITY_FIELDS]
            out.append(f"| {ev.ref.label} | {run} | all groups | {_pct(chance)} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def offline_online(evals: Sequence[RunEval]) -> dict[str, list[tuple[str, float, float]]]:
    """Column → [(run label, offline MSE, closed-loop success)] per seed of every run."""
    out: dict[str, list[tuple[str, float, float]]] = {}
    for ev in _sorted(evals):
        if ev.ref.algo == "expert":
            continue
        shared = "confusion_test_mse" in ev.offline
        for label, bids in experiment_behaviors(ev):
            for k in ev.kinds:
                split = ("confusion_" if shared and label == "Comp" else "") + k
                mse = ev.offline.get(f"{split}_mse")
                if mse is None:
                    continue
                succ = rate(ev, bids, k).per_seed
                col = label if k == "test" else f"{label} LG"
                out.setdefault(col, []).extend((ev.ref.label, float(m), float(s)) for m, s in zip(mse, succ))
    return out


def offline_online_table(points: dict[str, list[tuple[str, float, float]]]) -> str:
    out = ["| column | policies (run × seed) | Spearman's ρ (MSE vs success) | p | lowest-MSE policy's success | "
           "best success |", "|---|---|---|---|---|---|"]
    for col, pts in points.items():
        mse = np.array([p[1] for p in pts])
        suc = np.array([p[2] for p in pts])
        rho, p = spearman(mse, suc)
        i = int(np.argmin(mse))
        j = int(np.argmax(suc))
        rho_s = "– (a constant)" if not np.isfinite(rho) else f"{rho:+.2f}"
        p_s = "–" if not np.isfinite(p) else f"{p:.3f}"
        out.append(f"| {col} | {len(pts)} | {rho_s} | {p_s} | {_pct(suc[i])} ({pts[i][0]}, MSE {mse[i]:.4f}) | "
                   f"{_pct(suc[j])} ({pts[j][0]}, MSE {mse[j]:.4f}) |")
    return "\n".join(out)


def dagger_table(evals: Sequence[RunEval]) -> str:
    base = {(e.ref.algo, e.ref.experiment): e for e in evals if e.ref.dagger_round == 0}
    rows = []
    for ev in _sorted(evals):
        if ev.ref.dagger_round == 0 or (ev.ref.algo, ev.ref.experiment) not in base:
            continue
        b0 = base[(ev.ref.algo, ev.ref.experiment)]
        for label, bids in experiment_behaviors(ev):
            r0, r1 = rate(b0, bids, "test"), rate(ev, bids, "test")
            f0, f1 = rate(b0, bids, "test", "following"), rate(ev, bids, "test", "following")
            rows.append(f"| {b0.ref.label} | {label} | {ev.ref.dagger_round} | {b0.epochs} → {ev.epochs} | "
                        f"{r0.cell()} | {r1.cell()} | {f0.cell()} | {f1.cell()} |")
    if not rows:
        return ""
    head = ["| algorithm | column | rounds | epochs | success without | success with DAgger | following without | "
            "following with DAgger |", "|---|---|---|---|---|---|---|---|"]
    return "\n".join(head + rows)


# -- figures ----------------------------------------------------------------------------


def figure_trajectories(path: Path, evals: Sequence[RunEval], label: str, per_behavior: int = 4,
                        title: str = "") -> Path:
    """Seed 0's test episodes of each run on the map, coloured by outcome."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from lcil.report import save_figure
    from lcil.viz.map import draw_map

    sel = [(ev, bids) for ev in _sorted(evals) for lab, bids in experiment_behaviors(ev) if lab == label]
    n = len(sel)
    ncols = min(3, max(1, n))
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.6 * ncols, 6.0 * nrows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, (ev, bids) in zip(axes.ravel(), sel):
        draw_map(ax, street_names=False)
        counts = dict.fromkeys(OUTCOME_COLORS, 0)
        for b in bids:
            e = ev.episodes[b]
            if e.result.trajectories is None:
                continue
            test = np.flatnonzero(e.kind == "test")[:per_behavior]
            for i in test:
                o = e.result.outcomes[0][i]
                kind = o.failure or "success"
                counts[kind] += 1
                xy = np.asarray(e.result.trajectories[0][i])
                ax.plot(xy[:, 0], xy[:, 1], color=OUTCOME_COLORS[kind], lw=1.6, alpha=0.85, zorder=4)
                ax.plot(xy[-1, 0], xy[-1, 1], "o", color=OUTCOME_COLORS[kind], ms=4, mec="k", mew=0.5, zorder=5)
        ax.set_title(f"{ev.ref.label}: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [Line2D([], [], color=c, lw=3) for c in OUTCOME_COLORS.values()]
    fig.legend(handles, [k.replace("_", " ") for k in OUTCOME_COLORS], loc="lower center", ncol=5, fontsize=9,
               frameon=False, bbox_to_anchor=(0.5, -0.01))
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97 if title else 1))
    return save_figure(fig, path)


def figure_offline_online(path: Path, points: dict[str, list[tuple[str, float, float]]]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lcil.report import save_figure

    cols = list(points)
    fig, axes = plt.subplots(1, max(1, len(cols)), figsize=(4.2 * max(1, len(cols)), 3.8), squeeze=False)
    cmap = plt.get_cmap("tab10")
    names = list(dict.fromkeys(p[0] for pts in points.values() for p in pts))
    for ax, col in zip(axes[0], cols):
        pts = points[col]
        for k, name in enumerate(names):
            xs = [p[1] for p in pts if p[0] == name]
            ys = [100 * p[2] for p in pts if p[0] == name]
            if xs:
                ax.scatter(xs, ys, s=22, color=cmap(k % 10), label=name, alpha=0.85)
        rho, _ = spearman([p[1] for p in pts], [p[2] for p in pts])
        rho_s = "undefined" if not np.isfinite(rho) else f"{rho:+.2f}"
        ax.set_xscale("log")
        ax.set_xlabel("offline test MSE (last epoch)")
        ax.set_ylabel("closed-loop success (%)")
        ax.set_title(f"{col}: Spearman ρ = {rho_s}", fontsize=10)
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)


# -- the section ------------------------------------------------------------------------


def evaluate_runs(refs: Sequence[RunRef], n_episodes: int, seed: int = 0, log=None,
                  max_steps: int | None = None) -> list[RunEval]:
    """`evaluate_run` for every run (the expert's row included if listed)."""
    out = []
    for r in refs:
        if log:
            log(f"closed loop: {r.label} ({r.experiment}), {n_episodes} episodes per behaviour and seed")
        out.append(evaluate_run(r, n_episodes, seed, max_steps=max_steps))
    return out


def closed_loop_section(out_dir: Path, evals: Sequence[RunEval], n_episodes: int, seed: int = 0,
                        figure_prefix: str = "fig_closed_loop") -> tuple[str, list[tuple[str, str]]]:
    """(Markdown body of the "Closed-loop evaluation" section, [(figure file, caption)])."""
    out_dir = Path(out_dir)
    labels = list(dict.fromkeys(lab for ev in evals for lab, _ in experiment_behaviors(ev)
                                if ev.ref.algo != "expert"))
    md = [
        f"Every seed of every run drives **{n_episodes} episodes per behaviour** from fresh starts of the "
        "thesis's start distribution (the same starts for every seed and algorithm; start stream seed "
        f"{seed}), instructed with the behaviour's test sentences (and, for the language models, again with "
        "its new-word sentences; CIL is given the behaviour id, BC nothing). `lcil.evaluate.verifier` judges "
        "each episode: **success** = route completed in order, the car's centre on the road throughout "
        "(both lanes, junction boxes and the roundabout ring count as road), within the time limit "
        "(reference length at 2 px/step + 100 steps); **following** = the instructed branch taken at "
        "every decision point of the route.",
        "",
        "Cells read `mean ± h (lo–hi)` in %: the mean over seeds ± the half-width of the 95% Student-t "
        "interval across seeds, then the 95% Wilson interval over all episodes of all seeds pooled. (Where "
        "seeds count different numbers of episodes, as for *right branch* below, the mean of the seeds' "
        "shares can differ from the pooled share the Wilson interval is about.)",
        "",
        "### Success / instruction-following, over each column's behaviours",
        "",
        summary_table(evals),
        "",
    ]
    for label in labels:
        for what in ("success", "following"):
            t = behavior_table(evals, label, what)
            if t:
                md += [f"### {label}: {what} per behaviour", "", t, ""]
    md += ["### Failure kinds (test sentences, all seeds)", "", failure_table(evals), "",
           "### Instructed × executed manoeuvre (test sentences, all seeds)", "",
           "At the decision point where behaviours that start on the same lane part ways. `none`: the car "
           "never left the decision point (off the road or out of time there) or never reached it.", "",
           confusion_tables(evals), "",
           "### Instruction-following and language sensitivity", "",
           "Behaviours that start on the same lane (same collection) are told apart only by the instruction. "
           "Per group of k such behaviours: **following** (test episodes whose every instructed branch was "
           "taken), **right branch** (of the test episodes that took some branch at the point where the group "
           "parts ways, the share that took the instructed one: crashes before the decision are left out), "
           "and the **swap** check: each test start is driven again with the instruction of another member "
           "(test sentences; CIL: its id), spread evenly over the others, and judged against that member; "
           "**branch changed** compares, start by start and seed by seed, the branch taken with the original "
           "and with the new instruction. **Chance** = 1/k: a policy blind to its instruction drives a start the "
           "same way whatever it is told, so it follows (or follows the swapped instruction) on at most 1/k of "
           "the starts, takes the right branch on 1/k of them in expectation (the instructions are spread "
           "evenly over the group), and never changes branch.", "",
           sensitivity_table(evals), ""]
    figures: list[tuple[str, str]] = []
    points = offline_online(evals)
    if points:
        name = f"{figure_prefix}_offline_online.png"
        figure_offline_online(out_dir / name, points)
        figures.append((name, "Offline test MSE against closed-loop success, one point per seed of each run"))
        md += ["### Offline MSE against closed-loop success", "",
               "One point per seed of each run: its action MSE on the column's test set at the run's last epoch "
               "(where the closed-loop policy comes from; for shared composite runs this is the longer "
               "composite-ambiguous run's end, not Table 8.1's read epoch) against its closed-loop success rate. "
               "A negative ρ means lower MSE goes with more success.", "",
               offline_online_table(points), ""]
    dt = dagger_table(evals)
    if dt:
        md += ["### DAgger", "",
               "Test sentences; the same starts with and without DAgger. Each round also trains more epochs "
               "(warm start), so part of a gain may come from training longer: a plain run trained for as many "
               "epochs separates the two (`lcil train --epochs`).", "", dt, ""]
    for label in labels:
        name = f"{figure_prefix}_{label.lower().replace(' ', '_')}.png"
        figure_trajectories(out_dir / name, evals, label,
                            title=f"Closed-loop episodes ({label}, seed 0, test sentences), coloured by outcome")
        figures.append((name, f"Closed-loop trajectories ({label}), coloured by outcome"))
    return "\n".join(md), figures


# -- `lcil reproduce` -----------------------------------------------------------------------


def _summary_json(evals: Sequence[RunEval]) -> dict:
    """Machine-readable per-seed rates: run → behaviour → kind → {success, following} lists."""
    out: dict = {}
    for ev in evals:
        key = f"{ev.ref.experiment}/{ev.ref.label}"
        d = out.setdefault(key, {"algo": ev.ref.algo, "experiment": ev.ref.experiment, "seeds": ev.seeds,
                                 "dagger_round": ev.ref.dagger_round, "behaviors": {}})
        for b, e in ev.episodes.items():
            for k in ("test", "new_word", "swap"):
                if not (e.kind == k).any():
                    continue
                d["behaviors"].setdefault(b, {})[k] = {
                    "episodes_per_seed": int((e.kind == k).sum()),
                    "success": e.select(k, "success").mean(axis=1).tolist(),
                    "following": e.select(k, "following").mean(axis=1).tolist(),
                }
        d["sensitivity"] = [{"group": list(s.group), "node": s.node, "chance": s.chance,
                             **{f: s.rate(f).per_seed.tolist() for f in SENSITIVITY_FIELDS}} for s in sensitivity(ev)]
    return out


def reproduce_section(out_dir: Path, preset, records, dagger_rounds: int | None = None, seed: int = 0,
                      log=None) -> tuple[str, list[tuple[str, str]]]:
    """What `lcil reproduce` adds: optional DAgger rounds on every run of the grid, the
    closed-loop evaluation of every run (and of the expert), `closed_loop.json`, and the
    report section with its figures. `records` are `lcil.experiments.RunRecord`s."""
    import json

    from lcil.report import write_text_atomic

    say = log or (lambda s: None)
    k = preset.dagger_rounds if dagger_rounds is None else int(dagger_rounds)
    refs = [RunRef("expert", e, None) for e in dict.fromkeys(r.spec.train_experiment for r in records)]
    refs += [RunRef(r.spec.algo, r.spec.train_experiment, r.dir) for r in records]
    if k > 0:
        from lcil.dagger import DaggerConfig, dagger

        # The learner's episodes get the same step limit as the evaluation's (smoke: short).
        dc = DaggerConfig(rounds=k, max_steps=getattr(preset, "closed_loop_max_steps", None))
        only = getattr(preset, "dagger_experiments", None)
        for r in records:
            if only is not None and r.spec.train_experiment not in only:
                continue
            say(f"DAgger: {k} round(s) of {r.dir.name}")
            last = dagger(r.config, r.dir, dagger_config=dc, log=say)
            refs.append(RunRef(r.spec.algo, r.spec.train_experiment, last, dagger_round=k))
    n = preset.closed_loop_episodes
    evals = evaluate_runs(refs, n, seed, log=say, max_steps=getattr(preset, "closed_loop_max_steps", None))
    write_text_atomic(Path(out_dir) / "closed_loop.json", json.dumps(_summary_json(evals), indent=1) + "\n")
    return closed_loop_section(out_dir, evals, n, seed)

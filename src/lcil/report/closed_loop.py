"""# The report's "Closed-loop evaluation" section: tables, figures and closed_loop.json

`closed_loop_section(out_dir, evals, n_episodes, seed)` turns evaluated runs
(`lcil.evaluate.suite.evaluate_run`) into the section's Markdown and its figures:

1. **success and instruction-following** per algorithm × behaviour × sentence kind
   (test / new-word), each as `mean ± t-half-width (pooled Wilson low–high)` (`lcil.evaluate.rates.Rate`);
2. **failure kinds** (`lcil.evaluate.verifier`);
3. **instructed × executed manoeuvre** at each decision point where behaviours that share
   a start part ways (the Krucza junction, the roundabout, Marszalkowska);
4. **language sensitivity** against its chance level 1/k (`lcil.evaluate.rates.Sensitivity`);
5. **offline against online**: per seed of every run, the offline action MSE logged at its
   last epoch against its closed-loop success (test sentences), with Spearman's ρ;
6. **DAgger**: success without and with DAgger side by side, when runs have DAgger rounds;
7. a figure of closed-loop trajectories on the map, coloured by outcome, per experiment.

`summary_json(evals)` is the machine-readable `closed_loop.json` beside the report.
Everything here renders numbers computed in `lcil.evaluate`; it drives no car.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from lcil.evaluate.rates import (
    OUTCOMES,
    SENSITIVITY_FIELDS,
    Rate,
    confusion,
    experiment_behaviors,
    in_row_order,
    instructed_branch,
    offline_online,
    outcome_counts,
    pooled_rate,
    rate,
    sensitivity,
)
from lcil.evaluate.suite import EXPERT, RunEval
from lcil.metrics.intervals import binomial_pvalue, spearman
from lcil.registry import ALGORITHMS
from lcil.sim.mapfile import load_map
from lcil.viz.figures import save_figure
from lcil.viz.map import draw_map
from lcil.viz.style import OUTCOME_COLORS, short_behavior


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f}%"


# -- tables ---------------------------------------------------------------------------------


def summary_table(evals: Sequence[RunEval]) -> str:
    """Algorithm × (column, kind): success and following over the column's behaviours."""
    cols: list[str] = []
    for ev in evals:
        for label, _ in experiment_behaviors(ev):
            for k in ("test", "new_word"):
                c = label if k == "test" else f"{label} LG"
                if c not in cols:
                    cols.append(c)
    rows: dict[str, dict[str, str]] = {}
    for ev in in_row_order(evals):
        if ev.ref.algo == EXPERT:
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
    sel = [(ev, bids) for ev in in_row_order(evals) for lab, bids in experiment_behaviors(ev) if lab == label]
    if not sel:
        return ""
    bids = list(dict.fromkeys(b for _, bs in sel for b in bs))
    out = [
        "| algorithm | sentences | " + " | ".join(f"`{short_behavior(b)}`" for b in bids) + " | all |",
        "|---|---|" + "---|" * (len(bids) + 1),
    ]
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
    out = ["| algorithm | column | episodes | " + " | ".join(OUTCOMES) + " |", "|---|---|---|" + "---|" * len(OUTCOMES)]
    for ev in in_row_order(evals):
        for label, bids in experiment_behaviors(ev):
            counts, n = outcome_counts(ev, bids, "test")
            out.append(
                f"| {ev.ref.label} | {label} | {n} | "
                + " | ".join(_pct(counts[k] / n if n else np.nan) for k in OUTCOMES)
                + " |"
            )
    return "\n".join(out)


def confusion_tables(evals: Sequence[RunEval]) -> str:
    """Instructed × executed manoeuvre per decision point and algorithm (test sentences)."""
    roadmap = load_map()
    out = []
    for ev in in_row_order(evals):
        if ev.ref.algo == EXPERT or ev.ref.dagger_round:
            continue
        for g in ev.groups:
            node, labels, counts = confusion(ev, g)
            name = roadmap.junctions[node].name if node in roadmap.junctions else "the roundabout"
            out += [
                f"**{ev.ref.label}, {name}** (row: instructed behaviour and branch; % of its episodes)",
                "",
                "| instructed | " + " | ".join(labels) + " |",
                "|---|" + "---|" * len(labels),
            ]
            for b in g:
                inst = instructed_branch(b, node)
                tot = sum(counts[b].values())
                cells = [_pct(counts[b].get(x, 0) / tot) if tot else "–" for x in labels]
                cells = [f"**{c}**" if x == inst else c for c, x in zip(cells, labels)]
                out.append(f"| `{short_behavior(b)}` ({inst}) | " + " | ".join(cells) + " |")
            out.append("")
    return "\n".join(out)


def sensitivity_table(evals: Sequence[RunEval]) -> str:
    """Per algorithm and start group: following, branch accuracy and the swap check, with chance."""
    out = [
        "| algorithm | run | behaviours sharing a start | chance | following | right branch, of those that took "
        "one | right branch against chance: k/n, binomial p | new instruction followed (swap) | branch changed "
        "(swap) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for ev in in_row_order(evals):
        if ev.ref.algo == EXPERT:
            continue
        sens = sensitivity(ev)
        run = "/".join(lab for lab, _ in experiment_behaviors(ev))
        for s in sens:
            names = ", ".join(f"`{short_behavior(b)}`" for b in s.group)
            cells = [s.rate(f).cell() for f in SENSITIVITY_FIELDS]
            cells.insert(2, _chance_test(s.rate("accuracy"), s.chance))
            out.append(f"| {ev.ref.label} | {run} | {names} | {_pct(s.chance)} | " + " | ".join(cells) + " |")
        if len(sens) > 1:
            n = sum(s.rate("following").n for s in sens)
            chance = sum(s.rate("following").n * s.chance for s in sens) / n if n else float("nan")
            cells = [pooled_rate(sens, f).cell() for f in SENSITIVITY_FIELDS]
            # the groups' chance rates differ: the pooled count is tested against their mean weighted by the
            # episodes that took a branch in each (the expected hits of a blind policy, divided by n)
            n_acc = sum(s.rate("accuracy").n for s in sens)
            chance_acc = sum(s.rate("accuracy").n * s.chance for s in sens) / n_acc if n_acc else float("nan")
            cells.insert(2, _chance_test(pooled_rate(sens, "accuracy"), chance_acc))
            out.append(f"| {ev.ref.label} | {run} | all groups | {_pct(chance)} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _chance_test(r: Rate, chance: float) -> str:
    """`38/100, p = 0.310`: hits of the episodes that took a branch, and the exact binomial test of
    that count against `chance` (two-sided; every seed's episodes pooled, so it tests the pooled
    rate, not the algorithm across seeds)."""
    if r.n == 0 or not np.isfinite(chance):
        return "–"
    p = binomial_pvalue(r.k, r.n, chance)
    return f"{r.k}/{r.n}, " + ("p < 0.001" if p < 1e-3 else f"p = {p:.3f}")


def offline_online_table(points: dict[str, list[tuple[str, float, float]]]) -> str:
    """Per column: Spearman's ρ of offline MSE against closed-loop success, and the extremes."""
    out = [
        "| column | policies (run × seed) | Spearman's ρ (MSE vs success) | p | lowest-MSE policy's success | "
        "best success |",
        "|---|---|---|---|---|---|",
    ]
    for col, pts in points.items():
        mse = np.array([p[1] for p in pts])
        suc = np.array([p[2] for p in pts])
        rho, p = spearman(mse, suc)
        i = int(np.argmin(mse))
        j = int(np.argmax(suc))
        rho_s = "– (a constant)" if not np.isfinite(rho) else f"{rho:+.2f}"
        p_s = "–" if not np.isfinite(p) else f"{p:.3f}"
        out.append(
            f"| {col} | {len(pts)} | {rho_s} | {p_s} | {_pct(suc[i])} ({pts[i][0]}, MSE {mse[i]:.4f}) | "
            f"{_pct(suc[j])} ({pts[j][0]}, MSE {mse[j]:.4f}) |"
        )
    return "\n".join(out)


def dagger_table(evals: Sequence[RunEval]) -> str:
    """Success and following of each run without and with its DAgger rounds ("" if none)."""
    base = {(e.ref.algo, e.ref.experiment): e for e in evals if e.ref.dagger_round == 0}
    rows = []
    for ev in in_row_order(evals):
        if ev.ref.dagger_round == 0 or (ev.ref.algo, ev.ref.experiment) not in base:
            continue
        b0 = base[(ev.ref.algo, ev.ref.experiment)]
        for label, bids in experiment_behaviors(ev):
            r0, r1 = rate(b0, bids, "test"), rate(ev, bids, "test")
            f0, f1 = rate(b0, bids, "test", "following"), rate(ev, bids, "test", "following")
            rows.append(
                f"| {b0.ref.label} | {label} | {ev.ref.dagger_round} | {b0.epochs} → {ev.epochs} | "
                f"{r0.cell()} | {r1.cell()} | {f0.cell()} | {f1.cell()} |"
            )
    if not rows:
        return ""
    head = [
        "| algorithm | column | rounds | epochs | success without | success with DAgger | following without | "
        "following with DAgger |",
        "|---|---|---|---|---|---|---|---|",
    ]
    return "\n".join(head + rows)


# -- figures --------------------------------------------------------------------------------


def figure_trajectories(
    path: Path, evals: Sequence[RunEval], label: str, per_behavior: int = 4, title: str = ""
) -> Path:
    """Seed 0's test episodes of each run on the map, coloured by outcome."""
    sel = [(ev, bids) for ev in in_row_order(evals) for lab, bids in experiment_behaviors(ev) if lab == label]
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
    fig.legend(
        handles,
        [k.replace("_", " ") for k in OUTCOME_COLORS],
        loc="lower center",
        ncol=5,
        fontsize=9,
        frameon=False,
        bbox_to_anchor=(0.5, -0.01),
    )
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97 if title else 1))
    return save_figure(fig, path)


def figure_offline_online(path: Path, points: dict[str, list[tuple[str, float, float]]]) -> Path:
    """One panel per column: offline test MSE against closed-loop success, a point per seed of each run."""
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


# -- the section ----------------------------------------------------------------------------


def _beyond_lines(evals: Sequence[RunEval]) -> list[str]:
    names = list(
        dict.fromkeys(
            ALGORITHMS[ev.ref.algo].label
            for ev in evals
            if ev.ref.algo in ALGORITHMS and not ALGORITHMS[ev.ref.algo].thesis
        )
    )
    if not names:
        return []
    return [
        f"{', '.join(names)}: not a learner of the thesis (beyond the thesis), in the rows after the thesis's "
        "learners; it reads every sentence through a frozen pretrained encoder.",
        "",
    ]


def closed_loop_section(
    out_dir: Path, evals: Sequence[RunEval], n_episodes: int, seed: int = 0, figure_prefix: str = "fig_closed_loop"
) -> tuple[str, list[tuple[str, str]]]:
    """(Markdown body of the "Closed-loop evaluation" section, [(figure file, caption)])."""
    out_dir = Path(out_dir)
    labels = list(dict.fromkeys(lab for ev in evals for lab, _ in experiment_behaviors(ev) if ev.ref.algo != EXPERT))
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
        "Cells read `mean ± h (pooled lo–hi)` in %: the headline is the mean over seeds ± the half-width "
        "of the 95% Student-t interval across seeds (the seeds are the independent replications); in "
        "brackets, labelled pooled, the 95% Wilson interval over all episodes of all seeds pooled, which "
        "treats every episode as independent and is narrower than the seeds justify. (Where seeds count "
        "different numbers of episodes, as for *right branch* below, the mean of the seeds' shares can "
        "differ from the pooled share the Wilson interval is about.)",
        "",
        *_beyond_lines(evals),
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
    md += [
        "### Failure kinds (test sentences, all seeds)",
        "",
        failure_table(evals),
        "",
        "### Instructed × executed manoeuvre (test sentences, all seeds)",
        "",
        "At the decision point where behaviours that start on the same lane part ways. `none`: the car "
        "never left the decision point (off the road or out of time there) or never reached it.",
        "",
        confusion_tables(evals),
        "",
        "### Instruction-following and language sensitivity",
        "",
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
        "evenly over the group), and never changes branch. Whether *right branch* is at chance is a test, "
        "not a reading of the numbers: the hits of the episodes that took a branch (every seed's together) "
        "against 1/k, SciPy's exact two-sided binomial test, its p-value printed (for all groups, against "
        "the groups' chance rates weighted by their episodes); p ≥ 0.05 does not show the choice is blind, "
        "only that these episodes cannot tell it from chance.",
        "",
        sensitivity_table(evals),
        "",
    ]
    figures: list[tuple[str, str]] = []
    points = offline_online(evals)
    if points:
        name = f"{figure_prefix}_offline_online.png"
        figure_offline_online(out_dir / name, points)
        figures.append((name, "Offline test MSE against closed-loop success, one point per seed of each run"))
        md += [
            "### Offline MSE against closed-loop success",
            "",
            "One point per seed of each run: its action MSE on the column's test set at the run's last epoch "
            "(where the closed-loop policy comes from; for shared composite runs this is the longer "
            "composite-ambiguous run's end, not Table 8.1's read epoch) against its closed-loop success rate. "
            "A negative ρ means lower MSE goes with more success.",
            "",
            offline_online_table(points),
            "",
        ]
    dt = dagger_table(evals)
    if dt:
        md += [
            "### DAgger",
            "",
            "Test sentences; the same starts with and without DAgger. Each round also trains more epochs "
            "(warm start), so part of a gain may come from training longer: a plain run trained for as many "
            "epochs separates the two (`lcil train --epochs`).",
            "",
            dt,
            "",
        ]
    for label in labels:
        name = f"{figure_prefix}_{label.lower().replace(' ', '_')}.png"
        figure_trajectories(
            out_dir / name,
            evals,
            label,
            title=f"Closed-loop episodes ({label}, seed 0, test sentences), coloured by outcome",
        )
        figures.append((name, f"Closed-loop trajectories ({label}), coloured by outcome"))
    return "\n".join(md), figures


def summary_json(evals: Sequence[RunEval]) -> dict:
    """Machine-readable per-seed rates: run → behaviour → kind → {success, following} lists."""
    out: dict = {}
    for ev in evals:
        key = f"{ev.ref.experiment}/{ev.ref.label}"
        d = out.setdefault(
            key,
            {
                "algo": ev.ref.algo,
                "experiment": ev.ref.experiment,
                "seeds": ev.seeds,
                "dagger_round": ev.ref.dagger_round,
                "behaviors": {},
            },
        )
        for b, e in ev.episodes.items():
            for k in ("test", "new_word", "swap"):
                if not (e.kind == k).any():
                    continue
                d["behaviors"].setdefault(b, {})[k] = {
                    "episodes_per_seed": int((e.kind == k).sum()),
                    "success": e.select(k, "success").mean(axis=1).tolist(),
                    "following": e.select(k, "following").mean(axis=1).tolist(),
                }
        d["sensitivity"] = [
            {
                "group": list(s.group),
                "node": s.node,
                "chance": s.chance,
                **{f: s.rate(f).per_seed.tolist() for f in SENSITIVITY_FIELDS},
            }
            for s in sensitivity(ev)
        ]
    return out

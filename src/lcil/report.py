"""# Figures and the report of `lcil reproduce`

Everything here turns numbers that are already computed into pictures and Markdown; it
trains nothing and loads no model. The figures follow chapter 8 of the thesis:

| file | thesis | what |
|---|---|---|
| `fig06_map.png` | Fig. 6 | the map with expert routes |
| `fig07_multi.png` … `fig11_ambiguous_lg.png` | Figs. 7–11 | test MSE per epoch, 95% t-bands |
| `fig12_bleu.png` | Fig. 12 | BLEU per epoch for L-CIL and L-CIL f |
| `fig13_tsne.png`, `fig14_tsne_frozen.png` | Figs. 13–14 | t-SNE of test-sentence embeddings |
| `fig15_rollouts_multi.png` … `fig17_rollouts_ambiguous.png` | Figs. 15–17 | rollouts on the map |

Figures are matplotlib (Agg backend) PNGs written atomically. Colours are fixed per
algorithm and per behaviour so the same method looks the same in every figure.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lcil.metrics.stats import Cell, t_interval  # noqa: E402
from lcil.files import atomic_path, atomic_write_text  # noqa: E402
from lcil.experiments import ALGO_LABELS  # noqa: E402

ALGO_COLORS: Mapping[str, str] = {
    "bc": "#222222",
    "cil": "#1f77b4",
    "elcil": "#ff7f0e",
    "lcil": "#2ca02c",
    "elcil-f": "#d62728",
    "lcil-f": "#9467bd",
}
"""One colour per algorithm, in every figure."""

BEHAVIOR_COLORS: Mapping[str, str] = {
    "multi/straight_to_roundabout": "#1f77b4",
    "multi/right_at_krucza": "#ff7f0e",
    "multi/left_at_krucza": "#2ca02c",
    "multi/uturn_at_krucza": "#d62728",
    "multi/roundabout_first_exit": "#9467bd",
    "multi/roundabout_second_exit": "#8c564b",
    "composite/u_shape": "#e377c2",
    "composite/second_right": "#17becf",
    "ambiguous/second_left": "#3cb521",  # the thesis draws the ambiguous behaviour (light) green
}
"""One colour per behaviour id, in every figure."""

DPI = 110


def short_behavior(bid: str) -> str:
    """`composite/u_shape` → `u_shape` (legend text)."""
    return bid.split("/", 1)[-1]


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Write `fig` as PNG atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=DPI, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return path


# --- learning curves (Figs. 7–11) and BLEU (Fig. 12) -------------------------------


@dataclass
class CurvePanel:
    """One panel of curves: each entry is a (seeds, epochs) array drawn as mean ± 95% t-band."""

    title: str
    """Panel title."""
    curves: Mapping[str, np.ndarray]
    """Key (algorithm id or any label) → values of shape (seeds, epochs)."""
    ylabel: str = "test MSE"
    """Y axis label."""
    colors: Mapping[str, str] = field(default_factory=lambda: ALGO_COLORS)
    """Key → colour."""
    labels: Mapping[str, str] = field(default_factory=lambda: ALGO_LABELS)
    """Key → legend text (falls back to the key)."""
    log: bool | None = None
    """Log y axis; None picks it when the curves span more than 20×."""
    errorbars: bool = False
    """Draw vertical bars at each epoch instead of a shaded band (the thesis's Fig. 12)."""


def _draw_curves(ax: plt.Axes, panel: CurvePanel) -> None:
    lows = []
    highs = []
    for key, values in panel.curves.items():
        v = np.asarray(values, dtype=np.float64)
        if v.ndim == 1:
            v = v[None]
        iv = t_interval(v, axis=0)
        x = np.arange(1, v.shape[1] + 1)
        color = panel.colors.get(key)
        label = f"{panel.labels.get(key, key)} (n={v.shape[0]})"
        if panel.errorbars:
            yerr = None if iv.n < 2 else iv.half_width
            ax.errorbar(x, iv.mean, yerr=yerr, color=color, label=label, lw=1.6, capsize=2, elinewidth=0.8)
        else:
            ax.plot(x, iv.mean, color=color, label=label, lw=1.8)
            if iv.n >= 2:
                # on a log axis a band reaching below zero is drawn down to the axis' bottom
                low = np.maximum(iv.low, 1e-12) if panel.log is not False else iv.low
                ax.fill_between(x, low, iv.high, color=color, alpha=0.2, lw=0)
        lows.append(np.nanmin(iv.mean))
        highs.append(np.nanmax(iv.mean))
    log = panel.log
    if log is None and lows:
        lo = max(min(lows), 1e-12)
        log = bool(max(highs) / lo > 20.0)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=max(min(lows), 1e-12) / 3)
    elif lows and min(lows) >= 0:
        ax.set_ylim(bottom=0)  # an MSE or a BLEU is never negative, whatever a t-band says
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(panel.title, fontsize=11)
    ax.set_xlabel("epoch")
    ax.set_ylabel(panel.ylabel)
    ax.grid(alpha=0.3)
    if panel.curves:
        ax.legend(fontsize=8, loc="best")
    else:
        ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)


def figure_curves(path: Path, panels: Sequence[CurvePanel], suptitle: str = "") -> Path:
    """Side-by-side curve panels in one PNG."""
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(5.6 * n, 4.2), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        _draw_curves(ax, panel)
    if suptitle:
        fig.suptitle(suptitle, fontsize=12)
    fig.tight_layout()
    return save_figure(fig, path)


# --- t-SNE (Figs. 13–14) -----------------------------------------------------------


@dataclass
class ScatterPanel:
    """A 2-D projection of sentence embeddings, one point per sentence."""

    title: str
    """Panel title."""
    xy: np.ndarray
    """(N, 2) projected points."""
    labels: Sequence[str]
    """Behaviour id of each point."""


def figure_tsne(path: Path, panels: Sequence[ScatterPanel], suptitle: str = "") -> Path:
    """Scatter panels coloured by behaviour, the ambiguous behaviour drawn on top."""
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(5.4 * n, 5.0), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        xy = np.asarray(panel.xy, dtype=np.float64)
        lab = np.asarray(list(panel.labels))
        order = sorted(dict.fromkeys(lab.tolist()), key=lambda b: b.startswith("ambiguous"))
        for bid in order:
            m = lab == bid
            ax.scatter(
                xy[m, 0],
                xy[m, 1],
                s=28 if bid.startswith("ambiguous") else 20,
                c=BEHAVIOR_COLORS.get(bid, "#777777"),
                edgecolors="k" if bid.startswith("ambiguous") else "none",
                linewidths=0.4,
                label=f"{short_behavior(bid)} ({int(m.sum())})",
                alpha=0.85,
            )
        for text in ax.texts:  # street names of streets outside a zoomed view
            text.set_clip_on(True)
        ax.set_title(panel.title, fontsize=11)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=8, loc="best")
    if suptitle:
        fig.suptitle(suptitle, fontsize=12)
    fig.tight_layout()
    return save_figure(fig, path)


# --- rollouts on the map (Figs. 15–17) ---------------------------------------------


@dataclass
class Track:
    """One car's path."""

    xy: np.ndarray
    """(T, 2) positions, pixels (extra columns are ignored)."""
    color: str
    """Line colour."""
    outcome: str = ""
    """"success" | "off_road" | "timeout" (marks the end point)."""


@dataclass
class RolloutPanel:
    """One map panel with the tracks of one or more rollouts."""

    title: str
    """Panel title (e.g. the algorithm)."""
    tracks: Sequence[Track]
    """Policy rollouts."""
    captions: Sequence[tuple[str, str]] = ()
    """(colour, text) lines under the panel: the instruction each colour was given."""
    reference: Sequence[np.ndarray] = ()
    """Expert paths drawn thin and dashed for comparison."""


_END_MARKERS = {"success": "o", "off_road": "x", "timeout": "s"}


def figure_rollouts(
    path: Path,
    panels: Sequence[RolloutPanel],
    zoom: tuple[float, float, float, float] | None = None,
    draw_map: Callable[[plt.Axes], None] | None = None,
    suptitle: str = "",
    ncols: int = 3,
    auto_zoom: float = 0.0,
) -> Path:
    """Rollouts drawn on the map; `zoom` = (xmin, xmax, ymin, ymax) in pixels, or, with
    `auto_zoom` > 0, the tracks' bounding box plus that many pixels."""
    if draw_map is None:
        from lcil.viz.map import draw_map as _dm

        def draw_map(ax):  # noqa: E306 - the shipped map, street names only when not zoomed
            _dm(ax, street_names=zoom is None)

    n = len(panels)
    ncols = max(1, min(ncols, n))
    nrows = -(-n // ncols)
    size = 9.0 if ncols == 1 else 6.2  # inches per panel
    wrap = int(size * 11)
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, (size + 0.3) * nrows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, panel in zip(axes.ravel(), panels):
        draw_map(ax)
        for ref in panel.reference:
            ref = np.asarray(ref)
            ax.plot(ref[:, 0], ref[:, 1], color="#555555", lw=1.0, ls="--", alpha=0.7, zorder=3)
        for tr in panel.tracks:
            xy = np.asarray(tr.xy)
            if len(xy) == 0:
                continue
            ax.plot(xy[:, 0], xy[:, 1], color=tr.color, lw=2.0, alpha=0.9, zorder=4)
            ax.plot(xy[0, 0], xy[0, 1], marker="^", color=tr.color, ms=6, zorder=5)
            if tr.outcome in _END_MARKERS:
                ax.plot(xy[-1, 0], xy[-1, 1], marker=_END_MARKERS[tr.outcome], color=tr.color,
                        mec="k", ms=7, zorder=5)
        box = zoom
        if box is None and auto_zoom:
            pts = [np.asarray(t.xy)[:, :2] for t in panel.tracks if len(t.xy)]
            pts += [np.asarray(r)[:, :2] for r in panel.reference if len(r)]
            if pts:
                allp = np.concatenate(pts)
                (x0, y0), (x1, y1) = allp.min(0) - auto_zoom, allp.max(0) + auto_zoom
                box = (x0, x1, y0, y1)
        if box is not None:
            x0, x1, y0, y1 = box
            if auto_zoom and zoom is None:  # never past the map drawn by draw_map
                (mx0, mx1), (my0, my1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
                x0, x1, y0, y1 = max(x0, mx0), min(x1, mx1), max(y0, my0), min(y1, my1)
            ax.set_xlim(x0, x1)
            # keep whatever vertical orientation draw_map chose (screen y grows downwards)
            if ax.yaxis_inverted():
                ax.set_ylim(y1, y0)
            else:
                ax.set_ylim(y0, y1)
        for text in ax.texts:  # street names of streets outside a zoomed view
            text.set_clip_on(True)
        ax.set_title(panel.title, fontsize=11)
        ax.set_xticks([])
        ax.set_yticks([])
        if panel.captions:
            from matplotlib.lines import Line2D

            handles = [Line2D([], [], color=c or "k", lw=3) for c, _ in panel.captions]
            texts = [textwrap.fill(t, wrap) for _, t in panel.captions]
            ax.legend(handles, texts, loc="upper left", bbox_to_anchor=(0.0, -0.01), fontsize=8.5,
                      frameon=False, handlelength=1.5, borderaxespad=0.0)
    legend = "▲ start   ● route completed   ✕ left the road   ■ time-out   (dashed: the expert from the same start)"
    fig.suptitle(f"{suptitle}\n{legend}" if suptitle else legend, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (6.6 * nrows)))  # room for the marker legend
    return save_figure(fig, path)


# --- Table 8.1 ---------------------------------------------------------------------

THESIS_TABLE_81: Mapping[str, Mapping[str, str]] = {
    # Thesis Table 8.1 as printed (mean action MSE at the end of training; * = differs
    # significantly from the column's lowest mean). Columns as in `lcil.experiments.COLUMNS`.
    "bc": {"Multi": "0.062*", "Comp": "0.014*", "Amb": "0.028"},
    "cil": {"Multi": "0.021", "Comp": "0.008", "Amb": "1.064*"},
    "elcil": {"Multi": "0.017", "Multi LG": "0.022", "Comp": "0.016*", "Comp LG": "0.075*",
              "Amb": "0.101*", "Amb LG": "0.116*"},
    "lcil": {"Multi": "0.029*", "Multi LG": "0.032*", "Comp": "0.015*", "Comp LG": "0.098*",
             "Amb": "0.057*", "Amb LG": "0.069*"},
    "elcil-f": {"Comp": "0.014*", "Comp LG": "0.056", "Amb": "0.034", "Amb LG": "0.034"},
    "lcil-f": {"Comp": "0.015*", "Comp LG": "0.033", "Amb": "0.033", "Amb LG": "0.038"},
}


def _thesis_value(algo: str, col: str) -> float | None:
    s = THESIS_TABLE_81.get(algo, {}).get(col)
    return None if s is None else float(s.rstrip("*"))


def thesis_table_markdown(columns: Sequence[str], algos: Sequence[str]) -> str:
    """The thesis's Table 8.1 with its lowest mean per column in bold."""
    best = {}
    for c in columns:
        vals = {a: _thesis_value(a, c) for a in algos if _thesis_value(a, c) is not None}
        best[c] = min(vals, key=vals.get) if vals else None
    rows = ["| thesis | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for a in algos:
        cells = []
        for c in columns:
            s = THESIS_TABLE_81.get(a, {}).get(c)
            if s is None:
                cells.append("–")
            else:
                cells.append(f"**{s}**" if best[c] == a else s)
        rows.append(f"| {ALGO_LABELS[a]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "nan"
    if x == 0.0:
        return "0"
    if abs(x) >= 0.01:
        return f"{x:.3f}"
    return f"{x:.2g}"


def table_markdown(marked: Mapping[str, Mapping[str, Cell]], columns: Sequence[str],
                   algos: Sequence[str]) -> str:
    """Our Table 8.1: mean ± 95% half-width; lowest mean bold; * where Welch p < 0.05
    against it. `marked[column][algo]` comes from `lcil.metrics.stats.mark_column`."""
    rows = ["| ours | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for a in algos:
        cells = []
        for c in columns:
            cell = marked.get(c, {}).get(a)
            if cell is None:
                cells.append("–")
                continue
            m = _fmt(cell.mean)
            m = f"**{m}**" if cell.best else m
            star = "*" if cell.significant else ""
            hw = "" if not np.isfinite(cell.half_width) else f" ± {_fmt(cell.half_width)}"
            cells.append(f"{m}{star}{hw}")
        rows.append(f"| {ALGO_LABELS[a]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


# --- findings of chapter 8 ---------------------------------------------------------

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


def _mean(x) -> float:
    return float(np.mean(np.asarray(x, dtype=np.float64)))


def _paired_p(a, b) -> float:
    """Two-sided paired t-test p-value (seed i of `a` with seed i of `b`)."""
    from scipy import stats as st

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
    from lcil.metrics.stats import welch_pvalue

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
    parts = ", ".join(f"{ALGO_LABELS[a]} {_fmt(_mean(v))} ({_p(ps[a])})" for a, v in others.items())
    f.evidence = f"Multi: BC {_fmt(_mean(bc))} against {parts} (Welch, BC vs each)."
    return f


def finding_conditional_close(finals: Mapping[str, Mapping[str, np.ndarray]],
                              max_ratio: float = 2.0) -> Finding:
    """The conditional methods' means lie within `max_ratio` of each other on Multi and Comp."""
    f = Finding(
        "Conditional methods close to one another",
        "CIL, EL-CIL and L-CIL (and the frozen variants) perform similarly on the confusion "
        "experiments; L-CIL's curve lies largely inside CIL's interval (Multi 0.017–0.029, "
        "1.7×; Comp 0.008–0.016, 2.0×).",
        NOT_MEASURED,
        "",
        f"In both Multi and Comp, the largest conditional mean is at most {max_ratio:g}× the "
        "smallest (the thesis's own spread: 1.7× and 2.0×); one column only: partly.",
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
        oks.append(ratio <= max_ratio)
        lines.append(
            f"{c}: " + ", ".join(f"{ALGO_LABELS[a]} {_fmt(m)}" for a, m in means.items())
            + f" → spread {ratio:.2f}×"
        )
    if not oks:
        f.evidence = "No conditional runs in Multi or Comp."
        return f
    f.status = REPRODUCED if all(oks) and len(oks) == 2 else PARTLY if any(oks) else NOT_REPRODUCED
    f.evidence = "; ".join(lines) + "."
    return f


def finding_cil_fails_ambiguous(finals: Mapping[str, Mapping[str, np.ndarray]]) -> Finding:
    """CIL has the highest Amb MSE, significantly above the best (Welch)."""
    from lcil.metrics.stats import welch_pvalue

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
    best = min(means, key=means.get)
    highest = max(means, key=means.get) == "cil"
    p = welch_pvalue(col["cil"], col[best])
    f.status = REPRODUCED if highest and p < 0.05 else PARTLY if highest else NOT_REPRODUCED
    others = ", ".join(f"{ALGO_LABELS[a]} {_fmt(m)}" for a, m in means.items() if a != "cil")
    f.evidence = (f"Amb: CIL {_fmt(means['cil'])} ({means['cil'] / means[best]:.1f}× the best, "
                  f"{ALGO_LABELS[best]}; Welch {_p(p)}); others: {others}.")
    return f


def finding_freezing_helps(finals: Mapping[str, Mapping[str, np.ndarray]]) -> Finding:
    """Frozen variants have lower MSE than their unfrozen versions on Comp LG, Amb, Amb LG."""
    from lcil.metrics.stats import welch_pvalue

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
            rows.append(f"{c}: {ALGO_LABELS[base]} {_fmt(mb)} → {ALGO_LABELS[frozen]} {_fmt(mf)} ({_p(p)})")
    if not rows:
        f.evidence = "No frozen/unfrozen pairs were run."
        return f
    n = len(rows)
    f.status = (REPRODUCED if lower == n and sig >= n / 2 else PARTLY if lower >= 2 * n / 3
                else NOT_REPRODUCED)
    f.evidence = f"Frozen lower in {lower}/{n}, significantly in {sig}/{n}. " + "; ".join(rows) + "."
    return f


def finding_ambiguous_embeddings(distances: Mapping[str, Mapping[str, np.ndarray]],
                                 near: str = "composite/u_shape",
                                 far: str = "composite/second_right") -> Finding:
    """L-CIL's ambiguous-sentence embeddings lie nearer the u-shape centroid (paired t), and
    relatively nearer than EL-CIL's (Welch on the per-seed ratios)."""
    from lcil.metrics.stats import welch_pvalue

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

    def name(a):
        return ALGO_LABELS.get(a, a)

    text = [f"{name(a)}: d_u {_mean(dn):.3f}, d_r {_mean(df):.3f} (ratio {_mean(dn / df):.2f}"
            + (f"; nearer u-shape in {np.mean(dn < df):.0%} of {dn.size} seeds; paired {_p(p)})" if dn.size > 1 else ")")
            for a, (dn, df, p) in rows.items()]
    if "lcil" in rows:
        dn, df, p = rows["lcil"]
        a_ok = _mean(dn) < _mean(df) and p < 0.05
        b_ok = False
        if "elcil" in rows:
            en, ef, _ = rows["elcil"]
            pb = welch_pvalue(dn / df, en / ef)
            b_ok = _mean(dn / df) < _mean(en / ef) and pb < 0.05
            text.append(f"contrast: L-CIL ratio {_mean(dn / df):.2f} against EL-CIL {_mean(en / ef):.2f} (Welch {_p(pb)})")
        f.status = REPRODUCED if a_ok and b_ok else PARTLY if a_ok else NOT_REPRODUCED
    f.evidence = "; ".join(text) + "."
    return f


def finding_bleu(bleu: Mapping[str, Mapping[str, np.ndarray]], ambiguous: str = "ambiguous",
                 train_key: str = "composite train sentences") -> Finding:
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
    from lcil.metrics.stats import welch_pvalue

    def groups(algo):
        d = bleu.get(algo, {})
        if train_key in d:
            train_mean = np.asarray(d[train_key], dtype=np.float64)  # (seeds, epochs)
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
        lines.append(f"(b) ambiguous BLEU {_mean(amb[:, 0]):.3f} → {_mean(amb[:, -1]):.3f}, rise "
                     f"{_mean(rise_amb):+.3f} against {_mean(rise_tr):+.3f} ({_p(pb)})")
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


# --- report.md ---------------------------------------------------------------------


@dataclass
class ReportData:
    """Everything `report.md` shows, already computed."""

    preset: str
    """Preset name."""
    command: str
    """The command line that produced the report."""
    columns: Sequence[str]
    """Table 8.1's column labels."""
    algos: Sequence[str]
    """Table 8.1's rows (algorithm ids)."""
    marked: Mapping[str, Mapping[str, Cell]]
    """column → algo → marked cell (`lcil.metrics.stats.mark_column`)."""
    findings: Sequence[Finding]
    """Chapter 8's claims, checked."""
    figures: Sequence[tuple[str, str]]
    """(file name beside report.md, caption)."""
    deviations: Sequence[str]
    """Every way the preset differs from the thesis."""
    wall_seconds: float
    """Wall time of this invocation of `lcil reproduce`."""
    train_seconds: float
    """Training time summed over every run's logged epochs (includes earlier invocations)."""
    runs: Sequence[tuple[str, str]]
    """(run folder, "trained" | "resumed" | "skipped (done)")."""
    notes: Sequence[str] = ()
    """Further remarks (how columns were read, what was shared, ...)."""
    extra_sections: Sequence[tuple[str, str]] = ()
    """(heading, Markdown body) appended after the findings (e.g. closed-loop tables)."""
    machine: str = ""
    """Where it ran."""


def write_text_atomic(path: Path, text: str) -> Path:
    """Write `text` to `path` via a temp file in the same folder and a rename."""
    atomic_write_text(path, text)
    return Path(path)


def _duration(s: float) -> str:
    m, sec = divmod(int(round(s)), 60)
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min {sec:02d} s" if h else f"{m} min {sec:02d} s"


def render_report(data: ReportData) -> str:
    """The Markdown text of report.md."""
    out = [
        "# Reproducing *Language-Conditional Imitation Learning*, chapter 8",
        "",
        f"Preset **{data.preset}**, produced by `{data.command}`"
        + (f" on {data.machine}" if data.machine else "") + ".",
        f"Wall time of this invocation: **{_duration(data.wall_seconds)}** "
        f"({data.wall_seconds:.0f} s); training time logged by all runs: "
        f"{_duration(data.train_seconds)} ({data.train_seconds:.0f} s).",
        "",
        "## Table 8.1: mean action MSE at the end of training",
        "",
        "Mean over seeds ± half-width of the 95% t-interval (§8.1: mean ± t₀.₉₇₅,ₙ₋₁·√(Var/n), "
        "sample variance, n seeds). **Bold**: the lowest mean of the column. *: the method "
        "differs from the column's best with Welch's two-sided t-test, p < 0.05.",
        "",
        table_markdown(data.marked, data.columns, data.algos),
        "",
        "The thesis's Table 8.1 (its asterisks; bold recomputed as the lowest mean):",
        "",
        thesis_table_markdown(data.columns, data.algos),
        "",
        "## Findings of chapter 8",
        "",
    ]
    counts = {k: sum(f.status == k for f in data.findings) for k in (REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_MEASURED)}
    out.append(f"Summary, {len(data.findings)} findings: "
               + ", ".join(f"{v} {k}" for k, v in counts.items() if v) + ".")
    out.append("")
    for i, f in enumerate(data.findings, 1):
        out += [
            f"### {i}. {f.title}: **{f.status}**",
            "",
            f"- Thesis: {f.thesis}",
            f"- Test: {f.test}",
            f"- Ours: {f.evidence}",
            "",
        ]
    for heading, body in data.extra_sections:
        out += [f"## {heading}", "", body.rstrip(), ""]
    out += ["## Figures", ""]
    for name, caption in data.figures:
        out += [f"**{caption}**", "", f"![{caption}]({name})", ""]
    out += ["## This preset against the thesis", ""]
    out += [f"- {d}" for d in data.deviations] or ["- none: this is the thesis's setting."]
    out.append("")
    if data.notes:
        out += ["## Notes", ""] + [f"- {n}" for n in data.notes] + [""]
    out += ["## Runs", "", "| run folder | this invocation |", "|---|---|"]
    out += [f"| `{name}` | {status} |" for name, status in data.runs]
    out.append("")
    return "\n".join(out)


def write_report(out_dir: Path, data: ReportData) -> Path:
    """Write `out_dir/report.md` atomically; returns its path."""
    return write_text_atomic(Path(out_dir) / "report.md", render_report(data))


# --- the thesis's figures from the experiments' results ------------------------------

CURVE_FIGURES: Sequence[tuple[str, str, Sequence[tuple[str, Sequence[str] | None, str]]]] = (
    ("fig07_multi.png", "Fig. 7: Multi-confusion, test MSE per epoch (95% t-bands)",
     (("Multi", None, "(a) Multi-confusion, seen words"),
      ("Multi LG", ("cil", "elcil", "lcil"), "(b) with Linguistic Generalisation (new words)"))),
    ("fig08_composite.png", "Fig. 8: Composite-confusion, test MSE per epoch",
     (("Comp", None, "(a) Composite-confusion, seen words"),
      ("Comp LG", ("cil", "elcil", "lcil", "elcil-f", "lcil-f"), "(b) with Linguistic Generalisation"))),
    ("fig09_ambiguous.png", "Fig. 9: Composite-ambiguous (ambiguous area), test MSE per epoch",
     (("Amb", ("bc", "cil", "elcil", "lcil", "elcil-f", "lcil-f"), "(a) Composite-ambiguous, all methods"),
      ("Amb", ("bc", "elcil", "lcil"), "(b) L-CIL, EL-CIL and BC"))),
    ("fig10_ambiguous_frozen.png", "Fig. 10: Composite-ambiguous, frozen encoders against BC",
     (("Amb", ("bc", "elcil-f", "lcil-f"), "Composite-ambiguous: L-CIL f, EL-CIL f, BC"),)),
    ("fig11_ambiguous_lg.png", "Fig. 11: Composite-ambiguous with Linguistic Generalisation",
     (("Amb LG", ("elcil", "lcil"), "(a) Composite-ambiguous, new words"),
      ("Amb LG", ("elcil-f", "lcil-f"), "(b) frozen L-CIL and EL-CIL, new words"))),
)
"""(file, caption, panels): each panel is (column label, algorithms or None for all, title)."""

BLEU_COLORS = {"composite train sentences": "#e377c2", "composite test sentences": "#17becf",
               "ambiguous": "#3cb521"}


def learning_curve_figures(out_dir: Path, curves: Mapping[str, Mapping[str, np.ndarray]]) -> list[tuple[str, str]]:
    """Figures 7–11 from `curves[column][algo]` (seeds, epochs); returns (file, caption)."""
    made = []
    for name, caption, spec in CURVE_FIGURES:
        panels = []
        for col, algos, title in spec:
            have = curves.get(col, {})
            chosen = {a: have[a] for a in (algos or have) if a in have}
            panels.append(CurvePanel(title, chosen, ylabel="test action MSE"))
        figure_curves(Path(out_dir) / name, panels)
        made.append((name, caption))
    return made


def bleu_figure(out_dir: Path, bleu: Mapping[str, Mapping[str, np.ndarray]]) -> list[tuple[str, str]]:
    """Figure 12: BLEU per epoch for L-CIL and L-CIL f, one line per sentence set."""
    panels = []
    for algo, tag in (("lcil", "(a)"), ("lcil-f", "(b)")):
        panels.append(CurvePanel(f"{tag} BLEU for {ALGO_LABELS[algo]}", bleu.get(algo, {}), ylabel="BLEU (eq. 8.1)",
                                 colors=BLEU_COLORS, labels={}, log=False, errorbars=True))
    name = "fig12_bleu.png"
    figure_curves(Path(out_dir) / name, panels)
    return [(name, "Fig. 12: BLEU of decoded against input sentences, composite-ambiguous runs (95% t-bars)")]


def tsne_figures(out_dir: Path, points: Mapping[str, np.ndarray], labels: Mapping[str, Sequence[str]]) -> list[tuple[str, str]]:
    """Figures 13 (EL-CIL, L-CIL) and 14 (EL-CIL f, L-CIL f)."""
    made = []
    for name, algos, caption in (
        ("fig13_tsne.png", ("elcil", "lcil"), "Fig. 13: t-SNE of test-sentence embeddings, EL-CIL and L-CIL (seed 0)"),
        ("fig14_tsne_frozen.png", ("elcil-f", "lcil-f"),
         "Fig. 14: t-SNE of test-sentence embeddings, EL-CIL f and L-CIL f (seed 0)"),
    ):
        panels = [ScatterPanel(ALGO_LABELS[a], points[a], labels[a]) for a in algos if a in points]
        if not panels:
            continue
        figure_tsne(Path(out_dir) / name, panels)
        made.append((name, caption))
    return made


def _tracks(rs, color: str | None = None) -> list[Track]:
    c = color or BEHAVIOR_COLORS.get(rs.behavior, "#333333")
    return [Track(p[:, :2], c, o) for p, o in zip(rs.paths, rs.outcomes)]


def _caption(rs) -> str:
    if rs.algo == "cil":
        return f"behaviour id {rs.sentence} (CIL: an unused one-hot slot)"
    if rs.algo == "bc":
        return f"“{rs.sentence}” (BC ignores it)"
    return f"“{rs.sentence}”"


def rollout_figures(out_dir: Path, multi: Sequence, composite: Sequence, ambiguous: Sequence,
                    zoom: tuple[float, float, float, float] | None,
                    draw_map: Callable[[plt.Axes], None] | None = None) -> list[tuple[str, str]]:
    """Figures 15–17 from `lcil.experiments.RolloutSet`s: multi (L-CIL, one panel), composite
    (L-CIL, a panel per behaviour) and ambiguous (one panel per algorithm, zoomed)."""
    made = []
    if multi:
        panel = RolloutPanel(
            f"{ALGO_LABELS[multi[0].algo]}, multi behaviours (seed 0, test starts)",
            [t for rs in multi for t in _tracks(rs)],
            [(BEHAVIOR_COLORS.get(rs.behavior, "k"), f"{short_behavior(rs.behavior)}: “{rs.sentence}”") for rs in multi],
            [p[:, :2] for rs in multi for p in rs.expert],
        )
        figure_rollouts(Path(out_dir) / "fig15_rollouts_multi.png", [panel], draw_map=draw_map, ncols=1,
                        auto_zoom=200.0)
        made.append(("fig15_rollouts_multi.png", "Fig. 15: rollouts of L-CIL on the multi behaviours "
                     "(dashed: the expert from the same starts)"))
    if composite:
        panels = [RolloutPanel(f"{ALGO_LABELS[rs.algo]}: {short_behavior(rs.behavior)}", _tracks(rs),
                               [(BEHAVIOR_COLORS.get(rs.behavior, "k"), f"“{rs.sentence}”")], [p[:, :2] for p in rs.expert])
                  for rs in composite]
        figure_rollouts(Path(out_dir) / "fig16_rollouts_composite.png", panels, draw_map=draw_map, ncols=2)
        made.append(("fig16_rollouts_composite.png", "Fig. 16: rollouts of L-CIL on the composite behaviours"))
    if ambiguous:
        panels = [RolloutPanel(ALGO_LABELS[rs.algo], _tracks(rs), [(BEHAVIOR_COLORS.get(rs.behavior, "k"), _caption(rs))],
                               [p[:, :2] for p in rs.expert]) for rs in ambiguous]
        figure_rollouts(Path(out_dir) / "fig17_rollouts_ambiguous.png", panels, zoom=zoom, draw_map=draw_map, ncols=3)
        made.append(("fig17_rollouts_ambiguous.png", "Fig. 17: partial rollouts of the ambiguous behaviour from where "
                     "the test trajectories enter the ambiguous area, every method (seed 0; the correct move is a left "
                     "turn; each rollout is cut after a fixed number of steps, which ■ marks)"))
    return made

"""# Figure primitives of the report: learning curves, t-SNE scatters, rollouts on the map

Each function draws panels of already-computed numbers and writes one PNG through
`lcil.viz.figures.save_figure` (Agg backend, atomic). Colours are fixed per algorithm
(`lcil.registry`) and per behaviour (`lcil.viz.style`), so the same method or behaviour
looks the same in every figure. Which thesis figure uses which panels is in
`lcil.report.thesis_figures`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from lcil.metrics.stats import t_interval
from lcil.registry import ALGORITHMS
from lcil.registry import labels as algorithm_labels
from lcil.viz.figures import save_figure
from lcil.viz.map import draw_map as draw_shipped_map
from lcil.viz.style import BEHAVIOR_COLORS, short_behavior


def algorithm_colors() -> dict[str, str]:
    """{algorithm id: its colour} (`lcil.registry`), for curve panels keyed by algorithm."""
    return {a.id: a.color for a in ALGORITHMS.values()}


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
    colors: Mapping[str, str] = field(default_factory=algorithm_colors)
    """Key → colour."""
    labels: Mapping[str, str] = field(default_factory=algorithm_labels)
    """Key → legend text (falls back to the key)."""
    log: bool | None = None
    """Log y axis; None picks it when the curves span more than 20×."""
    errorbars: bool = False
    """Draw vertical bars at each epoch instead of a shaded band (the thesis's Fig. 12)."""
    epochs: Sequence[int] | None = None
    """The epoch of each column of the curves (None: 1, 2, ...); e.g. the probed epochs."""


def _draw_curves(ax: plt.Axes, panel: CurvePanel) -> None:
    lows = []
    highs = []
    for key, values in panel.curves.items():
        v = np.asarray(values, dtype=np.float64)
        if v.ndim == 1:
            v = v[None]
        iv = t_interval(v, axis=0)
        x = np.arange(1, v.shape[1] + 1) if panel.epochs is None else np.asarray(panel.epochs)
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
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(panel.title, fontsize=11)
    ax.set_xlabel("epoch")
    ax.set_ylabel(panel.ylabel)
    ax.grid(alpha=0.3)
    if panel.curves:
        ax.legend(fontsize=8, loc="best")
    else:
        ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)


def figure_curves(path: Path, panels: Sequence[CurvePanel], suptitle: str = "", ncols: int | None = None) -> Path:
    """Curve panels in one PNG: side by side, or in rows of `ncols`."""
    n = len(panels)
    ncols = n if ncols is None else max(1, min(ncols, n))
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.6 * ncols, 4.2 * nrows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, panel in zip(axes.ravel(), panels):
        _draw_curves(ax, panel)
    if suptitle:
        fig.suptitle(suptitle, fontsize=12)
    fig.tight_layout()
    return save_figure(fig, path)


def probe_curves(rows: Sequence[Mapping], metric: str) -> tuple[list[int], np.ndarray]:
    """(epochs that logged `metric`, (seeds, those epochs) values) from a run's metrics rows."""
    epochs = sorted({r["epoch"] for r in rows if r.get(metric) is not None})
    seeds = sorted({r["seed"] for r in rows})
    out = np.full((len(seeds), len(epochs)), np.nan)
    col, row = {e: i for i, e in enumerate(epochs)}, {s: i for i, s in enumerate(seeds)}
    for r in rows:
        if r.get(metric) is not None:
            out[row[r["seed"]], col[r["epoch"]]] = r[metric]
    return epochs, out


def figure_probe(path: Path, runs: Mapping[str, Sequence[Mapping]], suptitle: str = "") -> Path:
    """Test MSE per epoch beside the in-training closed-loop probe's success and following
    (`lcil.evaluate.probe`), one curve per run (`runs`: key → its metrics rows; keys that are
    algorithm ids get their colours). Runs without probe columns draw only the MSE."""
    panels = [
        CurvePanel("test MSE", {k: probe_curves(v, "test_mse")[1] for k, v in runs.items()}, ylabel="test action MSE")
    ]
    for metric, title in (("probe_success", "closed-loop success (probe)"), ("probe_following", "following (probe)")):
        for key, rows in runs.items():
            epochs, values = probe_curves(rows, metric)
            if epochs:
                panels.append(
                    CurvePanel(
                        f"{title}: {algorithm_labels().get(key, key)}",
                        {key: values},
                        ylabel=metric.replace("_", " "),
                        log=False,
                        epochs=epochs,
                    )
                )
    n = len(panels)
    cols = min(n, 3)
    fig, axes = plt.subplots(
        (n + cols - 1) // cols, cols, figsize=(5.6 * cols, 4.2 * ((n + cols - 1) // cols)), squeeze=False
    )
    for ax, panel in zip(axes.flat, panels):
        _draw_curves(ax, panel)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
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

        def draw_map(ax: Any) -> None:
            draw_shipped_map(ax, street_names=zoom is None)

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
                ax.plot(xy[-1, 0], xy[-1, 1], marker=_END_MARKERS[tr.outcome], color=tr.color, mec="k", ms=7, zorder=5)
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
            handles = [Line2D([], [], color=c or "k", lw=3) for c, _ in panel.captions]
            texts = [textwrap.fill(t, wrap) for _, t in panel.captions]
            ax.legend(
                handles,
                texts,
                loc="upper left",
                bbox_to_anchor=(0.0, -0.01),
                fontsize=8.5,
                frameon=False,
                handlelength=1.5,
                borderaxespad=0.0,
            )
    legend = "▲ start   ● route completed   ✕ left the road   ■ time-out   (dashed: the expert from the same start)"
    fig.suptitle(f"{suptitle}\n{legend}" if suptitle else legend, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (6.6 * nrows)))  # room for the marker legend
    return save_figure(fig, path)

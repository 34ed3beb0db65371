"""# The thesis's figures 7–17, made from the experiments' results

Which panels make which figure of chapter 8: the learning curves (Figs. 7–11) and BLEU
(Fig. 12) from the offline metrics, the t-SNE of sentence embeddings (Figs. 13–14) and the
rollouts on the map (Figs. 15–17). Each function returns the (file, caption) pairs it
wrote; the drawing itself is `lcil.report.figures`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes

from lcil.registry import ALGORITHMS
from lcil.report.figures import (
    CurvePanel,
    RolloutPanel,
    ScatterPanel,
    Track,
    figure_curves,
    figure_rollouts,
    figure_tsne,
)
from lcil.viz.style import BEHAVIOR_COLORS, short_behavior

CURVE_FIGURES: Sequence[tuple[str, str, Sequence[tuple[str, Sequence[str] | None, str]]]] = (
    (
        "fig07_multi.png",
        "Fig. 7: Multi-confusion, test MSE per epoch (95% t-bands)",
        (
            ("Multi", None, "(a) Multi-confusion, seen words"),
            ("Multi LG", ("cil", "elcil", "lcil"), "(b) with Linguistic Generalisation (new words)"),
        ),
    ),
    (
        "fig08_composite.png",
        "Fig. 8: Composite-confusion, test MSE per epoch",
        (
            ("Comp", None, "(a) Composite-confusion, seen words"),
            ("Comp LG", ("cil", "elcil", "lcil", "elcil-f", "lcil-f"), "(b) with Linguistic Generalisation"),
        ),
    ),
    (
        "fig09_ambiguous.png",
        "Fig. 9: Composite-ambiguous (ambiguous area), test MSE per epoch",
        (
            ("Amb", ("bc", "cil", "elcil", "lcil", "elcil-f", "lcil-f"), "(a) Composite-ambiguous, all methods"),
            ("Amb", ("bc", "elcil", "lcil"), "(b) L-CIL, EL-CIL and BC"),
        ),
    ),
    (
        "fig10_ambiguous_frozen.png",
        "Fig. 10: Composite-ambiguous, frozen encoders against BC",
        (("Amb", ("bc", "elcil-f", "lcil-f"), "Composite-ambiguous: L-CIL f, EL-CIL f, BC"),),
    ),
    (
        "fig11_ambiguous_lg.png",
        "Fig. 11: Composite-ambiguous with Linguistic Generalisation",
        (
            ("Amb LG", ("elcil", "lcil"), "(a) Composite-ambiguous, new words"),
            ("Amb LG", ("elcil-f", "lcil-f"), "(b) frozen L-CIL and EL-CIL, new words"),
        ),
    ),
)
"""(file, caption, panels): each panel is (column label, algorithms or None for all the
thesis's, title)."""

BEYOND_FIGURE = "fig18_beyond_thesis.png"
BEYOND_BASELINES = ("elcil", "lcil")
"""The thesis's learners drawn beside the learners beyond the thesis in `BEYOND_FIGURE`."""

BLEU_COLORS = {"composite train sentences": "#e377c2", "composite test sentences": "#17becf", "ambiguous": "#3cb521"}


def learning_curve_figures(out_dir: Path, curves: Mapping[str, Mapping[str, np.ndarray]]) -> list[tuple[str, str]]:
    """Figures 7–11 from `curves[column][algo]` (seeds, epochs); returns (file, caption)."""
    made = []
    for name, caption, spec in CURVE_FIGURES:
        panels = []
        for col, algos, title in spec:
            have = curves.get(col, {})
            chosen = {a: have[a] for a in (algos or [a for a in have if ALGORITHMS[a].thesis]) if a in have}
            panels.append(CurvePanel(title, chosen, ylabel="test action MSE"))
        figure_curves(Path(out_dir) / name, panels)
        made.append((name, caption))
    return made


def beyond_thesis_figure(
    out_dir: Path, curves: Mapping[str, Mapping[str, np.ndarray]], beside: Sequence[str]
) -> list[tuple[str, str]]:
    """Test MSE per epoch of the learners beyond the thesis beside EL-CIL and L-CIL, a panel
    per column of Table 8.1 they have a curve in ([] without such learners)."""
    panels = []
    for col, have in curves.items():
        if not any(a in have for a in beside):
            continue
        chosen = {a: have[a] for a in (*BEYOND_BASELINES, *beside) if a in have}
        panels.append(CurvePanel(col, chosen, ylabel="test action MSE"))
    if not panels:
        return []
    figure_curves(Path(out_dir) / BEYOND_FIGURE, panels, ncols=2)  # T and N of one experiment side by side
    names = ", ".join(ALGORITHMS[a].label for a in beside)
    return [
        (
            BEYOND_FIGURE,
            f"Beyond the thesis: {names} against EL-CIL and L-CIL, test MSE per epoch, every column "
            "of Table 8.1 (95% t-bands)",
        )
    ]


def bleu_figure(out_dir: Path, bleu: Mapping[str, Mapping[str, np.ndarray]]) -> list[tuple[str, str]]:
    """Figure 12: BLEU per epoch for L-CIL and L-CIL f, one line per sentence set."""
    panels = []
    for algo, tag in (("lcil", "(a)"), ("lcil-f", "(b)")):
        panels.append(
            CurvePanel(
                f"{tag} BLEU for {ALGORITHMS[algo].label}",
                bleu.get(algo, {}),
                ylabel="BLEU (eq. 8.1)",
                colors=BLEU_COLORS,
                labels={},
                log=False,
                errorbars=True,
            )
        )
    name = "fig12_bleu.png"
    figure_curves(Path(out_dir) / name, panels)
    return [(name, "Fig. 12: BLEU of decoded against input sentences, composite-ambiguous runs (95% t-bars)")]


def tsne_figures(
    out_dir: Path, points: Mapping[str, np.ndarray], labels: Mapping[str, Sequence[str]]
) -> list[tuple[str, str]]:
    """Figures 13 (EL-CIL, L-CIL) and 14 (EL-CIL f, L-CIL f)."""
    made = []
    for name, algos, caption in (
        ("fig13_tsne.png", ("elcil", "lcil"), "Fig. 13: t-SNE of test-sentence embeddings, EL-CIL and L-CIL (seed 0)"),
        (
            "fig14_tsne_frozen.png",
            ("elcil-f", "lcil-f"),
            "Fig. 14: t-SNE of test-sentence embeddings, EL-CIL f and L-CIL f (seed 0)",
        ),
    ):
        panels = [ScatterPanel(ALGORITHMS[a].label, points[a], labels[a]) for a in algos if a in points]
        if not panels:
            continue
        figure_tsne(Path(out_dir) / name, panels)
        made.append((name, caption))
    return made


def _tracks(rs: Any, color: str | None = None) -> list[Track]:
    c = color or BEHAVIOR_COLORS.get(rs.behavior, "#333333")
    return [Track(p[:, :2], c, o) for p, o in zip(rs.paths, rs.outcomes)]


def _caption(rs: Any) -> str:
    if rs.algo == "cil":
        return f"behaviour id {rs.sentence} (CIL: an unused one-hot slot)"
    if rs.algo == "bc":
        return f"“{rs.sentence}” (BC ignores it)"
    return f"“{rs.sentence}”"


def rollout_figures(
    out_dir: Path,
    multi: Sequence,
    composite: Sequence,
    ambiguous: Sequence,
    zoom: tuple[float, float, float, float] | None,
    draw_map: Callable[[Axes], None] | None = None,
) -> list[tuple[str, str]]:
    """Figures 15–17 from `lcil.experiments.rollouts.RolloutSet`s: multi (L-CIL, one panel), composite
    (L-CIL, a panel per behaviour) and ambiguous (one panel per algorithm, zoomed)."""
    made = []
    if multi:
        panel = RolloutPanel(
            f"{ALGORITHMS[multi[0].algo].label}, multi behaviours (seed 0, test starts)",
            [t for rs in multi for t in _tracks(rs)],
            [
                (BEHAVIOR_COLORS.get(rs.behavior, "k"), f"{short_behavior(rs.behavior)}: “{rs.sentence}”")
                for rs in multi
            ],
            [p[:, :2] for rs in multi for p in rs.expert],
        )
        figure_rollouts(
            Path(out_dir) / "fig15_rollouts_multi.png", [panel], draw_map=draw_map, ncols=1, auto_zoom=200.0
        )
        made.append(
            (
                "fig15_rollouts_multi.png",
                "Fig. 15: rollouts of L-CIL on the multi behaviours (dashed: the expert from the same starts)",
            )
        )
    if composite:
        panels = [
            RolloutPanel(
                f"{ALGORITHMS[rs.algo].label}: {short_behavior(rs.behavior)}",
                _tracks(rs),
                [(BEHAVIOR_COLORS.get(rs.behavior, "k"), f"“{rs.sentence}”")],
                [p[:, :2] for p in rs.expert],
            )
            for rs in composite
        ]
        figure_rollouts(Path(out_dir) / "fig16_rollouts_composite.png", panels, draw_map=draw_map, ncols=2)
        made.append(("fig16_rollouts_composite.png", "Fig. 16: rollouts of L-CIL on the composite behaviours"))
    if ambiguous:
        panels = [
            RolloutPanel(
                ALGORITHMS[rs.algo].label,
                _tracks(rs),
                [(BEHAVIOR_COLORS.get(rs.behavior, "k"), _caption(rs))],
                [p[:, :2] for p in rs.expert],
            )
            for rs in ambiguous
        ]
        figure_rollouts(Path(out_dir) / "fig17_rollouts_ambiguous.png", panels, zoom=zoom, draw_map=draw_map, ncols=3)
        made.append(
            (
                "fig17_rollouts_ambiguous.png",
                "Fig. 17: partial rollouts of the ambiguous behaviour from where "
                "the test trajectories enter the ambiguous area, every method (seed 0; the correct move is a left "
                "turn; each rollout is cut after a fixed number of steps, which ■ marks)",
            )
        )
    return made

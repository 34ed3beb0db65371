"""# The report of `lcil reproduce`: figures, Table 8.1, the findings, report.md

Everything here turns numbers that are already computed into pictures and Markdown; it
trains nothing and loads no model. The figures follow chapter 8 of the thesis:

| file | thesis | what |
|---|---|---|
| `fig06_map.png` | Fig. 6 | the map with expert routes |
| `fig07_multi.png` … `fig11_ambiguous_lg.png` | Figs. 7–11 | test MSE per epoch, 95% t-bands |
| `fig12_bleu.png` | Fig. 12 | BLEU per epoch for L-CIL and L-CIL f |
| `fig13_tsne.png`, `fig14_tsne_frozen.png` | Figs. 13–14 | t-SNE of test-sentence embeddings |
| `fig15_rollouts_multi.png` … `fig17_rollouts_ambiguous.png` | Figs. 15–17 | rollouts on the map |
| `fig18_beyond_thesis.png` | – | test MSE per epoch of the learners beyond the thesis beside EL-CIL and L-CIL |
| `fig_closed_loop_*.png`, `closed_loop.json` | – | the closed-loop evaluation |
| `ablation.json` | – | the ablation's per-seed rates (presets with an ablation: `drive`) |

| module | what |
|---|---|
| `figures` | figure primitives: curve panels, t-SNE scatters, rollouts on the map |
| `thesis_figures` | which panels make Figs. 7–17 (and Fig. 18, beyond the thesis) |
| `table` | Table 8.1, ours and the thesis's |
| `findings` | chapter 8's claims and their decision rules |
| `markdown` | `ReportData`, `render_report`, `write_report` |
| `closed_loop` | the closed-loop section's tables, figures and `closed_loop.json` |
| `paraphrases` | the paraphrase table (learner × unknown-word policy) of the closed-loop section |
| `worlds` | a world's grid: its runs collected, the table beside the BabyAI papers, its report |
| `ablation` | the "Ablation" section: per column, learner and lever set, MSE, success, following, failure kinds |

The names below are re-exported so `from lcil.report import render_report` keeps working.
"""

from lcil.report.figures import (
    CurvePanel,
    RolloutPanel,
    ScatterPanel,
    Track,
    figure_curves,
    figure_probe,
    figure_rollouts,
    figure_tsne,
)
from lcil.report.findings import (
    NOT_MEASURED,
    NOT_REPRODUCED,
    PARTLY,
    REPRODUCED,
    Finding,
    finding_ambiguous_embeddings,
    finding_bc_worst,
    finding_bleu,
    finding_cil_fails_ambiguous,
    finding_conditional_close,
    finding_freezing_helps,
)
from lcil.report.markdown import ReportData, render_report, write_report
from lcil.report.table import THESIS_TABLE_81, table_markdown, thesis_table_markdown
from lcil.report.thesis_figures import bleu_figure, learning_curve_figures, rollout_figures, tsne_figures

__all__ = [
    "NOT_MEASURED",
    "NOT_REPRODUCED",
    "PARTLY",
    "REPRODUCED",
    "THESIS_TABLE_81",
    "CurvePanel",
    "Finding",
    "ReportData",
    "RolloutPanel",
    "ScatterPanel",
    "Track",
    "bleu_figure",
    "figure_curves",
    "figure_probe",
    "figure_rollouts",
    "figure_tsne",
    "finding_ambiguous_embeddings",
    "finding_bc_worst",
    "finding_bleu",
    "finding_cil_fails_ambiguous",
    "finding_conditional_close",
    "finding_freezing_helps",
    "learning_curve_figures",
    "render_report",
    "rollout_figures",
    "table_markdown",
    "thesis_table_markdown",
    "tsne_figures",
    "write_report",
]

"""# Table 8.1: ours (mean ± 95% half-width, best bold, * for Welch p < 0.05) and the thesis's

`table_markdown` renders the cells `lcil.metrics.stats.mark_column` computed;
`thesis_table_markdown` prints the thesis's own Table 8.1 beside it. Row labels come from
`lcil.registry`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from lcil.metrics.stats import Cell
from lcil.registry import ALGORITHMS

THESIS_TABLE_81: Mapping[str, Mapping[str, str]] = {
    # Thesis Table 8.1 as printed (mean action MSE at the end of training; * = differs
    # significantly from the column's lowest mean). Columns as in `lcil.registry.COLUMNS`.
    "bc": {"Multi": "0.062*", "Comp": "0.014*", "Amb": "0.028"},
    "cil": {"Multi": "0.021", "Comp": "0.008", "Amb": "1.064*"},
    "elcil": {
        "Multi": "0.017",
        "Multi LG": "0.022",
        "Comp": "0.016*",
        "Comp LG": "0.075*",
        "Amb": "0.101*",
        "Amb LG": "0.116*",
    },
    "lcil": {
        "Multi": "0.029*",
        "Multi LG": "0.032*",
        "Comp": "0.015*",
        "Comp LG": "0.098*",
        "Amb": "0.057*",
        "Amb LG": "0.069*",
    },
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
        vals = {a: v for a in algos if (v := _thesis_value(a, c)) is not None}
        best[c] = min(vals, key=lambda a: vals[a]) if vals else None
    rows = ["| thesis | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for a in algos:
        cells = []
        for c in columns:
            s = THESIS_TABLE_81.get(a, {}).get(c)
            if s is None:
                cells.append("–")
            else:
                cells.append(f"**{s}**" if best[c] == a else s)
        rows.append(f"| {ALGORITHMS[a].label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def fmt_value(x: float) -> str:
    """A mean or half-width as the tables print it: 3 decimals, 2 significant digits below 0.01."""
    if not np.isfinite(x):
        return "nan"
    if x == 0.0:
        return "0"
    if abs(x) >= 0.01:
        return f"{x:.3f}"
    return f"{x:.2g}"


BEYOND_MARK = "†"
"""Appended to the row label of a learner that is not the thesis's."""


def cell_markdown(cell: Cell | None) -> str:
    """One cell as Table 8.1 prints it: the mean (bold where best, * where Welch p < 0.05
    against the best) ± its 95% half-width; "–" for no cell."""
    if cell is None:
        return "–"
    m = fmt_value(cell.mean)
    m = f"**{m}**" if cell.best else m
    star = "*" if cell.significant else ""
    hw = "" if not np.isfinite(cell.half_width) else f" ± {fmt_value(cell.half_width)}"
    return f"{m}{star}{hw}"


def table_markdown(
    marked: Mapping[str, Mapping[str, Cell]], columns: Sequence[str], algos: Sequence[str], beside: Sequence[str] = ()
) -> str:
    """Our Table 8.1: mean ± 95% half-width; lowest mean bold; * where Welch p < 0.05
    against it. `marked[column][algo]` comes from `lcil.metrics.stats.mark_column`; the
    rows of `beside` (learners beyond the thesis, `lcil.metrics.stats.mark_beside`) follow,
    their labels marked with `BEYOND_MARK`."""
    rows = ["| ours | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for a in list(algos) + list(beside):
        cells = [cell_markdown(marked.get(c, {}).get(a)) for c in columns]
        mark = f" {BEYOND_MARK}" if a in beside else ""
        rows.append(f"| {ALGORITHMS[a].label}{mark} | " + " | ".join(cells) + " |")
    return "\n".join(rows)

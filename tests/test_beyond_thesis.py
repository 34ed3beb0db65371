"""The learners beyond the thesis (FiLM-CIL, L-CIL-wm): registered, not Table 8.1's rows,
and rendered by the report's tables wherever a grid includes them."""

from __future__ import annotations

from lcil.experiments.deviations import reads
from lcil.metrics.stats import mark_column
from lcil.registry import ALGORITHM_IDS, ALGORITHMS, get_algorithm
from lcil.report.figures import algorithm_colors
from lcil.report.table import table_markdown

NEW = ("film-cil", "lcil-wm")


def test_they_are_registered_beyond_the_thesis():
    for algo in NEW:
        record = get_algorithm(algo)
        assert not record.thesis and algo not in ALGORITHM_IDS and record.uses_language
    assert get_algorithm("lcil-wm").decodes and get_algorithm("lcil-wm").models_world
    assert not get_algorithm("film-cil").decodes and not get_algorithm("lcil").models_world


def test_only_lcil_wm_reads_the_world_model_weight():
    assert [a for a in ALGORITHMS if reads(a, "world_model_weight")] == ["lcil-wm"]
    assert reads("lcil-wm", "sentence_weight") and reads("lcil-wm", "teacher_forcing")
    assert not reads("film-cil", "sentence_weight")


def test_the_tables_and_figures_show_them():
    marked = {"Multi": mark_column({"lcil": [0.020, 0.022], "film-cil": [0.010, 0.011], "lcil-wm": [0.030, 0.031]})}
    table = table_markdown(marked, ["Multi"], ["lcil", *NEW])
    assert "| FiLM-CIL | **0.010** ± " in table and "| L-CIL-wm | 0.030* ± " in table
    colors = algorithm_colors()
    assert len({colors[a] for a in ALGORITHMS}) == len(ALGORITHMS)

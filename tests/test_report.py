"""Figures, Table 8.1 and the findings, on small synthetic numbers."""

import matplotlib.image as mpimg
import numpy as np

from lcil.metrics.stats import mark_beside, mark_column
from lcil.report.figures import (
    CurvePanel,
    RolloutPanel,
    ScatterPanel,
    Track,
    figure_curves,
    figure_rollouts,
    figure_tsne,
)
from lcil.report.findings import (
    NOT_REPRODUCED,
    PARTLY,
    REPRODUCED,
    finding_ambiguous_embeddings,
    finding_bc_worst,
    finding_bleu,
    finding_cil_fails_ambiguous,
    finding_conditional_close,
    finding_freezing_helps,
)
from lcil.report.markdown import ReportData, render_report
from lcil.report.table import table_markdown, thesis_table_markdown

COLS = ["Multi", "Multi LG", "Comp", "Comp LG", "Amb", "Amb LG"]
ALGOS = ["bc", "cil", "elcil", "lcil", "elcil-f", "lcil-f"]


def _seeds(mean, n=10, sd=0.002, seed=0):
    z = np.random.default_rng(seed).normal(0, 1, n)
    return mean + sd * (z - z.mean()) / z.std(ddof=1)


def _png(path):
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    return img


def test_curve_figure(tmp_path):
    rng = np.random.default_rng(0)
    curves = {a: np.exp(-np.arange(10) / 5)[None] + rng.normal(0, 0.01, (5, 10)) for a in ("bc", "lcil")}
    p = figure_curves(tmp_path / "c.png", [CurvePanel("seen", curves), CurvePanel("empty", {})])
    _png(p)
    assert not list(tmp_path.glob("*.tmp*"))


def test_tsne_and_rollout_figures(tmp_path):
    xy = np.random.default_rng(0).normal(size=(30, 2))
    labels = ["composite/u_shape"] * 10 + ["composite/second_right"] * 10 + ["ambiguous/second_left"] * 10
    _png(figure_tsne(tmp_path / "t.png", [ScatterPanel("L-CIL", xy, labels)] * 2))

    def fake_map(ax):
        ax.set_xlim(0, 100)
        ax.set_ylim(100, 0)

    line = np.stack([np.linspace(10, 90, 20), np.linspace(10, 50, 20)], axis=1)
    panel = RolloutPanel("L-CIL", [Track(line, "#2ca02c", "success")], [("#2ca02c", "go straight " * 20)], [line + 2])
    _png(figure_rollouts(tmp_path / "r.png", [panel] * 4, zoom=(0, 60, 0, 60), draw_map=fake_map))


def _finals(**over):
    base = {
        "Multi": {"bc": _seeds(0.06, 5), "cil": _seeds(0.021), "elcil": _seeds(0.017), "lcil": _seeds(0.025)},
        "Comp": {
            a: _seeds(m)
            for a, m in {
                "bc": 0.014,
                "cil": 0.010,
                "elcil": 0.016,
                "lcil": 0.015,
                "elcil-f": 0.014,
                "lcil-f": 0.015,
            }.items()
        },
        "Comp LG": {"elcil": _seeds(0.075), "lcil": _seeds(0.098), "elcil-f": _seeds(0.056), "lcil-f": _seeds(0.033)},
        "Amb": {
            "bc": _seeds(0.028, 5),
            "cil": _seeds(1.0, sd=0.1),
            "elcil": _seeds(0.10),
            "lcil": _seeds(0.057),
            "elcil-f": _seeds(0.034),
            "lcil-f": _seeds(0.033),
        },
        "Amb LG": {"elcil": _seeds(0.116), "lcil": _seeds(0.069), "elcil-f": _seeds(0.034), "lcil-f": _seeds(0.038)},
    }
    base.update(over)
    return base


def test_findings_reproduced_on_thesis_like_numbers():
    f = _finals()
    assert finding_bc_worst(f).status == REPRODUCED
    assert finding_conditional_close(f).status == REPRODUCED
    assert finding_cil_fails_ambiguous(f).status == REPRODUCED
    assert finding_freezing_helps(f).status == REPRODUCED


def test_findings_not_reproduced_when_the_shape_differs():
    f = _finals(
        Multi={"bc": _seeds(0.01, 5), "cil": _seeds(0.02), "elcil": _seeds(0.017), "lcil": _seeds(0.09)},
        Amb={
            "bc": _seeds(0.028, 5),
            "cil": _seeds(0.03),
            "elcil": _seeds(0.02),
            "lcil": _seeds(0.05),
            "elcil-f": _seeds(0.2),
            "lcil-f": _seeds(0.2),
        },
    )
    assert finding_bc_worst(f).status == NOT_REPRODUCED
    assert finding_conditional_close(f).status == PARTLY  # Multi spread 5.3×, Comp fine
    assert finding_cil_fails_ambiguous(f).status == NOT_REPRODUCED
    # Amb: both frozen variants worse, Comp LG and Amb LG: both better: lower in 4 of 6, partly
    assert finding_freezing_helps(f).status == PARTLY
    worse = {a: _seeds(0.2) for a in ("elcil-f", "lcil-f")}
    f_worse = _finals(**{c: {**_finals()[c], **worse} for c in ("Comp LG", "Amb", "Amb LG")})
    assert finding_freezing_helps(f_worse).status == NOT_REPRODUCED
    # BC worst but indistinguishable from L-CIL: partly
    f2 = _finals(Multi={"bc": _seeds(0.030, 5), "cil": _seeds(0.021), "elcil": _seeds(0.017), "lcil": _seeds(0.0299)})
    assert finding_bc_worst(f2).status == PARTLY


def test_the_close_rule_is_the_thesiss_own_spread_per_column():
    # Multi 1.9× apart: within the lenient 2× the rule once had, beyond the thesis's 1.71× in Multi
    multi = {"bc": _seeds(0.06, 5), "cil": _seeds(0.019), "elcil": _seeds(0.010), "lcil": _seeds(0.015)}
    f = finding_conditional_close(_finals(Multi=multi))
    assert f.status == PARTLY and "Multi 1.71×" in f.test and "1.90× (limit 1.71×: beyond)" in f.evidence
    # Comp at 1.99×: inside the thesis's own Comp spread (2.0×)
    comp = {"cil": _seeds(0.008), "elcil": _seeds(0.0159), "lcil": _seeds(0.012)}
    assert finding_conditional_close(_finals(Comp=comp)).status == REPRODUCED
    assert finding_conditional_close(_finals(Multi=multi), max_ratio={"Multi": 2.0, "Comp": 2.0}).status == REPRODUCED


def test_the_at_chance_column_is_a_binomial_test_on_the_episodes_that_took_a_branch():
    from lcil.evaluate.rates import Rate
    from lcil.report.closed_loop import _chance_test

    # 38 of 100 against 1/3: two-sided exact p, the sum of P(X = k) over every k no likelier than 38, 0.340
    assert _chance_test(Rate(np.array([0.3, 0.46]), 38, 100), 1 / 3) == "38/100, p = 0.340"
    assert _chance_test(Rate(np.array([0.9, 0.9]), 90, 100), 1 / 3) == "90/100, p < 0.001"
    assert _chance_test(Rate(np.zeros(0), 0, 0), 1 / 3) == "–"


def test_embedding_finding():
    near, far = "composite/u_shape", "composite/second_right"
    d = {
        "lcil": {near: _seeds(1.0, sd=0.1), far: _seeds(2.0, sd=0.1, seed=1)},
        "elcil": {near: _seeds(2.0, sd=0.1), far: _seeds(1.0, sd=0.1, seed=1)},
    }
    assert finding_ambiguous_embeddings(d).status == REPRODUCED
    d["elcil"] = {near: _seeds(0.5, sd=0.05), far: _seeds(2.0, sd=0.1, seed=1)}  # EL-CIL even nearer
    assert finding_ambiguous_embeddings(d).status == PARTLY
    d["lcil"] = {near: _seeds(2.0, sd=0.1), far: _seeds(1.0, sd=0.1, seed=1)}
    assert finding_ambiguous_embeddings(d).status == NOT_REPRODUCED


def test_bleu_finding():
    ep = np.linspace(0, 1, 20)
    rng = np.random.default_rng(0)
    noise = lambda: rng.normal(0, 0.01, (5, 20))  # noqa: E731
    amb = "ambiguous"
    bleu = {
        "lcil": {
            "composite/u_shape": 0.2 + 0.5 * ep + noise(),
            "composite/second_right": 0.2 + 0.5 * ep + noise(),
            amb: 0.1 + 0.05 * ep + noise(),
        },
        "lcil-f": {"composite/u_shape": 0.8 + noise(), "composite/second_right": 0.8 + noise(), amb: 0.4 + noise()},
    }
    assert finding_bleu(bleu).status == REPRODUCED
    bleu["lcil"]["composite/u_shape"] = 0.5 - 0.2 * ep + noise()
    bleu["lcil"]["composite/second_right"] = 0.5 - 0.2 * ep + noise()
    # (a) and (b) fail (the training BLEU falls), (c) holds (L-CIL f higher): partly
    assert finding_bleu(bleu).status == PARTLY
    bleu["lcil-f"] = {k: 0.05 + noise() for k in bleu["lcil-f"]}  # (c) fails too
    assert finding_bleu(bleu).status == NOT_REPRODUCED


def test_tables_mark_best_and_significance():
    f = _finals()
    marked = {c: mark_column(v) for c, v in f.items()}
    md = table_markdown(marked, COLS, ALGOS)
    bc_row = next(line for line in md.splitlines() if line.startswith("| BC "))
    assert "0.060*" in bc_row  # Multi: clearly worse than EL-CIL
    assert "**0.028** ±" in bc_row  # Amb: the best
    elcil_row = next(line for line in md.splitlines() if line.startswith("| EL-CIL |"))
    assert "**0.017** ±" in elcil_row
    thesis = thesis_table_markdown(COLS, ALGOS)
    assert "**0.017**" in thesis and "**0.008**" in thesis and "1.064*" in thesis


def test_rows_beyond_the_thesis_follow_its_rows_marked_and_explained():
    f = _finals()
    marked = {c: mark_column(v) for c, v in f.items()}
    marked["Multi"] = {**marked["Multi"], **mark_beside(f["Multi"], {"st-cil": [0.001, 0.0012, 0.0011]})}
    data = ReportData(
        preset="quick",
        command="lcil reproduce",
        columns=COLS,
        algos=ALGOS,
        marked=marked,
        findings=[],
        figures=[],
        deviations=[],
        wall_seconds=1,
        train_seconds=1,
        runs=[],
        beside=["st-cil"],
        skipped=["Something skipped: because."],
    )
    text = render_report(data)
    ours = text.split("| ours |")[1].split("\n\n")[0].splitlines()
    assert ours[-1].startswith("| ST-CIL † | 0.0011")  # the last row, below the thesis's learners
    assert "**0.0011**" not in ours[-1] and "not a learner of the thesis" in text
    theirs = text.split("| thesis |")[1].split("\n\n")[0]
    assert "ST-CIL" not in theirs and "- Something skipped: because." in text


def test_render_report_has_every_part():
    f = _finals()
    data = ReportData(
        preset="smoke",
        command="lcil reproduce --preset smoke",
        columns=COLS,
        algos=ALGOS,
        marked={c: mark_column(v) for c, v in f.items()},
        findings=[finding_bc_worst(f)],
        figures=[("fig07_multi.png", "Fig. 7")],
        deviations=["epochs 2"],
        wall_seconds=61,
        train_seconds=30,
        runs=[("multi-confusion__bc__abc", "trained")],
        extra_sections=[("Closed loop", "a table")],
    )
    text = render_report(data)
    for c in COLS:
        assert f"| {c} " in text or f" {c} |" in text
    assert "![Fig. 7](fig07_multi.png)" in text and "## Closed loop" in text
    assert "1 min 01 s" in text and "epochs 2" in text and "reproduced" in text

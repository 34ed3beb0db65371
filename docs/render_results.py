"""Render the results tables of the README and the documentation site from the results files.

Every measured number the pages quote lives in a results file under version control:

- `benchmarks/results/*.json`, written by the benchmark scripts;
- `docs/results/quick_report.json`, collected from a `lcil reproduce` report by
  `docs/collect_report.py`;
- `docs/results/earlier_readme.json`, the tables of an earlier README whose runs are gone
  (marked so on every table);
- `src/lcil/scenarios/thesis_settings.toml`, the thesis's settings (read through `lcil.thesis`).

A page asks for a table with a marker pair; everything between the two lines is this script's:

    <!-- results: earlier driving-levers -->
    ...
    <!-- /results -->

`python docs/render_results.py` rewrites the pages; `--check` rewrites nothing and exits 1
naming every page that differs from what the files give (the test suite runs that check).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from lcil.report.worlds import markdown_table as table

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
BENCH = ROOT / "benchmarks" / "results"

MARKER = re.compile(r"^<!-- results: (?P<spec>[^>]*?) -->\n(?P<body>.*?)^<!-- /results -->$", re.S | re.M)


class ResultsError(ValueError):
    """A marker names no known table, or a results file lacks what a table reads."""


def _load(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def _provenance(*parts: str) -> str:
    return "*" + "; ".join(p for p in parts if p) + ".*"


# --- the tables of an earlier README -------------------------------------------------------


def earlier(table_id: str) -> str:
    """One table of `earlier_readme.json`, with its command and where it comes from."""
    doc = _load(RESULTS / "earlier_readme.json")
    found = [t for t in doc["tables"] if t["id"] == table_id]
    if not found:
        known = ", ".join(t["id"] for t in doc["tables"])
        raise ResultsError(f"earlier_readme.json has no table {table_id!r}; known: {known}")
    t = found[0]
    out = [table(t["headers"], t["rows"]), ""]
    if t.get("command"):
        out += ["```bash", t["command"], "```", ""]
    out.append(_provenance(f"From an earlier version (commit {doc['commit']})", doc["machine"], doc["date"]))
    return "\n".join(out)


# --- the quick report ----------------------------------------------------------------------


def _report() -> dict[str, Any]:
    return _load(RESULTS / "quick_report.json")


def _report_provenance(doc: dict[str, Any]) -> str:
    return _provenance(
        f"`{doc['command']}` on {doc['machine']}",
        f"commit {doc['commit']}",
        doc["date"],
        f"wall time {doc['wall_time']}",
    )


def report_part(part: str) -> str:
    """A part of the collected quick report: its Table 8.1, the thesis's, the findings, the closed loop."""
    doc = _report()
    if part == "provenance":
        return _report_provenance(doc)
    if part == "findings":
        rows = [(f["number"], f["title"], f"**{f['verdict']}**") for f in doc["findings"]]
        return "\n".join([doc["findings_summary"], "", table(["", "finding of chapter 8", "here"], rows)])
    if part == "teaser":
        # The README's teaser: the closed-loop success on the seen-word columns and the findings' count.
        t = doc["tables"]["closed-loop"]
        keep = [i for i, h in enumerate(t["headers"]) if i == 0 or h in ("Multi", "Comp", "Amb")]
        rows = [[r[i].split(" / ")[0] for i in keep] for r in t["rows"]]
        return "\n".join(
            [
                table([t["headers"][i] for i in keep], rows),
                "",
                "Closed-loop success in %, mean ± 95 % t over seeds (Wilson of the pooled episodes). "
                f"Chapter 8's {doc['findings_summary'].removeprefix('Summary, ')}",
                "",
                _report_provenance(doc),
            ]
        )
    if part not in doc["tables"]:
        raise ResultsError(f"quick_report.json has no table {part!r}; known: {', '.join(doc['tables'])}")
    t = doc["tables"][part]
    return "\n".join([table(t["headers"], t["rows"]), "", _report_provenance(doc)])


# --- the benchmarks ------------------------------------------------------------------------


def _bench_provenance(d: dict[str, Any], script: str, when: str) -> str:
    m = d.get("machine", d)
    return _provenance(
        f"`benchmarks/{script}.py`",
        f"Python {m.get('python', '?')}, {m.get('cpus', '?')} CPUs, {m.get('platform', '?')}",
        when or "the file records no date",
    )


def bench(name: str) -> str:
    """A table of one benchmark's results file."""
    if name == "sim":
        d = _load(BENCH / "bench_sim.json")
        s, tg, met = d["summary"], d["targets"], d["met"]
        rows = [
            (k, f"{v:,.4g}", f"{tg[k]:,.4g}" if k in tg else "–", ("yes" if met[k] else "**no**") if k in met else "–")
            for k, v in s.items()
        ]
        return "\n".join(
            [table(["measure", "value", "target", "met"], rows), "", _bench_provenance(d, "bench_sim", d["time"])]
        )
    if name == "train":
        d = _load(BENCH / "bench_train.json")
        rows = []
        for length, r in d["lcil"].items():
            for threads, t in r["threads"].items():
                batched, stepwise, base = (
                    t["batched_samples_seeds_per_s"],
                    t["stepwise_samples_seeds_per_s"],
                    t["baseline_samples_seeds_per_s"],
                )
                rows.append(
                    (length, threads, f"{batched:,.0f}", f"{stepwise:,.0f}", f"{base:,.0f}", f"{batched / base:.1f}×")
                )
        headers = [
            "sentences",
            "threads",
            "batched, compiled GRU",
            "batched, stepwise GRU",
            "one seed at a time",
            "speed-up",
        ]
        note = (
            f"L-CIL at thesis settings (batch {d['batch']}, {d['seeds']} seeds), samples × seeds per second; "
            f"torch {d['torch']}, load {d['load_avg_1min_start']:.2g} at the start."
        )
        return "\n".join([table(headers, rows), "", note, "", _bench_provenance(d, "bench_train", "")])
    if name == "grid":
        d = _load(BENCH / "bench_train.json")
        rows = [
            (
                "as `lcil reproduce` trains it",
                f"{d['grid_hours_experiments_py']:.1f}",
                f"{d['grid_hours_experiments_py_stepwise']:.1f}",
            ),
            ("as 165 separate runs", f"{d['grid_hours_165_runs']:.1f}", f"{d['grid_hours_165_runs_stepwise']:.1f}"),
        ]
        out = [table(["the thesis grid", "hours, compiled GRU", "hours, stepwise GRU"], rows), ""]
        out.append(f"One process at {d['grid_threads']} torch thread(s), from the per-batch times above.")
        rows = []
        for f in ("estimate_thesis_grid", "estimate_thesis_grid_rescaled"):
            e = _load(BENCH / f"{f}.json")
            rows.append((f"`{f}.json`", f"{e['serial_s'] / 3600:.1f}", f"{e['makespan_s'] / 3600:.1f}", e["jobs"]))
        out += ["", table(["estimate", "hours in one process", "hours on `jobs` processes", "jobs"], rows)]
        out += [
            "",
            "`estimate_thesis_grid.py` trains one epoch of every run at full settings and extrapolates; "
            "`--rescale` scales the last estimate by `bench_train.py`'s side-by-side ratios.",
        ]
        out += ["", _bench_provenance(d, "bench_train", "")]
        return "\n".join(out)
    if name == "unknown-words":
        d = _load(BENCH / "unknown_word_policies.json")
        rows = []
        for algo, r in d["learners"].items():
            for policy, p in r["policies"].items():
                rows.append((algo, policy, _pct_seed(p["success"]), _pct_seed(p["following"]), p["refused"]))
        headers = ["learner", "unknown-word policy", "success", "following", "paraphrases refused"]
        note = (
            f"The shipped paraphrases, {d['episodes_per_paraphrase_and_seed']} start(s) per paraphrase and seed, "
            "every seed of the quick report's Multi runs; mean ± 95 % t half-width over seeds, the Wilson "
            f"interval of the episodes pooled over seeds in brackets; the default, `auto`, is `{d['default']}` "
            f"here. Load {d['load_avg_1min_start']:.0f} at the start."
        )
        return "\n".join([table(headers, rows), "", note, "", _bench_provenance(d, "unknown_word_policies", d["date"])])
    if name == "experts":
        return _experts_table(_load(BENCH / "experts_composite.json"))
    if name == "babyai":
        return _world_runs_table(_load(BENCH / "babyai_levels.json"))
    if name == "babyai-autoencoder":
        return _autoencoder_table(_load(BENCH / "babyai_levels.json"))
    if name == "chains":
        return _chain_table(_load(BENCH / "chain_table.json"))
    if name == "stcil-adapter":
        return _stcil_adapter_table(_load(BENCH / "stcil_adapter.json"))
    if name == "stcil-everyday":
        return _stcil_adapter_table(_load(BENCH / "stcil_everyday.json"))
    if name == "everyday-sentences-study":
        return _everyday_study_table(_load(BENCH / "everyday_sentences_study.json"))
    if name == "stcil-paraphrase-study":
        return _paraphrase_study_table(_load(BENCH / "stcil_paraphrase_study.json"))
    if name == "stcil-paraphrase-closed-loop":
        return _paraphrase_closed_loop_table(
            {
                "as shipped": _load(BENCH / "stcil_paraphrase_closed_loop_base.json"),
                "64 training sentences per trajectory": _load(BENCH / "stcil_paraphrase_closed_loop_more.json"),
                "the encoder's last layer fine-tuned": _load(BENCH / "stcil_finetuned_encoder.json"),
            }
        )
    if name == "chain-preset":
        return _chain_preset_table(_load(BENCH / "chains.json"))
    if name == "thesis-grid":
        return _grid_progress_tables(_load(BENCH / "thesis_grid" / "progress.json"))
    if name == "chain-dart":
        return _chain_preset_table(_load(BENCH / "chain_table_dart.json"))
    raise ResultsError(
        f"no benchmark table {name!r}; known: sim, train, grid, unknown-words, experts, babyai, babyai-autoencoder, "
        "stcil-paraphrase-study, stcil-paraphrase-closed-loop, "
        "chains, chain-preset, chain-dart, stcil-adapter, stcil-everyday, everyday-sentences-study, thesis-grid"
    )


def _stcil_adapter_table(d: dict[str, Any]) -> str:
    """ST-CIL, ST-CIL adapter and EL-CIL on Multi (`benchmarks/stcil_adapter.py`): closed-loop
    success and following on test sentences, new words and the shipped paraphrases."""
    rows = []
    for algo, r in d["learners"].items():
        label = r.get("label", f"`{algo}`")
        for kind, name in (
            ("test", "test sentences"),
            ("new_word", "new words"),
            ("paraphrases", "shipped paraphrases"),
        ):
            read = f" ({r['paraphrases_read']})" if kind == "paraphrases" else ""
            rows.append((label, name + read, _pct_seed(r[kind]["success"]), _pct_seed(r[kind]["following"])))
    headers = ["learner", "Multi sentences", "success %", "following %"]
    note = (
        f"Each learner's Multi run trained as the `{d['preset']}` preset trains it, {d['seeds']} seeds; "
        f"{d['closed_loop_episodes_per_behavior_and_seed']} closed-loop episodes per behaviour, sentence kind and "
        "seed, "
        f"{d['paraphrase_episodes_per_paraphrase_and_seed']} per shipped paraphrase and seed; mean over seeds ± 95 % t "
        "half-width, the Wilson interval of the episodes pooled over seeds in brackets. "
        f"Command `{d['command']}` at commit {d['commit']}; load {d['load_avg_1min_start']:.0f} at the start, "
        f"{d.get('load_avg_1min_end', float('nan')):.0f} at the end."
    )
    return "\n".join([table(headers, rows), "", note, "", _bench_provenance(d, "stcil_adapter", d["date"])])


def _everyday_study_table(d: dict[str, Any]) -> str:
    """The ST-CIL adapter per number of everyday sentences per training trajectory
    (`benchmarks/everyday_sentences_study.py`): test sentences and held-out everyday ones."""
    rows = [
        (
            k,
            _rate_cell(v["test"]["success"]),
            _rate_cell(v["held_out_everyday"]["success"]),
            _rate_cell(v["held_out_everyday"]["following"]),
        )
        for k, v in d["variants"].items()
    ]
    headers = ["everyday sentences per trajectory", "test sentences", "held-out everyday"]
    headers += ["held-out everyday, following"]
    note = (
        f"The ST-CIL adapter's Multi run trained as the `{d['preset']}` preset trains it, {d['seeds']} seeds, on the "
        f"first {d['trained_sentences_per_behavior']} everyday sentences of each behaviour; held out: its last "
        f"{d['held_out_sentences_per_behavior']}, driven {d['episodes_per_held_out_sentence_and_seed']} times per "
        f"sentence and seed, as the paraphrases are. Success in % (following where said), mean over seeds ± 95 % t "
        f"half-width, the episodes pooled over seeds in brackets. Command `{d['command']}` at commit {d['commit']}; "
        f"load {d['load_avg_1min_start']:.0f} at the start, {d.get('load_avg_1min_end', float('nan')):.0f} at the end."
    )
    where = _provenance("`benchmarks/everyday_sentences_study.py`", d["machine"], d["date"])
    return "\n".join([table(headers, rows), "", note, "", where])


PROXY_SETS = {"test": "test", "new_word": "new words", "template": "held-out template", "paraphrases": "paraphrases"}
"""The proxy's sentence sets (`benchmarks/stcil_paraphrase_study.py`), in its order."""


def _paraphrase_study_table(d: dict[str, Any]) -> str:
    """The proxy of ST-CIL adapter's sentence reading: a behaviour classifier's accuracy per variant
    on sentences it never trained on; the paraphrases read only for the variants chosen without them."""
    rows = []
    for variant, sets in d["variants"].items():
        cells = [_seed_cell(sets[k]["per_seed"], 100) if k in sets else "–" for k in PROXY_SETS]
        rows.append((f"`{variant}`", *cells))
    note = (
        f"Behaviour-classifier accuracy in %, mean ± 95 % t half-width over {d['seeds']} seeds. The variants "
        "were compared on the new-word and held-out-template sentences only; the paraphrases were read after "
        "the choice, for the chosen variants and the shipped one (–: not read). "
        f"Command `{d['command']}` at commit {d['commit']}; load {d['load_avg_1min_start']:.0f} at the start."
    )
    headers = ["variant", *(f"{name} %" for name in PROXY_SETS.values())]
    return "\n".join([table(headers, rows), "", note, "", _bench_provenance(d, "stcil_paraphrase_study", d["date"])])


def _paraphrase_closed_loop_table(runs: dict[str, dict[str, Any]]) -> str:
    """ST-CIL adapter in the closed loop as shipped and under each change the proxy chose: success on
    test sentences, new words and the shipped paraphrases, and its u-turn paraphrases per seed."""
    rows, commands = [], []
    for what, d in runs.items():
        (r,) = d["learners"].values()
        uturn = r["paraphrase_successes_per_behavior"]["multi/uturn_at_krucza"]
        per_seed = ", ".join(map(str, uturn["successes_per_seed"]))
        rows.append(
            (
                what,
                _pct_seed(r["test"]["success"]),
                _pct_seed(r["new_word"]["success"]),
                _pct_seed(r["paraphrases"]["success"]),
                f"{per_seed} of {uturn['episodes_per_seed']}",
            )
        )
        commands.append(f"`{d['command']}` (commit {d['commit']}, {d['date']}, load {d['load_avg_1min_start']:.0f})")
    seeds = sorted({d["seeds"] for d in runs.values()})
    note = (
        f"Multi at the quick preset's sizes, {', '.join(map(str, seeds))} seeds, one core; success in %, mean over "
        "seeds ± 95 % t half-width (the episodes pooled over seeds in brackets). Commands, in the rows' order: "
        + "; ".join(commands)
        + "."
    )
    headers = [
        "ST-CIL adapter",
        "test sentences",
        "new words",
        "shipped paraphrases",
        "u-turn paraphrases won, per seed",
    ]
    return "\n".join([table(headers, rows), "", note])


def _chain_table(d: dict[str, Any]) -> str:
    """Learners on the chain benchmark (`benchmarks/chain_table.py`): per seed, the rate of completing
    1..length instructions in a row and the average completed length, then mean ± t over seeds."""
    labels = {"bc": "BC", "cil": "CIL", "elcil": "EL-CIL", "lcil": "L-CIL", "film-cil": "FiLM-CIL"}
    length = d["length"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in d["rows"]:
        groups.setdefault((r["algo"], r["words"]), []).append(r)
    rows = []
    for (algo, words), rs in groups.items():
        rates = [[sum(c >= k for c in r["completed"]) / len(r["completed"]) for r in rs] for k in range(1, length + 1)]
        average = [sum(r["completed"]) / len(r["completed"]) for r in rs]
        kinds: dict[str, int] = {}
        for r in rs:
            for kind, n in r["failures"].items():
                kinds[kind] = kinds.get(kind, 0) + n
        failures = ", ".join(f"{k} {n}" for k, n in kinds.items() if n) or "none"
        rows.append(
            (
                labels.get(algo, algo),
                words,
                len(rs),
                *(_seed_cell(x, 100) for x in rates),
                _seed_cell(average, 1, 2),
                failures,
            )
        )
    headers = ["learner", "words", "seeds", *(f"{k} in a row" for k in range(1, length + 1)), "average length"]
    headers.append("first failed step (all seeds)")
    z = d["sizes"]
    note = (
        f"Trained on step demonstrations of {z['routes']} random routes ({z['epochs']} epochs, lr 0.001, ego inputs); "
        f"each seed driven through the same {d['chains']} chains of {length} step instructions, told seen-word or "
        "held-out-word sentences, the next instruction given when the car completes the one before (CALVIN's "
        "protocol). Rates in %; every cell mean ± 95 % t half-width over seeds. BC, told nothing, is the floor."
    )
    where = f"code at {d['commit']}, {d['machine']}; 1-minute load at the end {d['load_average_at_end'][0]:.0f}"
    return "\n".join([table(headers, rows), "", note, "", _provenance("`benchmarks/chain_table.py`", where)])


def _chain_preset_table(d: dict[str, Any]) -> str:
    """The chain preset's table (`chains.json`'s layout), rendered as its report section renders it."""
    from lcil.report.chains import chain_table_markdown

    z = d["sizes"]

    def said(v: Any) -> str:  # one value, or each of several (`lcil reproduce`'s results list them)
        return "/".join(map(str, v)) if isinstance(v, list) else str(v)

    rounds = z.get("dagger_rounds", 0)
    dart = f", DART noise {z['dart_noise']} on the training routes" if z.get("dart_noise") else ""
    note = (
        f"Every learner trained on step demonstrations of {z['routes']} random routes ({z['test_routes']} more for "
        f"T and N; {said(z['epochs'])} epochs, {said(z['seeds'])} seeds, lr 0.001, ego inputs{dart}), each seed "
        f"driven through the same {d['chains']} chains of {d['length']} step instructions"
        + (f"; each run also given {rounds} DAgger rounds, its last round driven beside it." if rounds else ".")
    )
    load = ", ".join(f"{x:.1f}" for x in d["load_average_at_end"])
    where = f"code at {d['commit']}, {d['machine']}; load average (1, 5, 15 min) at the end {load}"
    return "\n".join([note, "", chain_table_markdown(d), "", _provenance(f"`{d['how']}`", where)])


def _world_runs_provenance(d: dict[str, Any]) -> str:
    where = d["machine"]
    if "commit" in d:
        load = ", ".join(f"{x:.1f}" for x in d["load_average"])
        where = f"collected at {d['commit']} by `{d['command']}`; {where}, load average (1, 5, 15 min) {load}"
    return _provenance("`lcil world-train`, collected by `benchmarks/collect_world_runs.py`", where)


def _world_runs_table(d: dict[str, Any]) -> str:
    """The world runs beside the BabyAI papers' numbers (`lcil.report.worlds`), with where they come from."""
    from lcil.report.worlds import world_runs_table

    return "\n".join([world_runs_table(d), "", _world_runs_provenance(d)])


def _autoencoder_table(d: dict[str, Any]) -> str:
    """L-CIL beside EL-CIL on BabyAI (`lcil.report.worlds`), with where the runs come from."""
    from lcil.report.worlds import autoencoder_table

    return "\n".join([autoencoder_table(d), "", _world_runs_provenance(d)])


def _rate_cell(c: dict[str, Any]) -> str:
    """The report's cell (`lcil.evaluate.rates.Rate.cell`) of a rate stored as per-seed rates, k and n."""
    import numpy as np

    from lcil.evaluate.rates import Rate

    return Rate(np.array(c["per_seed"]), c["k"], c["n"]).cell()


WHATS = ("success", "following")
KINDS = {"test": "test", "new_word": "new words"}
"""The closed loop's sentence kinds, as the tables name them."""


def _grid_progress_tables(d: dict[str, Any]) -> str:
    """A long grid as it trains (`benchmarks/thesis_grid_progress.py`): every run's epochs, then
    each finished run's closed loop per column and sentence kind beside its offline MSE."""
    from lcil.registry import labels

    names = labels()
    progress = [
        (
            names.get(r["algo"], r["algo"]),
            f"`{r['experiment']}`",
            r["seeds"],
            f"{r['epochs_done']} of {r['epochs']}" + (" (done)" if r["done"] else ""),
            f"{r['epoch_seconds'] / 3600:.1f}",
        )
        for r in d["runs"]
    ]
    finished = []
    for r in d["runs"]:
        if not r["done"]:
            continue
        for column, kinds in r["closed_loop"].items():
            for kind, cells in kinds.items():
                s, f = (_rate_cell(cells[w]) for w in WHATS)
                mse = _seed_cell(cells["mse"]["per_seed"], digits=4) if "mse" in cells else "–"
                learner = names.get(r["algo"], r["algo"])
                finished.append((learner, f"`{r['experiment']}`", column, KINDS[kind], s, f, mse))
    parts = [
        table(["learner", "trained on", "seeds", "epochs", "hours of its epochs"], progress),
        "",
        f"{d['runs_done']} of {len(d['runs'])} runs of `{d['command']}` finished when collected (code at "
        f"{d['grid_code_commit'] or 'an unrecorded commit'}). Hours: the wall time of the run's epochs, its seeds "
        "trained together, two runs at a time beside other work (so not a speed measurement).",
    ]
    if finished:
        headers = ["learner", "trained on", "column", "sentences", "success %", "following %", "MSE, last epoch"]
        parts += [
            "",
            table(headers, finished),
            "",
            f"{d['closed_loop_episodes_per_behavior_and_seed']} closed-loop episodes per behaviour, sentence kind and "
            "seed, as `lcil reproduce` runs them; mean over seeds ± 95 % t half-width, the Wilson interval of the "
            "episodes pooled over seeds in brackets. MSE: the column's offline error with those sentences at the "
            "last epoch (Amb: at the states where the training behaviours part), mean ± t over seeds.",
        ]
    parts += ["", _provenance(f"`{d['collected_by']}`", d["machine"], d["date"], f"load {d['load_avg_1min']:.1f}")]
    return "\n".join(parts)


def _seed_cell(values: Sequence[float], scale: float = 1.0, digits: int = 0) -> str:
    """mean ± the 95 % t half-width over seeds (`lcil.metrics.intervals.seed_interval`)."""
    from lcil.metrics.intervals import seed_interval

    iv = seed_interval([scale * v for v in values])
    return f"{iv.estimate:.{digits}f} ± {(iv.high - iv.low) / 2:.{digits}f}"


def _experts_table(d: dict[str, Any]) -> str:
    """BC and CIL on the composite runs with each expert (`benchmarks/thesis_readings.py --json`)."""
    rows = []

    def order(r: dict[str, Any]) -> tuple[bool, bool, str, bool]:
        c = r["config"]
        return (r["algo"] != "bc", c["observation"] != "state", str(c["dart_noise"]), c["expert"] != "smooth")

    for r in sorted(d["rows"], key=order):
        c = r["config"]
        rows.append(
            (
                r["algo"].upper(),
                f"`{c['expert']}`",
                f"{c['observation']}, DART {c['dart_noise']:g}",
                len(r["seeds"]),
                _seed_cell(r["confusion_test_mse"], digits=4),
                _seed_cell(r["test_mse"], digits=4),
                _seed_cell(r["Comp_success"], 100),
                _seed_cell(r["Amb_success"], 100),
                _seed_cell(r["Comp_following"], 100),
                _seed_cell(r["Amb_following"], 100),
            )
        )
    headers = ["learner", "expert", "inputs, DART noise", "seeds", "MSE Comp", "MSE Amb", "success Comp", "success Amb"]
    headers += ["following Comp", "following Amb"]
    first = d["rows"][0]
    cfg = first["config"]
    note = (
        f"One composite-ambiguous run per learner and expert (Comp: the two composite behaviours; Amb: the "
        f"ambiguous one, never trained on), {cfg['trajectories']} demonstrations per behaviour, every "
        f"{cfg['step_stride']}th step, {cfg['epochs']} epochs at lr {cfg['lr']:g}, independent seed data; "
        f"{first['episodes_per_behaviour_and_seed']} closed-loop episodes per behaviour and seed. MSE: offline "
        "test error at the last epoch (Amb: on the ambiguous behaviour's states where the training behaviours "
        "part). Rates in %; every cell mean ± 95 % t half-width over seeds."
    )
    loads = ", ".join(f"{r['load_average_at_end'][0]:.0f}" for r in d["rows"])
    where = f"code at {first['commit']}, {first['machine']}; 1-minute load at each run's end: {loads}"
    return "\n".join([table(headers, rows), "", note, "", _provenance("`benchmarks/thesis_readings.py --json`", where)])


def _pct_seed(s: dict[str, Any]) -> str:
    lo, hi = s["pooled_episodes_wilson"]
    return f"{100 * s['mean']:.0f} ± {100 * s['seed_t_half_width']:.0f} (pooled {100 * lo:.0f}–{100 * hi:.0f})"


# --- the thesis's settings -----------------------------------------------------------------


def _value(v: Any) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_value(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    return f"`{v}`" if v is not None else "–"


def thesis_settings_table() -> str:
    """The thesis's settings beside the `tuned` and the `quick` presets' values."""
    from lcil.thesis import thesis_settings
    from lcil.train.config import make_config

    tuned = make_config("tuned", algo="lcil", experiment="multi-confusion")
    quick = make_config("quick", algo="lcil", experiment="multi-confusion")
    rows = []
    for s in thesis_settings():
        if s.field:
            ours = (_value(getattr(tuned, s.name)), _value(getattr(quick, s.name)))
        else:
            ours = (s.package, s.package)
        reading = s.reading.replace("\n", " ").replace("|", "\\|") if s.reading else ""
        rows.append((f"`{s.name}`", s.what, s.where, _value(s.value) if s.field else s.thesis, *ours, reading))
    headers = [
        "setting",
        "what",
        "where",
        "the thesis (`thesis` preset)",
        "`tuned` (L-CIL, Multi)",
        "`quick` (L-CIL, Multi)",
        "reading taken",
    ]
    record = "Generated from `src/lcil/scenarios/thesis_settings.toml` through `lcil.thesis`"
    note = _provenance(record, "the other columns from `lcil.presets` through `make_config`")
    return "\n".join([table(headers, rows), "", note])


# --- pages ---------------------------------------------------------------------------------


def measured(name: str) -> str:
    """A Markdown results file a measuring command wrote (`benchmarks/results/NAME.md`), verbatim."""
    path = BENCH / f"{name}.md"
    if not re.fullmatch(r"[a-z0-9_]+", name) or not path.is_file():
        raise ResultsError(f"no measured results file benchmarks/results/{name}.md")
    return path.read_text(encoding="utf-8").strip()


SOURCES: dict[str, Callable[[str], str]] = {
    "earlier": earlier,
    "measured": measured,
    "report": report_part,
    "bench": bench,
    "thesis": lambda what: thesis_settings_table() if what == "settings" else _unknown("thesis", what),
}


def _unknown(kind: str, what: str) -> str:
    raise ResultsError(f"no {kind} table {what!r}")


def render_spec(spec: str) -> str:
    kind, _, what = spec.strip().partition(" ")
    if kind not in SOURCES:
        raise ResultsError(f"unknown results source {kind!r} in marker {spec!r}; known: {', '.join(SOURCES)}")
    return SOURCES[kind](what.strip())


def render_page(text: str) -> str:
    """The page with every marker pair's content rendered afresh."""
    return MARKER.sub(lambda m: f"<!-- results: {m['spec']} -->\n{render_spec(m['spec'])}\n<!-- /results -->", text)


def pages(root: Path = ROOT) -> list[Path]:
    """Every page that may hold markers: the README and the site's pages."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


@dataclasses.dataclass(frozen=True)
class Stale:
    page: Path
    rendered: str


def stale_pages(root: Path = ROOT) -> list[Stale]:
    """The pages whose tables differ from what the results files give."""
    out = []
    for p in pages(root):
        text = p.read_text(encoding="utf-8")
        new = render_page(text)
        if new != text:
            out.append(Stale(p, new))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="rewrite nothing; exit 1 naming every stale page")
    args = ap.parse_args(argv)
    stale = stale_pages()
    for s in stale:
        rel = s.page.relative_to(ROOT)
        if args.check:
            print(f"{rel}: its tables differ from the results files (run python docs/render_results.py)")
        else:
            s.page.write_text(s.rendered, encoding="utf-8")
            print(f"{rel}: tables rendered")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())

"""# A world's grid in numbers: its run folders collected, and the table beside the BabyAI papers'

`collect_world_runs` reads `lcil world-train` run folders (each `config.json` and `success.json`:
per seed, the level's own success on the held-out episodes, and with every mission swapped for
another) into one results dict, with the papers' numbers (`lcil.worlds.babyai.PUBLISHED`: each
with its paper, table and where it was read) beside them. `world_runs_table` renders it as one
table, ours and theirs; `autoencoder_table` sets L-CIL beside EL-CIL (what the sentence
auto-encoder adds). `lcil reproduce --preset babyai` writes both into its report, and the
documentation renders them from `benchmarks/results/babyai_levels.json`.
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from lcil.metrics.intervals import rate_seed_interval
from lcil.metrics.stats import welch_pvalue


class WorldRunsError(ValueError):
    """A folder is no finished world run, or a results file cannot be read or joined."""


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A Markdown table."""
    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def machine() -> str:
    """What a results file says of the machine: its architecture and cores."""
    return f"{platform.machine()}, {os.cpu_count()} cores"


def _key(row: dict[str, Any]) -> tuple[str, str, int, tuple[str, ...]]:
    c = row["config"]
    return row["success"]["task"], c["algo"], int(c["demos"]), tuple(c.get("held_out_words", ()))


def read_world_run(run: Path) -> dict[str, Any]:
    """A finished run folder's row: its name, config and judgement as written."""
    try:
        config = json.loads((run / "config.json").read_text(encoding="utf-8"))
        success = json.loads((run / "success.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise WorldRunsError(f"{run}: not a finished lcil world-train run folder ({e})") from None
    return {"run": run.name, "config": config, "success": success}


def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        loaded: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise WorldRunsError(f"{path}: not a readable {what} ({e})") from None
    return loaded


def collect_world_runs(
    runs: Sequence[Path], include: Sequence[Path] = (), published: Path | None = None
) -> dict[str, Any]:
    """Every run (included results files' runs first, in their order; a run folder of the same
    level, learner, demonstration count and held-out words replaces its row), and the papers'
    numbers as they were read. A results file collected on another machine is refused."""
    here = machine()
    rows: dict[tuple[str, str, int, tuple[str, ...]], dict[str, Any]] = {}
    for path in include:
        earlier = _read_json(path, "results file")
        if earlier.get("machine") != here:
            raise WorldRunsError(f"{path}: collected on {earlier.get('machine')}, not this machine ({here})")
        rows.update({_key(r): r for r in earlier["runs"]})
    rows.update({_key(r): r for r in map(read_world_run, runs)})
    out: dict[str, Any] = {"machine": here, "runs": list(rows.values())}
    if published is not None:
        out["published"] = _read_json(published, "published-numbers file")
    return out


LEVELS = ("GoToRedBallGrey", "GoToRedBall", "GoToLocal", "PickupLoc", "PutNextLocal")
"""The BabyAI levels in the papers' order of difficulty."""
WORLD_LEARNERS = {"bc": "BC", "elcil": "EL-CIL", "lcil": "L-CIL", "film-cil": "FiLM-CIL", "st-cil": "ST-CIL"}


def _level(task: str) -> str:
    return task.removeprefix("BabyAI-").removesuffix("-v0")


def _rate_cell(values: Sequence[float]) -> str:
    """mean [95 % t interval over seeds], in %, the ends clipped to [0, 100] (`rate_seed_interval`)."""
    iv = rate_seed_interval(values)
    return f"{100 * iv.estimate:.1f} [{100 * iv.low:.1f}, {100 * iv.high:.1f}]"


def to_99(rows: list[dict[str, Any]]) -> str:
    """The smallest demonstration count whose mean success over seeds reaches 99 %, of those run."""
    means = {r["config"]["demos"]: sum(r["success"]["success"]) / len(r["success"]["success"]) for r in rows}
    reached = [n for n, m in sorted(means.items()) if m >= 0.99]
    if reached:
        return f"{reached[0]:,} (of {', '.join(f'{n:,}' for n in sorted(means))})"
    return f"not reached up to {max(means):,}"


def _published_rows(level: str, numbers: list[dict[str, Any]]) -> list[tuple[Any, ...]]:
    """One row per published learner and demonstration count of `level`; its demonstrations-to-99 %
    on that learner's 1 M-demonstration row."""
    mine = [n for n in numbers if n["level"] == level]
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    for n in mine:
        demos = n.get("demos", 1_000_000)
        row = rows.setdefault((n["learner"], demos), {"success": "not found", "to_99": "not found", "from": []})
        checked = "checked in the paper's text" if n.get("checked_against_paper") else "unchecked"
        cite = f"[{n['source'].removeprefix('babyai-')}] {n['table'].split(' (')[0]} ({checked})"
        if cite not in row["from"]:
            row["from"].append(cite)
        if n["quantity"] == "success":
            pm = f" ± {100 * n['plus_minus']:.1f}" if "plus_minus" in n else ""
            row["success"] = f"{100 * n['value']:.1f}{pm}"
        else:
            row["to_99"] = f"{n['low']:,}–{n['high']:,}"
    ordered = sorted(rows.items(), key=lambda kv: (-kv[0][1], kv[0][0]))
    return [
        (level, f"{learner} (published)", f"{demos:,}", "–", r["success"], "–", r["to_99"], "; ".join(r["from"]))
        for (learner, demos), r in ordered
    ]


def _held_out_word_rows(level: str, runs: list[dict[str, Any]]) -> list[tuple[Any, ...]]:
    """Runs of `level` whose demonstrations left some words out: the level's own episodes, then
    apart those whose missions use trained words only and those that use a held-out one."""
    rows: list[tuple[Any, ...]] = []
    order = list(WORLD_LEARNERS)
    for r in sorted(
        runs, key=lambda r: (r["config"]["held_out_words"], order.index(r["config"]["algo"]), r["config"]["demos"])
    ):
        c, s = r["config"], r["success"]
        if _level(s["task"]) != level:
            continue
        label = f"{WORLD_LEARNERS.get(c['algo'], c['algo'])}, {' '.join(c['held_out_words'])} held out"
        parts = [("", s), *((f": {t.split()[-1]} episodes", p) for t, p in s.get("splits", {}).items())]
        for what, part in parts:
            other = part.get("misinstructed")
            told = _rate_cell(other["success"]) if other else "–"
            rows.append(
                (
                    level,
                    label + what,
                    f"{c['demos']:,}",
                    len(part["success"]),
                    _rate_cell(part["success"]),
                    told,
                    "–",
                    "lcil",
                )
            )
    return rows


def world_runs_table(d: dict[str, Any]) -> str:
    """`lcil world-train` runs (`benchmarks/collect_world_runs.py`) beside the BabyAI papers'
    numbers: success per seed, told its mission or another, and demonstrations to 99 %."""
    runs = d["runs"]
    numbers = d.get("published", {}).get("numbers", [])
    order = list(WORLD_LEARNERS)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in runs:
        if not r["config"].get("held_out_words"):  # the level's own protocol; held-out-word runs come after
            groups.setdefault((_level(r["success"]["task"]), r["config"]["algo"]), []).append(r)
    levels = sorted({lv for lv, _ in groups}, key=lambda lv: (LEVELS.index(lv) if lv in LEVELS else len(LEVELS), lv))
    rows: list[tuple[Any, ...]] = []
    for level in levels:
        for (lv, algo), rs in sorted(groups.items(), key=lambda kv: order.index(kv[0][1]) if kv[0][1] in order else 99):
            if lv != level:
                continue
            reached = to_99(rs)
            for r in sorted(rs, key=lambda r: r["config"]["demos"]):
                c, s = r["config"], r["success"]
                other = s.get("misinstructed")
                rows.append(
                    (
                        level,
                        WORLD_LEARNERS.get(algo, algo),
                        f"{c['demos']:,}",
                        len(s["success"]),
                        _rate_cell(s["success"]),
                        _rate_cell(other["success"]) if other else "– (one mission)",
                        reached,
                        "lcil",
                    )
                )
        rows += _held_out_word_rows(level, [r for r in runs if r["config"].get("held_out_words")])
        rows += _published_rows(level, numbers)
    settings = sorted({(c["epochs"], c["lr"], c["batch_size"]) for c in (r["config"] for r in runs)})
    episodes = sorted({r["success"]["episodes"] for r in runs})
    sources = sorted({r["config"]["source"] for r in runs})
    note = (
        f"lcil: {', '.join(f'{e} epochs, Adam at {lr:g}, batch {b}' for e, lr, b in settings)}; success on "
        f"{', '.join(map(str, episodes))} held-out episodes per seed, in %, mean [95 % t interval over seeds, "
        f"its ends clipped to 0 and 100] ({', '.join(sources)}). Demonstrations to 99 %: for lcil, the smallest "
        "demonstration count run whose mean over seeds reaches 99 %; for the papers, the 99 % credible interval "
        "of their interpolation over demonstration counts (BabyAI 1.0's bot-imitation sample efficiency)."
    )
    pub = d.get("published")
    cites = ""
    if pub:
        refs = "; ".join(
            f"[{k.removeprefix('babyai-')}] {v['paper']}, {v['version']}" for k, v in sorted(pub["sources"].items())
        )
        checked = sum(1 for n in numbers if n.get("checked_against_paper"))
        cites = (
            f"Published: {refs}. Of the file's {len(numbers)} published numbers, {checked} were found in the "
            "paper's own text (\"checked in the paper's text\"); every other one was read from a third-party "
            "transcription of the paper's table and is marked \"unchecked\": the papers' text reachable here is "
            "each page's opening, not its tables (`src/lcil/worlds/babyai_published.json` names, for each number, its "
            "paper, version, table and the line or passage it was read from). "
            '"not found": no number could be read for it.'
        )
    parts = [
        markdown_table(
            ["level", "learner", "demos", "seeds", "success", "told another mission", "demos to 99 %", "from"], rows
        ),
        "",
        note,
    ]
    if cites:
        parts += ["", cites]
    return "\n".join(parts)


def _autoencoder_comparisons(
    runs: list[dict[str, Any]],
) -> list[tuple[str, str, list[float] | None, list[float], list[float]]]:
    """(level, episodes judged, BC's per-seed success or None, EL-CIL's, L-CIL's) for every level and
    split where EL-CIL and L-CIL ran from the same demonstrations: the level's own episodes, then
    for a held-out-word run its own episodes and each split apart."""
    by: dict[tuple[str, str, int, tuple[str, ...]], dict[str, Any]] = {}
    for r in runs:
        c = r["config"]
        by[(_level(r["success"]["task"]), c["algo"], c["demos"], tuple(c.get("held_out_words", ())))] = r["success"]
    out: list[tuple[str, str, list[float] | None, list[float], list[float]]] = []
    keys = sorted({(lv, n, w) for lv, a, n, w in by}, key=lambda k: (LEVELS.index(k[0]) if k[0] in LEVELS else 99, k))
    for level, demos, words in keys:
        el, l_ = by.get((level, "elcil", demos, words)), by.get((level, "lcil", demos, words))
        if el is None or l_ is None:
            continue
        bc = by.get((level, "bc", demos, words))
        held = f", {' '.join(words)} held out" if words else ""
        out.append((level, f"the level's own{held}", bc["success"] if bc else None, el["success"], l_["success"]))
        for split, part in el.get("splits", {}).items():
            other = l_.get("splits", {}).get(split)
            floor = bc.get("splits", {}).get(split) if bc else None
            if other is not None:
                blind = floor["success"] if floor else None
                out.append((level, f"{split.split()[-1]}{held}", blind, part["success"], other["success"]))
    return out


def autoencoder_table(d: dict[str, Any]) -> str:
    """L-CIL (EL-CIL with the sentence auto-encoder) against EL-CIL on BabyAI, per level and
    held-out-word split: the two per-seed intervals, the difference of means and Welch's p."""
    comparisons = _autoencoder_comparisons(d["runs"])
    rows: list[tuple[Any, ...]] = []
    above = below = 0
    for level, episodes, bc, el, l_ in comparisons:
        diff = 100 * (sum(l_) / len(l_) - sum(el) / len(el))
        p = welch_pvalue(l_, el)
        if p < 0.05:
            above, below = above + (diff > 0), below + (diff < 0)
        blind = _rate_cell(bc) if bc else "–"
        rows.append((level, episodes, blind, _rate_cell(el), _rate_cell(l_), f"{diff:+.1f}", f"{p:.3f}"))
    n = len(comparisons)
    verdict = (
        f"Over these {n} comparisons L-CIL's mean is above EL-CIL's in "
        f"{sum(1 for *_, el, l_ in comparisons if sum(l_) / len(l_) > sum(el) / len(el))}; Welch's t over seeds "
        f"finds a difference at p < 0.05 in {above + below} ({above} with L-CIL above, {below} below), where "
        f"chance alone, with no difference anywhere, would give {0.05 * n:.2f} on average."
    )
    note = (
        "Success in %, mean [95 % t interval over seeds] as in the table above; BC: the instruction-blind "
        "learner on the same episodes; L-CIL − EL-CIL: the difference "
        "of the means in points; p: Welch's two-sided t-test over the seeds (three per learner, so only a large "
        "difference can show). L-CIL is EL-CIL with the sentence auto-encoder: a decoder reconstructs the "
        "mission from the sentence code, its loss added to the action loss."
    )
    headers = ["level", "episodes", "BC", "EL-CIL", "L-CIL", "L-CIL − EL-CIL", "p"]
    return "\n".join([markdown_table(headers, rows), "", verdict, "", note])


def render_world_report(results: dict[str, Any]) -> str:
    """report.md of a world's grid (`lcil.experiments.worlds`): how it was run, the table beside
    the papers, what the sentence auto-encoder adds (where EL-CIL and L-CIL both ran), the runs."""
    s = results["settings"]
    lines = [
        f"# {results['grid']}: lcil's learners beside the BabyAI papers",
        "",
        f"{results['about'][0].upper()}{results['about'][1:]}. Every run: {s['seeds']} seeds trained together, "
        f"{s['epochs']} epochs, each seed judged on {s['eval_episodes']} held-out episodes by the level's own success.",
        "",
        f"- command: `{results['command']}`",
        f"- machine: {results['described_machine']}; load average (1, 5, 15 min) at the end "
        + ", ".join(f"{x:.1f}" for x in results["load_average"]),
        f"- wall time: {results['wall_seconds']:.0f} s",
        *(f"- {line}" for line in results.get("left_out", ())),
        "",
        "## Success beside the papers",
        "",
        world_runs_table(results),
    ]
    if _autoencoder_comparisons(results["runs"]):
        lines += ["", "## What the sentence auto-encoder adds", "", autoencoder_table(results)]
    lines += ["", "## Runs", "", markdown_table(["run folder", "learner", "level"], _run_rows(results["runs"]))]
    return "\n".join(lines) + "\n"


def _run_rows(runs: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    return [
        (
            f"`runs/{r['run']}`",
            WORLD_LEARNERS.get(r["config"]["algo"], r["config"]["algo"]),
            _level(r["success"]["task"]),
        )
        for r in runs
    ]

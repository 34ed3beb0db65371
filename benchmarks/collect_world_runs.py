"""Collect `lcil world-train` run folders, and the BabyAI papers' numbers, into one results file.

    python benchmarks/collect_world_runs.py runs/babyai/* \\
        --include benchmarks/results/babyai_first.json --out benchmarks/results/babyai_levels.json

The results file records how it was made: this command, the checkout's commit, the machine
and its load average when it was collected. Each run folder's `config.json` and `success.json`
are copied as they are (`lcil.report.worlds.collect_world_runs`). `--include` carries the runs
of a results file collected before (a run folder of the same level, learner and demonstration
count, and the same held-out words, replaces its row); the papers' numbers are the package's
(`src/lcil/worlds/babyai_published.json`: each number with its paper, table and where it was
read) unless `--published` names another file, so the documentation renders ours and theirs
as one table.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

from lcil.files import atomic_write_text
from lcil.report.worlds import WorldRunsError, collect_world_runs
from lcil.worlds.babyai import PUBLISHED


def _commit() -> str:
    git = ["git", "rev-parse", "--short", "HEAD"]
    return subprocess.run(git, capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path)
    ap.add_argument("--include", nargs="*", type=Path, default=[], help="Results files collected before.")
    ap.add_argument("--published", type=Path, default=PUBLISHED, help="The papers' numbers (default: the package's).")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    made = {
        "command": shlex.join(
            ["python", "benchmarks/collect_world_runs.py", *(argv if argv is not None else sys.argv[1:])]
        ),
        "commit": _commit(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    try:
        collected = collect_world_runs(args.runs, args.include, args.published)
    except WorldRunsError as e:
        raise SystemExit(str(e)) from None
    atomic_write_text(args.out, json.dumps({**made, **collected}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What a run folder records of the work finished (`lcil.train.rundir.RunDir`): `metrics.jsonl`,
one JSON line per epoch per seed (read back row by row, checked to hold every (epoch, seed),
written as strict JSON), and `done`, the epochs each seed finished."""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from lcil.train.integrity import RunDirIntegrityError, _finite

_SEED_KEY = re.compile(r"^[0-9]+$")


def parse_metrics(path: Path, advice: str) -> list[dict]:
    """The rows of the metrics file `path` (none if absent); `RunDirIntegrityError` naming the
    line if one is not a metrics row (`advice`: what to do about it)."""
    if not path.exists():
        return []
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise RunDirIntegrityError(f"{path}: unreadable ({e}); {advice}") from None
    for i, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            if not (isinstance(row, dict) and isinstance(row["epoch"], int) and isinstance(row["seed"], int)):
                raise ValueError("not a row with an int epoch and seed")
        except (ValueError, KeyError) as e:
            raise RunDirIntegrityError(f"{path}, line {i}: not a metrics row ({e}); {advice}") from None
        rows.append(row)
    return rows


def check_complete(path: Path, rows: list[dict], epochs: int, seeds: Iterable[int], advice: str) -> None:
    """`RunDirIntegrityError` unless `rows` hold exactly one row per (epoch, seed), epochs 1..`epochs`."""
    seeds = list(seeds)
    want = {(e, s) for e in range(1, epochs + 1) for s in seeds}
    have = [(r["epoch"], r["seed"]) for r in rows]
    missing = sorted(want - set(have))
    extra = sorted(set(have) - want) or sorted({k for k in have if have.count(k) > 1})
    if missing or extra:
        what = (
            f"lacks {len(missing)} (epoch, seed) row(s), e.g. {missing[:3]}"
            if missing
            else f"has unexpected or repeated rows, e.g. {extra[:3]}"
        )
        raise RunDirIntegrityError(
            f"{path}: incomplete for epochs 1–{epochs} × seeds {sorted(seeds)}: {what}; {advice}"
        )


def metrics_text(rows: list[dict]) -> str:
    """The file's text: one strict-JSON line per row (non-finite values as null)."""
    return "".join(json.dumps({k: _finite(v) for k, v in r.items()}, allow_nan=False) + "\n" for r in rows)


def done_text(epochs: int, seeds: Iterable[int] | None) -> str:
    """`done`'s text: the epochs finished by each seed."""
    body: dict[str, Any] = {"epochs": int(epochs)}
    if seeds is not None:
        body["seeds"] = {str(s): int(epochs) for s in seeds}
    return json.dumps(body) + "\n"


def parse_done(path: Path, config: Path, advice: str) -> dict[int, int] | None:
    """{seed: epochs finished} from the `done` file `path` (None if absent). A legacy `done`
    (epochs only) takes its seeds from the run's `config` file."""
    if not path.exists():
        return None
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
        epochs = int(body["epochs"])
        if "seeds" in body:
            seeds = body["seeds"]
            if not (isinstance(seeds, dict) and all(_SEED_KEY.match(k) for k in seeds)):
                raise ValueError("seeds is not {seed: epochs}")
            return {int(k): int(v) for k, v in seeds.items()}
        cfg = json.loads(config.read_text(encoding="utf-8"))
        first, n = int(cfg.get("first_seed", 0)), int(cfg["seeds"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise RunDirIntegrityError(f"{path}: unreadable ({type(e).__name__}: {e}); {advice}") from None
    return dict.fromkeys(range(first, first + n), epochs)

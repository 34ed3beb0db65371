"""# How a preset differs from the thesis, read off the training configs it produces

Printed in the report's "This preset against the thesis" section: seeds, epochs per
experiment, and every `TrainConfig` field whose value differs from the thesis preset's,
with the algorithms it concerns.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lcil.experiments.grid import config_dict, grid, train_config
from lcil.presets import PRESETS, Preset
from lcil.registry import ALGORITHMS, EXPERIMENTS


def _ids(keep) -> str:
    return ", ".join(a.id for a in ALGORITHMS.values() if keep(a))


def _field_users() -> dict[str, str]:
    """TrainConfig fields only some algorithms read → those algorithms (`lcil.registry`)."""
    decoders = _ids(lambda a: a.decodes)
    return {"freeze_after_epochs": _ids(lambda a: a.freeze == "epochs"),
            "freeze_patience": _ids(lambda a: a.freeze == "rises"),
            "teacher_forcing": decoders, "sentence_loss": decoders}


def deviations(preset: Preset) -> list[str]:
    """How `preset` differs from the thesis, field by field, read off the actual configs."""
    thesis = PRESETS["thesis"]
    out: list[str] = []
    if (preset.seeds, preset.seeds_bc) != (thesis.seeds, thesis.seeds_bc):
        out.append(f"seeds: {preset.seeds} per algorithm, {preset.seeds_bc} for BC "
                   f"(thesis: {thesis.seeds}, {thesis.seeds_bc} for BC)")
    for e in EXPERIMENTS:
        if preset.epochs_for(e) != thesis.epochs_for(e):
            out.append(f"epochs of {e}: {preset.epochs_for(e)} (thesis: {thesis.epochs_for(e)})")
    seen: dict[str, tuple[Any, Any, set[str]]] = {}
    for spec in grid(preset):
        ours = config_dict(train_config(spec, preset))
        base = config_dict(train_config(dataclasses.replace(spec, seeds=thesis.seeds_for(spec.algo)), thesis))
        for k in sorted(set(ours) | set(base)):
            if k in ("epochs", "seeds", "device") or ours.get(k) == base.get(k):
                continue
            key = f"{k}={ours.get(k)!r}/{base.get(k)!r}"
            seen.setdefault(key, (ours.get(k), base.get(k), set()))[2].add(spec.algo)
    only = _field_users()
    for key, (v, b, algos) in seen.items():
        field_name = key.split("=", 1)[0]
        who = f" ({only[field_name]} only)" if field_name in only else ""
        if not who and len(algos) < len({s.algo for s in grid(preset)}):
            who = f" ({', '.join(sorted(algos))})"
        out.append(f"{field_name}: {v!r} (thesis: {b!r}){who}")
    return out

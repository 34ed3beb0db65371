"""The thesis's settings as data (`scenarios/thesis_settings.toml`) and a config's differences from them.

Every setting the thesis states is one `ThesisSetting`: its value (in `TrainConfig` terms where
a field holds it, per algorithm or per experiment where the thesis varies it), where the thesis
says so, and, where the text is ambiguous, garbled or silent, the reading taken and its
alternatives. `differences(config)` compares one run's config (a plain dict, so this base
module needs nothing above it) against the record, row by row; the report's "Differences
from the thesis" section is made of these rows (`lcil.experiments.deviations`).
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

#: The record's file, shipped with the package.
SETTINGS_FILE = "thesis_settings.toml"
#: TrainConfig fields that are not settings of the thesis: what runs, where, under which seed, on which
#: demonstrations, and what is measured while it trains (the closed-loop probe changes no number of the learner).
NOT_THESIS_SETTINGS = frozenset(
    {
        "algo",
        "experiment",
        "first_seed",
        "data_seed",
        "device",
        "demos",
        "demos_sha256",
        "probe_every",
        "probe_episodes",
    }
)


class ThesisRecordError(ValueError):
    """The shipped record is malformed (a row without its keys, an unknown `by`)."""


@dataclass(frozen=True)
class Alternative:
    """Another reading of an ambiguous setting."""

    value: Any
    reading: str


@dataclass(frozen=True)
class ThesisSetting:
    """One row of the record."""

    name: str
    """The `TrainConfig` field it is about (or a name of its own when `field` is False)."""
    what: str
    """The setting as the thesis names it."""
    thesis: str
    """The thesis's own words."""
    where: str
    """Section, table or equation."""
    value: Any = None
    """The thesis's value in config terms (`by`: a mapping per algo / experiment, "*" the rest)."""
    by: str | None = None
    """None, "algo" or "experiment"."""
    field: bool = True
    """False: the setting is fixed in the code, `package` says how."""
    reading: str = ""
    """The reading taken where the thesis is ambiguous or silent ("": it is explicit)."""
    alternatives: tuple[Alternative, ...] = ()
    package: str = ""
    """Fixed rows: what the code does."""
    same: bool = True
    """Fixed rows: whether that is the thesis's setting."""

    def expected(self, algo: str, experiment: str) -> Any:
        """The thesis's value for a run of `algo` on `experiment`."""
        if self.by is None:
            return self.value
        key = algo if self.by == "algo" else experiment
        return self.value.get(key, self.value["*"])


@dataclass(frozen=True)
class Difference:
    """One row where a run's config is not the thesis's."""

    setting: ThesisSetting
    ours: Any
    """The run's value (fixed rows: `setting.package`)."""
    theirs: Any
    """The thesis's value in config terms (fixed rows: `setting.thesis`)."""
    known_alternative: str = field(default="")
    """The record's reading of `ours`, when it is one of the recorded alternatives."""


def _row(d: Mapping[str, Any]) -> ThesisSetting:
    missing = [k for k in ("name", "what", "thesis", "where") if k not in d]
    if missing:
        raise ThesisRecordError(f"{SETTINGS_FILE}: setting {d.get('name', '?')!r} lacks {missing}")
    d = dict(d)
    d["alternatives"] = tuple(Alternative(a["value"], a["reading"]) for a in d.get("alternatives", ()))
    if d.get("by") not in (None, "algo", "experiment"):
        raise ThesisRecordError(f"{SETTINGS_FILE}: setting {d['name']!r}: by must be 'algo' or 'experiment'")
    if d.get("field", True) and "value" not in d:
        raise ThesisRecordError(f"{SETTINGS_FILE}: setting {d['name']!r} has no value")
    return ThesisSetting(**d)


@functools.cache
def thesis_settings() -> tuple[ThesisSetting, ...]:
    """Every row of the shipped record, in its order."""
    text = resources.files("lcil").joinpath("scenarios", SETTINGS_FILE).read_text(encoding="utf-8")
    return tuple(_row(d) for d in tomllib.loads(text)["setting"])


def get_setting(name: str) -> ThesisSetting:
    """The row called `name`; KeyError listing the names otherwise."""
    for s in thesis_settings():
        if s.name == name:
            return s
    raise KeyError(f"no thesis setting {name!r}; known: {', '.join(s.name for s in thesis_settings())}")


def thesis_values(algo: str, experiment: str) -> dict[str, Any]:
    """The thesis's value of every config field it states, for one run (a `TrainConfig` override dict)."""
    return {s.name: _plain(s.expected(algo, experiment)) for s in thesis_settings() if s.field}


def _plain(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _same(ours: Any, theirs: Any) -> bool:
    if isinstance(ours, (list, tuple)) or isinstance(theirs, (list, tuple)):
        return list(ours) == list(theirs)
    return bool(ours == theirs)


def fixed_differences() -> list[Difference]:
    """The rows fixed in the code (no config field) where the code is not the thesis (Python 2.7)."""
    return [Difference(s, s.package, s.thesis) for s in thesis_settings() if not s.field and not s.same]


def differences(config: Mapping[str, Any], fixed: bool = True) -> list[Difference]:
    """Every row of the record where `config` (a `TrainConfig` as a dict) is not the thesis's.

    `fixed`: include the rows fixed in the code that differ (`fixed_differences`).
    """
    algo, experiment = config["algo"], config["experiment"]
    out = []
    for s in thesis_settings():
        if not s.field:
            continue
        if s.name not in config:
            raise ThesisRecordError(f"{SETTINGS_FILE}: setting {s.name!r} is not a field of the config")
        ours, theirs = config[s.name], s.expected(algo, experiment)
        if not _same(ours, theirs):
            alt = next((a.reading for a in s.alternatives if _same(a.value, ours)), "")
            out.append(Difference(s, ours, theirs, alt))
    return out + (fixed_differences() if fixed else [])


__all__ = [
    "NOT_THESIS_SETTINGS",
    "Alternative",
    "Difference",
    "ThesisRecordError",
    "ThesisSetting",
    "differences",
    "fixed_differences",
    "get_setting",
    "thesis_settings",
    "thesis_values",
]

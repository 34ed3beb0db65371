"""The thesis's settings as data (`scenarios/thesis_settings.toml`) and a config's differences from them.

Every setting the thesis states, reads ambiguously or leaves unsaid is one `ThesisSetting`: its
value (in `TrainConfig` terms where a field holds it, per algorithm or per experiment where the
thesis varies it), the thesis's own words it reads (`quote`) and the exact places that say so
(`where`, each one of the thesis's table of contents, `scenarios/thesis_contents.toml`), whether
the thesis states it, is ambiguous, is silent or the row is lcil's own (`status`), and, where the
text is ambiguous, garbled or silent, the reading taken and its alternatives.
`differences(config)` compares one run's config (a plain dict, so this base module needs
nothing above it) against the record, row by row; the report's "Differences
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
#: The thesis's table of contents (numbers and titles of its sections, tables, figures, equations).
CONTENTS_FILE = "thesis_contents.toml"
#: What the thesis does with a setting: states it, words it ambiguously, says nothing of it, or
#: the row is a setting of lcil's own extensions (at the value that turns them off).
STATUSES = ("stated", "ambiguous", "silent", "beyond")
#: Statuses whose rows are readings of ours, listed in the report beside the departures.
READING_STATUSES = ("ambiguous", "silent")
#: How `where` names each kind of place (`"§8.1.3"`, `"Table 6.1"`, `"eq. 6.4"`, ...).
_PLACE_KINDS = {
    "§": "sections",
    "Table ": "tables",
    "Figure ": "figures",
    "eq. ": "equations",
    "Algorithm ": "algorithms",
    "Grammar ": "grammars",
}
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
    """The exact places, "; "-separated: sections, tables, figures, equations (`places`)."""
    quote: str = ""
    """The thesis's own words the row reads, verbatim ("" only where the thesis is silent)."""
    status: str = "stated"
    """One of `STATUSES`."""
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

    @property
    def places(self) -> tuple[str, ...]:
        """`where` split into its places: `("Table 6.1", "§6.2")`."""
        return tuple(p.strip() for p in self.where.split(";") if p.strip())

    @property
    def is_reading(self) -> bool:
        """Whether the row's value is a reading of ours (the thesis ambiguous or silent)."""
        return self.status in READING_STATUSES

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
    if d.get("status", "stated") not in STATUSES:
        raise ThesisRecordError(f"{SETTINGS_FILE}: setting {d['name']!r}: status must be one of {STATUSES}")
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


@functools.cache
def thesis_contents() -> dict[str, dict[str, str]]:
    """The thesis's table of contents: kind ("sections", "tables", ...) → {number: title}."""
    text = resources.files("lcil").joinpath("scenarios", CONTENTS_FILE).read_text(encoding="utf-8")
    return {kind: dict(rows) for kind, rows in tomllib.loads(text).items()}


def place_exists(place: str) -> bool:
    """Whether `place` ("§8.1.3", "Table 6.1", "eq. 6.4", ...) is in the thesis's table of contents."""
    for prefix, kind in _PLACE_KINDS.items():
        if place.startswith(prefix):
            return place[len(prefix) :] in thesis_contents().get(kind, {})
    return False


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
    """The rows fixed in the code (no config field) where the code is not the thesis."""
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
    "READING_STATUSES",
    "STATUSES",
    "Alternative",
    "Difference",
    "ThesisRecordError",
    "ThesisSetting",
    "differences",
    "fixed_differences",
    "get_setting",
    "place_exists",
    "thesis_contents",
    "thesis_settings",
    "thesis_values",
]

"""# Which studies, in which stages: from the registry's experiments to the report's sections

`study_names()` lists the studies the experiments of `lcil.registry.EXPERIMENTS` name
(`Experiment.studies`), in the registry's order; `get_study(name)` makes one (the module
`lcil.experiments.studies.<name>`, or a module outside the package named by its dotted
path, whose `STUDY` makes it). `run_studies(r, names)` keeps those that apply to the
preset and runs their jobs in stages (`lcil.experiments.stages.run_stage`): each stage
takes every study whose `after` studies have their results, its jobs all at once, longest
first. Then every study renders its parts, in order; `merge_sections` joins the parts with
one heading into one section.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Sequence
from typing import Any

from lcil.experiments.stages import run_stage
from lcil.experiments.studies.base import Reproduction, Section, Study
from lcil.registry import EXPERIMENTS


class UnknownStudyError(KeyError):
    """A study name that names no module with a `STUDY`."""

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0])


def study_names() -> list[str]:
    """Every study the registry's experiments name, in their order, once each."""
    return list(dict.fromkeys(name for e in EXPERIMENTS.values() for name in e.studies))


_NOT_STUDIES = ("base", "schedule", "splits")
"""The package's modules that hold no study."""


def _builtin_names() -> list[str]:
    package = importlib.import_module(__package__ or "lcil.experiments.studies")
    return sorted(m.name for m in pkgutil.iter_modules(package.__path__) if m.name not in _NOT_STUDIES)


def get_study(name: str) -> Study:
    """A new study of `name` (see the module docstring); an unknown one lists the package's."""
    path = name if "." in name else f"{__package__}.{name}"
    try:
        module = importlib.import_module(path)
    except ModuleNotFoundError as e:
        if e.name is not None and not path.startswith(e.name):
            raise  # the module exists but an import of its own failed
        raise UnknownStudyError(f"unknown study {name!r}; valid: {', '.join(_builtin_names())}") from None
    make = getattr(module, "STUDY", None)
    if make is None:
        raise UnknownStudyError(f"study module {path!r} has no STUDY")
    study = make()
    if not isinstance(study, Study):
        raise UnknownStudyError(f"{path}.STUDY made {study!r}, not a lcil.experiments.studies.Study")
    return study


def run_studies(r: Reproduction, names: Sequence[str | Study]) -> list[Section]:
    """Run the studies of `names` (names for `get_study`, or studies) that apply to
    `r.preset`, stage by stage, keeping each one's results in `r.results`; return the
    studies' parts of the report, in their order (`merge_sections` makes the report's
    sections of them; the figures are every part's, in that order)."""
    made = [get_study(n) if isinstance(n, str) else n for n in names]
    studies = [s for s in made if s.applies(r.preset)]
    applied = {s.name for s in studies}
    pending = list(studies)
    while pending:
        ready = [s for s in pending if all(d not in applied or d in r.results for d in s.after)]
        if not ready:
            raise ValueError(f"studies wait on one another: {', '.join(s.name for s in pending)}")
        planned = [(s, s.jobs(r)) for s in ready]
        jobs = [job for _, js in planned for job in js]
        owners = [s.name for s, js in planned for _ in js]
        results: dict[str, list[Any]] = {s.name: [] for s in ready}
        if jobs:
            title = ", ".join(s.title(r) for s, js in planned if js)
            r.say(f"{title} ...")
            for owner, result in zip(owners, run_stage(jobs, title, r.log, r.jobs, r.threads, r.executor)):
                results[owner].append(result)
        for s in ready:
            r.results[s.name] = s.collect(r, results[s.name])
        pending = [s for s in pending if s not in ready]
    return [part for s in studies for part in s.render(r)]


def merge_sections(parts: Sequence[Section]) -> list[tuple[str, str]]:
    """The report's sections of the studies' parts: (heading, body) once per heading, where
    its first part is, the parts' bodies joined by a blank line; parts without a heading
    (figures only) make none."""
    merged: dict[str, str] = {}
    for part in parts:
        if part.heading is None:
            continue
        body = part.body.rstrip("\n")
        merged[part.heading] = "\n\n".join(b for b in (merged.get(part.heading, ""), body) if b)
    return list(merged.items())

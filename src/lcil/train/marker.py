"""The mark lcil leaves on a folder it writes: `lcil.json`, saying which kind of lcil folder it
is (a run folder, a report folder) and, of a run folder, whether it has a manifest.

lcil writes into (and ever empties) only a folder that is new, empty, or marked as its own of
the kind it means to write; a folder written before the marker existed must prove itself lcil's
by its content (`lcil.train.rundir.RunDir.check_usable`, `lcil.experiments.report_folder`). A
user's folder that merely holds files of the same names is refused, never reset.

The marker also keeps the integrity checks from being switched off: a run folder whose marker
records a manifest and that has none lost it (`RunDirIntegrityError`), it is not a folder
from before the manifest.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from lcil.files import atomic_write_text

MARKER_NAME = "lcil.json"
MARKER_FORMAT = 1
RUN_FOLDER = "run folder"
REPORT_FOLDER = "report folder"
KINDS = (RUN_FOLDER, REPORT_FOLDER)


@dataclass(frozen=True)
class Marker:
    """What `lcil.json` says of its folder."""

    kind: str
    """`RUN_FOLDER` or `REPORT_FOLDER`."""
    manifest: bool = False
    """A run folder: its files are recorded in `manifest.json` (a missing one was lost)."""


def marker_path(folder: str | os.PathLike[str]) -> Path:
    return Path(folder) / MARKER_NAME


def read_marker(folder: str | os.PathLike[str]) -> Marker | None:
    """The folder's marker; None if it has none, or one lcil did not write (unreadable, another
    format or kind): such a folder must prove itself lcil's by its content, as one from before
    the marker."""
    try:
        body = json.loads(marker_path(folder).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (
        isinstance(body, dict)
        and body.get("format") == MARKER_FORMAT
        and body.get("lcil") in KINDS
        and isinstance(body.get("manifest", False), bool)
    ):
        return None
    return Marker(body["lcil"], body.get("manifest", False))


def write_marker(folder: str | os.PathLike[str], marker: Marker) -> None:
    """Write the folder's marker atomically (the folder exists)."""
    body: dict[str, object] = {"format": MARKER_FORMAT, "lcil": marker.kind}
    if marker.kind == RUN_FOLDER:
        body["manifest"] = marker.manifest
    atomic_write_text(marker_path(folder), json.dumps(body) + "\n")

"""A run folder's `manifest.json` read and checked: the SHA-256 of each of its files, current
and pending (`lcil.train.rundir.RunDir`, which writes it with every file, describes the steps).
Only a folder whose marker records no manifest may lack one (`lcil.train.marker`)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from lcil.train.integrity import MANIFEST_FORMAT, RunDirIntegrityError, file_sha256
from lcil.train.marker import MARKER_NAME, read_marker


def read_manifest(path: Path, advice: str) -> dict | None:
    """The manifest at `path` ({"files": {name: sha256}, "pending": {...}}), None for a folder
    from before manifests; `RunDirIntegrityError` if it is unreadable, or missing from a folder
    whose marker records one (`advice`: what to do about it)."""
    if not path.exists():
        marker = read_marker(path.parent)
        if marker is not None and marker.manifest:
            raise RunDirIntegrityError(
                f"{path}: missing, though {MARKER_NAME} records that this folder has one (it was "
                f"deleted, so its files can no longer be checked); {advice}"
            )
        return None
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
        if not (
            isinstance(m, dict)
            and m.get("format") == MANIFEST_FORMAT
            and isinstance(m.get("files"), dict)
            and isinstance(m.get("pending", {}), dict)
        ):
            raise ValueError("not a manifest of format 1")
    except (OSError, ValueError) as e:
        raise RunDirIntegrityError(f"{path}: unreadable manifest ({e}); {advice}") from None
    return m


def check_files(manifest: dict, path: Path, names: Iterable[str], advice: str) -> None:
    """`RunDirIntegrityError`, naming the file, unless each of the files `names` of the folder
    whose manifest (at `path`) is `manifest` matches its current or pending hash (or is not
    written yet)."""
    files, pending = manifest["files"], manifest.get("pending", {})
    for name in names:
        accepted = {h for h in (files.get(name), pending.get(name)) if h}
        file = path.parent / name
        if not accepted:
            if file.exists():
                raise RunDirIntegrityError(
                    f"{file}: not in {path.name}, so not written by this run (copied in?); {advice}"
                )
            continue  # not written yet
        if not file.exists():
            if name in pending and name not in files:
                continue  # killed before a first version was moved into place
            raise RunDirIntegrityError(f"{file}: missing, though {path.name} lists it; {advice}")
        if file_sha256(file) not in accepted:
            raise RunDirIntegrityError(
                f"{file}: its content does not match its SHA-256 in {path.name} (the "
                f"file, or {path.name}, was changed or corrupted after it was "
                f"written); {advice}"
            )

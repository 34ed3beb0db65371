"""An `lcil reproduce` output folder (a report folder): `runs/`, the data cache, report.md and
its figures. lcil writes only into one that is new, empty, or its own: marked as a report
folder (`lcil.train.marker`), or, written before the marker, one whose `runs/` holds lcil run
folders and nothing else. A user's folder with a `runs/` of its own (TensorBoard's default
name) or a report.md is refused, never written into."""

from __future__ import annotations

from pathlib import Path

from lcil.files import LOCK_NAME, is_temp_name
from lcil.train.marker import MARKER_NAME, REPORT_FOLDER, Marker, read_marker, write_marker
from lcil.train.rundir import NotARunDirError, RunDir

RUNS = "runs"
"""The folder of the grid's run folders."""


def check_out_dir(out_dir: str | Path) -> None:
    """`lcil.train.rundir.NotARunDirError` unless `out_dir` is new, empty, or a report folder lcil
    wrote: a foreign folder is never written into."""
    out = Path(out_dir)
    if not out.exists():
        return
    if not out.is_dir():
        raise NotARunDirError(f"{out} is a file; give --out a new or empty folder")
    names = sorted(p.name for p in out.iterdir() if p.name != LOCK_NAME and not is_temp_name(p.name))
    if not names:  # new, or a start that failed at once (its lock alone)
        return
    marker = read_marker(out)
    if marker is not None and marker.kind != REPORT_FOLDER:
        raise NotARunDirError(
            f"{out} is an lcil {marker.kind}, not a report folder lcil reproduce wrote; give --out another folder"
        )
    why = None if marker is not None else _unmarked_reason(out)
    if why is not None:
        shown = ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")
        raise NotARunDirError(
            f"{out} is not a folder lcil reproduce wrote (it holds {shown}; it has no {MARKER_NAME}, the mark "
            f"lcil leaves on its report folders, and {why}); give --out a new or empty folder"
        )


def _unmarked_reason(out: Path) -> str | None:
    """None if this unmarked folder is a report folder of an lcil from before the marker (its
    `runs/` holds lcil run folders and nothing else); else why it is not taken for one."""
    runs = out / RUNS
    if not runs.is_dir():
        return f"no {RUNS}/ of lcil run folders"
    entries = sorted(runs.iterdir())
    if not entries:
        return f"its {RUNS}/ is empty"
    for entry in entries:
        if not entry.is_dir():
            return f"its {RUNS}/ holds {entry.name}, not an lcil run folder"
        try:
            RunDir(entry).check_usable()
        except NotARunDirError:
            return f"its {RUNS}/{entry.name} is not an lcil run folder"
    return None


def claim_report_folder(out_dir: str | Path) -> Path:
    """`check_out_dir`, then create the folder and mark it as a report folder (under the
    folder's lock, as `run_grid` does, so that a refused command writes nothing); returns it."""
    out = Path(out_dir)
    check_out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    if read_marker(out) != Marker(REPORT_FOLDER):
        write_marker(out, Marker(REPORT_FOLDER))
    return out

"""Atomic file writes and folder locks: a long job that is killed never leaves a half-written
file, and two processes never write one folder at once.

Every writer in lcil goes through `atomic_path`: it yields a temporary path in the target's
folder (same file system, so the final `os.replace` is atomic), and only on success moves
it over the target. A crash or Ctrl-C leaves the previous version intact; a kill -9 can
leave the temp file (`.<name>.<random>.tmp<suffix>`), which `remove_stale_temps` deletes
on the next start. A full disk raises `DiskFullError`, which says so.

`FolderLock` is an advisory exclusive lock (`fcntl.flock`) on a lock file in a folder; the
kernel drops it when its holder dies, however it dies, so a killed run never blocks the
next. The lock file names its holder (pid, host, command) for the refusal message.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import socket
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

PathLike = str | os.PathLike[str]


class DiskFullError(OSError):
    """A write failed because the disk (or the user's quota) is full."""


def _disk_full(e: OSError, path: PathLike) -> DiskFullError:
    return DiskFullError(
        e.errno,
        f"no space left on the disk of {Path(path).parent}: free some space "
        f"(or choose another folder) and run the command again; {path} was not changed",
    )


@contextlib.contextmanager
def temp_path(path: PathLike) -> Iterator[str]:
    """Yield a temp path beside `path` (the same temp name `atomic_path` uses), removed on error;
    the caller moves it into place with `commit` (several files staged, then committed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield tmp
    except DiskFullError:
        _remove(tmp)
        raise
    except Exception as e:
        _remove(tmp)
        # torch and numpy report a full disk as their own errors (e.g. torch's RuntimeError
        # "PytorchStreamWriter failed writing file"): the free space tells
        if (isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT)) or _nearly_full(path.parent):
            raise _disk_full(e if isinstance(e, OSError) else OSError(errno.ENOSPC, str(e)), path) from e
        raise
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp: str) -> None:
    if os.path.exists(tmp):
        os.unlink(tmp)


def _nearly_full(folder: Path) -> bool:
    try:
        return shutil.disk_usage(folder).free < (1 << 20)
    except OSError:
        return False


def commit(tmp: PathLike, path: PathLike) -> None:
    """Move a staged temp file over `path` (atomic), with the permissions open() would give."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[str]:
    """Yield a temp path beside `path`; on success it replaces `path`, on error it is removed.

    The temp name keeps `path`'s suffix, so writers that pick a format by extension
    (matplotlib, numpy) still do the right thing.
    """
    with temp_path(path) as tmp:
        yield tmp
        commit(tmp, path)


def is_temp_name(name: str) -> bool:
    """A name `temp_path` makes (`.<name>.<random>.tmp<suffix>`)."""
    return name.startswith(".") and ".tmp" in name


def remove_stale_temps(folder: PathLike) -> list[str]:
    """Delete the temp files an interrupted write left in `folder` (call it only while holding the
    folder's lock: another writer's temp files are live). Returns the names removed."""
    folder = Path(folder)
    removed: list[str] = []
    if folder.is_dir():
        for p in folder.iterdir():
            if p.is_file() and is_temp_name(p.name):
                p.unlink(missing_ok=True)
                removed.append(p.name)
    return sorted(removed)


def atomic_write_text(path: PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def atomic_write_bytes(path: PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


def atomic_write_json(path: PathLike, obj: Any) -> None:
    """Write `obj` as indented JSON to `path` atomically."""
    atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def atomic_copy(src: PathLike, dst: PathLike) -> None:
    """Copy `src` to `dst` atomically."""
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)


def atomic_torch_save(obj: Any, path: PathLike) -> None:
    """`torch.save` to `path` atomically."""
    import torch  # lazily: the torch-free layers (simulator, world, language) use this module too

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


# --- folder locks ---------------------------------------------------------------------

LOCK_NAME = "lock"
"""The lock file of a locked folder (`FolderLock`)."""


class FolderLockedError(RuntimeError):
    """Another process holds the folder's lock."""


@dataclass
class _Held:
    """A lock this process holds: its open lock file and how many `with` blocks hold it."""

    file: IO[str]
    depth: int


_held: dict[str, _Held] = {}  # resolved folder -> its lock: re-entrant within a process
_held_guard = threading.Lock()


class FolderLock:
    """An exclusive advisory lock on `folder` (a context manager; re-entrant in one process).

    A second process refuses at once with `FolderLockedError`, naming the holder."""

    def __init__(self, folder: PathLike, what: str = "folder") -> None:
        self.folder = Path(folder)
        self.what = what

    @property
    def path(self) -> Path:
        return self.folder / LOCK_NAME

    def holder(self) -> dict[str, Any]:
        """What the lock file says of its (last) holder: pid, host, command."""
        try:
            holder: dict[str, Any] = json.loads(self.path.read_text(encoding="utf-8") or "{}")
            return holder
        except (OSError, ValueError):
            return {}

    def __enter__(self) -> FolderLock:
        key = os.path.realpath(self.folder)
        with _held_guard:
            if key in _held:
                _held[key].depth += 1
                return self
            self.folder.mkdir(parents=True, exist_ok=True)
            f = open(self.path, "a+", encoding="utf-8")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                h = self.holder()
                who = (
                    f"pid {h.get('pid', '?')} on host {h.get('host', '?')} (command: {h.get('command', '?')})"
                    if h
                    else "another process"
                )
                raise FolderLockedError(
                    f"{self.folder} is in use by {who}: one {self.what} has one writer at a "
                    "time; wait for it to finish or stop it, or use another --out folder"
                ) from None
            f.seek(0)
            f.truncate()
            f.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv)}))
            f.flush()
            _held[key] = _Held(f, 1)
        return self

    def __exit__(self, *exc: object) -> None:
        key = os.path.realpath(self.folder)
        with _held_guard:
            entry = _held.get(key)
            if entry is None:
                return
            entry.depth -= 1
            if entry.depth == 0:
                del _held[key]
                entry.file.close()  # closing drops the flock; the file stays (unlinking it would race)

"""The faults the suite injects into a run-folder file: each keeps the file's name and only
damages its content (`flip` keeps the file's structure valid, so only a content check sees it)."""

import json
import random
import re
import zipfile
from pathlib import Path

import numpy as np

from lcil.train import make_config

FAULTS = ("truncate", "empty", "garbage", "flip")


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def empty(path: Path) -> None:
    path.write_bytes(b"")


def garbage(path: Path) -> None:
    path.write_bytes(random.Random(path.name).randbytes(max(64, path.stat().st_size)))


def _flip_zip_payload(path: Path, n: int = 100) -> None:
    """Flip `n` bytes inside the largest stored record of a (torch) zip: the archive stays valid
    (torch.load checks no CRC), the tensor data change."""
    with zipfile.ZipFile(path) as z:
        info = max(z.infolist(), key=lambda i: i.file_size)
    assert info.compress_type == zipfile.ZIP_STORED
    data = bytearray(path.read_bytes())
    name_len = int.from_bytes(data[info.header_offset + 26 : info.header_offset + 28], "little")
    extra_len = int.from_bytes(data[info.header_offset + 28 : info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_len + extra_len
    mid = start + info.file_size // 2
    for i in range(mid, min(mid + n, start + info.file_size)):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


def _edit_npz(path: Path) -> None:
    """A valid `.npz` with one word vector changed (what an edit of the file would give)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["vectors"][0, 0] += 1.0
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def _edit_number(path: Path) -> None:
    """Valid JSON (or JSON lines) with one digit changed: a plausible hand edit."""
    text = path.read_text()
    digits = [m.start() for m in re.finditer(r"[0-8]", text)]
    i = digits[len(digits) // 2]
    text = text[:i] + str(int(text[i]) + 1) + text[i + 1 :]
    for line in text.splitlines():
        if line.strip() and path.suffix == ".jsonl":
            json.loads(line)
    if path.suffix != ".jsonl":
        json.loads(text)
    path.write_text(text)


def flip(path: Path) -> None:
    if path.suffix == ".pt":
        _flip_zip_payload(path)
    elif path.suffix == ".npz":
        _edit_npz(path)
    else:
        _edit_number(path)


def inject(path: Path, fault: str) -> None:
    {"truncate": truncate, "empty": empty, "garbage": garbage, "flip": flip}[fault](path)


def smoke_config(epochs: int = 2):
    """The run the fault tests break: L-CIL (it has every run-folder file), 2 seeds."""
    return make_config("smoke", algo="lcil", experiment="multi-confusion", seeds=2, epochs=epochs, device="cpu")

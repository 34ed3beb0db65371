"""Where torch runs: the device and the CPU thread count, decided in one place.

`import lcil.device` does not import torch; each function loads it when called, so the
simulator, the world and the language can use these helpers without paying for torch.
"""

from __future__ import annotations

import os
import platform
import sys
from typing import TYPE_CHECKING, overload

if TYPE_CHECKING:
    import torch

DEVICES = ("cpu", "cuda", "auto")


class DeviceError(ValueError):
    """A device or thread setting that cannot be honoured (the message names it)."""


def resolve_device(device: str) -> torch.device:
    """`torch.device` of "cpu", "cuda" or "auto" (cuda when torch sees one)."""
    import torch  # lazily: this module is imported by torch-free layers

    if device not in DEVICES:
        raise DeviceError(f"device: unknown value {device!r}; valid: {', '.join(DEVICES)}")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise DeviceError("device: 'cuda' requested but torch sees no CUDA device")
    return torch.device(device)


def default_threads() -> int:
    """torch threads per training process: `OMP_NUM_THREADS` if set, else 1.

    The models are small (batch 128 × seeds, width 128): on a 2-core CPU that anything
    else also uses, torch's default of one thread per core spends its time waiting at
    OpenMP barriers, so a training epoch, and a single-state policy step above all, run
    many times slower with 2 threads than with 1.
    """
    env = os.environ.get("OMP_NUM_THREADS")
    try:
        return max(1, int(env)) if env else 1
    except ValueError:
        return 1


@overload
def check_threads(threads: int) -> int: ...
@overload
def check_threads(threads: None) -> None: ...
def check_threads(threads: int | None) -> int | None:
    """`threads` unchanged if None or ≥ 1; `DeviceError` otherwise."""
    if threads is not None and threads < 1:
        raise DeviceError(f"threads must be >= 1, got {threads}")
    return threads


class torch_threads:
    """Context manager setting torch's intra-op thread count, restoring it on exit.

    `n=None` takes `default_threads()`. With `only_if_loaded`, a process that has not
    imported torch is left alone (policies of other kinds need no threads set).
    """

    def __init__(self, n: int | None = None, only_if_loaded: bool = False) -> None:
        self.n = default_threads() if n is None else int(check_threads(n))
        self.only_if_loaded = only_if_loaded
        self.old: int | None = None

    def __enter__(self) -> torch_threads:
        torch = sys.modules.get("torch")
        if torch is None and not self.only_if_loaded:
            import torch  # lazily: see the module docstring
        if torch is not None:
            self.old = torch.get_num_threads()
            torch.set_num_threads(self.n)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.old is not None:
            sys.modules["torch"].set_num_threads(self.old)


def default_jobs(device: str = "auto", threads: int | None = None) -> int:
    """Training processes run at once: one per `threads` CPU cores on CPU, one on a GPU."""
    if resolve_device(device).type == "cuda":
        return 1
    t = default_threads() if threads is None else max(1, int(threads))
    return max(1, (os.cpu_count() or 1) // t)


def describe_machine(device: str) -> str:
    """ "host, CPU (n cores) | GPU name, torch version", for reports."""
    import torch  # lazily: see the module docstring

    dev = resolve_device(device)
    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else f"CPU ({os.cpu_count()} cores)"
    return f"{platform.node() or 'this machine'}, {name}, torch {torch.__version__}"

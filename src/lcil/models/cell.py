"""One GRU step's elementwise work, fused into a single C loop per direction (CPU).

A GRU step of 32 units is ~7 small elementwise operations forward and ~8 backward in
eager PyTorch, each a pass over memory with its own dispatch; `kernels/gru_cell.c` does
each direction in one pass. It is compiled on first use with the system's C compiler
(`cc -O3 -march=native`, under a second) into a per-user cache (`$LCIL_KERNEL_DIR`, else
`$XDG_CACHE_HOME/lcil/kernels`, else `~/.cache/lcil/kernels`), keyed by the source's hash
and the flags, and loaded with `ctypes`. Where it cannot be used (`usable` is False: no
compiler, a CUDA tensor, a dtype other than float32/float64, `LCIL_FUSED_CELL=0`, inside
`use_kernel(False)`), `lcil.models.gru` runs the same equations as torch ops, so the code
is device-agnostic; the two agree to float rounding (tested).

Layouts: every tensor argument is `(S, n, k)` with a contiguous last dimension (seed and
row strides may be anything, e.g. a row range of a time-major buffer). `saved` holds
`[r | z | n | q]` per row, `q = (h W_hn + b_hn) r (1 − r)`; a gate gradient row is
`[∂ghn | ∂pre_r | ∂pre_z | ∂pre_n]` (see `lcil.models.fused_gru`).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import torch

from lcil.files import atomic_path

SOURCE = Path(__file__).with_name("kernels") / "gru_cell.c"
# -ffast-math lets the compiler reorder and vectorise; inf and NaN keep their meaning, so a
# diverging loss still shows as non-finite.
FLAGS = ["-O3", "-march=native", "-ffast-math", "-fno-finite-math-only", "-shared", "-fPIC", "-std=c99"]

_lib: ctypes.CDLL | None | bool = None  # None: not tried yet; False: unavailable
_switch: list[bool] = []


def kernel_dir() -> Path:
    if os.environ.get("LCIL_KERNEL_DIR"):
        return Path(os.environ["LCIL_KERNEL_DIR"])
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "lcil" / "kernels"


def _build() -> ctypes.CDLL | bool:
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None or not SOURCE.is_file():
        return False
    digest = hashlib.sha256(SOURCE.read_bytes() + " ".join(FLAGS).encode()).hexdigest()[:16]
    lib_path = kernel_dir() / f"gru_cell-{digest}.so"
    try:
        if not lib_path.is_file():
            with atomic_path(lib_path) as tmp:  # two processes building at once: the last wins, both whole
                subprocess.run([compiler, *FLAGS, str(SOURCE), "-o", tmp, "-lm"], check=True,
                               capture_output=True, timeout=120)
        lib = ctypes.CDLL(str(lib_path))
    except (OSError, subprocess.SubprocessError):
        return False
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    for suffix in ("f32", "f64"):
        fwd, bwd = getattr(lib, f"gru_forward_{suffix}"), getattr(lib, f"gru_backward_{suffix}")
        fwd.argtypes = [i64] * 3 + [ptr, i64, i64] * 3 + [ptr, i64] + [ptr, i64, i64] * 3
        bwd.argtypes = [i64] * 3 + [ptr, i64, i64] * 6
        fwd.restype = bwd.restype = ctypes.c_int
    return lib


def enabled() -> bool:
    """Whether the compiled kernel is available and switched on (built on the first call)."""
    global _lib
    if (_switch[-1] if _switch else os.environ.get("LCIL_FUSED_CELL", "1") != "0") is False:
        return False
    if _lib is None:
        _lib = _build()
    return _lib is not False


@contextlib.contextmanager
def use_kernel(on: bool) -> Iterator[None]:
    """Switch the kernel on or off for a block (benchmarks and tests compare both paths)."""
    _switch.append(bool(on))
    try:
        yield
    finally:
        _switch.pop()


def usable(*ts: torch.Tensor) -> bool:
    """Whether the kernel can take these tensors: CPU, one float dtype, last dimension contiguous."""
    t = ts[0]
    return t.device.type == "cpu" and t.dtype in (torch.float32, torch.float64) and enabled() and all(
        x.dtype == t.dtype and x.stride(-1) == 1 for x in ts)


def _args(t: torch.Tensor | None) -> tuple:
    if t is None:
        return (None, 0, 0)
    return (t.data_ptr(), t.stride(0), t.stride(1))


def forward(gxa: torch.Tensor, gxb: torch.Tensor | None, gh: torch.Tensor, b_hn: torch.Tensor, h: torch.Tensor,
            h_out: torch.Tensor, saved: torch.Tensor) -> None:
    """One step: `h_out ← GRU(h)` from the input share `gxa (+ gxb)` `(S, n, 3H)` (all biases
    but `b_hn`), the state's `gh = h W_hh (S, n, ≥3H)` (first 3H columns read), `b_hn (S, 1, H)`;
    writes `saved (S, n, 4H)`. Call only where `usable`."""
    S, n, H = h.shape
    fn = _lib.gru_forward_f32 if h.dtype == torch.float32 else _lib.gru_forward_f64
    fn(S, n, H, *_args(gxa), *_args(gxb), *_args(gh), b_hn.data_ptr(), b_hn.stride(0), *_args(h), *_args(h_out),
       *_args(saved))


def backward(dh: torch.Tensor, d: torch.Tensor | None, saved: torch.Tensor, h_new: torch.Tensor, G: torch.Tensor,
             base: torch.Tensor) -> None:
    """One step back: gate gradients `G (S, n, 4H)` from `dh = ∂/∂h' (S, n, H)`, and
    `base = dh z (+ d)`, the state-before's gradient except through `W_hh`. Call only where `usable`."""
    S, n, H = dh.shape
    fn = _lib.gru_backward_f32 if dh.dtype == torch.float32 else _lib.gru_backward_f64
    fn(S, n, H, *_args(dh), *_args(d), *_args(saved), *_args(h_new), *_args(G), *_args(base))

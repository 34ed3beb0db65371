"""The compiled GRU kernels: a step's elementwise work, and whole recurrences (CPU).

A GRU step of 32 units is ~7 small elementwise operations forward and ~8 backward in
eager PyTorch, each a pass over memory with its own dispatch, around products too small
for a matrix library to run near its peak. `kernels/gru_cell.c` does a step's elementwise
work in one pass each way (used by `lcil.models.gru`'s stepwise loops), and
`kernels/gru_sequence.c` whole recurrences, products included, in one call each way
(`lcil.models.sequence`, the default on CPU).

Both are compiled on first use with the system's C compiler (`cc -O3 -march=native`;
seconds, once per machine) into a per-user cache (`$LCIL_KERNEL_DIR`, else
`$XDG_CACHE_HOME/lcil/kernels`, else `~/.cache/lcil/kernels`), keyed by the sources' hash,
the compiler, the flags and the CPU, and loaded with `ctypes`.
Where they cannot be used (no compiler, a CUDA tensor, a dtype other than float32/float64,
`LCIL_FUSED_CELL=0` in the environment, inside `use_kernel(False)`), `lcil.models.gru` runs
the same equations as torch operations, so the code is device-agnostic; the paths agree to
float rounding (tested).

## Reproducibility across CPUs

The kernels' numbers do not depend on the CPU, the instruction set the compiler targets or
the compiler: in float32 (what training runs) every build gives the same bits. They are
compiled without `-ffast-math` and with `-ffp-contract=off` (`FLAGS`), so each addition and
multiplication is the one IEEE operation the C source writes, in the order it writes it:
vectorising only runs independent rows' and columns' operations side by side, never
reorders a sum, and never fuses a multiply-add. The float32 exponential is the kernels'
own polynomial (no C library call), so no `libm` version enters either. `-march=native`
therefore only sets the speed (tested: a generic x86-64 build and the native one give
bit-identical recurrences and gradients). In float64 (tests only) `exp` and `tanh` come
from the C library, whose results may differ between its versions.

The two options kept beside the ISO defaults change no value: `-fno-trapping-math` (no
floating-point exception flags to preserve, which lets `floorf` vectorise) and
`-fno-math-errno`. `-ffast-math` also set the processor's flush-to-zero and
denormals-are-zero modes for the whole process when the library was loaded (gcc links
`crtfastmath.o`), so torch's own operations rounded differently once the kernels were in
use; without it they keep IEEE denormals.

What this does not cover: torch's operations around the recurrences (the action network's
products, Adam) pick their own kernels per CPU (`ATEN_CPU_CAPABILITY`, oneDNN/MKL), which may
sum in another order on another instruction set; machines of one CPU model and one torch
build give the same numbers.

Layouts of the step kernels: every tensor argument is `(S, n, k)` with a contiguous last
dimension (seed and row strides may be anything, e.g. a row range of a time-major buffer).
`saved` holds `[r | z | n | q]` per row, `q = (h W_hn + b_hn) r (1 − r)`; a gate-gradient
row is `[∂ghn | ∂pre_r | ∂pre_z | ∂pre_n]` (as `lcil.models.gru`'s backward lays it out).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import torch

from lcil.files import atomic_path

SOURCES = [Path(__file__).with_name("kernels") / name for name in ("gru_cell.c", "gru_sequence.c")]
#: No `-ffast-math`, no contraction: the results are the C source's IEEE operations whatever
#: the target (see "Reproducibility across CPUs"); the two `-fno-` options change no value.
FLAGS = ["-O3", "-ffp-contract=off", "-fno-trapping-math", "-fno-math-errno", "-shared", "-fPIC", "-std=c99"]
#: The instruction set compiled for: the fastest here; the numbers are the same on any (tested).
TARGET = "native"

_lib: ctypes.CDLL | bool | None = None  # None: not tried yet; False: unavailable
_switch: list[bool] = []


def kernel_dir() -> Path:
    if os.environ.get("LCIL_KERNEL_DIR"):
        return Path(os.environ["LCIL_KERNEL_DIR"])
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "lcil" / "kernels"


def _cpu_signature() -> bytes:
    """What `-march=native` compiles for: a cache shared by machines of different CPUs (a home
    folder on a cluster) then keeps one library per CPU, never one another CPU cannot run."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    picked = sorted({ln for ln in lines if ln.startswith(("model name", "flags", "Features", "CPU part"))})
    return ("\n".join(picked) + platform.machine() + platform.processor()).encode()


def build(target: str = TARGET) -> ctypes.CDLL | bool:
    """The kernels compiled for `-march=target` (built once into `kernel_dir()`, then loaded from
    there); False where they cannot be (no compiler, an unknown target). `function` and
    `enabled` use the `TARGET` build; `use_library` swaps another in (tests compare builds)."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None or not all(p.is_file() for p in SOURCES):
        return False
    flags = [*FLAGS, f"-march={target}"]
    cpu = _cpu_signature() if target == "native" else b""
    key = b"".join(p.read_bytes() for p in SOURCES) + " ".join([compiler, *flags]).encode() + cpu
    digest = hashlib.sha256(key).hexdigest()[:16]
    lib_path = kernel_dir() / f"gru-{digest}.so"
    try:
        if not lib_path.is_file():
            with atomic_path(lib_path) as tmp:  # two processes building at once: the last wins, both whole
                subprocess.run(
                    [compiler, *flags, *map(str, SOURCES), "-o", tmp, "-lm"],
                    check=True,
                    capture_output=True,
                    timeout=600,  # ~10 s of CPU; minutes on a loaded machine
                )
        lib = ctypes.CDLL(str(lib_path))
    except (OSError, subprocess.SubprocessError):
        return False
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    # Argument kinds per function: "i" an int64, "p" a pointer, "a" an array (pointer, seed
    # stride, row stride).
    kinds = {
        "gru_forward": "iii" + "a" * 3 + "pi" + "a" * 3,
        "gru_backward": "iii" + "a" * 6,
        "gru_encoder_forward": "iiiii" + "p" * 8,
        "gru_encoder_backward": "iiiii" + "p" * 15,
        "gru_decoder_forward": "iiiiii" + "p" * 8 + "i" + "p" * 5,
        "gru_decoder_backward": "iiiiii" + "p" * 15,
    }
    expand: dict[str, list[type[ctypes.c_int64] | type[ctypes.c_void_p]]] = {
        "i": [i64],
        "p": [ptr],
        "a": [ptr, i64, i64],
    }
    for name, kind in kinds.items():
        for suffix in ("f32", "f64"):
            fn = getattr(lib, f"{name}_{suffix}")
            fn.argtypes = [t for k in kind for t in expand[k]]
            fn.restype = ctypes.c_int
    return lib


def function(name: str, dtype: torch.dtype) -> Callable[..., int]:
    """The compiled function `name` for `dtype` (float32 or float64); only where `enabled`."""
    global _lib
    if _lib is None:
        _lib = build()
    if _lib is False:
        raise RuntimeError("lcil.models.cell: the compiled GRU kernels are not available here")
    return getattr(_lib, f"{name}_{'f32' if dtype == torch.float32 else 'f64'}")


def enabled() -> bool:
    """Whether the compiled kernel is available and switched on (built on the first call)."""
    global _lib
    if (_switch[-1] if _switch else os.environ.get("LCIL_FUSED_CELL", "1") != "0") is False:
        return False
    if _lib is None:
        _lib = build()
    return _lib is not False


@contextlib.contextmanager
def use_library(lib: ctypes.CDLL) -> Iterator[None]:
    """Run the kernels of `lib` (a `build` result) for a block instead of the `TARGET` build."""
    global _lib
    kept = _lib
    _lib = lib
    try:
        yield
    finally:
        _lib = kept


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
    return (
        t.device.type == "cpu"
        and t.dtype in (torch.float32, torch.float64)
        and enabled()
        and all(x.dtype == t.dtype and x.stride(-1) == 1 for x in ts)
    )


def _args(t: torch.Tensor | None) -> tuple[int | None, int, int]:
    if t is None:
        return (None, 0, 0)
    return (t.data_ptr(), t.stride(0), t.stride(1))


def forward(
    gxa: torch.Tensor,
    gxb: torch.Tensor | None,
    gh: torch.Tensor,
    b_hn: torch.Tensor,
    h: torch.Tensor,
    h_out: torch.Tensor,
    saved: torch.Tensor,
) -> None:
    """One step: `h_out ← GRU(h)` from the input share `gxa (+ gxb)` `(S, n, 3H)` (all biases
    but `b_hn`), the state's `gh = h W_hh (S, n, ≥3H)` (first 3H columns read), `b_hn (S, 1, H)`;
    writes `saved (S, n, 4H)`. Call only where `usable`."""
    S, n, H = h.shape
    function("gru_forward", h.dtype)(
        S,
        n,
        H,
        *_args(gxa),
        *_args(gxb),
        *_args(gh),
        b_hn.data_ptr(),
        b_hn.stride(0),
        *_args(h),
        *_args(h_out),
        *_args(saved),
    )


def backward(
    dh: torch.Tensor,
    d: torch.Tensor | None,
    saved: torch.Tensor,
    h_new: torch.Tensor,
    G: torch.Tensor,
    base: torch.Tensor,
) -> None:
    """One step back: gate gradients `G (S, n, 4H)` from `dh = ∂/∂h' (S, n, H)`, and
    `base = dh z (+ d)`, the state-before's gradient except through `W_hh`. Call only where `usable`."""
    S, n, H = dh.shape
    function("gru_backward", dh.dtype)(
        S, n, H, *_args(dh), *_args(d), *_args(saved), *_args(h_new), *_args(G), *_args(base)
    )

"""The one way a figure is written: PNG, atomically, closed after (no figure leaks)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from lcil.files import atomic_path

DPI = 110


def save_figure(fig: plt.Figure, path: str | os.PathLike, dpi: int = DPI) -> Path:
    """Write `fig` to `path` atomically (temp file in the same folder, then rename) and close it.

    The format follows the suffix (PNG when there is none).
    """
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path

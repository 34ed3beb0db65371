"""The map as a picture in memory, with the transform from map pixels to image pixels.

`map_raster(view, width)` draws `lcil.viz.map.draw_map` onto a figure that fills the
whole image (no margins, no axes), so a point of the map (px, y down) lands at
`MapRaster.to_pixels(xy)` in the image: the animation draws the car frame by frame on a
copy of it (`lcil.drive.animate`), and the web page draws the replayed trajectory on it
in a canvas (`lcil.drive.server`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike

from lcil.sim.mapfile import load_map
from lcil.sim.road import RoadMap
from lcil.viz.map import draw_map

if TYPE_CHECKING:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

_DPI = 100


@dataclass(frozen=True)
class MapRaster:
    """An RGB picture of part of the map."""

    image: np.ndarray
    """(H, W, 3) uint8"""
    view: tuple[float, float, float, float]
    """(xmin, ymin, xmax, ymax) map px shown"""

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) image px"""
        return self.image.shape[1], self.image.shape[0]

    def to_pixels(self, xy: ArrayLike) -> np.ndarray:
        """(N, 2) map px → (N, 2) image px (float; y down in both)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, y0, x1, y1 = self.view
        w, h = self.size
        return np.column_stack([(p[:, 0] - x0) / (x1 - x0) * w, (p[:, 1] - y0) / (y1 - y0) * h])

    @property
    def scale(self) -> float:
        """image px per map px"""
        return self.size[0] / (self.view[2] - self.view[0])


def view_around(
    points: ArrayLike, margin: float = 150.0, roadmap: RoadMap | None = None
) -> tuple[float, float, float, float]:
    """The bounding box of `points` (N, 2) plus `margin` px, inside the map's bounds."""
    m = roadmap if roadmap is not None else load_map()
    bx0, by0, bx1, by1 = m.bounds
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x0, y0 = np.maximum(p.min(0) - margin, (bx0, by0))
    x1, y1 = np.minimum(p.max(0) + margin, (bx1, by1))
    return float(x0), float(y0), float(x1), float(y1)


def map_raster(
    view: tuple[float, float, float, float] | None = None,
    width: int = 480,
    roadmap: RoadMap | None = None,
    street_names: bool = True,
) -> MapRaster:
    """The map (or the `view` part of it) drawn `width` image px wide, aspect kept."""
    m = roadmap if roadmap is not None else load_map()
    x0, y0, x1, y1 = view if view is not None else m.bounds
    if not (x1 > x0 and y1 > y0) or width < 16:
        raise ValueError(f"need a non-empty view and width >= 16, got view {view} and width {width}")
    height = max(16, int(round(width * (y1 - y0) / (x1 - x0))))
    fig = plt.figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    try:
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        draw_map(ax, m, street_names=street_names)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y1, y0)
        ax.set_aspect("auto")
        ax.axis("off")
        fig.canvas.draw()
        canvas = cast("FigureCanvasAgg", fig.canvas)  # the Agg backend (`matplotlib.use` above)
        image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)
    return MapRaster(image, (float(x0), float(y0), float(x1), float(y1)))

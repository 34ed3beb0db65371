"""A driven episode as pictures: a GIF of the car, and a PNG still of its whole path.

`write_gif(drive, path)` draws one frame per step of the episode (frame k: the state
before the k-th action), each with the instruction and "step k / steps" written on it,
over a picture of the map around the route (`lcil.viz.raster`): the route as a faint
line, the path so far, the car as an arrow. Frames are drawn with Pillow, so an
episode of the verifier's time limit (under a thousand steps) takes a few seconds.
`write_still(drive, path)` draws the whole path on the map in matplotlib, coloured by the
verdict, through `lcil.viz.figures.save_figure`.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from lcil.drive.episode import Drive
from lcil.files import atomic_path
from lcil.viz.figures import save_figure
from lcil.viz.map import draw_map
from lcil.viz.raster import map_raster, view_around
from lcil.viz.style import OUTCOME_COLORS
from lcil.world.behaviors import get_behavior

FPS = 30
"""Frames per second of the GIF (one frame per simulator step)."""

_BAND = 38  # px of text band above the map in each frame


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one fixed-size bitmap font
        return ImageFont.load_default()


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def gif_frames(drive: Drive, width: int = 420) -> list[Image.Image]:
    """One RGB frame per step of `drive` (see the module docstring)."""
    traj = np.asarray(drive.trajectory, dtype=np.float64)
    route = get_behavior(drive.behavior).path().points
    raster = map_raster(view_around(np.vstack([traj[:, :2], route])), width=width)
    w, h = raster.size
    base = Image.new("RGB", (w, h + _BAND), "white")
    base.paste(Image.fromarray(raster.image), (0, _BAND))
    ImageDraw.Draw(base).line([tuple(p) for p in (raster.to_pixels(route) + (0, _BAND))], fill=(255, 255, 255), width=3)
    px = raster.to_pixels(traj[:, :2]) + (0, _BAND)
    font, small = _font(13), _font(11)
    title = _clip(drive.sentence, max(20, w // 7))
    colour = OUTCOME_COLORS.get(drive.result, "#1f5fbf")
    n = len(traj)
    L = max(6.0, 45.0 * raster.scale)  # the car's length in image px (45 px on the map)
    frames = []
    for k in range(n):
        im = base.copy()
        d = ImageDraw.Draw(im)
        if k > 0:
            d.line([tuple(p) for p in px[: k + 1]], fill=(31, 95, 191), width=2)
        x, y = px[k]
        th = traj[k, 2]
        u = np.array([np.sin(th), np.cos(th)])  # the simulator's heading convention (lcil.sim.dynamics)
        nrm = np.array([-u[1], u[0]])
        tip, back = np.array([x, y]) + u * L / 2, np.array([x, y]) - u * L / 2
        d.polygon(
            [tuple(tip), tuple(back + nrm * L / 3), tuple(back - nrm * L / 3)], fill=(230, 57, 70), outline=(40, 40, 40)
        )
        d.text((6, 3), title, fill=(20, 20, 20), font=font)
        status = f"step {k + 1} / {n}" + (f"   {drive.result}" if k == n - 1 else "")
        d.text((6, 20), status, fill=colour if k == n - 1 else (90, 90, 90), font=small)
        frames.append(im)
    return frames


def write_gif(drive: Drive, path: str | os.PathLike, width: int = 420, fps: int = FPS) -> Path:
    """Write the episode's GIF (one frame per step) atomically; returns the path."""
    frames = gif_frames(drive, width)
    path = Path(path)
    with atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path


def write_still(drive: Drive, path: str | os.PathLike) -> Path:
    """The whole path on the whole map, coloured by the verdict, with the route dashed; a PNG."""
    traj = np.asarray(drive.trajectory, dtype=np.float64)
    route = get_behavior(drive.behavior).path().points
    fig, ax = plt.subplots(figsize=(7, 7.8))
    draw_map(ax)  # the whole map, so the path is seen in its place
    ax.plot(
        route[:, 0], route[:, 1], color="#ffd21f", lw=2.5, ls=(0, (4, 3)), zorder=3, label=f"route of {drive.behavior}"
    )
    colour = OUTCOME_COLORS.get(drive.result, "#1f5fbf")
    ax.plot(traj[:, 0], traj[:, 1], color=colour, lw=2.2, zorder=4, label=f"driven: {drive.result}")
    ax.plot(*traj[0, :2], marker="o", color=colour, ms=6, zorder=5)
    ax.plot(*traj[-1, :2], marker="s", color=colour, ms=6, zorder=5)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    ax.set_title(
        _clip(drive.sentence, 70)
        + f"\n{drive.result}, {drive.steps} steps"
        + (f" — matches {', '.join(drive.matches)}" if drive.matches else ""),
        fontsize=9,
    )
    ax.tick_params(labelsize=7)
    return save_figure(fig, path)

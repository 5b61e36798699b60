"""Animations of runs: data for the HTML canvas player, and animated GIFs (Pillow)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..kinematics import joint_positions

if TYPE_CHECKING:
    from PIL.ImageFont import FreeTypeFont, ImageFont as BitmapFont

    from ..result import Result

__all__ = ["player_data", "write_gif", "motion_box"]


def _frames(res: Result, fps: float) -> NDArray[np.intp]:
    t = res.t
    step = max(1, int(round((1.0 / fps) / (t[1] - t[0])))) if t.shape[0] > 1 else 1
    idx = np.arange(0, t.shape[0], step)
    if idx[-1] != t.shape[0] - 1:
        idx = np.append(idx, t.shape[0] - 1)
    return idx


def _is_fixed(ref: NDArray[np.float64]) -> bool:
    """Whether a reference path ``(N, 2)`` stays at one point (a set point)."""
    return bool(np.ptp(ref, axis=0).max() < 1e-9)


def motion_box(res: Result, *, margin: float = 0.08) -> tuple[float, float, float, float]:
    """The rectangle ``(x_min, y_min, x_max, y_max)`` [m] that holds the arm (base,
    joints, end effector) over the whole run and the reference path, widened by
    ``margin`` of its larger side on every edge."""
    pts = joint_positions(res.arm, res.q).reshape(-1, 2)
    allp = np.vstack([pts, res.x_ref[:, :2], np.zeros((1, 2))])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = margin * max(float(np.max(hi - lo)), 0.1 * float(res.arm.reach))
    return (float(lo[0] - pad), float(lo[1] - pad), float(hi[0] + pad), float(hi[1] + pad))


def player_data(label: str, res: Result, *, fps: float = 25.0) -> dict[str, Any]:
    """The run as plain lists for the canvas player.

    ``t`` [s] per frame; ``joints[k]`` the n+1 points (base to end effector) at frame
    k [m]; ``tau[k]`` the joint torques [N m]; ``ref`` the reference path [m] on the
    same frames (``target``, the set point, when it does not move, else ``None``);
    ``box`` the region to show (:func:`motion_box`) [m].
    """
    idx = _frames(res, fps)
    pts = joint_positions(res.arm, res.q[idx])
    ref = res.x_ref[idx, :2]
    return {
        "label": label,
        "t": np.round(res.t[idx], 4).tolist(),
        "joints": np.round(pts, 5).tolist(),
        "tau": np.round(res.tau[idx], 3).tolist(),
        "ref": np.round(ref, 5).tolist(),
        "target": np.round(ref[0], 5).tolist() if _is_fixed(ref) else None,
        "box": [round(v, 4) for v in motion_box(res)],
        "reach": float(res.arm.reach),
    }


def _font(px: int) -> FreeTypeFont | BitmapFont:
    """DejaVu Sans (shipped with matplotlib) at ``px`` pixels; Pillow's default if absent."""
    from PIL import ImageFont
    import matplotlib

    path = os.path.join(matplotlib.get_data_path(), "fonts", "ttf", "DejaVuSans.ttf")
    try:
        return ImageFont.truetype(path, px)
    except OSError:
        return ImageFont.load_default()


def write_gif(res: Result, path: str | os.PathLike[str], *, fps: float = 10.0, size: int = 360,
              title: str = "") -> int:
    """Write an animated GIF of the arm, its trace and the reference path.

    The picture is cropped to the arm's motion (:func:`motion_box`), ``size`` pixels
    wide, under a title strip with ``title`` and the time. Returns the number of frames.
    """
    from PIL import Image, ImageDraw

    idx = _frames(res, fps)
    pts = joint_positions(res.arm, res.q[idx])
    ref = res.x_ref[:, :2]
    x0, y0, x1, y1 = motion_box(res)
    scale = size / (x1 - x0)
    strip = 30
    height = strip + int(np.ceil((y1 - y0) * scale))

    def px(p: Sequence[float] | NDArray[np.float64]) -> tuple[float, float]:
        return (float((p[0] - x0) * scale), strip + float((y1 - p[1]) * scale))

    # what every frame shares (palette, reference path, title) is drawn once, and the
    # fonts loaded once
    font, small = _font(16), _font(13)
    base = Image.new("P", (size, height), 0)
    base.putpalette([255, 255, 255, 40, 40, 40, 31, 119, 180, 255, 127, 14, 150, 150, 150,
                     235, 235, 235] + [0] * (256 * 3 - 18))
    d = ImageDraw.Draw(base)
    d.rectangle([0, 0, size, strip - 1], fill=5)
    if _is_fixed(ref):
        c = px(ref[0])
        d.line([c[0] - 7, c[1], c[0] + 7, c[1]], fill=4, width=2)
        d.line([c[0], c[1] - 7, c[0], c[1] + 7], fill=4, width=2)
    else:
        ref_px = [px(p) for p in ref[::5]]
        d.line(ref_px, fill=4, width=1)
    b = px((0.0, 0.0))
    base_mark = [(b[0] - 8, b[1] + 10), (b[0] + 8, b[1] + 10), (b[0], b[1] - 2)]
    d.text((8, 6), title, fill=1, font=font)
    frames = []
    trace = []
    for k, i in enumerate(idx):
        im = base.copy()
        d = ImageDraw.Draw(im)
        trace.append(px(pts[k][-1]))
        if len(trace) > 1:
            d.line(trace, fill=3, width=2)
        chain = [px(p) for p in pts[k]]
        d.line(chain, fill=2, width=5)
        d.polygon(base_mark, fill=1)
        for c in chain[:-1]:
            d.ellipse([c[0] - 3, c[1] - 3, c[0] + 3, c[1] + 3], fill=1)
        e = chain[-1]
        d.ellipse([e[0] - 4, e[1] - 4, e[0] + 4, e[1] + 4], fill=3)
        d.text((size - 8, 8), f"t = {res.t[i]:5.2f} s", fill=1, font=small, anchor="ra")
        frames.append(im)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps),
                   loop=0, optimize=False)
    return len(frames)

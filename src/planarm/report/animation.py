"""Animations of runs: data for the HTML canvas player, and animated GIFs (Pillow)."""

from __future__ import annotations

import numpy as np

from ..kinematics import joint_positions

__all__ = ["player_data", "write_gif"]


def _frames(res, fps: float):
    t = res.t
    step = max(1, int(round((1.0 / fps) / (t[1] - t[0])))) if t.shape[0] > 1 else 1
    idx = np.arange(0, t.shape[0], step)
    if idx[-1] != t.shape[0] - 1:
        idx = np.append(idx, t.shape[0] - 1)
    return idx


def player_data(label: str, res, *, fps: float = 25.0) -> dict:
    """The run as plain lists for the canvas player: times, joint points, paths.

    ``joints[k]`` holds the n+1 points (base to end effector) at frame k [m].
    """
    idx = _frames(res, fps)
    pts = joint_positions(res.arm, res.q[idx])
    return {
        "label": label,
        "t": np.round(res.t[idx], 4).tolist(),
        "joints": np.round(pts, 5).tolist(),
        "ref": np.round(res.x_ref[idx, :2], 5).tolist(),
        "reach": float(res.arm.reach),
    }


def write_gif(res, path: str, *, fps: float = 10.0, size: int = 320, title: str = "") -> int:
    """Write an animated GIF of the arm, its trace and the reference path.

    Returns the number of frames.
    """
    from PIL import Image, ImageDraw, ImageFont

    idx = _frames(res, fps)
    pts = joint_positions(res.arm, res.q[idx])
    ref = res.x_ref[:, :2]
    reach = res.arm.reach * 1.05
    scale = size / (2 * reach)

    def px(p):
        return (size / 2 + p[0] * scale, size / 2 - p[1] * scale)

    # what every frame shares (palette, reference path, title) is drawn once, and the
    # font loaded once: ImageDraw would otherwise load its default font per frame
    font = ImageFont.load_default()
    base = Image.new("P", (size, size), 0)
    base.putpalette([255, 255, 255, 40, 40, 40, 31, 119, 180, 255, 127, 14, 160, 160, 160]
                    + [0] * (256 * 3 - 15))
    d = ImageDraw.Draw(base)
    ref_px = [px(p) for p in ref[::5]]
    if len(ref_px) > 1:
        d.line(ref_px, fill=4, width=1)
    prefix = f"{title}  "
    d.text((6, 6), prefix, fill=1, font=font)
    t_x = 6 + d.textlength(prefix, font=font)
    frames = []
    trace = []
    for k, i in enumerate(idx):
        im = base.copy()
        d = ImageDraw.Draw(im)
        trace.append(px(pts[k][-1]))
        if len(trace) > 1:
            d.line(trace, fill=3, width=2)
        chain = [px(p) for p in pts[k]]
        d.line(chain, fill=2, width=4)
        for c in chain:
            d.ellipse([c[0] - 3, c[1] - 3, c[0] + 3, c[1] + 3], fill=1)
        d.text((t_x, 6), f"t = {res.t[i]:5.2f} s", fill=1, font=font)
        frames.append(im)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps),
                   loop=0, optimize=False)
    return len(frames)

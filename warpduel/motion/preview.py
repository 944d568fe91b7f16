"""A filmstrip image of a clip: the character as a stick figure at evenly spaced times.

Columns are times (stamped above each panel), rows are views: ``side`` (world X right, Z up),
``top`` (X right, Y up), ``front`` (seen from +X, the opponent's view) and ``34`` (a three-quarter
view from the front right). Links are lines from the parent joint to the child joint (left side
blue, right side red, spine black), gloves and head are circles, feet are their foot boxes, the
fencer's blade continues the right forearm. Every panel is centred on the root and has the same
scale; the grid is fixed in the world, so travel shows against it. Matplotlib, Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import WarpduelError
from .clip import Clip
from ..atomic import atomic_output
from .mirror import mirror_partner
from .quat import quat_rotate
from .rig import CharacterRig, forward_kinematics

VIEWS = ("side", "top", "front", "34")
_LEFT, _RIGHT, _MID = "#1f5fbf", "#c8322a", "#222222"
HAND_OFFSET = 0.06  # glove centre below the wrist joint, along the forearm (skeleton.py)
HEAD_OFFSET, HEAD_RADIUS = 0.09, 0.10
BLADE = (0.10, 0.70)  # blade from/to, metres beyond the wrist along the forearm (skeleton.py)


def _basis(view: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Screen right, screen up and the towards-camera direction of a view (world vectors)."""
    if view == "side":  # camera on -Y, looking at the character's right side
        return np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, -1.0, 0])
    if view == "top":
        return np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])
    if view == "front":  # camera on +X, looking back at the character
        return np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    if view == "34":
        az, el = np.radians(-50.0), np.radians(15.0)
        c = np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
        right = np.cross([0, 0, 1.0], c)
        right /= np.linalg.norm(right)
        return right, np.cross(c, right), c
    raise WarpduelError(f"unknown view {view!r}", hint=f"views: {', '.join(VIEWS)}")


def _side(name: str, names: tuple[str, ...]) -> str:
    partner = mirror_partner(name, names)
    if partner == name:
        return _MID
    return _LEFT if name.startswith("l") else _RIGHT


def stick_segments(rig: CharacterRig, pos: np.ndarray, rot: np.ndarray, blade: bool = False):
    """For one frame: list of (points (n, 3), colour, width) polylines and (centre, radius, colour)
    circles, world coordinates."""
    names = rig.link_names
    lines, circles = [], []
    for j in range(rig.num_links):
        p = rig.parents[j]
        if p >= 0:
            lines.append((np.stack([pos[p], pos[j]]), _side(names[j], names), 2.2))
    for j, name in enumerate(names):
        kids = rig.children(j)
        color = _side(name, names)
        if name.endswith("wrist"):
            parent = rig.parents[j]
            along = pos[j] - pos[parent]
            along /= max(np.linalg.norm(along), 1e-9)
            circles.append((pos[j] + HAND_OFFSET * along, 0.05, color))
            if blade and name == "rwrist":
                lines.append((np.stack([pos[j] + BLADE[0] * along, pos[j] + BLADE[1] * along]), "#707070", 1.6))
        elif not kids and j not in rig.foot_corners and name not in ("root",):
            top = pos[j] + quat_rotate(rot[j], [0.0, 0.0, HEAD_OFFSET])
            circles.append((top, HEAD_RADIUS, color))
        if j in rig.foot_corners:
            c = rig.foot_corners[j]
            lo, hi = c.min(axis=0), c.max(axis=0)
            sole = np.array([[lo[0], 0, lo[2]], [hi[0], 0, lo[2]], [hi[0], 0, hi[2]], [lo[0], 0, hi[2]],
                             [lo[0], 0, lo[2]]])
            lines.append((pos[j] + quat_rotate(rot[j], sole), color, 1.6))
    return lines, circles


def render_filmstrip(
    clip: Clip,
    rig: CharacterRig,
    output: str | Path,
    *,
    frames: int = 8,
    start: float | None = None,
    end: float | None = None,
    views: tuple[str, ...] = ("side", "top"),
    blade: bool = False,
    title: str | None = None,
    dpi: int = 110,
) -> Path:
    """Write the filmstrip of ``clip`` between ``start`` and ``end`` seconds to ``output``.

    The image is written to a temporary file in the same folder and renamed into place."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    if frames < 1:
        raise WarpduelError("--frames must be at least 1")
    for v in views:
        _basis(v)
    t0 = 0.0 if start is None else float(start)
    t1 = clip.duration if end is None else float(end)
    if not (0.0 <= t0 <= clip.duration) or not (t0 <= t1):
        raise WarpduelError(f"time range {t0:g}..{t1:g} s is outside clip {clip.name!r} (0..{clip.duration:.2f} s)")
    t1 = min(t1, clip.duration)
    times = np.linspace(t0, t1, frames) if frames > 1 else np.array([t0])
    idx = np.clip(np.round(times * clip.fps).astype(int), 0, clip.num_frames - 1)
    pos, rot, _, _ = forward_kinematics(rig, clip.joint_q[idx])

    half_w = {"side": 1.0, "top": 1.0, "front": 0.8, "34": 1.0}
    fig, axes = plt.subplots(len(views), frames, figsize=(1.9 * frames, 2.0 * len(views) + 0.5), squeeze=False)
    for col, f in enumerate(idx):
        lines, circles = stick_segments(rig, pos[col], rot[col], blade=blade)
        for row, view in enumerate(views):
            ax = axes[row, col]
            right, up, towards = _basis(view)
            root = pos[col, 0]
            cx = float(root @ right)
            hw = half_w[view]
            if view == "top":
                cy, hh = float(root @ up), hw
            else:
                cy, hh = 0.9, 1.05
            # ground: a line in the side views, a grid of lines in the 3/4 view
            if view in ("side", "front"):
                ax.axhline(0.0, color="#8a6d3b", lw=1.2, zorder=0)
            grid = 0.5
            if view != "34":
                for g in np.arange(np.floor((cx - hw) / grid) * grid, cx + hw + grid, grid):
                    ax.axvline(g, color="#e3e3e3", lw=0.6, zorder=0)
                if view == "top":
                    for g in np.arange(np.floor((cy - hh) / grid) * grid, cy + hh + grid, grid):
                        ax.axhline(g, color="#e3e3e3", lw=0.6, zorder=0)
            else:
                gx = np.floor(root[0] / grid) * grid + np.arange(-3, 4) * grid
                gy = np.floor(root[1] / grid) * grid + np.arange(-3, 4) * grid
                for a in gx:
                    seg = np.stack([[a, gy[0], 0.0], [a, gy[-1], 0.0]])
                    ax.plot(seg @ right, seg @ up, color="#d8ccb4", lw=0.6, zorder=0)
                for b in gy:
                    seg = np.stack([[gx[0], b, 0.0], [gx[-1], b, 0.0]])
                    ax.plot(seg @ right, seg @ up, color="#d8ccb4", lw=0.6, zorder=0)
                cy = float(root @ up) - 0.05
            order = sorted(range(len(lines)), key=lambda i: float(lines[i][0].mean(axis=0) @ towards))
            for i in order:
                pts, color, lw = lines[i]
                ax.plot(pts @ right, pts @ up, color=color, lw=lw, solid_capstyle="round", zorder=2)
            for centre, radius, color in circles:
                ax.add_patch(plt.Circle((centre @ right, centre @ up), radius, fill=False, color=color, lw=1.4,
                                        zorder=3))
            ax.set_xlim(cx - hw, cx + hw)
            ax.set_ylim(cy - hh, cy + hh)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(f"t = {f / clip.fps:.2f} s", fontsize=9)
            if col == 0:
                ax.set_ylabel(view, fontsize=9)
    name = title or f"{clip.name}  ({clip.source or 'clip'}{', mirrored' if clip.mirrored else ''})"
    fig.suptitle(name, fontsize=10)
    fig.tight_layout()
    output = Path(output)
    fmt = (output.suffix or ".png").lstrip(".").lower()
    try:
        with atomic_output(output, suffix="." + fmt) as tmp:
            fig.savefig(tmp, dpi=dpi, format=fmt)
    except ValueError as e:  # matplotlib: unknown format
        raise WarpduelError(f"{output}: cannot write this image format ({e})") from None
    finally:
        plt.close(fig)
    return output

"""Bouts as BVH, one file per player, for animators' tools (Blender, MotionBuilder, Maya).

Each BVH joint is one character link (its origin is the joint), so a frame is the root position
plus every link's rotation relative to its parent link; OFFSETs are the rest skeleton's (links
are world-aligned at rest). Written **Y-up, metres**, 30 fps, channel order Z X Y (R = Rz·Rx·Ry,
degrees) — Blender's importer defaults (forward −Z, up Y) read it upright; both players share the
world frame, so two files imported together stand where they fought.
"""

from __future__ import annotations

import contextlib

from pathlib import Path

import numpy as np

from warpduel.atomic import atomic_output
from warpduel.motion.quat import quat_to_matrix

# Z-up world -> Y-up world: (x, y, z) -> (x, z, -y)
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
END_SITE_M = 0.08  # leaf bones need a tail for the importers


def euler_zxy_degrees(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices R = Rz(z) Rx(x) Ry(y) -> (..., 3) angles (z, x, y) in degrees."""
    x = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    y = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    return np.degrees(np.stack([z, x, y], axis=-1))


def player_bvh(link_names, parents, body_q: np.ndarray, fps: float) -> str:
    """BVH text of one player: ``body_q`` (frames, links, 7) world poses (x, y, z, qx, qy, qz, qw)."""
    parents = np.asarray(parents)
    pos = body_q[..., :3].astype(np.float64)
    rot = quat_to_matrix(body_q[..., 3:7].astype(np.float64))  # (F, L, 3, 3)
    local = rot.copy()
    for j, p in enumerate(parents):
        if p >= 0:
            local[:, j] = np.swapaxes(rot[:, p], -1, -2) @ rot[:, j]
    local = _Z_TO_Y @ local @ _Z_TO_Y.T
    angles = np.unwrap(np.radians(euler_zxy_degrees(local)), axis=0)  # no 360° jumps between frames
    # OFFSET of a link: where it sits in its parent's frame (constant: link origins are the joints)
    offsets = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        if p >= 0:
            offsets[j] = np.swapaxes(rot[0, p], -1, -2) @ (pos[0, j] - pos[0, p])
    offsets = offsets @ _Z_TO_Y.T
    lines = ["HIERARCHY"]
    children = {j: [c for c in range(len(parents)) if parents[c] == j] for j in range(len(parents))}

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        if parents[j] < 0:
            lines.append(f"{pad}ROOT {link_names[j]}")
        else:
            lines.append(f"{pad}JOINT {link_names[j]}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {offsets[j, 0]:.6f} {offsets[j, 1]:.6f} {offsets[j, 2]:.6f}")
        if parents[j] < 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            tail = offsets[j] / (np.linalg.norm(offsets[j]) or 1.0) * END_SITE_M
            lines.extend([f"{pad}  End Site", pad + "  {",
                          f"{pad}    OFFSET {tail[0]:.6f} {tail[1]:.6f} {tail[2]:.6f}", pad + "  }"])
        lines.append(pad + "}")

    order = []

    def visit(j: int) -> None:
        order.append(j)
        for c in children[j]:
            visit(c)

    root = int(np.flatnonzero(parents < 0)[0])
    emit(root, 0)
    visit(root)
    root_pos = pos[:, root] @ _Z_TO_Y.T
    frames = np.concatenate([root_pos] + [np.degrees(angles[:, j]) for j in order], axis=1)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in frames]
    return "\n".join(lines) + "\n"


def bvh_paths(path: str | Path) -> tuple[Path, Path]:
    """``bout.bvh`` -> ``bout_red.bvh``, ``bout_blue.bvh``."""
    path = Path(path)
    return tuple(path.with_name(f"{path.stem}_{side}{path.suffix}") for side in ("red", "blue"))


def write_bout_bvh(rec, path: str | Path) -> tuple[Path, Path]:
    """One BVH per player of a :class:`~warpduel.export.usd_bout.BoutRecording`."""
    from warpduel.motion.rig import load_rig

    rig = load_rig(str(rec.character))
    if tuple(rig.link_names) != tuple(rec.link_names):
        raise ValueError("recording and character disagree on the links")
    out = bvh_paths(path)
    # both written before either is renamed: a write that fails (a full disk) leaves neither, not half a pair
    with contextlib.ExitStack() as stack:
        for player, target in enumerate(out):
            tmp = stack.enter_context(atomic_output(target))
            Path(tmp).write_text(player_bvh(rig.link_names, rig.parents, rec.body_q[:, player], rec.fps))
    return out

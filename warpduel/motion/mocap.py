"""The common result of the motion-capture readers (BVH, ASF/AMC).

Conventions, the same for every reader:

* Metres. Z-up, right-handed. A Y-up source is turned by +90 degrees about X, i.e.
  (x, y, z) -> (x, -z, y): +Y becomes +Z, +Z becomes -Y, X is kept. That is a proper
  rotation (no mirroring), so left stays left. CMU subjects face +Z in their Y-up files and
  therefore face -Y here.
* Quaternions (x, y, z, w), see ``quat.py``. ``local_rotations[f, j]`` rotates joint j's
  frame relative to its parent's; rest pose = all identity, with ``offsets`` giving the rest
  skeleton in the (converted) world axes. This is the BVH model; ASF/AMC is brought into it
  by its reader.
* Joints are sorted so that ``parents[j] < j``; joint 0 is the only root
  (``parents[0] == -1``). Forward kinematics:
  ``G[j] = G[parent] * L[j]`` and ``P[j] = P[parent] + G[parent] . t[j]`` with
  ``t[j] = offsets[j]`` (or ``joint_translations[:, j]`` when a file animates it), and
  ``P[0] = root_positions``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionError
from .quat import quat_conj, quat_from_axis_angle, quat_mul, quat_rotate

# CMU FAQ (shared/mocap/SOURCES.md): ASF/AMC lengths (and the cgspeed BVH conversions) are in
# inches times 0.45, so metres = value * (1/0.45) * 2.54/100.
CMU_TO_METRES = (1.0 / 0.45) * 2.54 / 100.0

# Y-up -> Z-up: +90 degrees about X, (x, y, z) -> (x, -z, y).
_Y_TO_Z = quat_from_axis_angle("X", np.pi / 2)


@dataclass(frozen=True, eq=False)
class Mocap:
    joint_names: list[str]
    parents: np.ndarray  # (J,) int, -1 for the root
    offsets: np.ndarray  # (J, 3) rest offset from the parent joint, metres
    local_rotations: np.ndarray  # (F, J, 4) quaternions (x, y, z, w), relative to the parent
    root_positions: np.ndarray  # (F, 3) metres
    fps: float
    source: str
    up_axis: str  # "Y" or "Z": the up axis of the *source* file; the data here is always Z-up
    # (F, J, 3) per-frame local translations, only when the file animates non-root joint
    # positions (BVH position channels below the root); None means "always offsets".
    joint_translations: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        # Frozen means frozen: store read-only float arrays so nobody edits a shared take.
        def ro(a, dtype=np.float64):
            a = np.array(a, dtype=dtype)
            a.flags.writeable = False
            return a

        object.__setattr__(self, "joint_names", list(self.joint_names))
        for name in ("offsets", "local_rotations", "root_positions"):
            object.__setattr__(self, name, ro(getattr(self, name)))
        object.__setattr__(self, "parents", ro(self.parents, np.int64))
        if self.joint_translations is not None:
            object.__setattr__(self, "joint_translations", ro(self.joint_translations))
        j, f = len(self.joint_names), self.local_rotations.shape[0]
        if (
            self.parents.shape != (j,)
            or self.offsets.shape != (j, 3)
            or self.local_rotations.shape != (f, j, 4)
            or self.root_positions.shape != (f, 3)
            or (self.joint_translations is not None and self.joint_translations.shape != (f, j, 3))
        ):
            raise ValueError("Mocap arrays have inconsistent shapes")
        below = self.parents[1:]
        if j == 0 or self.parents[0] != -1 or np.any(below < 0) or np.any(below >= np.arange(1, j)):
            raise ValueError("Mocap joints must be sorted parents-first with a single root at index 0")

    @property
    def num_frames(self) -> int:
        return self.local_rotations.shape[0]

    @property
    def duration(self) -> float:
        """Seconds = frames / fps."""
        return self.num_frames / self.fps

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    def global_rotations(self) -> np.ndarray:
        """(F, J, 4) world rotation of each joint frame."""
        g = np.empty_like(self.local_rotations)
        g[:, 0] = self.local_rotations[:, 0]
        for j in range(1, len(self.joint_names)):
            g[:, j] = quat_mul(g[:, self.parents[j]], self.local_rotations[:, j])
        return g

    def global_positions(self) -> np.ndarray:
        """(F, J, 3) world position of each joint, metres, Z-up."""
        g = self.global_rotations()
        p = np.empty(g.shape[:2] + (3,))
        p[:, 0] = self.root_positions
        for j in range(1, len(self.joint_names)):
            parent = self.parents[j]
            t = self.offsets[j] if self.joint_translations is None else self.joint_translations[:, j]
            p[:, j] = p[:, parent] + quat_rotate(g[:, parent], t)
        return p


def rest_positions(parents: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(J, 3) joint positions of the rest pose (offsets summed down the tree)."""
    p = np.zeros((len(parents), 3))
    for j, parent in enumerate(parents):
        p[j] = offsets[j] + (p[parent] if parent >= 0 else 0.0)
    return p


def detect_up_axis(rest: np.ndarray) -> str:
    """Guess "Y" or "Z" from a rest skeleton (J, 3).

    A standing human is much taller than it is deep (front to back), whether in a T-pose
    or an A-pose; the arm span may rival the height, so X is not considered (both common
    conventions keep X lateral). The up axis is whichever of Y and Z spans more. A
    degenerate rest pose falls back to "Y", the BVH norm.
    """
    extent = np.ptp(rest, axis=0) if len(rest) else np.zeros(3)
    return "Z" if extent[2] > extent[1] else "Y"


def y_up_to_z_up(v: np.ndarray) -> np.ndarray:
    """(x, y, z) -> (x, -z, y), exactly (no round-off from a rotation matrix)."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


def build_mocap(
    *,
    joint_names: list[str],
    parents: np.ndarray,
    offsets: np.ndarray,
    local_rotations: np.ndarray,
    root_positions: np.ndarray,
    fps: float,
    source: str,
    up_axis: str,
    scale: float,
    joint_translations: np.ndarray | None = None,
) -> Mocap:
    """Scale source units to metres and turn a Y-up source into Z-up (see module doc)."""
    offsets = np.asarray(offsets, dtype=np.float64) * scale
    root_positions = np.asarray(root_positions, dtype=np.float64) * scale
    if joint_translations is not None:
        joint_translations = np.asarray(joint_translations, dtype=np.float64) * scale
    if up_axis == "Y":
        # Rotating the whole world by A: positions p -> A p and rotations R -> A R A^-1,
        # which keeps P = P_parent + G_parent t consistent (A G A^-1 A t = A G t).
        offsets = y_up_to_z_up(offsets)
        root_positions = y_up_to_z_up(root_positions)
        if joint_translations is not None:
            joint_translations = y_up_to_z_up(joint_translations)
        local_rotations = quat_mul(quat_mul(_Y_TO_Z, local_rotations), quat_conj(_Y_TO_Z))
    elif up_axis != "Z":
        raise ValueError(f"up_axis must be 'Y' or 'Z', not {up_axis!r}")
    return Mocap(
        joint_names=joint_names,
        parents=parents,
        offsets=offsets,
        local_rotations=local_rotations,
        root_positions=root_positions,
        fps=float(fps),
        source=source,
        up_axis=up_axis,
        joint_translations=joint_translations,
    )


def read_text(path) -> str:
    """File contents for a reader, or MotionError (missing, unreadable, empty)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:  # universal newlines: CMU files are CRLF
            text = f.read()
    except OSError as e:
        raise MotionError(str(path), f"cannot read file ({e.strerror or e})") from None
    if not text.strip():
        raise MotionError(str(path), "file is empty")
    return text

"""A retargeted motion clip in the player's joint-coordinate layout, and its .npz file format.

``joint_q[f]`` is what ``world.reset`` takes for one player: root (x, y, z, qx, qy, qz, qw) then
the 3-DoF joint angles in ``joint_names`` order; ``joint_qd[f]``: root COM linear velocity and
angular velocity (world), then the angle rates (Newton's free-joint and D6 convention, see
rig.py). Frame f is at time f / fps; the clip lasts ``(frames - 1) / fps``.

File: one ``.npz`` holds many clips: arrays ``clip{i}_joint_q`` / ``clip{i}_joint_qd`` and a
JSON string ``meta`` with, per clip, name, fps, source, mirrored, joint_names and ``info``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MotionError

FORMAT = "warpduel-clips-1"


@dataclass(frozen=True, eq=False)
class Clip:
    name: str
    fps: float
    joint_q: np.ndarray  # (F, 7 + 3J)
    joint_qd: np.ndarray  # (F, 6 + 3J)
    joint_names: tuple[str, ...]  # the 3-DoF joints, joint_q order
    source: str = ""
    mirrored: bool = False
    info: dict = field(default_factory=dict)  # JSON-able notes (retarget report, ...)

    def __post_init__(self) -> None:
        q = np.array(self.joint_q, dtype=np.float64)
        qd = np.array(self.joint_qd, dtype=np.float64)
        q.flags.writeable = qd.flags.writeable = False
        object.__setattr__(self, "joint_q", q)
        object.__setattr__(self, "joint_qd", qd)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        j = len(self.joint_names)
        if q.ndim != 2 or qd.ndim != 2 or q.shape != (len(q), 7 + 3 * j) or qd.shape != (len(q), 6 + 3 * j):
            raise ValueError(f"clip {self.name!r}: joint_q {q.shape} / joint_qd {qd.shape} do not fit {j} joints")
        if len(q) < 1 or not self.fps > 0:
            raise ValueError(f"clip {self.name!r}: needs at least one frame and a positive fps")

    @property
    def num_frames(self) -> int:
        return self.joint_q.shape[0]

    @property
    def duration(self) -> float:
        """Time of the last frame, seconds."""
        return (self.num_frames - 1) / self.fps

    @property
    def angles(self) -> np.ndarray:
        """(F, J, 3) joint angles."""
        return self.joint_q[:, 7:].reshape(self.num_frames, -1, 3)


def save_clips(path: str | Path, clips: list[Clip]) -> None:
    meta = {
        "format": FORMAT,
        "clips": [
            {"name": c.name, "fps": c.fps, "source": c.source, "mirrored": c.mirrored,
             "joint_names": list(c.joint_names), "info": c.info}
            for c in clips
        ],
    }
    arrays = {}
    for i, c in enumerate(clips):
        arrays[f"clip{i}_joint_q"] = c.joint_q
        arrays[f"clip{i}_joint_qd"] = c.joint_qd
    with open(path, "wb") as f:  # a file object: np.savez would append ".npz" to other names
        np.savez_compressed(f, meta=np.array(json.dumps(meta)), **arrays)


def load_clips(path: str | Path) -> list[Clip]:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            if meta.get("format") != FORMAT:
                raise MotionError(str(path), f"not a warpduel clip file (format {meta.get('format')!r})")
            return [
                Clip(name=m["name"], fps=float(m["fps"]), joint_q=data[f"clip{i}_joint_q"],
                     joint_qd=data[f"clip{i}_joint_qd"], joint_names=tuple(m["joint_names"]),
                     source=m.get("source", ""), mirrored=bool(m.get("mirrored", False)), info=m.get("info", {}))
                for i, m in enumerate(meta["clips"])
            ]
    except FileNotFoundError:
        raise MotionError(str(path), "clip file not found") from None
    except (OSError, ValueError, KeyError) as e:
        raise MotionError(str(path), f"not a readable clip file ({type(e).__name__}: {e})") from None

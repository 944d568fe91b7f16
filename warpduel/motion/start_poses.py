"""The start poses of a sport's bouts: the segments of its built-in clips in the sport's start skill
(``SportMotion.start_skill``: boxing's guard, fencing's en garde; a bout begins from a random frame of them, with its
velocities) as a table shipped in ``assets/motion/`` (joint states as float32, what the device
samples), so a bout or a transfer reads them instead of
running the keyframe engine and its leg IK (~0.3 s an env, and the data flows one way: motion
authoring → table → envs). Pretraining still builds the clips, with their skill notes.

After a change to the built-in motion (``warpduel/motion/builtin.py`` and what it uses), rewrite
the tables; ``tests/test_start_poses.py`` fails until they match it::

    python3 -m warpduel.motion.start_poses
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import numpy as np

from warpduel.errors import WarpduelError
from warpduel.motion.clip import Clip, load_clips, save_clips


def table_path(clip_set: str) -> Path:
    """``assets/motion/CLIP_SET_starts.npz`` (``clip_set``: a sport's built-in clip set, e.g. boxing)."""
    return Path(str(resources.files("warpduel.assets").joinpath("motion", f"{clip_set}_starts.npz")))


def start_clips(clip_set: str) -> list[Clip]:
    """The clips a competition env draws its start states from (random clip and time, as before)."""
    path = table_path(clip_set)
    if not path.is_file():
        raise WarpduelError(f"no start-pose table for the clip set {clip_set!r} ({path})",
                            hint="python3 -m warpduel.motion.start_poses writes the built-in sets' tables")
    return load_clips(path)


def table_of(clips: list[Clip], start_skill: str = "") -> list[Clip]:
    """What a table keeps of ``clips``: with ``start_skill``, each segment of that skill (the
    guard) as a clip of its own, else the whole clips; joint states rounded to float32 (the
    device's precision, so sampling them gives the same numbers as the clips themselves), names,
    rates and sources."""
    def kept(c: Clip, f0: int, f1: int, name: str) -> Clip:
        return Clip(name=name, fps=c.fps, joint_q=c.joint_q[f0:f1 + 1].astype(np.float32),
                    joint_qd=c.joint_qd[f0:f1 + 1].astype(np.float32), joint_names=c.joint_names,
                    source=c.source, mirrored=c.mirrored)
    if not start_skill:
        return [kept(c, 0, c.num_frames - 1, c.name) for c in clips]
    out = []
    for c in clips:
        segments = [s for s in c.info.get("skills", ()) if s[0] == start_skill]
        for k, (_, t0, t1, *_) in enumerate(segments):
            f0, f1 = int(round(t0 * c.fps)), min(int(round(t1 * c.fps)), c.num_frames - 1)
            if f1 > f0:  # a start time needs two frames to be drawn between
                out.append(kept(c, f0, f1, f"{c.name}_{start_skill}{k}"))
    if not out:
        raise WarpduelError(f"no segment of the start skill {start_skill!r} in the clips",
                            hint="name a skill the sport's clips contain (warpduel/motion/poses_<sport>.py)")
    return out


def write_table(clip_set: str, path: Path | None = None) -> Path:
    from warpduel.atomic import atomic_output
    from warpduel.motion.builtin import MOTIONS, builtin_clips

    path = Path(path or table_path(clip_set))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        save_clips(tmp, table_of(builtin_clips(clip_set), MOTIONS[clip_set].start_skill))
    return path


def main(argv: list[str]) -> int:
    from warpduel.motion.builtin import SPORTS

    for clip_set in argv or SPORTS:
        print(f"wrote {write_table(clip_set)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""What ``warpduel motion inspect / preview / import`` read, and the numbers inspect reports.

An input is a motion-capture file (``.bvh``, or a CMU ``.amc`` with its ``.asf`` next to it), a
clip file written by ``warpduel motion import`` (``.npz``), or a built-in clip set
(``builtin:boxing`` / ``builtin:fencing``). :func:`load_input` turns any of them into retargeted
:class:`~warpduel.motion.clip.Clip` s plus what is known about the source; :func:`inspect_input`
adds, per clip, measured from the character's forward kinematics: the lowest / highest foot-box
point over the frames, the root height range, and the joints at a limit with their frame counts
(for retargeted mocap: the frames the retargeting clipped; for clips: frames within 1e-4 rad of
a limit).

The kinematic rig is the sport's shipped character built without Newton
(:func:`warpduel.motion.builtin.builtin_rig`, identical to ``load_rig`` of the shipped USD), so
these commands start fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MotionError, WarpduelError
from .clip import Clip, load_clips
from .rig import CharacterRig, forward_kinematics

BUILTIN_PREFIX = "builtin:"
MOTION_SUFFIXES = (".bvh", ".amc")
AT_LIMIT_TOL = 1e-4  # rad: a clip angle this close to a limit counts as "at the limit"


@dataclass
class LoadedInput:
    """One input: its clips (retargeted) and what is known about the source."""

    spec: str  # as given: a path or builtin:<sport>
    kind: str  # "bvh" | "amc" | "npz" | "builtin"
    clips: list[Clip]
    rig: CharacterRig
    sport: str = "boxing"
    source_frames: int = 0
    source_fps: float = 0.0
    source_duration: float = 0.0
    source_joints: int = 0
    limit_frames: list[dict[str, int]] = field(default_factory=list)  # per clip: joint -> frames


def motion_files(folder: Path) -> list[Path]:
    """The motion files directly inside ``folder`` (.bvh, .amc), sorted."""
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)


def load_input(spec: str | Path, joint_map: str | Path | None = None, name: str | None = None,
               smooth_s: float = 0.0) -> LoadedInput:
    """Read and (for mocap) retarget one input (``smooth_s``: see MotionConfig). Raises
    :class:`MotionError` / :class:`WarpduelError`."""
    from . import builtin

    spec = str(spec)
    if joint_map is not None and (spec.startswith(BUILTIN_PREFIX) or Path(spec).suffix.lower() == ".npz"):
        raise WarpduelError(f"--joint-map retargets motion capture (.bvh, .amc); {spec} is already in the "
                            "character's joints", hint="drop --joint-map for it")
    if joint_map is not None and not isinstance(joint_map, dict):
        from .joint_map import load_joint_map

        load_joint_map(joint_map)  # unreadable: its own error, naming the map rather than the motion file
    if spec.startswith(BUILTIN_PREFIX):
        sport = spec[len(BUILTIN_PREFIX):]
        if sport not in builtin.SPORTS:
            raise WarpduelError(f"unknown built-in clip set {spec!r}",
                                hint=", ".join(BUILTIN_PREFIX + s for s in builtin.SPORTS))
        clips = builtin.builtin_clips(sport)
        frames = sum(c.num_frames for c in clips)
        return LoadedInput(spec, "builtin", clips, builtin.builtin_rig(sport), sport, frames, clips[0].fps,
                           sum(c.duration for c in clips), len(clips[0].joint_names),
                           [_clip_limit_frames(c, builtin.builtin_rig(sport)) for c in clips])
    path = Path(spec)
    if path.is_dir():
        raise MotionError(spec, "is a folder", hint="pass its motion files, or use 'warpduel motion import FOLDER'")
    if not path.exists():
        raise MotionError(spec, "file not found")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        clips = load_clips(path)
        if not clips:
            raise MotionError(spec, "the clip file holds no clips")
        sport = str(clips[0].info.get("sport", "boxing"))
        rig = builtin.builtin_rig(sport if sport in builtin.SPORTS else "boxing")
        bad = [c.name for c in clips if c.joint_names != rig.joint_names]
        if bad:
            raise MotionError(spec, f"clip(s) {', '.join(bad)} are not in the character's joint layout")
        frames = sum(c.num_frames for c in clips)
        return LoadedInput(spec, "npz", clips, rig, sport, frames, clips[0].fps, sum(c.duration for c in clips),
                           len(clips[0].joint_names), [_clip_limit_frames(c, rig) for c in clips])
    if suffix not in MOTION_SUFFIXES:
        raise MotionError(spec, f"unknown motion file type {path.suffix!r}",
                          hint="use .bvh, .amc (+ .asf), .npz clip files or builtin:boxing / builtin:fencing")
    from .config import MotionConfig
    from .retarget import read_mocap, retarget

    mocap = read_mocap(path)
    rig = builtin.builtin_rig("boxing")
    try:
        clip, report = retarget(mocap, rig, joint_map=joint_map, name=name or path.stem,
                                config=MotionConfig(smooth_s=smooth_s))
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as e:  # degenerate data
        raise MotionError(spec, f"cannot retarget this motion ({e})") from None
    if not (np.isfinite(clip.joint_q).all() and np.isfinite(clip.joint_qd).all()):
        raise MotionError(spec, "retargeting gave non-finite values (degenerate skeleton or motion)")
    return LoadedInput(spec, suffix[1:], [clip], rig, "boxing", mocap.num_frames, mocap.fps, mocap.duration,
                       len(mocap.joint_names), [{k: v for k, v in report.limit_frames.items() if v}])


def _clip_limit_frames(clip: Clip, rig: CharacterRig) -> dict[str, int]:
    a = clip.angles
    near = (np.abs(a - rig.lower) < AT_LIMIT_TOL) | (np.abs(a - rig.upper) < AT_LIMIT_TOL) | (a < rig.lower) | (
        a > rig.upper)
    frames = near.any(axis=2).sum(axis=0)
    return {n: int(f) for n, f in zip(clip.joint_names, frames) if f}


def clip_stats(clip: Clip, rig: CharacterRig) -> dict:
    """Foot and root heights of one clip, from forward kinematics."""
    from .retarget import foot_heights

    pos, rot, _, _ = forward_kinematics(rig, clip.joint_q)
    feet = foot_heights(rig, pos, rot)
    root_z = pos[:, 0, 2]
    return {
        "name": clip.name,
        "frames": clip.num_frames,
        "fps": clip.fps,
        "duration_s": round(clip.duration, 4),
        "mirrored": clip.mirrored,
        "foot_height_min_m": round(float(feet.min()), 4),
        "foot_height_max_m": round(float(feet.max()), 4),
        "root_height_min_m": round(float(root_z.min()), 4),
        "root_height_max_m": round(float(root_z.max()), 4),
    }


def inspect_input(loaded: LoadedInput) -> dict:
    """One JSON-able summary of an input (see the module doc)."""
    per_clip = []
    limits: dict[str, int] = {}
    for clip, lim in zip(loaded.clips, loaded.limit_frames):
        stats = clip_stats(clip, loaded.rig)
        stats["joints_at_limit"] = dict(sorted(lim.items(), key=lambda kv: -kv[1]))
        if "skills" in clip.info:
            stats["skills"] = sorted({s[0] for s in clip.info["skills"]})
        per_clip.append(stats)
        for k, v in lim.items():
            limits[k] = limits.get(k, 0) + v
    out = {
        "file": loaded.spec,
        "kind": loaded.kind,
        "frames": loaded.source_frames,
        "fps": loaded.source_fps,
        "duration_s": round(loaded.source_duration, 4),
        "joints": loaded.source_joints,
        "clips": len(loaded.clips),
        "retargeted_frames": sum(c.num_frames for c in loaded.clips),
        "retargeted_fps": loaded.clips[0].fps,
        "foot_height_min_m": min(c["foot_height_min_m"] for c in per_clip),
        "foot_height_max_m": max(c["foot_height_max_m"] for c in per_clip),
        "root_height_min_m": min(c["root_height_min_m"] for c in per_clip),
        "root_height_max_m": max(c["root_height_max_m"] for c in per_clip),
        "joints_at_limit": dict(sorted(limits.items(), key=lambda kv: -kv[1])),
    }
    if len(per_clip) > 1 or loaded.kind in ("npz", "builtin"):
        out["clip_details"] = per_clip
    return out


def pick_clip(loaded: LoadedInput, name: str | None) -> Clip:
    """The clip called ``name`` (default: the first one)."""
    if name is None:
        return loaded.clips[0]
    for c in loaded.clips:
        if c.name == name:
            return c
    raise WarpduelError(f"{loaded.spec}: no clip named {name!r}",
                        hint="clips: " + ", ".join(c.name for c in loaded.clips))



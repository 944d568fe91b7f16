"""Turn what a user names on the command line into clips: mocap files, directories, .npz."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from warpduel.errors import MotionError, WarpduelError

MOCAP_SUFFIXES = (".bvh", ".amc")


@dataclass
class SourceReport:
    clips: list = field(default_factory=list)
    failed: list[tuple[Path, str]] = field(default_factory=list)  # (file, one-line reason)


def _expand(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            found = sorted(f for f in p.rglob("*") if f.suffix.lower() in MOCAP_SUFFIXES + (".npz",))
            if not found:
                raise WarpduelError(f"{p}: no .bvh, .amc or .npz files in this directory")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise WarpduelError(f"{p}: no such file or directory")
    return files


def collect_clip_sources(paths: list[Path], mirror: bool = False, joint_map=None, rig=None) -> SourceReport:
    """Read every source; a bad file is recorded with its reason instead of stopping the rest."""
    from warpduel.motion.clip import load_clips
    from warpduel.motion.mirror import with_mirrors
    from warpduel.motion.retarget import read_mocap, retarget

    report = SourceReport()
    for f in _expand(paths):
        try:
            if f.suffix.lower() == ".npz":
                clips = load_clips(f)
            elif f.suffix.lower() in MOCAP_SUFFIXES:
                clip, _ = retarget(read_mocap(f), rig=rig, joint_map=joint_map, name=f.stem)
                clips = [clip]
            else:
                raise MotionError(str(f), f"unknown motion file type {f.suffix!r}",
                                  hint="use .bvh, .amc (with its .asf beside it) or .npz")
        except WarpduelError as e:
            report.failed.append((f, str(e)))
            continue
        report.clips += with_mirrors(clips) if mirror and not any(c.mirrored for c in clips) else clips
    return report


def load_clip_sources(paths: list[Path], mirror: bool = False, joint_map=None, rig=None) -> list:
    """All clips, or the first failure as an error (training should not silently skip data)."""
    report = collect_clip_sources(paths, mirror=mirror, joint_map=joint_map, rig=rig)
    if report.failed:
        f, reason = report.failed[0]
        more = f" (and {len(report.failed) - 1} more)" if len(report.failed) > 1 else ""
        raise WarpduelError(f"{reason}{more}")
    return report.clips

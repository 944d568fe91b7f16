"""BVH (Biovision hierarchy) reader -> :class:`~warpduel.motion.mocap.Mocap`.

Semantics, as in the common readers (Blender, cgspeed, amc2bvh):

* Each joint's rotation channels, in any order and any subset of X/Y/Z, compose in the
  listed order: "Zrotation Xrotation Yrotation" is R = Rz @ Rx @ Ry. Angles are degrees.
* Position channels (root or not) *replace* the matching OFFSET component; translation is
  applied before rotation whatever the channel order. For the root they give
  ``root_positions``; below the root they fill ``Mocap.joint_translations``.
* End Sites are dropped by default (they carry no channels). With ``keep_end_sites=True``
  they become extra zero-channel leaf joints named ``<parent>_end`` with identity rotation,
  which is handy to get the head top, toe tips and finger tips.
* Units: BVH does not say. ``scale=None`` picks, among metres, cm, mm, inches and CMU
  units (inch/0.45, used by the cgspeed CMU conversions, see shared/mocap/SOURCES.md), the
  one that makes the rest skeleton closest to 1.7 m tall. Pass ``scale=`` (metres per file
  unit) to be explicit, e.g. ``CMU_TO_METRES``.
* Up axis: ``up_axis=None`` guesses Y or Z from the rest skeleton (see
  ``mocap.detect_up_axis``); the result is always Z-up.
* ``skip_first_frame``: False (default) keeps every frame, True drops frame 0 (cgspeed's
  T-pose frame), None drops frame 0 only if all its rotation channels are exactly zero.
* ``fps = 1 / Frame Time``, snapped to the nearest integer when within 0.01 % of it because
  files print Frame Time rounded (0.0083333 for 120 fps).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionError
from .mocap import CMU_TO_METRES, Mocap, build_mocap, detect_up_axis, read_text, rest_positions
from .quat import quat_from_euler, quat_identity

# Metres per unit of the units a BVH file is commonly written in.
UNIT_CANDIDATES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": CMU_TO_METRES}
_TYPICAL_HEIGHT_M = 1.7

_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_CHANNEL = re.compile(r"^([XYZ])(position|rotation)$", re.IGNORECASE)
_FRAMES = re.compile(r"^\s*Frames\s*:\s*(\S+)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*Frame\s+Time\s*:\s*(\S+)\s*$", re.IGNORECASE)


@dataclass
class _Joint:
    name: str
    parent: int
    line: int
    offset: np.ndarray | None = None
    channels: list[tuple[str, str]] = field(default_factory=list)  # (axis "X", kind "rotation")
    end_site: bool = False


def guess_scale(height: float) -> float:
    """Metres per file unit, from the rest height in file units (see UNIT_CANDIDATES)."""
    if not height > 0:
        return 1.0
    return min(UNIT_CANDIDATES.values(), key=lambda s: abs(np.log(height * s / _TYPICAL_HEIGHT_M)))


def read_bvh(
    path,
    *,
    scale: float | None = None,
    up_axis: str | None = None,
    skip_first_frame: bool | None = False,
    keep_end_sites: bool = False,
) -> Mocap:
    """Read a BVH file. See the module doc for the conventions and options."""
    return parse_bvh(
        read_text(path),
        source=str(path),
        scale=scale,
        up_axis=up_axis,
        skip_first_frame=skip_first_frame,
        keep_end_sites=keep_end_sites,
    )


def parse_bvh(
    text: str,
    source: str = "<string>",
    *,
    scale: float | None = None,
    up_axis: str | None = None,
    skip_first_frame: bool | None = False,
    keep_end_sites: bool = False,
) -> Mocap:
    """Parse BVH text; ``source`` is only used in errors and ``Mocap.source``."""
    lines = text.split("\n")
    motion_at = next((i for i, ln in enumerate(lines) if ln.strip().upper() == "MOTION"), None)
    # Hierarchy first, so garbage is reported at its first line rather than as "no MOTION".
    joints = _parse_hierarchy(lines if motion_at is None else lines[:motion_at], source)
    if motion_at is None:
        raise MotionError(source, "no MOTION section after the HIERARCHY", line=len(lines))
    data, frame_time = _parse_motion(lines, motion_at, sum(len(j.channels) for j in joints), source)

    if skip_first_frame is None:
        rot_cols = [c for c, (_, kind) in enumerate(ch for j in joints for ch in j.channels) if kind == "rotation"]
        skip_first_frame = len(data) > 1 and bool(np.all(data[0, rot_cols] == 0.0))
    if skip_first_frame:
        if len(data) < 2:
            raise MotionError(source, "skip_first_frame leaves no frames")
        data = data[1:]

    parents = np.array([j.parent for j in joints])
    offsets = np.array([j.offset for j in joints])
    rest = rest_positions(parents, offsets)  # end sites included: they mark the head top and feet
    up = up_axis.upper() if up_axis else detect_up_axis(rest)
    if up not in ("Y", "Z"):
        raise ValueError(f"up_axis must be 'Y' or 'Z', not {up_axis!r}")
    if scale is None:
        scale = guess_scale(float(np.ptp(rest[:, "XYZ".index(up)])))

    nf = len(data)
    rotations = np.empty((nf, len(joints), 4))
    root_positions = np.broadcast_to(offsets[0], (nf, 3)).copy()
    translations = None
    col = 0
    for j, joint in enumerate(joints):  # loop over joints, vectorised over frames
        cols = np.arange(col, col + len(joint.channels))
        col += len(joint.channels)
        rot = [(c, a) for c, (a, kind) in zip(cols, joint.channels) if kind == "rotation"]
        pos = [(c, a) for c, (a, kind) in zip(cols, joint.channels) if kind == "position"]
        if rot:
            order = "".join(a for _, a in rot)
            rotations[:, j] = quat_from_euler(data[:, [c for c, _ in rot]], order, degrees=True)
        else:
            rotations[:, j] = quat_identity()
        if pos and j == 0:
            for c, a in pos:
                root_positions[:, "XYZ".index(a)] = data[:, c]
        elif pos:
            if translations is None:
                translations = np.broadcast_to(offsets, (nf,) + offsets.shape).copy()
            for c, a in pos:
                translations[:, j, "XYZ".index(a)] = data[:, c]

    keep = [j for j, joint in enumerate(joints) if keep_end_sites or not joint.end_site]
    new_index = {old: new for new, old in enumerate(keep)}
    return build_mocap(
        joint_names=[joints[j].name for j in keep],
        parents=np.array([new_index[parents[j]] if parents[j] >= 0 else -1 for j in keep]),
        offsets=offsets[keep],
        local_rotations=rotations[:, keep],
        root_positions=root_positions,
        fps=_fps(frame_time),
        source=source,
        up_axis=up,
        scale=scale,
        joint_translations=None if translations is None else translations[:, keep],
    )


def _fps(frame_time: float) -> float:
    fps = 1.0 / frame_time
    return float(round(fps)) if round(fps) > 0 and abs(fps - round(fps)) < 1e-4 * fps else fps


def _parse_hierarchy(lines: list[str], source: str) -> list[_Joint]:
    tokens = [(t, n + 1) for n, ln in enumerate(lines) for t in _TOKEN.findall(ln)]
    if not tokens:  # nothing before MOTION (or an all-blank file)
        raise MotionError(source, "no HIERARCHY section", line=len(lines) + 1)
    last_line = len(lines)
    pos = 0
    joints: list[_Joint] = []

    def fail(problem: str, line: int) -> MotionError:
        return MotionError(source, problem, line=line)

    def take(expected: str) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            raise fail(f"unexpected end of HIERARCHY, expected {expected} (truncated file?)", last_line)
        pos += 1
        return tokens[pos - 1]

    def rest_of_line(line: int) -> list[str]:
        nonlocal pos
        out = []
        while pos < len(tokens) and tokens[pos][1] == line and tokens[pos][0] not in ("{", "}"):
            out.append(tokens[pos][0])
            pos += 1
        return out

    def floats3(what: str, line: int) -> np.ndarray:
        vals = rest_of_line(line)
        try:
            if len(vals) != 3:
                raise ValueError
            out = np.array([float(v) for v in vals])
        except ValueError:
            raise fail(f"{what} needs 3 numbers, got {' '.join(vals) or 'none'}", line) from None
        if not np.all(np.isfinite(out)):
            raise fail(f"{what} is not finite", line)
        return out

    def brace() -> None:
        tok, line = take("'{'")
        if tok != "{":
            raise fail(f"expected '{{', got {tok!r}", line)

    def joint(parent: int, kw_line: int) -> None:
        name = " ".join(rest_of_line(kw_line))  # names with spaces exist (rare)
        if not name:
            raise fail("joint without a name", kw_line)
        brace()
        me = len(joints)
        joints.append(_Joint(name, parent, kw_line))
        while True:
            tok, line = take("'}'")
            word = tok.upper()
            if word == "OFFSET":
                joints[me].offset = floats3("OFFSET", line)
            elif word == "CHANNELS":
                words = rest_of_line(line)
                if not words or not words[0].isdigit():
                    raise fail("CHANNELS needs a count", line)
                count, names = int(words[0]), words[1:]
                if len(names) != count:
                    raise fail(f"CHANNELS says {count} but lists {len(names)}", line)
                parsed = [_CHANNEL.match(c) for c in names]
                if not all(parsed):
                    bad = names[parsed.index(None)]
                    raise fail(f"unknown channel {bad!r}", line)
                joints[me].channels = [(m.group(1).upper(), m.group(2).lower()) for m in parsed]
            elif word == "JOINT":
                joint(me, line)
            elif word == "END":
                site, _ = take("'Site'")
                if site.upper() != "SITE":
                    raise fail(f"expected 'End Site', got 'End {site}'", line)
                brace()
                taken = {j.name for j in joints}
                end_name, k = f"{joints[me].name}_end", 1
                while end_name in taken:  # several end sites under one joint
                    k += 1
                    end_name = f"{joints[me].name}_end{k}"
                end = _Joint(end_name, me, line, end_site=True)
                joints.append(end)
                tok, line2 = take("OFFSET")
                if tok.upper() != "OFFSET":
                    raise fail(f"End Site needs an OFFSET, got {tok!r}", line2)
                end.offset = floats3("OFFSET", line2)
                tok, line2 = take("'}'")
                if tok != "}":
                    raise fail(f"expected '}}' closing End Site, got {tok!r}", line2)
            elif tok == "}":
                break
            else:
                raise fail(f"unexpected {tok!r} in joint {joints[me].name!r}", line)
        if joints[me].offset is None:
            raise fail(f"joint {joints[me].name!r} has no OFFSET", kw_line)

    tok, line = take("HIERARCHY")
    if tok.upper() != "HIERARCHY":
        raise fail(f"not a BVH file: expected HIERARCHY, got {tok[:40]!r}", line)
    tok, line = take("ROOT")
    if tok.upper() != "ROOT":
        raise fail(f"expected ROOT, got {tok[:40]!r}", line)
    joint(-1, line)
    if pos < len(tokens):
        tok, line = tokens[pos]
        if tok.upper() == "ROOT":
            raise fail("more than one ROOT is not supported", line)
        raise fail(f"unexpected {tok[:40]!r} after the root joint", line)
    return joints


def _parse_motion(lines: list[str], motion_at: int, ncols: int, source: str) -> tuple[np.ndarray, float]:
    """(frames, channels) array and Frame Time, checking every line's value count."""
    header = []  # the two header lines: (line index, text)
    i = motion_at + 1
    while len(header) < 2 and i < len(lines):
        if lines[i].strip():
            header.append((i, lines[i]))
        i += 1
    if len(header) < 2:
        raise MotionError(source, "MOTION needs 'Frames:' and 'Frame Time:' lines (truncated file?)", line=len(lines))
    (frames_at, frames_line), (time_at, time_line) = header
    m_frames, m_time = _FRAMES.match(frames_line), _FRAME_TIME.match(time_line)
    try:
        declared = int(m_frames.group(1)) if m_frames else -1
    except ValueError:
        declared = -1
    if declared < 0:
        raise MotionError(source, "expected 'Frames: <count>'", line=frames_at + 1)
    try:
        frame_time = float(m_time.group(1)) if m_time else 0.0
    except ValueError:
        frame_time = 0.0
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise MotionError(source, "expected 'Frame Time: <seconds>' with a positive value", line=time_at + 1)
    if declared == 0:
        raise MotionError(source, "no frames ('Frames: 0')", line=frames_at + 1)
    if ncols == 0:
        raise MotionError(source, "the HIERARCHY has no channels")

    rows, at = [], []
    for n in range(i, len(lines)):
        parts = lines[n].split()
        if not parts:
            continue
        if len(parts) != ncols:
            raise MotionError(
                source, f"frame {len(rows) + 1} has {len(parts)} values, the HIERARCHY has {ncols} channels", line=n + 1
            )
        rows.append(parts)
        at.append(n + 1)
    if len(rows) != declared:
        line = frames_at + 1 if len(rows) < declared else at[declared]
        problem = f"'Frames: {declared}' but the file has {len(rows)} frames (truncated file?)"
        raise MotionError(source, problem, line=line)
    try:
        data = np.array(rows, dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    except ValueError:  # find the offending line only on the error path
        bad = [k for k, row in enumerate(rows) if not _all_numbers(row)]
    if len(bad):
        raise MotionError(source, f"frame {bad[0] + 1} has a value that is not a finite number", line=at[bad[0]])
    return data, frame_time


def _all_numbers(row: list[str]) -> bool:
    try:
        return all(np.isfinite(float(v)) for v in row)
    except ValueError:
        return False

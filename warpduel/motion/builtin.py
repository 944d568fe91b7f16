"""Built-in boxing and fencing clips, authored here as keyframes (no motion-capture data).

``builtin_clips("boxing")`` / ``builtin_clips("fencing")`` return four 18-20 s clips each (77 s
of boxing, 76 s of fencing) in the player's joint layout, deterministic, in under a second.
Boxing is orthodox (left lead), fencing right-handed (right foot and blade hand lead); the
mirrored copies (``mirror.with_mirrors``) give the other stance.

How a clip is made:

1. A **skill** (guard, jab, lunge, ...) is a small keyframe table (:class:`Skill`): times and
   channel values. Channels: the root (pelvis) position and yaw/pitch/roll (degrees); per foot
   a ground position and heading (``lfoot = (x, y, yaw)``), a ``lift`` height, a ``pitch`` (+
   heel up, pivoting on the toe edge; - toes up, on the heel edge) and a ``roll`` (onto a side
   edge); the upper-body joint angles, named, in degrees (``lshoulder = (x, y, z)``, the
   joint's Rx·Ry·Rz angles). A key sets only the channels it names (``HOLD`` pins one at its
   current value); positions are relative to the *stance origin* at the skill's start and
   footwork skills move the origin (``travel``). The poses (``GUARD``, ``JAB``, ``LUNGE_BODY``,
   ...) were found by solving the arms for glove / blade targets, then rounded.
2. Skills are **sequenced** (``_box_program`` / ``_fence_program``: seeded, deterministic
   choices of footwork and combinations that keep the fighter near the start): times and
   origins accumulate and every channel is keyed at each skill boundary. Each channel is
   interpolated by a monotone cubic (:func:`pchip`: continuous velocity, no overshoot, so a
   planted foot stays exactly put and a lift never dips below the floor). Small procedural
   layers go on top (a boxer's bounce and sway, a fencer's blade point moving).
3. **Legs by analytic IK**: each hip-knee-ankle chain reaches its foot's ankle target; the knee
   direction (a swivel about the hip-ankle line, near "over the toes") is chosen per frame to
   keep hip and ankle inside their limits, as a smooth path (dynamic programming); the ankle
   turns the foot to its authored attitude. Where a leg cannot reach, the root is lowered.
4. **Limits and ground**: angles are clipped to the joint limits (the authored motion stays
   within about 3 degrees of them anyway); then forward kinematics measures the lowest
   foot-box point per frame and the root height is corrected so it is exactly 0.
5. **Velocities** by central differences in retarget.py's joint_qd convention (root COM linear
   and world angular velocity, then angle rates).

``info`` of each clip: ``{"sport", "builtin": True, "skills": [[skill, start_s, end_s,
variant], ...], "solve": {...}}``; every name of :data:`SKILLS` occurs in each sport's clips.

The default rig is built from :mod:`warpduel.skeleton` without Newton (:func:`builtin_rig`);
tests check it equals ``load_rig("boxer.usda" / "fencer.usda")``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import WarpduelError
from .clip import Clip
from .euler import euler_xyz_continuous
from .quat import quat_conj, quat_from_axis_angle, quat_mul, quat_rotate, quat_to_matrix
from .retarget import angular_velocity, finite_difference
from .rig import D6, FIXED, FREE, CharacterRig, forward_kinematics

FPS = 30.0
SPORTS = ("boxing", "fencing")
CHARACTER = {"boxing": "boxer", "fencing": "fencer"}
SKILLS = {
    "boxing": ("guard", "footwork", "jab", "cross", "hook", "slip", "duck"),
    "fencing": ("en_garde", "advance", "retreat", "lunge", "recovery", "parry"),
}

# The joints driven by keyframed angles; hips, knees and ankles come from the leg IK.
UPPER = ("lowerback", "upperback", "chest", "lowerneck", "upperneck",
         "lclavicle", "lshoulder", "lelbow", "rclavicle", "rshoulder", "relbow")
_ROOT = ("root_x", "root_y", "root_z", "yaw", "pitch", "roll")
_FOOT = ("x", "y", "yaw", "lift", "pitch", "roll")
CHANNELS = _ROOT + tuple(f"{s}foot_{c}" for s in "lr" for c in _FOOT) + tuple(
    f"{j}.{a}" for j in UPPER for a in "xyz")
_INDEX = {c: i for i, c in enumerate(CHANNELS)}
_POSITIONAL = {"root_x": 0, "root_y": 1, "lfoot_x": 0, "lfoot_y": 1, "rfoot_x": 0, "rfoot_y": 1}

KNEE_MIN_FLEX = np.radians(8.0)  # a stance knee never locks straight (IK singularity)


# ---------------------------------------------------------------- authoring


@dataclass(frozen=True)
class Skill:
    """A keyframe table. ``keys``: (time s from the skill start, channel values); time 0 is the
    state the previous skill ended in. ``travel``: how far the stance origin moves."""

    name: str
    keys: tuple[tuple[float, dict], ...]
    travel: tuple[float, float] = (0.0, 0.0)

    @property
    def duration(self) -> float:
        return self.keys[-1][0]


def _expand(values: dict) -> dict[str, float]:
    """Authoring shorthands -> channel values. ``root=(x, y, z)``, ``lfoot=(x, y, yaw)``,
    ``llift=h``, ``lpitch=deg``, ``<joint>=(x, y, z)`` degrees, or any channel name."""
    out: dict[str, float] = {}
    for k, v in values.items():
        if k == "root":
            out.update(zip(("root_x", "root_y", "root_z"), v))
        elif k in ("lfoot", "rfoot"):
            out.update(zip((f"{k}_x", f"{k}_y", f"{k}_yaw"), v))
        elif k in ("llift", "rlift", "lpitch", "rpitch", "lroll", "rroll"):
            out[f"{k[0]}foot_{k[1:]}"] = v
        elif k in UPPER:
            out.update(zip((f"{k}.x", f"{k}.y", f"{k}.z"), v))
        elif k in _INDEX:
            out[k] = v
        else:
            raise KeyError(f"unknown keyframe channel {k!r}")
    return {k: (None if v is None else float(v)) for k, v in out.items()}


def _vector(base: dict) -> np.ndarray:
    vals = _expand(base)
    missing = [c for c in CHANNELS if c not in vals]
    if missing:
        raise KeyError(f"base pose lacks channels {missing}")
    return np.array([vals[c] for c in CHANNELS])


HOLD = None  # a key value meaning "the channel's current value" (pins it until that time)


@dataclass
class Timeline:
    """Per-channel keys ``{channel: (times, values)}`` of a sequence of skills."""

    keys: dict[str, tuple[np.ndarray, np.ndarray]]
    duration: float
    segments: list = field(default_factory=list)  # [skill, start s, end s, variant]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """(len(t), channels) values, each channel by monotone cubic interpolation of its keys."""
        out = np.empty((len(t), len(CHANNELS)))
        for i, c in enumerate(CHANNELS):
            kt, kv = self.keys[c]
            out[:, i] = kv[0] if len(kt) == 1 else pchip(kt, kv[:, None], t)[:, 0]
        return out


def sequence(base: dict, skills: list[Skill]) -> Timeline:
    """The skills performed one after the other from the ``base`` stance at the origin.

    A key sets only the channels it names (``HOLD``: the current value); every channel is keyed
    at each skill boundary with its current value, so a skill never leaks into the next."""
    state = _vector(base)
    keys: dict[str, list] = {c: [(0.0, state[i])] for i, c in enumerate(CHANNELS)}
    t0, origin, segments = 0.0, np.zeros(2), []
    for skill in skills:
        for t, vals in skill.keys:
            if not 0.0 < t <= skill.duration:
                raise ValueError(f"skill {skill.name}: key time {t} outside (0, {skill.duration}]")
            for c, v in _expand(vals).items():
                i = _INDEX[c]
                if v is not None:
                    state[i] = v + (origin[_POSITIONAL[c]] if c in _POSITIONAL else 0.0)
                if keys[c][-1][0] >= t0 + t - 1e-9:
                    raise ValueError(f"skill {skill.name}: keys of {c} must have increasing times")
                keys[c].append((t0 + t, state[i]))
        variant = skill.name.partition(":")[2]
        segments.append([skill.name.partition(":")[0], round(t0, 6), round(t0 + skill.duration, 6), variant])
        t0 += skill.duration
        origin = origin + np.asarray(skill.travel, dtype=np.float64)
        for i, c in enumerate(CHANNELS):
            if keys[c][-1][0] < t0 - 1e-9:
                keys[c].append((t0, state[i]))
    arrays = {c: (np.array([k[0] for k in v]), np.array([k[1] for k in v])) for c, v in keys.items()}
    return Timeline(arrays, t0, segments)


def pchip(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Monotone piecewise-cubic Hermite interpolation (Fritsch-Carlson), per column.

    C1; flat between equal keys; never overshoots the keys (a local extremum has zero slope);
    zero slope at the first and last key; constant outside them."""
    h = np.diff(times)[:, None]
    delta = np.diff(values, axis=0) / h
    m = np.zeros_like(values)
    if len(times) > 2:
        d0, d1 = delta[:-1], delta[1:]
        h0, h1 = h[:-1], h[1:]
        w0, w1 = 2 * h1 + h0, h1 + 2 * h0
        same = (d0 * d1) > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            harm = (w0 + w1) / (w0 / d0 + w1 / d1)
        m[1:-1] = np.where(same, harm, 0.0)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    s = np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)[:, None]
    hk = (times[k + 1] - times[k])[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * values[k] + (s3 - 2 * s2 + s) * hk * m[k]
            + (-2 * s3 + 3 * s2) * values[k + 1] + (s3 - s2) * hk * m[k + 1])


# ---------------------------------------------------------------- the rig without Newton


def _shape_volume(shape) -> float:
    if shape.kind == "sphere":
        return 4.0 / 3.0 * np.pi * shape.radius ** 3
    if shape.kind == "capsule":
        return np.pi * shape.radius ** 2 * shape.height + 4.0 / 3.0 * np.pi * shape.radius ** 3
    return float(np.prod(shape.size))


@lru_cache(maxsize=4)
def builtin_rig(sport: str) -> CharacterRig:
    """The sport's shipped character as a :class:`CharacterRig`, from :mod:`warpduel.skeleton`
    (no USD, no Newton). Link order as Newton imports the file: depth first, children by name."""
    from .. import skeleton  # noqa: PLC0415

    spec = skeleton.CHARACTERS[CHARACTER[_check_sport(sport)]]()
    by_name = {link.name: link for link in spec.links}
    kids: dict[str | None, list[str]] = {}
    for link in spec.links:
        kids.setdefault(link.parent, []).append(link.name)
    order: list[str] = []

    def visit(name: str) -> None:
        order.append(name)
        for child in sorted(kids.get(name, [])):
            visit(child)

    for root in kids[None]:
        visit(root)
    n = len(order)
    parents = np.array([order.index(by_name[nm].parent) if by_name[nm].parent else -1 for nm in order])
    types, coord, dof = [], [], []
    c = d = 0
    for nm in order:
        link = by_name[nm]
        kind = FREE if link.parent is None else (FIXED if link.limits is None else D6)
        types.append(kind)
        coord.append(c)
        dof.append(d)
        c += {FREE: 7, D6: 3, FIXED: 0}[kind]
        d += {FREE: 6, D6: 3, FIXED: 0}[kind]
    parent_pos = np.zeros((n, 3))
    for j, nm in enumerate(order):
        if parents[j] >= 0:
            parent_pos[j] = np.subtract(by_name[nm].joint_pos, by_name[order[parents[j]]].joint_pos)
    com = np.zeros((n, 3))
    corners = {}
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    for j, nm in enumerate(order):
        shapes = by_name[nm].shapes
        vol = np.array([_shape_volume(s) for s in shapes])
        com[j] = (vol[:, None] * np.array([s.pos for s in shapes])).sum(0) / vol.sum()
        boxes = [np.asarray(s.pos) + signs * np.asarray(s.size) / 2 for s in shapes
                 if s.kind == "box" and s.role == "foot"]
        if boxes:
            corners[j] = np.vstack(boxes)
    lims = [by_name[nm].limits for nm in order if by_name[nm].limits is not None]
    rest = np.zeros(c)
    rest[2], rest[6] = by_name[order[0]].joint_pos[2], 1.0
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    axes = np.array([np.eye(3) if t == D6 else np.zeros((3, 3)) for t in types])
    return CharacterRig(
        path=f"builtin:{spec.name}", link_names=tuple(order), parents=parents, joint_types=tuple(types),
        parent_pos=parent_pos, parent_rot=identity.copy(), child_pos=np.zeros((n, 3)), child_rot=identity.copy(),
        axes=axes, coord_start=np.array(coord), dof_start=np.array(dof), body_com=com,
        body_mass=np.array([by_name[nm].mass for nm in order], dtype=np.float64),
        lower=np.array([[lim.x[0], lim.y[0], lim.z[0]] for lim in lims]),
        upper=np.array([[lim.x[1], lim.y[1], lim.z[1]] for lim in lims]),
        rest_q=rest, foot_corners=corners)


# ---------------------------------------------------------------- rotations


def _rz(a):
    return quat_from_axis_angle("Z", a)


def _ry(a):
    return quat_from_axis_angle("Y", a)


def _rx(a):
    return quat_from_axis_angle("X", a)


def _matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (x, y, z, w) (Shepperd's method, w >= 0)."""
    m = np.asarray(m, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(cand, -1)
    q = np.empty(m.shape[:-2] + (4,))
    r = np.sqrt(np.maximum(1.0 + 2.0 * cand.max(-1) - tr, 1e-300))  # 1 + 2*max - trace >= 1
    s = 0.5 / r
    w = np.stack([0.5 * r, (m[..., 2, 1] - m[..., 1, 2]) * s, (m[..., 0, 2] - m[..., 2, 0]) * s,
                  (m[..., 1, 0] - m[..., 0, 1]) * s], -1)
    x = np.stack([(m[..., 2, 1] - m[..., 1, 2]) * s, 0.5 * r, (m[..., 0, 1] + m[..., 1, 0]) * s,
                  (m[..., 0, 2] + m[..., 2, 0]) * s], -1)
    y = np.stack([(m[..., 0, 2] - m[..., 2, 0]) * s, (m[..., 0, 1] + m[..., 1, 0]) * s, 0.5 * r,
                  (m[..., 1, 2] + m[..., 2, 1]) * s], -1)
    z = np.stack([(m[..., 1, 0] - m[..., 0, 1]) * s, (m[..., 0, 2] + m[..., 2, 0]) * s,
                  (m[..., 1, 2] + m[..., 2, 1]) * s, 0.5 * r], -1)
    for i, cand_q in enumerate((w, x, y, z)):  # components in (w, x, y, z) order
        sel = best == i
        q[sel] = cand_q[sel][..., [1, 2, 3, 0]]
    q = np.where(q[..., 3:] < 0.0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _mat(q: np.ndarray) -> np.ndarray:
    return quat_to_matrix(q)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


# ---------------------------------------------------------------- solving a clip


@dataclass
class _Leg:
    hip: int
    knee: int
    ankle: int
    j_hip: int  # index among the 3-DoF joints
    j_knee: int
    j_ankle: int
    offset: np.ndarray  # hip joint in the root frame
    thigh: float
    shin: float
    box_lo: np.ndarray  # foot-box corners' minimum (x, y, z), ankle frame
    box_hi: np.ndarray  # maximum


def _legs(rig: CharacterRig) -> dict[str, _Leg]:
    jn = list(rig.joint_names)
    out = {}
    for s in "lr":
        hip, knee, ankle = (rig.link_index(f"{s}{n}") for n in ("hip", "knee", "ankle"))
        for a, b in ((hip, knee), (knee, ankle)):
            if rig.parents[b] != a or np.abs(rig.parent_pos[b][:2]).max() > 1e-6 or rig.parent_pos[b][2] >= 0:
                raise WarpduelError(f"{rig.path}: built-in clips need legs that hang straight down at rest")
        c = rig.foot_corners[ankle]
        out[s] = _Leg(hip, knee, ankle, jn.index(f"{s}hip"), jn.index(f"{s}knee"), jn.index(f"{s}ankle"),
                      rig.parent_pos[hip].copy(), float(-rig.parent_pos[knee][2]), float(-rig.parent_pos[ankle][2]),
                      c.min(axis=0), c.max(axis=0))
    return out


def _foot_pose(leg: _Leg, x, y, yaw, lift, pitch, roll) -> tuple[np.ndarray, np.ndarray]:
    """Ankle target (F, 3) and foot world rotation (F, 4) from the foot channels (angles in rad).

    (x, y) is the ankle's ground position of the flat foot. A pitched or rolled foot pivots on
    the box edge that stays down: heel up (pitch > 0) on the toe edge, toes up on the heel
    edge, roll > 0 (left edge up) on the right edge."""
    lo, hi = leg.box_lo, leg.box_hi
    q_yaw = _rz(yaw)
    q = quat_mul(quat_mul(q_yaw, _ry(pitch)), _rx(roll))
    pivot = np.stack([np.where(pitch >= 0, hi[0], lo[0]), np.where(roll >= 0, lo[1], hi[1]),
                      np.full_like(pitch, lo[2])], -1)
    flat_ankle = np.stack([x, y, lift - lo[2]], -1)
    ground_pivot = flat_ankle + quat_rotate(q_yaw, pivot)
    return ground_pivot - quat_rotate(q, pivot), q


def _leg_frames(leg: _Leg, hip_pos, root_q, ankle, foot_q, pole):
    """Hip, knee and ankle local rotations (quats) reaching ``ankle`` with the knee towards ``pole``."""
    l1, l2 = leg.thigh, leg.shin
    v = ankle - hip_pos
    d = np.linalg.norm(v, axis=-1)
    d_max = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(KNEE_MIN_FLEX))
    d = np.clip(d, abs(l1 - l2) + 1e-3, d_max)
    knee = np.arccos(np.clip((d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0))
    w = _unit(v)
    u = np.stack([-l2 * np.sin(knee), np.zeros_like(knee), -l1 - l2 * np.cos(knee)], -1) / d[:, None]
    ey = np.broadcast_to([0.0, 1.0, 0.0], u.shape)
    p = pole - np.sum(pole * w, -1, keepdims=True) * w
    yw = _unit(np.cross(p, w))
    a_loc = np.stack([u, ey, np.cross(u, ey)], -1)  # columns
    b_wld = np.stack([w, yw, np.cross(w, yw)], -1)
    hip_world = b_wld @ np.swapaxes(a_loc, -1, -2)
    q_hip_w = _matrix_to_quat(hip_world)
    q_hip = quat_mul(quat_conj(root_q), q_hip_w)
    q_knee_w = quat_mul(q_hip_w, _ry(knee))
    q_ankle = quat_mul(quat_conj(q_knee_w), foot_q)
    return q_hip, knee, q_ankle


def _principal_xyz(q: np.ndarray) -> np.ndarray:
    """XYZ angles (..., 3) of rotations (..., 4) with the Y angle in [-90, 90] degrees."""
    m = _mat(q)
    b = np.arcsin(np.clip(m[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-m[..., 1, 2], m[..., 2, 2])
    c = np.arctan2(-m[..., 0, 1], m[..., 0, 0])
    return np.stack([a, b, c], -1)


def _violation(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Limit violation (rad, summed over axes) of rotations (..., 4): the better XYZ solution."""
    first = _principal_xyz(q)
    a, b, c = first[..., 0], first[..., 1], first[..., 2]
    second = np.stack([a + np.pi, np.pi - b, c + np.pi], -1)
    second = (second + np.pi) % (2 * np.pi) - np.pi

    def viol(x):
        return (np.maximum(lower - x, 0.0) + np.maximum(x - upper, 0.0)).sum(-1)

    return np.minimum(viol(first), viol(second))


SWIVEL = np.radians(np.arange(-60.0, 60.1, 5.0))  # knee directions tried about the hip-ankle line
SWIVEL_COST = np.radians(25.0)  # a knee turned this far from over the toes costs like 0.1 rad of limit
SWIVEL_SMOOTH = 0.02  # cost per (rad/frame)^2 of swivel change: the knee turns smoothly


def _solve_leg(rig: CharacterRig, leg: _Leg, hip_pos, root_q, ankle, foot_q, pole, fps: float):
    """Leg IK choosing the knee direction (a swivel about the hip-ankle line, near ``pole``) that
    keeps the hip and ankle inside their limits: a smooth path over the frames (dynamic
    programming over a grid of swivel angles, then a short moving average)."""
    w = _unit(ankle - hip_pos)
    lo_h, hi_h = rig.lower[leg.j_hip], rig.upper[leg.j_hip]
    lo_a, hi_a = rig.lower[leg.j_ankle], rig.upper[leg.j_ankle]
    frames, n = len(w), len(SWIVEL)

    def tile(a):  # (F, k) -> (S * F, k), all swivels at once
        return np.broadcast_to(a, (n,) + a.shape).reshape(n * frames, a.shape[-1])

    phis = np.repeat(SWIVEL, frames)
    p = quat_rotate(quat_from_axis_angle(tile(w), phis), tile(pole))
    q_hip, _, q_ankle = _leg_frames(leg, tile(hip_pos), tile(root_q), tile(ankle), tile(foot_q), p)
    viol = _violation(q_hip, lo_h, hi_h) + _violation(q_ankle, lo_a, hi_a)
    cost = (10.0 * viol + (phis / SWIVEL_COST) ** 2).reshape(n, frames).T  # (F, S)
    step = SWIVEL_SMOOTH * ((SWIVEL[:, None] - SWIVEL[None, :]) * fps / 30.0) ** 2 / (np.radians(5.0) ** 2)
    total, back = cost[0].copy(), np.zeros((frames, len(SWIVEL)), dtype=np.int64)
    for f in range(1, frames):  # Viterbi: best path ending in each swivel
        cand = total[None, :] + step  # [to, from]
        back[f] = np.argmin(cand, axis=1)
        total = cand[np.arange(len(SWIVEL)), back[f]] + cost[f]
    path = np.empty(frames, dtype=np.int64)
    path[-1] = int(np.argmin(total))
    for f in range(frames - 1, 0, -1):
        path[f - 1] = back[f, path[f]]
    phi = SWIVEL[path]
    width = max(1, int(round(0.05 * fps)))
    phi = np.convolve(np.pad(phi, width, mode="edge"), np.ones(2 * width + 1) / (2 * width + 1), mode="valid")
    p = quat_rotate(quat_from_axis_angle(w, phi), pole)
    return _leg_frames(leg, hip_pos, root_q, ankle, foot_q, p)


def solve_clip(rig: CharacterRig, timeline: Timeline, layers=None, fps: float = FPS,
               clip_to_limits: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """joint_q (F, coords), joint_qd (F, dofs) and notes from a timeline (+ procedural layers:
    a function of the frame times returning (F, channels) offsets)."""
    if np.abs(rig.parent_pos[0]).max() > 1e-9 or np.abs(rig.parent_rot[0] - rig.child_rot[0]).max() > 1e-9 \
            or np.abs(rig.child_pos[0]).max() > 1e-9 or np.abs(rig.parent_rot[0][:3]).max() > 1e-9:
        raise WarpduelError(f"{rig.path}: built-in clips need a root joint at the world origin, unrotated")
    t = np.arange(int(np.floor(timeline.duration * fps + 1e-9)) + 1) / fps
    ch = timeline.sample(t)
    if layers is not None:
        ch = ch + layers(t)
    col = {c: ch[:, i] for i, c in enumerate(CHANNELS)}
    rad = np.radians
    frames = len(t)
    root_q = quat_mul(quat_mul(_rz(rad(col["yaw"])), _ry(rad(col["pitch"]))), _rx(rad(col["roll"])))
    root_p = np.stack([col["root_x"], col["root_y"], col["root_z"]], -1)
    legs = _legs(rig)
    feet = {s: _foot_pose(legs[s], col[f"{s}foot_x"], col[f"{s}foot_y"], rad(col[f"{s}foot_yaw"]),
                          col[f"{s}foot_lift"], rad(col[f"{s}foot_pitch"]), rad(col[f"{s}foot_roll"]))
            for s in "lr"}
    # Lower the root where a leg cannot reach its foot with the knee a little bent.
    lowered = np.zeros(frames)
    for s, leg in legs.items():
        hip = root_p + quat_rotate(root_q, leg.offset)
        ankle = feet[s][0]
        d_max = np.sqrt(leg.thigh ** 2 + leg.shin ** 2 + 2 * leg.thigh * leg.shin * np.cos(KNEE_MIN_FLEX)) - 1e-4
        horiz = np.linalg.norm((hip - ankle)[:, :2], axis=-1)
        top = ankle[:, 2] + np.sqrt(np.maximum(d_max ** 2 - horiz ** 2, 0.0))
        lowered = np.maximum(lowered, hip[:, 2] - top)
    root_p[:, 2] -= lowered

    angles = np.zeros((frames, len(rig.joint_names), 3))
    fwd = quat_rotate(root_q, [1.0, 0.0, 0.0])
    ik_joints, ik_quats = [], []
    for s, leg in legs.items():
        hip = root_p + quat_rotate(root_q, leg.offset)
        ankle, foot_q = feet[s]
        foot_fwd = quat_rotate(_rz(rad(col[f"{s}foot_yaw"])), [1.0, 0.0, 0.0])
        pole = _unit(0.65 * foot_fwd + 0.35 * fwd * np.array([1.0, 1.0, 0.0]))
        q_hip, knee, q_ankle = _solve_leg(rig, leg, hip, root_q, ankle, foot_q, pole, fps)
        ik_joints += [leg.j_hip, leg.j_ankle]
        ik_quats += [q_hip, q_ankle]
        angles[:, leg.j_knee, 1] = knee
    ik_quats = np.stack(ik_quats, axis=1)
    principal = _principal_xyz(ik_quats)
    if np.abs(principal[..., 1]).max() < np.radians(80.0):
        angles[:, ik_joints] = principal  # away from gimbal lock: one continuous branch, vectorised
    else:
        angles[:, ik_joints] = euler_xyz_continuous(ik_quats, rig.lower[ik_joints], rig.upper[ik_joints])
    jn = list(rig.joint_names)
    for name in UPPER:
        angles[:, jn.index(name)] = np.radians(np.stack([col[f"{name}.{a}"] for a in "xyz"], -1))
    excess = np.maximum(rig.lower - angles, 0.0) + np.maximum(angles - rig.upper, 0.0)
    if clip_to_limits:
        angles = np.clip(angles, rig.lower, rig.upper)

    q = np.zeros((frames, rig.coords))
    q[:, 0:3], q[:, 3:7] = root_p, root_q
    q[:, 7:] = angles.reshape(frames, -1)
    # Ground: the lowest foot-box point of every frame exactly at z = 0.
    pos, rot, _, _ = forward_kinematics(rig, q)
    lowest = _foot_heights(rig, pos, rot).min(axis=1)
    q[:, 2] -= lowest
    pos[..., 2] -= lowest[:, None]

    dt = 1.0 / fps
    com = pos[:, 0] + quat_rotate(rot[:, 0], rig.body_com[0])
    qd = np.concatenate([finite_difference(com, dt), angular_velocity(q[:, 3:7], dt),
                         finite_difference(angles, dt).reshape(frames, -1)], axis=1)
    excess_by_joint = excess.max(axis=0)
    notes = {
        "root_lowered_max_m": float(lowered.max(initial=0.0)),
        "ground_fix_max_m": float(np.abs(lowest).max(initial=0.0)),
        "limit_excess_deg": {n: np.degrees(e).round(2).tolist() for n, e in zip(jn, excess_by_joint) if e.max() > 1e-9},
    }
    return q, qd, notes


def _foot_heights(rig: CharacterRig, pos, rot) -> np.ndarray:
    out = []
    for link, corners in sorted(rig.foot_corners.items()):
        world = pos[:, link, None] + quat_rotate(rot[:, link, None], corners)
        out.append(world[..., 2].min(axis=1))
    return np.stack(out, axis=1)


def _check_sport(sport: str) -> str:
    if sport not in SPORTS:
        raise WarpduelError(f"unknown sport {sport!r} for built-in clips", hint="use boxing or fencing")
    return sport


# ================================================================ the authored motions
#
# Poses are dicts of channel values (see _expand); positions are relative to the stance origin.
# Angles in degrees. Arm angles were found by solving for glove / blade targets relative to the
# head and shoulders (then rounded); legs are always IK.

BODY = ("root", "yaw", "pitch", "roll") + UPPER


def _pose(base: dict, **changes) -> dict:
    """The body part (root + upper body, no feet) of ``base`` with ``changes``."""
    out = {k: base[k] for k in BODY}
    out.update(changes)
    return out


def _merge(*dicts: dict) -> dict:
    out: dict = {}
    for d in dicts:
        out.update(d)
    return out


def _add(foot: tuple, dx: float = 0.0, dy: float = 0.0, dyaw: float = 0.0) -> tuple:
    return (foot[0] + dx, foot[1] + dy, foot[2] + dyaw)


def _pivot(foot: tuple, dyaw: float, ball: float = 0.11) -> tuple:
    """The foot turned by ``dyaw`` degrees about the ball of the foot (``ball`` m ahead of the
    ankle), so the ball stays put and the heel swings: a boxer's pivot."""
    a0, a1 = np.radians(foot[2]), np.radians(foot[2] + dyaw)
    bx, by = foot[0] + ball * np.cos(a0), foot[1] + ball * np.sin(a0)
    return (bx - ball * np.cos(a1), by - ball * np.sin(a1), foot[2] + dyaw)


def _skill(name: str, keys: list[tuple[float, dict]], duration: float, travel=(0.0, 0.0)) -> Skill:
    """A skill; keys at equal times are merged, the last key time is the duration."""
    merged: dict[float, dict] = {}
    for t, vals in keys:
        merged.setdefault(round(t, 6), {}).update(vals)
    if duration not in merged:
        merged[round(duration, 6)] = {}
    return Skill(name, tuple(sorted(merged.items())), (float(travel[0]), float(travel[1])))


def _step(side: str, start: tuple, end: tuple, t0: float, t1: float, lift: float,
          pitch: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[tuple[float, dict]]:
    """One foot from ``start`` to ``end`` (x, y, yaw) between t0 and t1, lifted ``lift`` m at
    40 % of the way; ``pitch`` = foot pitch at lift-off, in the air, at landing (deg)."""
    f, li, pi = f"{side}foot", f"{side}lift", f"{side}pitch"
    tm = t0 + 0.45 * (t1 - t0)
    mid = tuple(a + 0.4 * (b - a) for a, b in zip(start, end))
    keys = [(tm, {f: mid, li: lift, pi: pitch[1]}), (t1, {f: end, li: 0.0, pi: pitch[2]})]
    if t0 > 0:
        keys.insert(0, (t0, {f: start, li: 0.0, pi: pitch[0]}))
    return keys


# ---------------------------------------------------------------- boxing (orthodox: left lead)

BOX_GUARD = dict(
    root=(0.0, 0.0, 0.87), yaw=-30.0, pitch=6.0, roll=0.0,
    lfoot=(0.21, 0.12, -10.0), llift=0.0, lpitch=0.0, lroll=0.0,
    rfoot=(-0.21, -0.14, -50.0), rlift=0.0, rpitch=0.0, rroll=0.0,
    lowerback=(0, 4, 4), upperback=(0, 4, 3), chest=(0, 3, 3), lowerneck=(0, -5, 10), upperneck=(0, -8, 10),
    lclavicle=(0, 0, 0), lshoulder=(0, -60, -4), lelbow=(0, -120, 0),
    rclavicle=(0, 0, 0), rshoulder=(37, -42, 62), relbow=(0, -114, 0),
)
_BG = BOX_GUARD
GUARD = _pose(_BG)
JAB = _pose(_BG, root=(0.05, 0.0, 0.86), lowerback=(0, 5, 2), upperback=(0, 5, -3), chest=(0, 3, -3),
            lowerneck=(0, -5, 18), upperneck=(0, -8, 18), lshoulder=(-38, -125, 21), lelbow=(0, -4, 0))
CROSS = _pose(_BG, root=(0.05, -0.01, 0.86), yaw=-8, lowerback=(0, 5, 10), upperback=(0, 4, 10), chest=(0, 3, 8),
              rclavicle=(0, 0, 20), lowerneck=(0, -5, -5), upperneck=(0, -8, -5),
              lshoulder=(-38, -64, -67), lelbow=(0, -88, 0), rshoulder=(29, -124, -4), relbow=(0, -3, 0))
HOOK_LOAD = _pose(_BG, root=(0.01, 0.02, 0.86), yaw=-22, lowerback=(0, 4, 7), upperback=(0, 4, 6),
                  lshoulder=(30, -55, -10), lelbow=(0, -112, 0))
HOOK = _pose(_BG, root=(0.03, 0.0, 0.85), yaw=-48, lowerback=(0, 5, -4), upperback=(0, 4, -6), chest=(0, 3, -5),
             lclavicle=(10, 0, -10), lowerneck=(0, -5, 22), upperneck=(0, -8, 22),
             lshoulder=(84, 13, 27), lelbow=(0, -114, 0), rshoulder=(38, -39, 86), relbow=(0, -102, 0))
SLIP = {
    "left": _pose(_BG, root=(0.03, 0.07, 0.83), lowerback=(-8, 8, 2), upperback=(-8, 6, 2), chest=(-5, 4, 3),
                  lowerneck=(8, -5, 10), upperneck=(6, -8, 10)),
    "right": _pose(_BG, root=(0.03, -0.07, 0.83), lowerback=(8, 8, 7), upperback=(8, 6, 6), chest=(5, 4, 5),
                   lowerneck=(-8, -5, 10), upperneck=(-6, -8, 10)),
}
DUCK = _pose(_BG, root=(0.02, 0.0, 0.72), pitch=14, lowerback=(0, 12, 4), upperback=(0, 10, 3), chest=(0, 6, 3),
             lowerneck=(0, -18, 10), upperneck=(0, -20, 10))


def _box_guard(seconds: float) -> Skill:
    return _skill("guard", [], seconds)


def _box_jab(double: bool = False) -> Skill:
    keys = [(0.16, JAB), (0.38, GUARD)]
    if double:
        half = _pose(_BG, lshoulder=(-20, -95, 8), lelbow=(0, -60, 0))
        keys = [(0.15, JAB), (0.30, half), (0.45, JAB), (0.68, GUARD)]
    return _skill("jab" + (":double" if double else ""), keys, keys[-1][0] + 0.1)


def _box_cross() -> Skill:
    rf = _BG["rfoot"]
    return _skill("cross", [(0.20, _merge(CROSS, {"rfoot": _pivot(rf, 18), "rpitch": 22})),
                            (0.50, _merge(GUARD, {"rfoot": rf, "rpitch": 0.0}))], 0.62)


def _box_hook() -> Skill:
    lf = _BG["lfoot"]
    return _skill("hook", [(0.14, HOOK_LOAD), (0.32, _merge(HOOK, {"lfoot": _pivot(lf, -20), "lpitch": 12})),
                           (0.64, _merge(GUARD, {"lfoot": lf, "lpitch": 0.0}))], 0.76)


def _box_slip(side: str) -> Skill:
    return _skill(f"slip:{side}", [(0.22, SLIP[side]), (0.40, SLIP[side]), (0.66, GUARD)], 0.74)


def _box_duck() -> Skill:
    return _skill("duck", [(0.30, DUCK), (0.46, DUCK), (0.80, GUARD)], 0.88)


def _box_footwork(kind: str) -> Skill:
    """A step in guard: the foot on the side of travel moves first, the other follows."""
    lf, rf = _BG["lfoot"], _BG["rfoot"]
    d = {"forward": (0.16, 0.0), "back": (-0.16, 0.0), "left": (0.0, 0.14), "right": (0.0, -0.14),
         "shuffle_forward": (0.09, 0.0), "shuffle_back": (-0.09, 0.0)}[kind]
    quick = kind.startswith("shuffle")
    first, second = ("l", "r") if (d[0] > 0 or d[1] > 0) else ("r", "l")
    feet = {"l": lf, "r": rf}
    t = (0.0, 0.18, 0.22, 0.40) if quick else (0.0, 0.24, 0.30, 0.54)
    lift = 0.03 if quick else 0.045
    keys = _step(first, feet[first], _add(feet[first], *d), t[0], t[1], lift)
    keys += _step(second, feet[second], _add(feet[second], *d), t[2], t[3], lift)
    root = _BG["root"]
    keys += [(0.5 * (t[1] + t[2]), {"root_x": root[0] + 0.55 * d[0], "root_y": root[1] + 0.55 * d[1]}),
             (t[3], {"root_x": root[0] + d[0], "root_y": root[1] + d[1]})]
    return _skill(f"footwork:{kind}", keys, t[3] + 0.06, travel=d)


_BOX_COMBOS = (
    (3, ("jab",)), (2, ("jab_double",)), (3, ("jab", "cross")), (2, ("jab", "cross", "hook")),
    (2, ("cross", "hook")), (2, ("slip_left", "cross")), (2, ("slip_right", "hook")), (2, ("duck", "hook")),
    (1, ("jab", "slip_right", "cross")), (1, ("hook", "cross")), (1, ("duck",)), (1, ("slip_left", "slip_right")),
    (1, ("jab", "jab", "cross")), (1, ("jab", "duck", "cross")),
)


def _box_make(name: str) -> Skill:
    if name == "jab_double":
        return _box_jab(double=True)
    if name.startswith("slip_"):
        return _box_slip(name[5:])
    return {"jab": _box_jab, "cross": _box_cross, "hook": _box_hook, "duck": _box_duck}[name]()


def _box_program(rng: np.random.Generator, seconds: float, deck: list) -> list[Skill]:
    """Guard, footwork and combinations in a seeded random order, staying near the start. The
    combinations are dealt from a shuffled ``deck`` shared by a sport's clips, so all come up."""
    skills, t, origin = [_box_guard(1.0)], 1.0, np.zeros(2)
    while t < seconds:
        # footwork, biased back towards the start
        for _ in range(int(rng.integers(0, 3))):
            options = ["forward", "back", "left", "right", "shuffle_forward", "shuffle_back"]
            w = np.ones(len(options))
            for i, o in enumerate(options):
                dx = (0.16 if o == "forward" else -0.16 if o == "back" else 0.09 if o == "shuffle_forward"
                      else -0.09 if o == "shuffle_back" else 0.0)
                dy = 0.14 if o == "left" else -0.14 if o == "right" else 0.0
                w[i] = np.exp(-4.0 * ((origin[0] + dx) ** 2 + (origin[1] + dy) ** 2))
            skill = _box_footwork(options[rng.choice(len(options), p=w / w.sum())])
            skills.append(skill)
            origin = origin + skill.travel
            t += skill.duration
        if not deck:
            cards = [c for w, c in _BOX_COMBOS for _ in range(w)]
            deck.extend(cards[i] for i in rng.permutation(len(cards)))
        combo = deck.pop()
        for name in combo:
            skills.append(_box_make(name))
            t += skills[-1].duration
        hold = float(np.round(rng.uniform(0.3, 1.0), 2))
        skills.append(_box_guard(hold))
        t += hold
    skills.append(_box_guard(0.8))
    return skills


def _box_layers(t: np.ndarray) -> np.ndarray:
    """A boxer's bounce (knees), weight sway, a lively lead hand."""
    out = np.zeros((len(t), len(CHANNELS)))
    ramp = np.clip(t / 0.8, 0.0, 1.0) * np.clip((t[-1] - t) / 0.8, 0.0, 1.0)
    out[:, _INDEX["root_z"]] = ramp * 0.012 * np.sin(2 * np.pi * 1.7 * t)
    out[:, _INDEX["root_y"]] = ramp * 0.015 * np.sin(2 * np.pi * 0.45 * t)
    out[:, _INDEX["yaw"]] = ramp * 3.0 * np.sin(2 * np.pi * 0.3 * t + 1.0)
    out[:, _INDEX["lshoulder.y"]] = ramp * 4.0 * np.sin(2 * np.pi * 0.9 * t + 0.5)
    out[:, _INDEX["upperneck.y"]] = ramp * 2.0 * np.sin(2 * np.pi * 0.6 * t)
    return out


# ---------------------------------------------------------------- fencing (right-handed: right lead)

EN_GARDE = dict(
    root=(-0.04, 0.0, 0.80), yaw=40.0, pitch=0.0, roll=0.0,
    rfoot=(0.26, -0.05, 0.0), rlift=0.0, rpitch=0.0, rroll=0.0,
    lfoot=(-0.24, 0.06, 60.0), llift=0.0, lpitch=0.0, lroll=0.0,
    lowerback=(0, 0, 5), upperback=(0, 0, 5), chest=(0, 0, 5), lowerneck=(0, 0, -25), upperneck=(0, 0, -28),
    lclavicle=(0, 0, 0), lshoulder=(102, 0, 82), lelbow=(0, -89, 0),
    rclavicle=(0, 0, 0), rshoulder=(-31, -3, -38), relbow=(0, -73, 0),
)
_EG = EN_GARDE
GARDE = _pose(_EG)
EXTEND = {"rclavicle": (0, 0, 6), "rshoulder": (-84, -18, -16), "relbow": (0, -36, 0)}
LUNGE_BODY = _pose(_EG, root=(0.40, 0.0, 0.66), yaw=40, pitch=3, lowerback=(0, 4, 5), upperback=(0, 2, 5),
                   chest=(0, 0, 5), rclavicle=(0, 0, 10), lowerneck=(0, 0, -25), upperneck=(0, 0, -25),
                   rshoulder=(-100, -28, -1), relbow=(0, -6, 0), lshoulder=(58, 21, 1), lelbow=(0, -5, 0))
LUNGE_REACH = 0.64  # how far the front foot lands ahead
PARRY = {
    "quarte": {"rshoulder": (-30, -13, -25), "relbow": (0, -81, 0)},  # blade to the inside (left)
    "sixte": {"rshoulder": (-33, 0, -57), "relbow": (0, -79, 0)},  # blade to the outside (right)
}


def _fence_garde(seconds: float) -> Skill:
    return _skill("en_garde", [], seconds)


def _fence_advance(d: float = 0.25) -> Skill:
    """Front foot first (toes up, heel lands first), then the back foot."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    keys = _step("r", rf, _add(rf, d), 0.0, 0.26, 0.04, pitch=(0.0, -15.0, -8.0))
    keys += [(0.32, {"rpitch": 0.0})]
    keys += _step("l", lf, _add(lf, d), 0.32, 0.56, 0.03)
    keys += [(0.28, {"root_x": root[0] + 0.5 * d}), (0.56, {"root_x": root[0] + d})]
    return _skill("advance", keys, 0.62, travel=(d, 0.0))


def _fence_retreat(d: float = 0.25) -> Skill:
    """Back foot first, then the front foot."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    keys = _step("l", lf, _add(lf, -d), 0.0, 0.24, 0.03)
    keys += _step("r", rf, _add(rf, -d), 0.28, 0.52, 0.035, pitch=(0.0, -10.0, 0.0))
    keys += [(0.26, {"root_x": root[0] - 0.5 * d}), (0.52, {"root_x": root[0] - d})]
    return _skill("retreat", keys, 0.6, travel=(-d, 0.0))


def _fence_lunge() -> Skill:
    """Arm extends first, the front foot kicks out toes-up and lands heel first, the back leg
    drives straight, the back arm swings down behind."""
    rf, root = _EG["rfoot"], _EG["root"]
    lunge_root = LUNGE_BODY["root"]
    reach = LUNGE_REACH
    keys = [
        (0.14, EXTEND),
        (0.20, {"rfoot": rf, "rpitch": -12.0, "rlift": 0.0, "root": (root[0] + 0.03, 0.0, root[2] - 0.01)}),
        (0.36, {"rfoot": _add(rf, 0.45 * reach), "rlift": 0.07, "rpitch": -20.0,
                "root": (root[0] + 0.45 * (lunge_root[0] - root[0]), 0.0, 0.73), "lroll": 15.0,
                "lshoulder": (80, 12, 40), "lelbow": (0, -50, 0)}),
        (0.50, {"rfoot": _add(rf, reach), "rlift": 0.0, "rpitch": -14.0}),
        (0.58, _merge(LUNGE_BODY, {"rpitch": 0.0, "lroll": 26.0})),
        (0.95, {"root": (lunge_root[0] + 0.01, 0.0, lunge_root[2] - 0.005)}),
    ]
    return _skill("lunge", keys, 0.95)


def _fence_recovery(forward: bool = False) -> Skill:
    """Back to en garde from a lunge: pushing off the front foot (backward), or bringing the
    back foot up (forward, the stance origin moves by the lunge's reach)."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    reach = LUNGE_REACH
    lunge_root = LUNGE_BODY["root"]
    if not forward:
        keys = [(0.12, {"rfoot": _add(rf, reach), "rlift": 0.0, "rpitch": -10.0, "lroll": HOLD}),
                (0.30, {"rfoot": _add(rf, 0.35 * reach), "rlift": 0.05, "rpitch": -12.0, "lroll": 14.0,
                        "root": (root[0] + 0.35 * (lunge_root[0] - root[0]), 0.0, 0.75)}),
                (0.46, _merge(GARDE, {"rfoot": rf, "rlift": 0.0, "rpitch": 0.0, "lroll": 0.0}))]
        return _skill("recovery:backward", keys, 0.56)
    new_lf = _add(lf, reach)
    keys = [(0.10, {"lroll": HOLD}), (0.30, {"lroll": 16.0}), (0.42, {"lroll": 0.0})]
    keys += _step("l", lf, new_lf, 0.10, 0.42, 0.04, pitch=(0.0, 12.0, 0.0))
    keys += [(0.26, {"root": (root[0] + 0.5 * (lunge_root[0] + reach - root[0]), 0.0, 0.73)}),
             (0.46, _merge(_pose(_EG, root=(root[0] + reach, 0.0, root[2]))))]
    return _skill("recovery:forward", keys, 0.56, travel=(reach, 0.0))


def _fence_parry(kind: str) -> Skill:
    keys = [(0.14, PARRY[kind]), (0.30, PARRY[kind]), (0.50, _pose(_EG))]
    return _skill(f"parry:{kind}", keys, 0.56)


def _fence_program(rng: np.random.Generator, seconds: float, deck: list) -> list[Skill]:
    """Footwork, attacks and parries in a seeded random order, staying near the start; actions
    dealt from a shuffled ``deck`` shared by a sport's clips."""
    skills, t, x = [_fence_garde(1.2)], 1.2, 0.0

    def add(skill):
        nonlocal t, x
        skills.append(skill)
        t += skill.duration
        x += skill.travel[0]

    while t < seconds:
        n = int(rng.integers(1, 4))
        go_back = x > 0.8 or (x > -0.8 and rng.random() < 0.5 - 0.3 * x)
        for _ in range(n):
            add(_fence_retreat() if go_back else _fence_advance())
        if not deck:
            cards = ["lunge", "lunge", "parry_riposte:quarte", "parry_riposte:sixte", "parry:quarte",
                     "parry:sixte", "advance_lunge"]
            deck.extend(cards[i] for i in rng.permutation(len(cards)))
        action, _, parry = deck.pop().partition(":")
        if action == "parry":
            add(_fence_parry(parry))
        elif action == "parry_riposte":
            add(_fence_parry(parry))
            add(_fence_lunge())
            add(_fence_recovery(forward=False))
        else:
            if action == "advance_lunge":
                add(_fence_advance())
            add(_fence_lunge())
            add(_fence_recovery(forward=bool(x < -0.5 and rng.random() < 0.7)))
        add(_fence_garde(float(np.round(rng.uniform(0.5, 1.3), 2))))
    add(_fence_garde(0.8))
    return skills


def _fence_layers(t: np.ndarray) -> np.ndarray:
    """A fencer's small bounce and the blade's point moving (wrist fixed: through the arm)."""
    out = np.zeros((len(t), len(CHANNELS)))
    ramp = np.clip(t / 0.8, 0.0, 1.0) * np.clip((t[-1] - t) / 0.8, 0.0, 1.0)
    out[:, _INDEX["root_z"]] = ramp * 0.008 * np.sin(2 * np.pi * 1.1 * t)
    out[:, _INDEX["rshoulder.z"]] = ramp * 3.0 * np.sin(2 * np.pi * 0.7 * t)
    out[:, _INDEX["relbow.y"]] = ramp * 3.0 * np.sin(2 * np.pi * 0.5 * t + 1.0)
    out[:, _INDEX["upperneck.y"]] = ramp * 1.5 * np.sin(2 * np.pi * 0.4 * t)
    return out


# ---------------------------------------------------------------- the clips

_PROGRAMS = {
    # sport: (stance, program, layers, seed, [(clip name, seconds)])
    "boxing": (BOX_GUARD, _box_program, _box_layers, 11,
               [("boxing_rounds_a", 17.0), ("boxing_rounds_b", 17.0), ("boxing_rounds_c", 17.0),
                ("boxing_rounds_d", 17.0)]),
    "fencing": (EN_GARDE, _fence_program, _fence_layers, 21,
                [("fencing_bout_a", 17.0), ("fencing_bout_b", 17.0), ("fencing_bout_c", 17.0),
                 ("fencing_bout_d", 17.0)]),
}


def builtin_programs(sport: str) -> list[tuple[str, list[Skill]]]:
    """The skill sequences of a sport's built-in clips: (clip name, skills)."""
    _, program, _, seed, clips = _PROGRAMS[_check_sport(sport)]
    rng, deck = np.random.default_rng(seed), []
    return [(name, program(rng, seconds, deck)) for name, seconds in clips]


def build_clip(sport: str, name: str, skills: list[Skill], rig: CharacterRig | None = None,
               layers=None, fps: float = FPS) -> Clip:
    """One clip of ``skills`` performed from the sport's stance (see the module doc)."""
    stance = _PROGRAMS[_check_sport(sport)][0]
    rig = rig or builtin_rig(sport)
    timeline = sequence(stance, skills)
    q, qd, notes = solve_clip(rig, timeline, layers, fps)
    info = {"sport": sport, "builtin": True, "skills": timeline.segments, "solve": notes}
    return Clip(name=name, fps=fps, joint_q=q, joint_qd=qd, joint_names=rig.joint_names,
                source=f"builtin:{sport}", mirrored=False, info=info)


def builtin_clips(sport: str, rig: CharacterRig | None = None) -> list[Clip]:
    """The built-in clips of ``sport`` ("boxing" or "fencing"), deterministic.

    ``rig``: the character to solve the legs for (default: the sport's shipped character,
    built from warpduel.skeleton); its joints must follow the shipped layout."""
    layers = _PROGRAMS[_check_sport(sport)][2]
    return [build_clip(sport, name, skills, rig, layers) for name, skills in builtin_programs(sport)]


def skill_seconds(clips: list[Clip]) -> dict[str, float]:
    """Total seconds per skill name over clips' ``info["skills"]`` segments."""
    out: dict[str, float] = {}
    for c in clips:
        for name, start, end, *_ in c.info.get("skills", ()):
            out[name] = out.get(name, 0.0) + (end - start)
    return out

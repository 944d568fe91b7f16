"""The keyframe language of the built-in clips: channels, skills, sequencing, interpolation.

A **skill** (guard, jab, lunge, ...) is a small keyframe table (:class:`Skill`): times and
channel values. Channels: the root (pelvis) position and yaw/pitch/roll (degrees); per foot a
ground position and heading (``lfoot = (x, y, yaw)``), a ``lift`` height, a ``pitch`` (+ heel
up, pivoting on the toe edge; - toes up, on the heel edge) and a ``roll`` (onto a side edge);
the upper-body joint angles, named, in degrees (``lshoulder = (x, y, z)``, the joint's Rx·Ry·Rz
angles). A key sets only the channels it names (``HOLD`` pins one at its current value);
positions are relative to the *stance origin* at the skill's start and footwork skills move
the origin (``travel``).

:func:`sequence` performs skills one after the other: times and origins accumulate and every
channel is keyed at each skill boundary. Each channel is interpolated by a monotone cubic
(:func:`pchip`: continuous velocity, no overshoot, so a planted foot stays exactly put and a
lift never dips below the floor). Legs are not channels: clip_solver.py solves them by IK.

A sport's motion is a data module (poses_boxing.py, ...) exposing a :class:`SportMotion`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

# The joints driven by keyframed angles; hips, knees and ankles come from the leg IK.
UPPER = ("lowerback", "upperback", "chest", "lowerneck", "upperneck",
         "lclavicle", "lshoulder", "lelbow", "rclavicle", "rshoulder", "relbow")
_ROOT = ("root_x", "root_y", "root_z", "yaw", "pitch", "roll")
_FOOT = ("x", "y", "yaw", "lift", "pitch", "roll")
CHANNELS = _ROOT + tuple(f"{s}foot_{c}" for s in "lr" for c in _FOOT) + tuple(
    f"{j}.{a}" for j in UPPER for a in "xyz")
INDEX = {c: i for i, c in enumerate(CHANNELS)}
# Channels keyed relative to the stance origin: which origin component each adds.
_POSITIONAL = {"root_x": 0, "root_y": 1, "lfoot_x": 0, "lfoot_y": 1, "rfoot_x": 0, "rfoot_y": 1}
BODY = ("root", "yaw", "pitch", "roll") + UPPER  # the shorthands of a pose without the feet

HOLD = None  # a key value meaning "the channel's current value" (pins it until that time)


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


@dataclass(frozen=True)
class SportMotion:
    """What a sport's data module gives the clip builder (builtin.py)."""

    sport: str
    character: str  # a key of warpduel.skeleton.CHARACTERS
    skills: tuple[str, ...]  # skill names every set of its clips contains
    stance: dict  # the pose every clip starts from (all channels)
    program: Callable  # (rng, seconds, deck) -> list[Skill]; the deck is shared by the clips
    layers: Callable  # frame times (F,) -> (F, channels) offsets added after interpolation
    seed: int
    clips: tuple[tuple[str, float], ...]  # (clip name, seconds to program)
    # the skill a bout starts in (the guard, en garde): its segments are the start-pose table
    # (warpduel/motion/start_poses.py); "" = any frame of the clips
    start_skill: str = ""


def expand(values: dict) -> dict[str, float]:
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
        elif k in INDEX:
            out[k] = v
        else:
            raise KeyError(f"unknown keyframe channel {k!r}")
    return {k: (None if v is None else float(v)) for k, v in out.items()}


def _vector(base: dict) -> np.ndarray:
    vals = expand(base)
    missing = [c for c in CHANNELS if c not in vals]
    if missing:
        raise KeyError(f"base pose lacks channels {missing}")
    return np.array([vals[c] for c in CHANNELS])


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
            for c, v in expand(vals).items():
                i = INDEX[c]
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


# ---------------------------------------------------------------- authoring helpers
#
# Poses are dicts of channel shorthands (see expand); positions are relative to the stance
# origin, angles in degrees.


def body_pose(base: dict, **changes) -> dict:
    """The body part (root + upper body, no feet) of ``base`` with ``changes``: a key of it
    leaves the feet where they are."""
    out = {k: base[k] for k in BODY}
    out.update(changes)
    return out


def merge(*dicts: dict) -> dict:
    out: dict = {}
    for d in dicts:
        out.update(d)
    return out


def moved(foot: tuple, dx: float = 0.0, dy: float = 0.0, dyaw: float = 0.0) -> tuple:
    """A foot (x, y, yaw) moved."""
    return (foot[0] + dx, foot[1] + dy, foot[2] + dyaw)


def pivot(foot: tuple, dyaw: float, ball: float = 0.11) -> tuple:
    """The foot turned by ``dyaw`` degrees about the ball of the foot (``ball`` m ahead of the
    ankle), so the ball stays put and the heel swings: a boxer's pivot."""
    a0, a1 = np.radians(foot[2]), np.radians(foot[2] + dyaw)
    bx, by = foot[0] + ball * np.cos(a0), foot[1] + ball * np.sin(a0)
    return (bx - ball * np.cos(a1), by - ball * np.sin(a1), foot[2] + dyaw)


def make_skill(name: str, keys: list[tuple[float, dict]], duration: float, travel=(0.0, 0.0)) -> Skill:
    """A skill; keys at equal times are merged (helpers return keys independently), and a key
    at ``duration`` is added if missing, since a skill's last key time is its duration."""
    merged: dict[float, dict] = {}
    for t, vals in keys:
        merged.setdefault(round(t, 6), {}).update(vals)
    if duration not in merged:
        merged[round(duration, 6)] = {}
    return Skill(name, tuple(sorted(merged.items())), (float(travel[0]), float(travel[1])))


def step(side: str, start: tuple, end: tuple, t0: float, t1: float, lift: float,
         pitch: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[tuple[float, dict]]:
    """One foot from ``start`` to ``end`` (x, y, yaw) between t0 and t1, lifted ``lift`` m at
    40 % of the way; ``pitch`` = foot pitch at lift-off, in the air, at landing (deg)."""
    f, li, pi = f"{side}foot", f"{side}lift", f"{side}pitch"
    tm = t0 + 0.45 * (t1 - t0)
    mid = tuple(a + 0.4 * (b - a) for a, b in zip(start, end))
    keys = [(tm, {f: mid, li: lift, pi: pitch[1]}), (t1, {f: end, li: 0.0, pi: pitch[2]})]
    if t0 > 0:  # at t0 == 0 the foot already is at start: the previous skill ended there
        keys.insert(0, (t0, {f: start, li: 0.0, pi: pitch[0]}))
    return keys


def fade(t: np.ndarray, seconds: float = 0.8) -> np.ndarray:
    """0 at the clip's ends, 1 inside: procedural layers must not move the first and last
    frames, where a clip starts from and returns to its stance."""
    return np.clip(t / seconds, 0.0, 1.0) * np.clip((t[-1] - t) / seconds, 0.0, 1.0)


def offsets(t: np.ndarray, by_channel: dict[str, np.ndarray]) -> np.ndarray:
    """(len(t), channels) layer offsets, zero but for the named channels."""
    out = np.zeros((len(t), len(CHANNELS)))
    for c, v in by_channel.items():
        out[:, INDEX[c]] = v
    return out

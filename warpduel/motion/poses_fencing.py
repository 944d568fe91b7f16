"""Fencing's built-in motion (right-handed: right foot and blade hand lead): poses, skills, the
clip program, layers.

A data module of the keyframe language (keyframes.py); builtin.py lists it in its sports table.
Poses are channel shorthands (keyframes.expand), positions relative to the stance origin, angles
in degrees. The arm angles were found by solving for blade targets relative to the head and
shoulders, then rounded; legs are always IK.
"""

from __future__ import annotations

import numpy as np

from .keyframes import HOLD, Skill, SportMotion, body_pose, fade, make_skill, merge, moved, offsets, step

EN_GARDE = dict(
    root=(-0.04, 0.0, 0.80), yaw=40.0, pitch=0.0, roll=0.0,
    rfoot=(0.26, -0.05, 0.0), rlift=0.0, rpitch=0.0, rroll=0.0,
    lfoot=(-0.24, 0.06, 60.0), llift=0.0, lpitch=0.0, lroll=0.0,
    lowerback=(0, 0, 5), upperback=(0, 0, 5), chest=(0, 0, 5), lowerneck=(0, 0, -25), upperneck=(0, 0, -28),
    lclavicle=(0, 0, 0), lshoulder=(102, 0, 82), lelbow=(0, -89, 0),
    rclavicle=(0, 0, 0), rshoulder=(-31, -3, -38), relbow=(0, -73, 0),
)
_EG = EN_GARDE
GARDE = body_pose(_EG)
EXTEND = {"rclavicle": (0, 0, 6), "rshoulder": (-84, -18, -16), "relbow": (0, -36, 0)}
LUNGE_BODY = body_pose(_EG, root=(0.40, 0.0, 0.66), yaw=40, pitch=3, lowerback=(0, 4, 5), upperback=(0, 2, 5),
                       chest=(0, 0, 5), rclavicle=(0, 0, 10), lowerneck=(0, 0, -25), upperneck=(0, 0, -25),
                       rshoulder=(-100, -28, -1), relbow=(0, -6, 0), lshoulder=(58, 21, 1), lelbow=(0, -5, 0))
LUNGE_REACH = 0.64  # how far the front foot lands ahead
PARRY = {
    "quarte": {"rshoulder": (-30, -13, -25), "relbow": (0, -81, 0)},  # blade to the inside (left)
    "sixte": {"rshoulder": (-33, 0, -57), "relbow": (0, -79, 0)},  # blade to the outside (right)
}


def _garde(seconds: float) -> Skill:
    return make_skill("en_garde", [], seconds)


def _advance(d: float = 0.25) -> Skill:
    """Front foot first (toes up, heel lands first), then the back foot."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    keys = step("r", rf, moved(rf, d), 0.0, 0.26, 0.04, pitch=(0.0, -15.0, -8.0))
    keys += [(0.32, {"rpitch": 0.0})]
    keys += step("l", lf, moved(lf, d), 0.32, 0.56, 0.03)
    keys += [(0.28, {"root_x": root[0] + 0.5 * d}), (0.56, {"root_x": root[0] + d})]
    return make_skill("advance", keys, 0.62, travel=(d, 0.0))


def _retreat(d: float = 0.25) -> Skill:
    """Back foot first, then the front foot."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    keys = step("l", lf, moved(lf, -d), 0.0, 0.24, 0.03)
    keys += step("r", rf, moved(rf, -d), 0.28, 0.52, 0.035, pitch=(0.0, -10.0, 0.0))
    keys += [(0.26, {"root_x": root[0] - 0.5 * d}), (0.52, {"root_x": root[0] - d})]
    return make_skill("retreat", keys, 0.6, travel=(-d, 0.0))


def _lunge() -> Skill:
    """Arm extends first, the front foot kicks out toes-up and lands heel first, the back leg
    drives straight, the back arm swings down behind."""
    rf, root = _EG["rfoot"], _EG["root"]
    lunge_root = LUNGE_BODY["root"]
    reach = LUNGE_REACH
    keys = [
        (0.14, EXTEND),
        (0.20, {"rfoot": rf, "rpitch": -12.0, "rlift": 0.0, "root": (root[0] + 0.03, 0.0, root[2] - 0.01)}),
        (0.36, {"rfoot": moved(rf, 0.45 * reach), "rlift": 0.07, "rpitch": -20.0,
                "root": (root[0] + 0.45 * (lunge_root[0] - root[0]), 0.0, 0.73), "lroll": 15.0,
                "lshoulder": (80, 12, 40), "lelbow": (0, -50, 0)}),
        (0.50, {"rfoot": moved(rf, reach), "rlift": 0.0, "rpitch": -14.0}),
        (0.58, merge(LUNGE_BODY, {"rpitch": 0.0, "lroll": 26.0})),
        (0.95, {"root": (lunge_root[0] + 0.01, 0.0, lunge_root[2] - 0.005)}),
    ]
    return make_skill("lunge", keys, 0.95)


def _recovery(forward: bool = False) -> Skill:
    """Back to en garde from a lunge: pushing off the front foot (backward), or bringing the
    back foot up (forward, the stance origin moves by the lunge's reach)."""
    rf, lf, root = _EG["rfoot"], _EG["lfoot"], _EG["root"]
    reach = LUNGE_REACH
    lunge_root = LUNGE_BODY["root"]
    if not forward:
        keys = [(0.12, {"rfoot": moved(rf, reach), "rlift": 0.0, "rpitch": -10.0, "lroll": HOLD}),
                (0.30, {"rfoot": moved(rf, 0.35 * reach), "rlift": 0.05, "rpitch": -12.0, "lroll": 14.0,
                        "root": (root[0] + 0.35 * (lunge_root[0] - root[0]), 0.0, 0.75)}),
                (0.46, merge(GARDE, {"rfoot": rf, "rlift": 0.0, "rpitch": 0.0, "lroll": 0.0}))]
        return make_skill("recovery:backward", keys, 0.56)
    new_lf = moved(lf, reach)
    keys = [(0.10, {"lroll": HOLD}), (0.30, {"lroll": 16.0}), (0.42, {"lroll": 0.0})]
    keys += step("l", lf, new_lf, 0.10, 0.42, 0.04, pitch=(0.0, 12.0, 0.0))
    keys += [(0.26, {"root": (root[0] + 0.5 * (lunge_root[0] + reach - root[0]), 0.0, 0.73)}),
             (0.46, merge(body_pose(_EG, root=(root[0] + reach, 0.0, root[2]))))]
    return make_skill("recovery:forward", keys, 0.56, travel=(reach, 0.0))


def _parry(kind: str) -> Skill:
    keys = [(0.14, PARRY[kind]), (0.30, PARRY[kind]), (0.50, body_pose(_EG))]
    return make_skill(f"parry:{kind}", keys, 0.56)


def _program(rng: np.random.Generator, seconds: float, deck: list) -> list[Skill]:
    """Footwork, attacks and parries in a seeded random order, staying near the start; actions
    dealt from a shuffled ``deck`` shared by a sport's clips."""
    skills, t, x = [_garde(1.2)], 1.2, 0.0

    def add(skill):
        nonlocal t, x
        skills.append(skill)
        t += skill.duration
        x += skill.travel[0]

    while t < seconds:
        n = int(rng.integers(1, 4))
        go_back = x > 0.8 or (x > -0.8 and rng.random() < 0.5 - 0.3 * x)
        for _ in range(n):
            add(_retreat() if go_back else _advance())
        if not deck:
            cards = ["lunge", "lunge", "parry_riposte:quarte", "parry_riposte:sixte", "parry:quarte",
                     "parry:sixte", "advance_lunge"]
            deck.extend(cards[i] for i in rng.permutation(len(cards)))
        action, _, parry = deck.pop().partition(":")
        if action == "parry":
            add(_parry(parry))
        elif action == "parry_riposte":
            add(_parry(parry))
            add(_lunge())
            add(_recovery(forward=False))
        else:
            if action == "advance_lunge":
                add(_advance())
            add(_lunge())
            add(_recovery(forward=bool(x < -0.5 and rng.random() < 0.7)))
        add(_garde(float(np.round(rng.uniform(0.5, 1.3), 2))))
    add(_garde(0.8))
    return skills


def _layers(t: np.ndarray) -> np.ndarray:
    """A fencer's small bounce and the blade's point moving (wrist fixed: through the arm)."""
    ramp = fade(t)
    return offsets(t, {
        "root_z": ramp * 0.008 * np.sin(2 * np.pi * 1.1 * t),
        "rshoulder.z": ramp * 3.0 * np.sin(2 * np.pi * 0.7 * t),
        "relbow.y": ramp * 3.0 * np.sin(2 * np.pi * 0.5 * t + 1.0),
        "upperneck.y": ramp * 1.5 * np.sin(2 * np.pi * 0.4 * t),
    })


MOTION = SportMotion(
    sport="fencing", character="fencer",
    skills=("en_garde", "advance", "retreat", "lunge", "recovery", "parry"),
    stance=EN_GARDE, program=_program, layers=_layers, seed=21,
    clips=(("fencing_bout_a", 17.0), ("fencing_bout_b", 17.0), ("fencing_bout_c", 17.0),
           ("fencing_bout_d", 17.0)),
    start_skill="en_garde",
)

"""Boxing's built-in motion (orthodox: left lead): poses, skills, the clip program, layers.

A data module of the keyframe language (keyframes.py); builtin.py lists it in its sports table.
Poses are channel shorthands (keyframes.expand), positions relative to the stance origin, angles
in degrees. The arm angles were found by solving for glove targets relative to the head and
shoulders, then rounded; legs are always IK.
"""

from __future__ import annotations

import numpy as np

from .keyframes import Skill, SportMotion, body_pose, fade, make_skill, merge, moved, offsets, pivot, step

BOX_GUARD = dict(
    root=(0.0, 0.0, 0.87), yaw=-30.0, pitch=6.0, roll=0.0,
    lfoot=(0.21, 0.12, -10.0), llift=0.0, lpitch=0.0, lroll=0.0,
    rfoot=(-0.21, -0.14, -50.0), rlift=0.0, rpitch=0.0, rroll=0.0,
    lowerback=(0, 4, 4), upperback=(0, 4, 3), chest=(0, 3, 3), lowerneck=(0, -5, 10), upperneck=(0, -8, 10),
    lclavicle=(0, 0, 0), lshoulder=(0, -60, -4), lelbow=(0, -120, 0),
    rclavicle=(0, 0, 0), rshoulder=(37, -42, 62), relbow=(0, -114, 0),
)
_BG = BOX_GUARD
GUARD = body_pose(_BG)
JAB = body_pose(_BG, root=(0.05, 0.0, 0.86), lowerback=(0, 5, 2), upperback=(0, 5, -3), chest=(0, 3, -3),
                lowerneck=(0, -5, 18), upperneck=(0, -8, 18), lshoulder=(-38, -125, 21), lelbow=(0, -4, 0))
CROSS = body_pose(_BG, root=(0.05, -0.01, 0.86), yaw=-8, lowerback=(0, 5, 10), upperback=(0, 4, 10), chest=(0, 3, 8),
                  rclavicle=(0, 0, 20), lowerneck=(0, -5, -5), upperneck=(0, -8, -5),
                  lshoulder=(-38, -64, -67), lelbow=(0, -88, 0), rshoulder=(29, -124, -4), relbow=(0, -3, 0))
HOOK_LOAD = body_pose(_BG, root=(0.01, 0.02, 0.86), yaw=-22, lowerback=(0, 4, 7), upperback=(0, 4, 6),
                      lshoulder=(30, -55, -10), lelbow=(0, -112, 0))
HOOK = body_pose(_BG, root=(0.03, 0.0, 0.85), yaw=-48, lowerback=(0, 5, -4), upperback=(0, 4, -6), chest=(0, 3, -5),
                 lclavicle=(10, 0, -10), lowerneck=(0, -5, 22), upperneck=(0, -8, 22),
                 lshoulder=(84, 13, 27), lelbow=(0, -114, 0), rshoulder=(38, -39, 86), relbow=(0, -102, 0))
SLIP = {
    "left": body_pose(_BG, root=(0.03, 0.07, 0.83), lowerback=(-8, 8, 2), upperback=(-8, 6, 2), chest=(-5, 4, 3),
                      lowerneck=(8, -5, 10), upperneck=(6, -8, 10)),
    "right": body_pose(_BG, root=(0.03, -0.07, 0.83), lowerback=(8, 8, 7), upperback=(8, 6, 6), chest=(5, 4, 5),
                       lowerneck=(-8, -5, 10), upperneck=(-6, -8, 10)),
}
DUCK = body_pose(_BG, root=(0.02, 0.0, 0.72), pitch=14, lowerback=(0, 12, 4), upperback=(0, 10, 3), chest=(0, 6, 3),
                 lowerneck=(0, -18, 10), upperneck=(0, -20, 10))


def _guard(seconds: float) -> Skill:
    return make_skill("guard", [], seconds)


def _jab(double: bool = False) -> Skill:
    keys = [(0.16, JAB), (0.38, GUARD)]
    if double:
        half = body_pose(_BG, lshoulder=(-20, -95, 8), lelbow=(0, -60, 0))
        keys = [(0.15, JAB), (0.30, half), (0.45, JAB), (0.68, GUARD)]
    return make_skill("jab" + (":double" if double else ""), keys, keys[-1][0] + 0.1)


def _cross() -> Skill:
    rf = _BG["rfoot"]
    return make_skill("cross", [(0.20, merge(CROSS, {"rfoot": pivot(rf, 18), "rpitch": 22})),
                                (0.50, merge(GUARD, {"rfoot": rf, "rpitch": 0.0}))], 0.62)


def _hook() -> Skill:
    lf = _BG["lfoot"]
    return make_skill("hook", [(0.14, HOOK_LOAD), (0.32, merge(HOOK, {"lfoot": pivot(lf, -20), "lpitch": 12})),
                               (0.64, merge(GUARD, {"lfoot": lf, "lpitch": 0.0}))], 0.76)


def _slip(side: str) -> Skill:
    return make_skill(f"slip:{side}", [(0.22, SLIP[side]), (0.40, SLIP[side]), (0.66, GUARD)], 0.74)


def _duck() -> Skill:
    return make_skill("duck", [(0.30, DUCK), (0.46, DUCK), (0.80, GUARD)], 0.88)


def _footwork(kind: str) -> Skill:
    """A step in guard: the foot on the side of travel moves first, the other follows."""
    lf, rf = _BG["lfoot"], _BG["rfoot"]
    d = {"forward": (0.16, 0.0), "back": (-0.16, 0.0), "left": (0.0, 0.14), "right": (0.0, -0.14),
         "shuffle_forward": (0.09, 0.0), "shuffle_back": (-0.09, 0.0)}[kind]
    quick = kind.startswith("shuffle")
    first, second = ("l", "r") if (d[0] > 0 or d[1] > 0) else ("r", "l")
    feet = {"l": lf, "r": rf}
    t = (0.0, 0.18, 0.22, 0.40) if quick else (0.0, 0.24, 0.30, 0.54)
    lift = 0.03 if quick else 0.045
    keys = step(first, feet[first], moved(feet[first], *d), t[0], t[1], lift)
    keys += step(second, feet[second], moved(feet[second], *d), t[2], t[3], lift)
    root = _BG["root"]
    keys += [(0.5 * (t[1] + t[2]), {"root_x": root[0] + 0.55 * d[0], "root_y": root[1] + 0.55 * d[1]}),
             (t[3], {"root_x": root[0] + d[0], "root_y": root[1] + d[1]})]
    return make_skill(f"footwork:{kind}", keys, t[3] + 0.06, travel=d)


_COMBOS = (
    (3, ("jab",)), (2, ("jab_double",)), (3, ("jab", "cross")), (2, ("jab", "cross", "hook")),
    (2, ("cross", "hook")), (2, ("slip_left", "cross")), (2, ("slip_right", "hook")), (2, ("duck", "hook")),
    (1, ("jab", "slip_right", "cross")), (1, ("hook", "cross")), (1, ("duck",)), (1, ("slip_left", "slip_right")),
    (1, ("jab", "jab", "cross")), (1, ("jab", "duck", "cross")),
)


def _make(name: str) -> Skill:
    if name == "jab_double":
        return _jab(double=True)
    if name.startswith("slip_"):
        return _slip(name[5:])
    return {"jab": _jab, "cross": _cross, "hook": _hook, "duck": _duck}[name]()


def _program(rng: np.random.Generator, seconds: float, deck: list) -> list[Skill]:
    """Guard, footwork and combinations in a seeded random order, staying near the start. The
    combinations are dealt from a shuffled ``deck`` shared by a sport's clips, so all come up."""
    skills, t, origin = [_guard(1.0)], 1.0, np.zeros(2)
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
            skill = _footwork(options[rng.choice(len(options), p=w / w.sum())])
            skills.append(skill)
            origin = origin + skill.travel
            t += skill.duration
        if not deck:
            cards = [c for w, c in _COMBOS for _ in range(w)]
            deck.extend(cards[i] for i in rng.permutation(len(cards)))
        combo = deck.pop()
        for name in combo:
            skills.append(_make(name))
            t += skills[-1].duration
        hold = float(np.round(rng.uniform(0.3, 1.0), 2))
        skills.append(_guard(hold))
        t += hold
    skills.append(_guard(0.8))
    return skills


def _layers(t: np.ndarray) -> np.ndarray:
    """A boxer's bounce (knees), weight sway, a lively lead hand."""
    ramp = fade(t)
    return offsets(t, {
        "root_z": ramp * 0.012 * np.sin(2 * np.pi * 1.7 * t),
        "root_y": ramp * 0.015 * np.sin(2 * np.pi * 0.45 * t),
        "yaw": ramp * 3.0 * np.sin(2 * np.pi * 0.3 * t + 1.0),
        "lshoulder.y": ramp * 4.0 * np.sin(2 * np.pi * 0.9 * t + 0.5),
        "upperneck.y": ramp * 2.0 * np.sin(2 * np.pi * 0.6 * t),
    })


MOTION = SportMotion(
    sport="boxing", character="boxer",
    skills=("guard", "footwork", "jab", "cross", "hook", "slip", "duck"),
    stance=BOX_GUARD, program=_program, layers=_layers, seed=11,
    clips=(("boxing_rounds_a", 17.0), ("boxing_rounds_b", 17.0), ("boxing_rounds_c", 17.0),
           ("boxing_rounds_d", 17.0)),
    start_skill="guard",
)

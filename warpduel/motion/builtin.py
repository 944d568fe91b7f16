"""Built-in boxing and fencing clips, authored as keyframes (no motion-capture data).

``builtin_clips("boxing")`` / ``builtin_clips("fencing")`` return four 18-20 s clips each (77 s
of boxing, 76 s of fencing) in the player's joint layout, deterministic, in under a second.
Boxing is orthodox (left lead), fencing right-handed (right foot and blade hand lead); the
mirrored copies (``mirror.with_mirrors``) give the other stance.

How a clip is made, and where:

- keyframes.py: the keyframe language. Skills (guard, jab, lunge, ...) are keyframe tables of
  channels (root, feet, upper-body angles); a seeded *program* sequences them and each channel
  is interpolated by a monotone cubic; small procedural *layers* go on top.
- poses_<sport>.py: a sport's data: its poses, skills, program and layers, as a
  :class:`~warpduel.motion.keyframes.SportMotion`. :data:`MOTIONS` lists them; a new sport's
  clips need one such module and one entry there.
- leg_ik.py, clip_solver.py: legs by analytic IK, joint limits, the ground, velocities.

``info`` of each clip: ``{"sport", "builtin": True, "skills": [[skill, start_s, end_s,
variant], ...], "solve": {...}}``; every name of :data:`SKILLS` occurs in each sport's clips.

The default rig is built from :mod:`warpduel.skeleton` without Newton (:func:`builtin_rig`);
tests check it equals ``load_rig("boxer.usda" / "fencer.usda")``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..errors import WarpduelError
from . import poses_boxing, poses_fencing
from .clip import Clip
from .clip_solver import FPS, solve_clip
from .keyframes import Skill, SportMotion, sequence
from .rig import D6, FIXED, FREE, CharacterRig

# sport -> its motion data module's descriptor: the one table to extend with a sport
MOTIONS: dict[str, SportMotion] = {m.sport: m for m in (poses_boxing.MOTION, poses_fencing.MOTION)}
SPORTS = tuple(MOTIONS)
CHARACTER = {s: m.character for s, m in MOTIONS.items()}
SKILLS = {s: m.skills for s, m in MOTIONS.items()}
CLIP_NAMES = {s: tuple(name for name, _ in m.clips) for s, m in MOTIONS.items()}

__all__ = ["CHARACTER", "CLIP_NAMES", "FPS", "MOTIONS", "SKILLS", "SPORTS", "build_clip", "builtin_clips",
           "builtin_programs", "builtin_rig", "skill_seconds"]


def _motion(sport: str) -> SportMotion:
    if sport not in MOTIONS:
        raise WarpduelError(f"unknown sport {sport!r} for built-in clips", hint="use " + " or ".join(SPORTS))
    return MOTIONS[sport]


def builtin_programs(sport: str) -> list[tuple[str, list[Skill]]]:
    """The skill sequences of a sport's built-in clips: (clip name, skills)."""
    m = _motion(sport)
    rng, deck = np.random.default_rng(m.seed), []
    return [(name, m.program(rng, seconds, deck)) for name, seconds in m.clips]


def build_clip(sport: str, name: str, skills: list[Skill], rig: CharacterRig | None = None,
               layers=None, fps: float = FPS) -> Clip:
    """One clip of ``skills`` performed from the sport's stance (see the module doc)."""
    stance = _motion(sport).stance
    rig = rig or builtin_rig(sport)
    timeline = sequence(stance, skills)
    q, qd, notes = solve_clip(rig, timeline, layers, fps)
    info = {"sport": sport, "builtin": True, "skills": timeline.segments, "solve": notes}
    return Clip(name=name, fps=fps, joint_q=q, joint_qd=qd, joint_names=rig.joint_names,
                source=f"builtin:{sport}", mirrored=False, info=info)


def builtin_clips(sport: str, rig: CharacterRig | None = None) -> list[Clip]:
    """The built-in clips of ``sport`` (one of :data:`SPORTS`), deterministic.

    ``rig``: the character to solve the legs for (default: the sport's shipped character,
    built from warpduel.skeleton); its joints must follow the shipped layout."""
    layers = _motion(sport).layers
    return [build_clip(sport, name, skills, rig, layers) for name, skills in builtin_programs(sport)]


def skill_seconds(clips: list[Clip]) -> dict[str, float]:
    """Total seconds per skill name over clips' ``info["skills"]`` segments."""
    out: dict[str, float] = {}
    for c in clips:
        for name, start, end, *_ in c.info.get("skills", ()):
            out[name] = out.get(name, 0.0) + (end - start)
    return out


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
    from .. import skeleton

    spec = skeleton.CHARACTERS[_motion(sport).character]()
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

"""Which joint of a motion-capture skeleton drives which link of the character.

A map is ``{character link: source joint}``. A source joint's *global rotation* is what moves
the link (see retarget.py), so the source joint is the one at the start of the bone that the
link's body follows. In the readers' model a joint sits where its bone starts (ASF bone
``lfemur`` = BVH ``LeftUpLeg`` = the hip, rotating the thigh), which gives the table below.

Choices that are not one-to-one, decided from CMU subject 13's boxing takes:
* CMU has three neck/head bones (lowerneck, upperneck, head) and the character two links
  (lowerneck = the neck, upperneck = carries the head sphere). The head link takes the CMU
  ``head`` bone, so the head looks where the actor looks; the neck link takes ``lowerneck``
  (its rest direction is aligned with the whole CMU neck, lowerneck→head). The CMU upperneck
  (about 20° relative to lowerneck on average in 13_18) is absorbed between the two.
* The elbow link takes ``lradius`` (the forearm hinge). The forearm twist that CMU keeps in
  ``lwrist`` (up to 108° in 13_18) is dropped: the character's wrist is fixed and its glove
  is a sphere, so twist changes nothing physical and would exceed the elbow's ±80° z limit.
* Toes, fingers, thumbs, hip and clavicle "joint" bones (lhipjoint) have no link; toes still
  orient the foot's rest direction (see retarget.py).

A TOML file overrides entries (``--joint-map``)::

    [joints]
    lhip = "LeftUpLeg"
    upperneck = "Neck1"
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..errors import MotionError

# character link -> source joint candidates: CMU ASF bone name, then cgspeed BVH joint name.
BUILTIN_JOINT_MAP: dict[str, tuple[str, ...]] = {
    "root": ("root", "Hips"),
    "lhip": ("lfemur", "LeftUpLeg"),
    "lknee": ("ltibia", "LeftLeg"),
    "lankle": ("lfoot", "LeftFoot"),
    "rhip": ("rfemur", "RightUpLeg"),
    "rknee": ("rtibia", "RightLeg"),
    "rankle": ("rfoot", "RightFoot"),
    "lowerback": ("lowerback", "LowerBack"),
    "upperback": ("upperback", "Spine"),
    "chest": ("thorax", "Spine1"),
    "lowerneck": ("lowerneck", "Neck"),
    "upperneck": ("head", "Head"),
    "lclavicle": ("lclavicle", "LeftShoulder"),
    "lshoulder": ("lhumerus", "LeftArm"),
    "lelbow": ("lradius", "LeftForeArm"),
    "lwrist": ("lwrist", "LeftHand"),
    "rclavicle": ("rclavicle", "RightShoulder"),
    "rshoulder": ("rhumerus", "RightArm"),
    "relbow": ("rradius", "RightForeArm"),
    "rwrist": ("rwrist", "RightHand"),
}

HINT = "pass --joint-map FILE.toml with a [joints] table, e.g. lhip = \"LeftUpLeg\""


def _key(name: str) -> str:
    # Tolerate case and an exporter namespace ("mixamorig:LeftUpLeg").
    return name.rsplit(":", 1)[-1].lower()


def load_joint_map(path: str | Path) -> dict[str, str]:
    """``{character link: source joint}`` from the ``[joints]`` table of a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MotionError(str(path), "joint map file not found") from None
    except IsADirectoryError:
        raise MotionError(str(path), "a folder, not a joint map file") from None
    except UnicodeDecodeError:
        raise MotionError(str(path), "not a text file (TOML is UTF-8)") from None
    except OSError as e:
        raise MotionError(str(path), f"cannot read the joint map ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise MotionError(str(path), f"not valid TOML ({e})") from None
    joints = data.get("joints")
    if not isinstance(joints, dict):
        raise MotionError(str(path), "no [joints] table", hint='write e.g. [joints] lhip = "LeftUpLeg"')
    bad = [k for k, v in joints.items() if not isinstance(v, str)]
    if bad:
        raise MotionError(str(path), f"[joints] values must be joint names (strings): {', '.join(bad)}")
    return dict(joints)


def resolve_joint_map(
    source_names: list[str],
    source: str,
    links: tuple[str, ...],
    required: tuple[str, ...],
    overrides: dict[str, str] | None = None,
    overrides_from: str = "joint map",
) -> dict[str, str]:
    """Map every character link in ``links`` that can be mapped; all of ``required`` must be.

    ``source_names`` are the motion's joints, ``source`` its file (for errors). Raises
    :class:`MotionError` naming the file and listing the unmapped character joints.
    """
    overrides = dict(overrides or {})
    unknown = [k for k in overrides if k not in links]
    if unknown:
        raise MotionError(overrides_from, f"unknown character joint(s) {', '.join(unknown)}",
                          hint=f"character joints: {', '.join(links)}")
    by_key = {}
    for n in source_names:
        by_key.setdefault(_key(n), n)
    out: dict[str, str] = {}
    for link in links:
        if link in overrides:
            name = overrides[link]
            found = name if name in source_names else by_key.get(_key(name))
            if found is None:
                raise MotionError(source, f"joint map names {name!r} for {link}, which is not a joint of this file",
                                  hint=f"its joints: {', '.join(source_names)}")
            out[link] = found
            continue
        # then the link's own name: warpduel's BVH export names each joint after the link it moves
        for cand in (*BUILTIN_JOINT_MAP.get(link, ()), link):
            found = cand if cand in source_names else by_key.get(_key(cand))
            if found is not None:
                out[link] = found
                break
    missing = [link for link in required if link not in out]
    if missing:
        shown = ", ".join(source_names[:40]) + (" ..." if len(source_names) > 40 else "")
        raise MotionError(
            source,
            f"no source joint for character joint(s) {', '.join(missing)} (file joints: {shown})",
            hint=HINT,
        )
    used = list(out.values())
    twice = sorted({n for n in used if used.count(n) > 1})
    if twice:
        raise MotionError(source, f"source joint(s) {', '.join(twice)} drive more than one character joint",
                          hint=HINT)
    return out

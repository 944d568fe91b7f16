"""Tests of the BVH and ASF/AMC readers (warpduel.motion.bvh / asf_amc / mocap / quat)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

try:
    import warpduel  # noqa: F401
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpduel.errors import MotionError
from warpduel.motion.asf_amc import parse_amc, parse_asf, read_asf_amc
from warpduel.motion.bvh import guess_scale, parse_bvh, read_bvh
from warpduel.motion.mocap import CMU_TO_METRES, y_up_to_z_up
from warpduel.motion.quat import quat_from_euler, quat_mul, quat_rotate, quat_to_matrix

from tests.conftest import MOCAP as SHARED_MOCAP, need_mocap as need

MOCAP = SHARED_MOCAP / "cmu_boxing"


# Joint correspondence, from SOURCES.md and checked against both files: cgspeed names the
# BVH joint after the *start* of an ASF bone, which is where that bone's rotation acts,
# e.g. BVH LeftUpLeg (hip) = ASF lfemur. The ASF reader puts its joints at bone starts too,
# so the pairs below are the same points. End sites: BVH "<joint>_end" = ASF "<bone>_end".
BVH_TO_ASF = dict(
    zip(
        "Hips LHipJoint LeftUpLeg LeftLeg LeftFoot LeftToeBase RHipJoint RightUpLeg RightLeg "
        "RightFoot RightToeBase LowerBack Spine Spine1 Neck Neck1 Head LeftShoulder LeftArm "
        "LeftForeArm LeftHand LeftFingerBase LeftHandIndex1 LThumb RightShoulder RightArm "
        "RightForeArm RightHand RightFingerBase RightHandIndex1 RThumb".split(),
        "root lhipjoint lfemur ltibia lfoot ltoes rhipjoint rfemur rtibia rfoot rtoes lowerback "
        "upperback thorax lowerneck upperneck head lclavicle lhumerus lradius lwrist lhand "
        "lfingers lthumb rclavicle rhumerus rradius rwrist rhand rfingers rthumb".split(),
    )
)
END_SITES = ["LeftToeBase", "RightToeBase", "Head", "LeftHandIndex1", "LThumb", "RightHandIndex1", "RThumb"]


# ---------------------------------------------------------------- the shared CMU files


@pytest.mark.parametrize("take,frames", [("13_17", 4840), ("13_18", 3000), ("14_02", 5423)])
def test_bvh_cmu_files(take, frames):
    path = MOCAP / "bvh" / f"{take}.bvh"
    need(path)
    m = read_bvh(path)
    assert m.num_frames == frames and m.fps == 120.0
    assert m.duration == pytest.approx(frames / 120.0)
    assert len(m.joint_names) == 31 and m.joint_names[0] == "Hips"
    assert m.up_axis == "Y"  # detected
    assert m.local_rotations.shape == (frames, 31, 4) and m.root_positions.shape == (frames, 3)
    p = m.global_positions()
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(m.global_rotations()))
    # The unit guess is the CMU unit (SOURCES.md: raw CMU units, x0.056444 gives metres).
    np.testing.assert_array_equal(read_bvh(path, scale=CMU_TO_METRES).offsets, m.offsets)
    # Z-up metres: the lowest joint sits a few cm above the floor (SOURCES.md: 3-4 cm),
    # the head is 1.3-1.8 m up, above the hips.
    lowest = p[..., 2].min(axis=1)
    assert 0.0 < np.median(lowest) < 0.08
    head, hips = p[:, m.joint_index("Head")], p[:, 0]
    assert np.all(head[:, 2] > hips[:, 2]) and 1.3 < np.median(head[:, 2]) < 1.8


def test_asf_amc_cmu_file():
    asf, amc = MOCAP / "asf_amc" / "13.asf", MOCAP / "asf_amc" / "13_18.amc"
    need(asf, amc)
    m = read_asf_amc(asf, amc)
    assert m.num_frames == 3000 and m.fps == 120.0 and m.duration == pytest.approx(25.0)
    assert len(m.joint_names) == 31 and m.joint_names[:3] == ["root", "lhipjoint", "lfemur"]
    assert m.up_axis == "Y"
    assert np.all(np.isfinite(m.global_positions()))
    # Metres: femur 7.61162 ASF units = 7.61162 / 0.45 inches.
    knee = m.offsets[m.joint_index("ltibia")]
    assert np.linalg.norm(knee) == pytest.approx(7.61162 / 0.45 * 0.0254, rel=1e-5)
    assert len(read_asf_amc(asf, amc, keep_end_sites=True).joint_names) == 31 + 7


def _cmu_pair():
    bvh = MOCAP / "bvh" / "13_18.bvh"
    asf, amc = MOCAP / "asf_amc" / "13.asf", MOCAP / "asf_amc" / "13_18.amc"
    need(bvh, asf, amc)
    return read_bvh(bvh, keep_end_sites=True), read_asf_amc(asf, amc, keep_end_sites=True)


def test_bvh_matches_asf_amc():
    b, a = _cmu_pair()
    pairs = dict(BVH_TO_ASF) | {f"{j}_end": f"{BVH_TO_ASF[j]}_end" for j in END_SITES}
    assert sorted(pairs) == sorted(b.joint_names) and sorted(pairs.values()) == sorted(a.joint_names)
    ib = [b.joint_index(n) for n in pairs]
    ia = [a.joint_index(n) for n in pairs.values()]
    # Frame alignment: BVH frame k = AMC frame k+1 (SOURCES.md: no T-pose frame added), the
    # same 120 fps, the same 3000 frames. A shift of one frame gives errors of ~6 cm.
    assert b.num_frames == a.num_frames == 3000 and b.fps == a.fps
    np.testing.assert_allclose(b.offsets[ib], a.offsets[ia], atol=1e-7)  # OFFSETs have 6 decimals
    err = np.linalg.norm(b.global_positions()[:, ib] - a.global_positions()[:, ia], axis=-1)
    # Measured max 5.8e-6 m (over all 38 points and 3000 frames). The cause is the BVH's
    # 4-decimal rounding (test below): root position +-5e-5 CMU units = 2.8 um, each angle
    # +-5e-5 deg, i.e. ~1 um per metre of lever arm per channel, summed along the chain.
    # 1e-5 m is the tightest bound that this rounding honestly allows.
    assert err.max() < 1e-5
    shifted = np.linalg.norm(b.global_positions()[1:, ib] - a.global_positions()[:-1, ia], axis=-1)
    assert shifted.max() > 1e-2


def test_bvh_channels_are_the_amc_rounded():
    """The BVH values are C.M.C^-1 of the AMC written as Z, Y, X angles to 4 decimals, so
    the ASF semantics (axis, dof order, x first) are exactly right, not merely close."""
    b, a = _cmu_pair()
    # up_axis="Z" turns the axis conversion off, so this is in the files' own Y-up frame.
    src = read_asf_amc(MOCAP / "asf_amc" / "13.asf", MOCAP / "asf_amc" / "13_18.amc", up_axis="Z")
    r = quat_to_matrix(src.local_rotations)  # R = Rz Ry Rx
    z = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    y = np.arcsin(np.clip(-r[..., 2, 0], -1, 1))
    x = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    zyx = np.degrees(np.stack([z, y, x], -1))
    text = Path(MOCAP / "bvh" / "13_18.bvh").read_text().split("\n")
    start = next(i for i, ln in enumerate(text) if ln.startswith("Frame Time")) + 1
    data = np.array([ln.split() for ln in text[start:] if ln.strip()], dtype=float)
    angles = np.concatenate([data[:, 3:6], data[:, 6:]], axis=1).reshape(3000, 31, 3)
    wrapped = (angles - zyx + 180.0) % 360.0 - 180.0  # the BVH channels are unwrapped over time
    assert np.abs(wrapped).max() <= 5e-5 + 1e-9
    assert np.abs(data[:, :3] - src.root_positions / CMU_TO_METRES).max() <= 5e-5 + 1e-9


def test_bvh_10k_frames_fast():
    path = MOCAP / "bvh" / "13_18.bvh"
    need(path)
    lines = path.read_text().split("\n")
    start = next(i for i, ln in enumerate(lines) if ln.startswith("Frames:"))
    body = [ln for ln in lines[start + 2 :] if ln.strip()]
    text = "\n".join(lines[:start] + ["Frames: 10000", lines[start + 1]] + (body * 4)[:10000])
    t = time.perf_counter()
    m = parse_bvh(text)
    elapsed = time.perf_counter() - t
    assert m.num_frames == 10000
    # a guard against a per-value Python loop (tens of seconds), not a speed target: the vectorised
    # reader takes ~0.5 s, and 1.0 s flaked at 1.19 s on a busy 2-core CI machine
    assert elapsed < 5.0, f"10k-frame BVH took {elapsed:.2f} s"


# ---------------------------------------------------------------- hand-written BVH

# Three unusual channel orders: root ZXY (with positions), B YXZ, C XYZ followed by
# position channels on a non-root joint. Z-up, unit scale, so no conversion happens.
TINY = """HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT B
  {
    OFFSET 0 1 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    JOINT C
    {
      OFFSET 0 0 1
      CHANNELS 6 Xrotation Yrotation Zrotation Xposition Yposition Zposition
      End Site
      {
        OFFSET 0 0 1
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 90 90 0 90 90 0 90 0 0 0 2 0
0 0 0 0 0 0 0 0 0 0 0 0 0 0 1
"""


def _rx(d):
    c, s = np.cos(np.radians(d)), np.sin(np.radians(d))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(d):
    c, s = np.cos(np.radians(d)), np.sin(np.radians(d))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(d):
    c, s = np.cos(np.radians(d)), np.sin(np.radians(d))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_tiny_bvh_hand_fk():
    m = parse_bvh(TINY, scale=1.0, up_axis="Z", keep_end_sites=True)
    assert m.joint_names == ["A", "B", "C", "C_end"] and list(m.parents) == [-1, 0, 1, 2]
    assert m.fps == 25.0 and m.num_frames == 2
    p = m.global_positions()
    # Frame 0, by hand (Rz90: x->y, y->-x; Rx90: y->z, z->-y; Ry90: z->x, x->-z):
    #   A = (1,2,3); R_A = Rz90 Rx90 (ZXY, 0 about Y).
    #   B = A + R_A (0,1,0) = A + Rz90 (0,0,1) = (1,2,4); R_B = Ry90 Rx90 (YXZ).
    #   C's position channels replace its OFFSET: C = B + R_A R_B (0,2,0)
    #     = B + R_A Ry90 (0,0,2) = B + R_A (2,0,0) = B + (0,2,0) = (1,4,4).
    #   End = C + R_A R_B Rx90 (0,0,1) = C + R_A R_B (0,-1,0) = C + R_A Ry90 (0,0,-1)
    #     = C + R_A (-1,0,0) = C + (0,-1,0) = (1,3,4).
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 2, 4], [1, 4, 4], [1, 3, 4]], atol=1e-12)
    # Frame 1: rest pose except C's Z position channel = 1 (= its OFFSET).
    np.testing.assert_allclose(p[1], [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 1, 2]], atol=1e-12)
    g = quat_to_matrix(m.global_rotations()[0])
    np.testing.assert_allclose(g[2], _rz(90) @ _rx(90) @ _ry(90) @ _rx(90) @ _rx(90), atol=1e-12)
    assert m.joint_translations is not None  # the non-root position channels are kept


def test_every_rotation_order_matches_matrix_fk():
    """All six root channel orders, generic angles, against plain matrix products."""
    mats = {"X": _rx, "Y": _ry, "Z": _rz}
    ends = []
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        text = TINY.replace("Zrotation Xrotation Yrotation", " ".join(f"{a}rotation" for a in order))
        text = text.replace("1 2 3 90 90 0 90 90 0 90 0 0 0 2 0", "1 2 3 30 -60 45 10 20 30 40 50 60 0 2 0")
        p = parse_bvh(text, scale=1.0, up_axis="Z", keep_end_sites=True).global_positions()[0]
        r_a = mats[order[0]](30) @ mats[order[1]](-60) @ mats[order[2]](45)  # listed order
        r_b = _ry(10) @ _rx(20) @ _rz(30)  # YXZ
        r_c = _rx(40) @ _ry(50) @ _rz(60)  # XYZ
        a = np.array([1.0, 2, 3])
        b = a + r_a @ [0, 1, 0]
        c = b + r_a @ r_b @ [0, 2, 0]  # position channels, not the OFFSET (0, 0, 1)
        e = c + r_a @ r_b @ r_c @ [0, 0, 1]
        np.testing.assert_allclose(p, [a, b, c, e], atol=1e-12)
        ends.append(e)
    assert min(np.linalg.norm(x - y) for i, x in enumerate(ends) for y in ends[:i]) > 0.1  # the order matters


def _humanoid_bvh(up: str, frames: np.ndarray) -> str:
    """A small humanoid, written Y-up, or the same take rewritten Z-up by hand.

    Z-up version: offsets/positions (x, y, z) -> (x, -z, y); a rotation about +Y becomes
    one about +Z, and one about +Z becomes one about -Y (negated angle), X stays.
    """
    joints = [  # name, parent, Y-up offset, channels
        ("Hips", None, (0.0, 0.9, 0.0), "Xposition Yposition Zposition Zrotation Xrotation Yrotation"),
        ("Spine", "Hips", (0.0, 0.3, -0.05), "Xrotation Yrotation Zrotation"),
        ("Head", "Spine", (0.0, 0.35, 0.02), "Yrotation Xrotation Zrotation"),
        ("LArm", "Spine", (0.2, 0.25, 0.0), "Zrotation Yrotation Xrotation"),
        ("LLeg", "Hips", (0.1, -0.45, 0.0), "Xrotation Zrotation Yrotation"),
        ("RLeg", "Hips", (-0.1, -0.45, 0.0), "Yrotation Zrotation Xrotation"),
    ]
    conv = {"X": ("X", 1), "Y": ("Z", 1), "Z": ("Y", -1)} if up == "Z" else {a: (a, 1) for a in "XYZ"}
    signs, out, depth = [], ["HIERARCHY"], {}

    def emit(name, parent):
        _, _, off, chans = next(j for j in joints if j[0] == name)
        d = depth[name] = 0 if parent is None else depth[parent] + 1
        pad = "  " * d
        off = y_up_to_z_up(off) if up == "Z" else np.array(off)
        names = []
        for c in chans.split():
            axis, sign = conv[c[0]]
            names.append(axis + c[1:])
            signs.append(sign)
        out.extend([f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}", pad + "{"])
        out.append(f"{pad}  OFFSET {float(off[0])!r} {float(off[1])!r} {float(off[2])!r}")
        out.append(f"{pad}  CHANNELS {len(names)} {' '.join(names)}")
        kids = [j[0] for j in joints if j[1] == name]
        for k in kids:
            emit(k, name)
        if not kids:
            tip = "0 0.1 0" if up == "Y" else "0 0 0.1"
            out.extend([pad + "  End Site", pad + "  {", f"{pad}    OFFSET {tip}", pad + "  }"])
        out.append(pad + "}")

    emit("Hips", None)
    vals = frames * np.array(signs)
    out += ["MOTION", f"Frames: {len(frames)}", "Frame Time: 0.0333333"]
    out += [" ".join(repr(float(v)) for v in row) for row in vals]
    return "\n".join(out) + "\n"


def test_y_up_and_z_up_agree():
    rng = np.random.default_rng(7)
    frames = np.hstack([rng.uniform(-1, 1, (20, 3)), rng.uniform(-170, 170, (20, 18))])
    y = parse_bvh(_humanoid_bvh("Y", frames), scale=1.0, keep_end_sites=True)
    z = parse_bvh(_humanoid_bvh("Z", frames), scale=1.0, keep_end_sites=True)
    assert (y.up_axis, z.up_axis) == ("Y", "Z")  # both detected from the rest skeleton
    assert y.fps == 30.0
    np.testing.assert_allclose(y.offsets, z.offsets, atol=1e-15)
    np.testing.assert_allclose(y.global_positions(), z.global_positions(), atol=1e-12)
    # Converted Y-up: the head is above the hips along +Z, and x is kept (no mirroring).
    rest = parse_bvh(_humanoid_bvh("Y", frames * 0), scale=1.0).global_positions()[0]
    # (The zero root position channels put the hips at the origin.)
    np.testing.assert_allclose(rest[2], [0.0, 0.03, 0.65], atol=1e-12)  # Head: (0, 0.65, -0.03) Y-up
    np.testing.assert_allclose(rest[3], [0.2, 0.05, 0.55], atol=1e-12)  # LArm: x stays +0.2


def test_skip_first_frame():
    tpose_line = "5 5 5 0 0 0 0 0 0 0 0 0 0 0 1\n"  # all rotation channels zero
    tpose = TINY.replace("Frames: 2", "Frames: 3").replace("0.04\n", "0.04\n" + tpose_line)
    assert parse_bvh(tpose).num_frames == 3  # default: keep everything
    assert parse_bvh(tpose, skip_first_frame=True).num_frames == 2
    auto = parse_bvh(tpose, skip_first_frame=None, scale=1.0, up_axis="Z")  # frame 0 has all-zero rotations
    assert auto.num_frames == 2 and auto.root_positions[0].tolist() == [1, 2, 3]
    assert parse_bvh(TINY, skip_first_frame=None).num_frames == 2  # frame 0 is not a T-pose


def test_guess_scale():
    assert guess_scale(170.0) == 0.01 and guess_scale(1.7) == 1.0 and guess_scale(1700.0) == 0.001
    assert guess_scale(67.0) == 0.0254 and guess_scale(30.0) == CMU_TO_METRES


def test_quat_helpers():
    rng = np.random.default_rng(1)
    ang = rng.uniform(-180, 180, (5, 3))
    for order in ("XYZ", "ZXY", "YXZ", "ZYX"):
        mats = {"X": _rx, "Y": _ry, "Z": _rz}
        want = [mats[order[0]](a[0]) @ mats[order[1]](a[1]) @ mats[order[2]](a[2]) for a in ang]
        np.testing.assert_allclose(quat_to_matrix(quat_from_euler(ang, order, degrees=True)), want, atol=1e-12)
    q = quat_from_euler(ang, "ZXY", degrees=True)
    v = rng.normal(size=(5, 3))
    np.testing.assert_allclose(quat_rotate(q, v), np.einsum("nij,nj->ni", quat_to_matrix(q), v), atol=1e-12)
    want = quat_to_matrix(q) @ quat_to_matrix(q[::-1])
    np.testing.assert_allclose(quat_to_matrix(quat_mul(q, q[::-1])), want, atol=1e-12)


# ---------------------------------------------------------------- hand-written ASF/AMC

TINY_ASF = """:version 1.10
:name test
:units
  mass 1.0
  length 1.0
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name up
     direction 0 1 0
     length 2
     axis 0 0 90 XYZ
    dof rx rz
    limits (-10.0 10.0)
           (-10.0 10.0)
  end
  begin
     id 2
     name tip
     direction 1 0 0
     length 1
     axis 0 0 0 XYZ
    dof ry
  end
:hierarchy
  begin
    root up
    up tip
  end
"""

TINY_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 0 0 0 0 0 0
up 90 0
tip 0
2
root 1 2 3 0 90 0
up 0 0
tip 90
3
root 0 0 0 0 0 0
up 90 90
tip 0
"""


def test_tiny_asf_amc_hand_fk():
    m = parse_amc(TINY_AMC, parse_asf(TINY_ASF), scale=1.0, keep_end_sites=True)
    assert m.joint_names == ["root", "up", "tip", "tip_end"] and m.fps == 120.0 and m.up_axis == "Y"
    want_y_up = [
        # Frame 1: C = Rz90, M = Rx90, so C M C^-1 = 90 deg about C x = +Y. Joint "up" sits
        # at the root, "tip" at the end of up: (0,2,0) is unchanged by a Y turn; tip_end =
        # tip + Ry90 (1,0,0) = (0,2,-1).
        [[0, 0, 0], [0, 0, 0], [0, 2, 0], [0, 2, -1]],
        # Frame 2: root at (1,2,3) turned Ry90; up has no rotation, tip Ry90:
        # tip = (1,2,3) + Ry90 (0,2,0) = (1,4,3); tip_end = tip + Ry180 (1,0,0) = (0,4,3).
        [[1, 2, 3], [1, 2, 3], [1, 4, 3], [0, 4, 3]],
        # Frame 3: rx = rz = 90, x first: M = Rz90 Rx90. tip = C M C^-1 (0,2,0)
        # = C M (2,0,0) = C (0,2,0) = (-2,0,0). (z first would give (0,0,2).)
        # tip_end = tip + C M C^-1 (1,0,0) = tip + C M (0,-1,0) = tip + C (0,0,-1) = (-2,0,-1).
        [[0, 0, 0], [0, 0, 0], [-2, 0, 0], [-2, 0, -1]],
    ]
    np.testing.assert_allclose(m.global_positions(), y_up_to_z_up(np.array(want_y_up, float)), atol=1e-12)


# ---------------------------------------------------------------- bad input


def _line_of(text: str, fragment: str) -> int:
    """1-based number of the first line containing fragment."""
    return next(n for n, ln in enumerate(text.split("\n"), 1) if fragment in ln)


def _line_is(text: str, whole: str) -> int:
    return next(n for n, ln in enumerate(text.split("\n"), 1) if ln.strip() == whole)


LAST = "0 0 0 0 0 0 0 0 0 0 0 0 0 0 1"  # TINY's last frame

BAD_BVH = {
    # name: (text, expected line or None, words in the message)
    "garbage": ("hello world\nthis is not mocap\n", 1, "not a BVH file"),
    "missing hierarchy": (TINY[TINY.index("MOTION"):], 1, "no HIERARCHY"),
    "missing motion": (TINY[: TINY.index("MOTION")], TINY[: TINY.index("MOTION")].count("\n") + 1, "no MOTION"),
    "truncated hierarchy": (TINY[: TINY.index("      End Site")], _line_of(TINY, "End Site"), "unexpected end"),
    "truncated mid frame": (TINY[:-8], _line_of(TINY, "0 0 0 0 0 0 0 0"), "frame 2 has 11 values"),
    "truncated at a frame": (TINY[: TINY.index("0 0 0 0 0 0 0 0")], _line_of(TINY, "Frames:"), "truncated"),
    "extra value": (TINY.replace("0 2 0\n", "0 2 0 7\n"), _line_of(TINY, "1 2 3 90"), "16 values"),
    "missing value": (TINY.replace(LAST, LAST[:-2]), _line_of(TINY, LAST), "frame 2 has 14 values"),
    "extra frame": (TINY + LAST + "\n", _line_of(TINY, LAST) + 1, "'Frames: 2'"),
    "not a number": (TINY.replace("90 0 0 0 2 0", "90 0 x 0 2 0"), _line_of(TINY, "1 2 3 90"), "not a finite number"),
    "nan": (TINY.replace("90 0 0 0 2 0", "90 0 nan 0 2 0"), _line_of(TINY, "1 2 3 90"), "not a finite number"),
    "channel count": (
        TINY.replace("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation"),
        _line_of(TINY, "CHANNELS 3"),
        "CHANNELS says 3 but lists 2",
    ),
    "unknown channel": (TINY.replace("3 Yrotation", "3 Wrotation"), _line_of(TINY, "CHANNELS 3"), "Wrotation"),
    "short offset": (TINY.replace("OFFSET 0 1 0", "OFFSET 0 1"), _line_of(TINY, "OFFSET 0 1 0"), "OFFSET needs 3"),
    "bad frame time": (TINY.replace("0.04", "soon"), _line_of(TINY, "Frame Time"), "Frame Time"),
    "bad frames": (TINY.replace("Frames: 2", "Frames: two"), _line_of(TINY, "Frames:"), "Frames"),
    "two roots": (TINY.replace("MOTION", "ROOT Z\n{\n OFFSET 0 0 0\n}\nMOTION"), _line_of(TINY, "MOTION"), "ROOT"),
    "stray token": (TINY.replace("    JOINT C", "    BONE C"), _line_of(TINY, "JOINT C"), "unexpected 'BONE'"),
}


@pytest.mark.parametrize("case", list(BAD_BVH))
def test_bad_bvh(case):
    text, line, words = BAD_BVH[case]
    with pytest.raises(MotionError) as e:
        parse_bvh(text, source="bad.bvh")
    assert e.value.line == line, str(e.value)
    assert words in str(e.value) and str(e.value).startswith(f"bad.bvh:{line}: ")


def test_bad_files(tmp_path):
    empty = tmp_path / "empty.bvh"
    empty.write_text("  \n")
    with pytest.raises(MotionError, match="empty"):
        read_bvh(empty)
    with pytest.raises(MotionError, match="cannot read"):
        read_bvh(tmp_path / "missing.bvh")
    binary = tmp_path / "binary.bvh"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MotionError):
        read_bvh(binary)
    asf = tmp_path / "x.asf"
    asf.write_text(TINY_ASF)
    with pytest.raises(MotionError, match="empty"):
        read_asf_amc(asf, empty)
    with pytest.raises(MotionError, match="cannot read"):
        read_asf_amc(tmp_path / "none.asf", empty)


BAD_AMC = {
    "unknown bone": (TINY_AMC.replace("tip 90", "finger 90"), _line_of(TINY_AMC, "tip 90"), "unknown bone 'finger'"),
    "value count": (TINY_AMC.replace("up 0 0", "up 0"), _line_of(TINY_AMC, "up 0 0"), "has 1 values"),
    "not a number": (TINY_AMC.replace("up 0 0", "up 0 zero"), _line_of(TINY_AMC, "up 0 0"), "not a finite number"),
    "truncated": (TINY_AMC[: TINY_AMC.rindex("tip 0")], _line_is(TINY_AMC, "3"), "frame 3 lacks bone(s) tip"),
    "garbage": ("hello\nworld\n", 1, "not an AMC file"),
    "no frames": (":FULLY-SPECIFIED\n:DEGREES\n", None, "no frames"),
    "frame gap": (TINY_AMC.replace("\n3\n", "\n5\n"), _line_is(TINY_AMC, "3"), "frame 5 follows frame 2"),
    "duplicate bone": (TINY_AMC.replace("tip 90", "tip 90\ntip 90"), _line_of(TINY_AMC, "tip 90") + 1, "twice"),
}


@pytest.mark.parametrize("case", list(BAD_AMC))
def test_bad_amc(case):
    text, line, words = BAD_AMC[case]
    with pytest.raises(MotionError) as e:
        parse_amc(text, parse_asf(TINY_ASF), source="bad.amc")
    assert e.value.line == line and words in str(e.value), str(e.value)


BAD_ASF = {
    "garbage": ("hello\n", 1, "not an ASF file"),
    "no hierarchy": (TINY_ASF[: TINY_ASF.index(":hierarchy")], _line_of(TINY_ASF, "dof ry") + 1, "no :hierarchy"),
    "unknown bone": (TINY_ASF.replace("up tip", "up toe"), _line_of(TINY_ASF, "up tip"), "unknown bone 'toe'"),
    "unconnected": (TINY_ASF.replace("    up tip\n", ""), _line_of(TINY_ASF, "id 2") - 1, "not connected"),
    "translation dof": (TINY_ASF.replace("dof ry", "dof ry tx"), _line_of(TINY_ASF, "dof ry"), "unsupported dof"),
    "bad direction": (TINY_ASF.replace("direction 1 0 0", "direction 1 0"), _line_of(TINY_ASF, "direction 1 0 0"), "direction"),
    "no length": (TINY_ASF.replace("     length 1\n", ""), _line_of(TINY_ASF, "id 2") - 1, "without 'length'"),
    "unclosed bone": (TINY_ASF.replace("    dof ry\n  end", "    dof ry"), _line_of(TINY_ASF, "id 2") - 1, "not closed"),
    "bad axis order": (TINY_ASF.replace("90 XYZ", "90 XXZ"), _line_of(TINY_ASF, "90 XYZ"), "permutation"),
}


@pytest.mark.parametrize("case", list(BAD_ASF))
def test_bad_asf(case):
    text, line, words = BAD_ASF[case]
    with pytest.raises(MotionError) as e:
        parse_asf(text, source="bad.asf")
    assert e.value.line == line and words in str(e.value), str(e.value)

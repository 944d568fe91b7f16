"""Retargeting CMU boxing onto the character (warpduel.motion.retarget / joint_map / clip)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import warpduel  # noqa: F401
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpduel.errors import MotionError
from warpduel.motion.clip import Clip, load_clips, save_clips
from warpduel.motion.config import MotionConfig
from warpduel.motion.euler import euler_xyz_continuous
from warpduel.motion.quat import quat_conj, quat_from_euler, quat_mul, quat_rotate, quat_to_rotvec
from warpduel.motion.retarget import foot_heights, read_mocap, retarget
from warpduel.motion.rig import forward_kinematics, load_rig

from tests.conftest import MOCAP as SHARED_MOCAP, need_mocap

MOCAP = SHARED_MOCAP / "cmu_boxing"
TAKES = {
    "13_17_bvh": MOCAP / "bvh" / "13_17.bvh",
    "13_18_bvh": MOCAP / "bvh" / "13_18.bvh",
    "13_18_amc": MOCAP / "asf_amc" / "13_18.amc",
}
STANCE_SPEED = 0.2  # m/s: a foot slower than this is standing


@pytest.fixture(scope="module")
def rig():
    return load_rig("boxer.usda")


@pytest.fixture(scope="module")
def takes(rig):
    out = {}
    for key, path in TAKES.items():
        need_mocap(path)
        mocap = read_mocap(path)
        out[key] = (mocap, *retarget(mocap, rig))
    return out


@pytest.mark.parametrize("key", list(TAKES))
def test_clip_is_finite_and_keeps_duration(takes, rig, key):
    mocap, clip, report = takes[key]
    assert clip.fps == 30.0
    assert clip.joint_q.shape == (clip.num_frames, 58) and clip.joint_qd.shape == (clip.num_frames, 57)
    assert clip.joint_names == rig.joint_names
    assert np.isfinite(clip.joint_q).all() and np.isfinite(clip.joint_qd).all()
    source_duration = (mocap.num_frames - 1) / mocap.fps
    assert abs(clip.duration - source_duration) <= 1.0 / clip.fps
    # Root quaternions unit length and continuous (no sign flips between frames).
    rq = clip.joint_q[:, 3:7]
    assert np.allclose(np.linalg.norm(rq, axis=1), 1.0, atol=1e-9)
    assert (np.sum(rq[1:] * rq[:-1], axis=1) > 0).all()
    assert report.frames == clip.num_frames and 0.8 < report.scale < 1.1


@pytest.mark.parametrize("key", list(TAKES))
def test_feet_on_ground_and_root_height(takes, rig, key):
    _, clip, _ = takes[key]
    pos, rot, _, _ = forward_kinematics(rig, clip.joint_q)
    heights = foot_heights(rig, pos, rot)  # (F, 2) lowest foot-box point per foot
    feet = sorted(rig.foot_corners)
    speed = np.linalg.norm(np.gradient(pos[:, feet], 1.0 / clip.fps, axis=0), axis=-1)
    stance = speed < STANCE_SPEED
    assert stance.mean() > 0.05
    # Stance feet within a few cm of the ground; the clip barely goes through it.
    assert np.median(heights[stance]) < 0.045
    assert np.percentile(heights[stance], 90) < 0.06
    # no frame deeper than the floor tolerance; the 1 % lift sets the clip's level, and the frames
    # it left deeper are lifted onto the tolerance (which moves that percentile up by a little)
    assert heights.min() >= -0.01 - 1e-9
    assert -1e-9 <= np.percentile(heights.min(axis=1), 1) < 0.01
    root_z = clip.joint_q[:, 2]
    assert 0.8 < np.median(root_z) < 1.0


@pytest.mark.parametrize("key", list(TAKES))
def test_limits_respected_and_reported(takes, rig, key):
    _, clip, report = takes[key]
    a = clip.angles
    assert (a >= rig.lower - 1e-12).all() and (a <= rig.upper + 1e-12).all()
    assert set(report.limit_frames) == set(rig.joint_names)
    assert report.limit_values >= max(report.limit_frames.values())
    # Knees and elbows are hinges after the rest alignment: no sideways bend or twist.
    for hinge in ("lknee", "rknee", "lelbow", "relbow"):
        j = rig.joint_names.index(hinge)
        assert np.percentile(np.abs(a[:, j, [0, 2]]), 99) < np.radians(2.0), hinge
    assert clip.info["retarget"]["limit_values"] == report.limit_values


def test_velocities_follow_newton_convention(takes, rig):
    """joint_qd fed to FK gives link COM / angular velocities that match finite differences of
    the FK poses: root linear = COM velocity (world), root angular = world, then angle rates."""
    _, clip, _ = takes["13_18_bvh"]
    pos, rot, vel, ang = forward_kinematics(rig, clip.joint_q, clip.joint_qd)
    dt = 1.0 / clip.fps
    com = pos + quat_rotate(rot, rig.body_com)
    lin_fd = (com[2:] - com[:-2]) / (2 * dt)
    ang_fd = quat_to_rotvec(quat_mul(rot[2:], quat_conj(rot[:-2]))) / (2 * dt)
    lin_err = np.linalg.norm(lin_fd - vel[1:-1], axis=-1)
    ang_err = np.linalg.norm(ang_fd - ang[1:-1], axis=-1)
    assert np.median(lin_err) < 0.02 and np.median(ang_err) < 0.05
    assert np.allclose(clip.joint_qd[1:-1, 6:], (clip.joint_q[2:, 7:] - clip.joint_q[:-2, 7:]) / (2 * dt))


def test_bvh_and_asf_amc_give_the_same_clip(takes, rig):
    _, a, _ = takes["13_18_bvh"]
    _, b, _ = takes["13_18_amc"]
    assert a.num_frames == b.num_frames
    # The BVH stores 4 decimals of degrees; the only amplification is the x/z split of an elbow
    # bent to ~90° (XYZ gimbal), which does not move any link.
    assert np.abs(a.joint_q - b.joint_q).max() < 1e-3
    assert np.abs(a.joint_q[:, :7] - b.joint_q[:, :7]).max() < 1e-5
    pa, _, _, _ = forward_kinematics(rig, a.joint_q)
    pb, _, _, _ = forward_kinematics(rig, b.joint_q)
    assert np.abs(pa - pb).max() < 1e-4
    assert np.abs(a.joint_qd - b.joint_qd).max() < 2e-2


def test_source_poses_transfer(takes, rig):
    """Bone directions of the character follow the actor's (after the heading turn)."""
    mocap, clip, report = takes["13_18_bvh"]
    pos, _, _, _ = forward_kinematics(rig, clip.joint_q)
    src = mocap.global_positions()[:: int(mocap.fps / clip.fps)][: clip.num_frames]
    m = report.joint_map
    for a, b in (("lshoulder", "lelbow"), ("relbow", "rwrist"), ("lhip", "lknee"), ("rknee", "rankle")):
        dc = pos[:, rig.link_index(b)] - pos[:, rig.link_index(a)]
        ds = src[:, mocap.joint_index(m[b])] - src[:, mocap.joint_index(m[a])]
        cos = np.sum(dc * ds, -1) / np.linalg.norm(dc, axis=-1) / np.linalg.norm(ds, axis=-1)
        assert np.median(cos) > 0.98, (a, b)


def test_euler_continuity_and_gimbal():
    rng = np.random.default_rng(0)
    # A smooth path through gimbal lock (y = -90°) and past +-180° in x.
    t = np.linspace(0, 1, 200)
    angles = np.stack([np.radians(-170 + 340 * t), np.radians(-60 - 60 * t), np.radians(30 * np.sin(6 * t))], -1)
    q = quat_from_euler(angles, "XYZ")[:, None]
    out = euler_xyz_continuous(q)
    back = quat_from_euler(out[:, 0], "XYZ")
    dots = np.abs(np.sum(back * q[:, 0], -1))
    assert (dots > 1 - 1e-9).all()  # exact rotations
    assert np.abs(np.diff(out[:, 0], axis=0)).max() < 0.5  # continuous, no 2 pi jumps
    # Exactly at gimbal lock only x - z is defined: split the change evenly, stay exact.
    locked = np.stack([0.3 + 0.5 * t[:21], np.full(21, -np.pi / 2), 0.2 - 0.5 * t[:21]], -1)
    q = quat_from_euler(locked, "XYZ")[:, None]
    out = euler_xyz_continuous(q, start=locked[:1])
    assert np.abs(np.abs(np.sum(quat_from_euler(out[:, 0], "XYZ") * q[:, 0], -1)) - 1).max() < 1e-12
    assert np.abs(np.diff(out[:, 0], axis=0)).max() < 0.01
    r = quat_from_euler(rng.uniform(-3, 3, (50, 4, 3)), "XYZ")
    back = quat_from_euler(euler_xyz_continuous(r), "XYZ")
    assert (np.abs(np.sum(back * r, -1)) > 1 - 1e-9).all()


# ---------------------------------------------------------------- joint maps and errors


def test_unmapped_joints_raise_motion_error(takes, rig):
    mocap = takes["13_18_bvh"][0]
    renamed = [{"LeftUpLeg": "L_Thigh", "RightArm": "R_UpperArm"}.get(n, n) for n in mocap.joint_names]
    odd = dataclasses.replace(mocap, joint_names=renamed, source="odd_skeleton.bvh")
    with pytest.raises(MotionError) as err:
        retarget(odd, rig)
    text = str(err.value)
    assert "odd_skeleton.bvh" in text and "lhip" in text and "rshoulder" in text and "--joint-map" in text


def test_joint_map_file_overrides(tmp_path, takes, rig):
    mocap, reference, _ = takes["13_18_bvh"]
    renamed = [{"LeftUpLeg": "L_Thigh", "RightArm": "R_UpperArm"}.get(n, n) for n in mocap.joint_names]
    odd = dataclasses.replace(mocap, joint_names=renamed, source="odd_skeleton.bvh")
    path = tmp_path / "map.toml"
    path.write_text('[joints]\nlhip = "L_Thigh"\nrshoulder = "R_UpperArm"\n')
    clip, report = retarget(odd, rig, joint_map=path)
    assert report.joint_map["lhip"] == "L_Thigh"
    assert np.array_equal(clip.joint_q, reference.joint_q)
    bad = tmp_path / "bad.toml"
    bad.write_text('[joints]\nlhip = "NoSuchJoint"\n')
    with pytest.raises(MotionError, match="NoSuchJoint"):
        retarget(odd, rig, joint_map=bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('[joints]\nleftleg = "L_Thigh"\n')
    with pytest.raises(MotionError, match="leftleg"):
        retarget(odd, rig, joint_map=unknown)


def test_read_mocap_errors(tmp_path):
    with pytest.raises(MotionError, match="unknown motion file type"):
        read_mocap(tmp_path / "take.fbx")
    (tmp_path / "99_01.amc").write_text("1\n")
    with pytest.raises(MotionError, match="99.asf"):
        read_mocap(tmp_path / "99_01.amc")


# ---------------------------------------------------------------- clip files


def test_save_and_load_clips(tmp_path, takes):
    _, a, _ = takes["13_18_bvh"]
    b = Clip("tiny", 30.0, a.joint_q[:3], a.joint_qd[:3], a.joint_names, source="x", mirrored=True)
    path = tmp_path / "clips.data"
    save_clips(path, [a, b])
    back = load_clips(path)
    assert [c.name for c in back] == [a.name, "tiny"]
    for c, d in zip(back, [a, b]):
        assert np.array_equal(c.joint_q, d.joint_q) and np.array_equal(c.joint_qd, d.joint_qd)
        assert (c.fps, c.source, c.mirrored, c.joint_names) == (d.fps, d.source, d.mirrored, d.joint_names)
    assert back[0].info["retarget"]["joint_map"]["lhip"] == "LeftUpLeg"
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(MotionError, match="junk.npz"):
        load_clips(tmp_path / "junk.npz")
    with pytest.raises(MotionError, match="not found"):
        load_clips(tmp_path / "missing.npz")


def test_config_resample_rate(takes, rig):
    mocap = takes["13_18_bvh"][0]
    clip, _ = retarget(mocap, rig, config=MotionConfig(fps=60.0, ground_percentile=0.0))
    assert clip.fps == 60.0 and abs(clip.duration - (mocap.num_frames - 1) / mocap.fps) <= 1 / 60
    pos, rot, _, _ = forward_kinematics(rig, clip.joint_q)
    assert foot_heights(rig, pos, rot).min() == pytest.approx(0.0, abs=1e-9)


def test_lowpass_keeps_slow_motion_and_removes_jitter():
    from warpduel.motion.retarget import gaussian_lowpass, smooth_rotations

    t = np.arange(480) / 120.0
    slow = np.sin(2 * np.pi * 1.0 * t)[:, None]  # a 1 Hz swing survives
    jitter = 0.01 * np.where(np.arange(480) % 2, 1.0, -1.0)[:, None]  # 60 Hz marker jitter does not
    out = gaussian_lowpass(slow + jitter, 0.02 * 120)
    assert np.abs(out - slow)[20:-20].max() < 0.02 and np.abs(np.diff(out - slow, axis=0))[20:-20].max() < 1e-3
    np.testing.assert_allclose(gaussian_lowpass(np.ones((10, 3)), 2.0), 1.0)
    q = quat_from_euler(np.stack([np.zeros(50), np.linspace(0, 1, 50), np.zeros(50)], 1), "XYZ")
    q[::2] *= -1  # the same rotations with alternating signs
    s = smooth_rotations(q, 1.5)
    np.testing.assert_allclose(np.linalg.norm(s, axis=-1), 1.0, atol=1e-12)
    angle = 2 * np.arccos(np.clip(np.abs((s * q).sum(-1)), 0, 1))
    assert angle[5:-5].max() < 1e-3  # a steady turn is kept, signs no obstacle


def test_smoothing_lowers_reference_velocity_jitter(takes, rig):
    mocap = takes["13_18_bvh"][0]
    raw = takes["13_18_bvh"][1]
    smooth, _ = retarget(mocap, rig, config=MotionConfig(smooth_s=0.04))
    jump = [(np.diff(c.joint_qd[:, 6:], axis=0) ** 2).mean() for c in (raw, smooth)]
    assert jump[1] < 0.8 * jump[0]  # measured: 13_17 5.2 → 3.4 (rad/s)² per joint and frame
    pos_raw, _, _, _ = forward_kinematics(rig, raw.joint_q)
    pos_s, _, _, _ = forward_kinematics(rig, smooth.joint_q)
    assert np.abs(pos_raw - pos_s).max() < 0.1  # the motion itself stays


def test_every_frame_of_the_cmu_set_keeps_its_feet_on_the_floor():
    """No frame's foot deeper than the floor tolerance (1 cm) below the ground, for every take of
    ../shared/mocap (CMU 14_02 had a foot 6.3 cm deep where the clip's 1 % lift left it)."""
    from pathlib import Path

    import pytest

    from warpduel.motion.config import MotionConfig
    from warpduel.motion.retarget import foot_heights, read_mocap, retarget
    from warpduel.motion.rig import forward_kinematics, load_rig

    takes = sorted((Path(__file__).parents[2] / "shared" / "mocap" / "cmu_boxing" / "bvh").glob("*.bvh"))
    if not takes:
        pytest.skip("no ../shared/mocap/cmu_boxing beside the repository")
    rig, cfg = load_rig(), MotionConfig()
    for take in takes:
        clip, report = retarget(read_mocap(take), rig)
        pos, rot = forward_kinematics(rig, clip.joint_q)[:2]
        lowest = foot_heights(rig, pos, rot).min(axis=1)
        assert lowest.min() >= cfg.ground_clearance - cfg.floor_tolerance - 1e-6, (take.name, lowest.min())
        # the lift is smooth: no root jump between frames beyond what the take itself moves
        assert np.abs(np.diff(clip.joint_q[:, 2])).max() < 0.05, take.name

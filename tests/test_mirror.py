"""Left/right mirroring of clips (warpduel.motion.mirror)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import warpduel  # noqa: F401
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpduel.motion.clip import Clip
from warpduel.motion.mirror import mirror_clip, mirror_partner, with_mirrors
from warpduel.motion.quat import quat_from_axis_angle, quat_rotate
from warpduel.motion.retarget import read_mocap, retarget
from warpduel.motion.rig import forward_kinematics, load_rig

from tests.conftest import MOCAP, need_mocap

TAKE = MOCAP / "cmu_boxing" / "bvh" / "13_18.bvh"
REFLECT = np.array([1.0, -1.0, 1.0])
PSEUDO = np.array([-1.0, 1.0, -1.0])


@pytest.fixture(scope="module")
def rig():
    return load_rig("boxer.usda")


@pytest.fixture(scope="module")
def boxing_clip(rig):
    need_mocap(TAKE)
    return retarget(read_mocap(TAKE), rig)[0]


def random_clip(rig, frames=20, seed=0) -> Clip:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(frames, rig.coords))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    return Clip("random", 30.0, q, rng.normal(size=(frames, rig.dofs)), rig.joint_names, source="rng")


def test_mirror_twice_is_identity_exactly(rig, boxing_clip):
    for clip in (random_clip(rig), boxing_clip):
        once = mirror_clip(clip)
        twice = mirror_clip(once)
        assert once.mirrored and not twice.mirrored
        assert once.name == clip.name + "_mirror" and twice.name == clip.name
        assert np.array_equal(twice.joint_q, clip.joint_q)
        assert np.array_equal(twice.joint_qd, clip.joint_qd)
        assert not np.array_equal(once.joint_q, clip.joint_q)


def test_partners():
    names = ("lhip", "lowerback", "chest", "rhip", "relbow", "lelbow", "lowerneck")
    assert [mirror_partner(n, names) for n in names] == ["rhip", "lowerback", "chest", "lhip", "lelbow",
                                                         "relbow", "lowerneck"]


def test_mirrored_pose_is_the_reflected_pose(rig, boxing_clip):
    """FK of the mirrored clip = the reflected FK of the original with left and right swapped,
    for positions, orientations and velocities."""
    clip = boxing_clip
    m = mirror_clip(clip)
    pos, rot, vel, ang = forward_kinematics(rig, clip.joint_q[::10], clip.joint_qd[::10])
    mpos, mrot, mvel, mang = forward_kinematics(rig, m.joint_q[::10], m.joint_qd[::10])
    perm = [rig.link_index(mirror_partner(n, rig.link_names)) for n in rig.link_names]
    assert np.abs(mpos - pos[:, perm] * REFLECT).max() < 1e-9
    assert np.abs(mvel - vel[:, perm] * REFLECT).max() < 1e-9
    assert np.abs(mang - ang[:, perm] * PSEUDO).max() < 1e-9
    # Rotation M R M: quaternion (x, y, z, w) -> (-x, y, -z, w), up to sign.
    reflected = rot[:, perm] * np.array([-1.0, 1.0, -1.0, 1.0])
    assert np.abs(np.abs(np.sum(mrot * reflected, -1)) - 1.0).max() < 1e-9
    # The character's limits are mirror images, so a clip inside them stays inside.
    assert (m.angles >= rig.lower - 1e-12).all() and (m.angles <= rig.upper + 1e-12).all()
    assert [c.name for c in with_mirrors([clip])] == [clip.name, clip.name + "_mirror"]


def jab_clip(rig, frames=10) -> Clip:
    """A right jab from the rest pose: the right arm swings forward (-90° about y) in 1/3 s,
    facing a turned heading so that the mirror is not trivially about the character's own plane."""
    q = np.tile(rig.rest_q, (frames, 1))
    q[:, 3:7] = quat_from_axis_angle("Z", 0.4)
    j = rig.joint_names.index("rshoulder")
    q[:, 7 + 3 * j + 1] = np.linspace(0.0, -np.pi / 2, frames)
    qd = np.zeros((frames, rig.dofs))
    qd[:, 6 + 3 * j + 1] = -np.pi / 2 * 30.0 / (frames - 1)
    return Clip("jab", 30.0, q, qd, rig.joint_names)


def test_mirrored_right_jab_is_a_left_jab(rig):
    clip = jab_clip(rig)
    m = mirror_clip(clip)
    lw, rw = rig.link_index("lwrist"), rig.link_index("rwrist")
    pos, rot, vel, _ = forward_kinematics(rig, clip.joint_q, clip.joint_qd)
    mpos, mrot, mvel, _ = forward_kinematics(rig, m.joint_q, m.joint_qd)

    def forward(p, r):  # displacement from the root along the character's own facing direction
        heading = quat_rotate(r[:, 0], [1.0, 0.0, 0.0]) * np.array([1.0, 1.0, 0.0])
        heading /= np.linalg.norm(heading, axis=-1, keepdims=True)
        return np.sum((p - p[:, :1]) * heading[:, None], -1)

    # Original: the right hand goes forward fast, the left stays.
    fwd, mfwd = forward(pos, rot), forward(mpos, mrot)
    assert fwd[-1, rw] - fwd[0, rw] > 0.4 and abs(fwd[-1, lw] - fwd[0, lw]) < 1e-9
    # Mirror: the left hand does it, the right stays; the left wrist moves fast.
    assert mfwd[-1, lw] - mfwd[0, lw] > 0.4 and abs(mfwd[-1, rw] - mfwd[0, rw]) < 1e-9
    assert np.linalg.norm(mvel[:, lw], axis=-1).max() > 3.0 and np.abs(mvel[:, rw]).max() < 1e-9
    # And its trajectory is the reflection of the right wrist's.
    assert np.abs(mpos[:, lw] - pos[:, rw] * REFLECT).max() < 1e-12
    # The left arm is the character's left: +y side of its facing frame.
    yaw = -0.4
    side = -np.sin(yaw) * (mpos[:, lw, 0] - mpos[:, 0, 0]) + np.cos(yaw) * (mpos[:, lw, 1] - mpos[:, 0, 1])
    assert (side > 0.1).all()

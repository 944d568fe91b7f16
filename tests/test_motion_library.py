"""The device motion library (warpduel.motion.library, kernels/motion.py) against numpy and
against the simulator's own body-state kernel."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import warpduel  # noqa: F401
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warp as wp

from warpduel.config import WorldConfig, sport_config
from warpduel.errors import WarpduelError
from warpduel.motion.clip import Clip
from warpduel.motion.library import MotionLibrary
from warpduel.motion.mirror import mirror_clip
from warpduel.motion.quat import quat_conj, quat_from_axis_angle, quat_mul, quat_rotate, quat_slerp
from warpduel.motion.retarget import read_mocap, retarget
from warpduel.motion.rig import forward_kinematics, load_rig

from tests.conftest import MOCAP, need_mocap

BOXING = sport_config("boxing")

TAKE = MOCAP / "cmu_boxing" / "bvh" / "13_18.bvh"
WORLDS = 4
TOL = 1e-4  # float32 device arrays vs float64 numpy


@pytest.fixture(scope="module")
def rig():
    return load_rig("boxer.usda")


@pytest.fixture(scope="module")
def clips(rig):
    need_mocap(TAKE)
    boxing = retarget(read_mocap(TAKE), rig)[0]
    still = Clip("still", 30.0, rig.rest_q[None], np.zeros((1, rig.dofs)), rig.joint_names)  # one frame
    rng = np.random.default_rng(1)
    q = np.tile(rig.rest_q, (7, 1))
    q[:, 7:] = rng.uniform(-0.5, 0.5, (7, 3 * len(rig.joint_names)))
    q[:, 3:7] = quat_from_axis_angle("Z", np.linspace(0, 3.0, 7))  # turns fast: slerp matters
    wiggle = Clip("wiggle", 15.0, q, rng.normal(size=(7, rig.dofs)), rig.joint_names)
    return [boxing, mirror_clip(boxing), still, wiggle]


@pytest.fixture(scope="module")
def lib(clips, rig):
    return MotionLibrary(clips, rig, device="cpu", seed=123)


@pytest.fixture(scope="module")
def world():
    from warpduel.world import DuelWorld

    return DuelWorld(WorldConfig(sport=BOXING, worlds=WORLDS, players=1), device="cpu")


# ---------------------------------------------------------------- numpy reference


def frame_pair(lib, c, t):
    start, frames, fps = int(lib.starts[c]), int(lib.frames[c]), float(lib.fps[c])
    u = np.clip(t, 0.0, (frames - 1) / fps) * fps
    i0 = min(int(np.floor(u)), frames - 1)
    return start + i0, start + min(i0 + 1, frames - 1), float(np.clip(u - i0, 0.0, 1.0))


def numpy_body_state(lib, c, t):
    h = lib.host
    f0, f1, a = frame_pair(lib, c, t)
    lerp = lambda k: (1 - a) * h[k][f0] + a * h[k][f1]  # noqa: E731
    pos, vel, ang = lerp("pos"), lerp("vel"), lerp("ang")
    rot = quat_slerp(h["rot"][f0], h["rot"][f1], np.full(lib.links, a))
    fwd = quat_rotate(rot[0], [1.0, 0.0, 0.0])
    inv = quat_conj(quat_from_axis_angle("Z", np.arctan2(fwd[1], fwd[0])))
    origin = np.array([pos[0, 0], pos[0, 1], 0.0])
    q = quat_mul(inv, rot)
    q = np.where(q[:, 3:] < 0, -q, q)
    per_link = np.concatenate([quat_rotate(inv, pos - origin), q, quat_rotate(inv, vel), quat_rotate(inv, ang)], 1)
    com = quat_rotate(inv, lerp("com") - origin)
    return np.concatenate([per_link.reshape(-1), com, quat_rotate(inv, lerp("com_vel"))])


def numpy_joint_state(lib, c, t):
    h = lib.host
    f0, f1, a = frame_pair(lib, c, t)
    q = (1 - a) * h["joint_q"][f0] + a * h["joint_q"][f1]
    q[3:7] = quat_slerp(h["joint_q"][f0, 3:7], h["joint_q"][f1, 3:7], a)
    return q, (1 - a) * h["joint_qd"][f0] + a * h["joint_qd"][f1]


def queries(lib, n=64, seed=7):
    """Random (clip, time) pairs plus every clip's ends, before the start and past the end."""
    rng = np.random.default_rng(seed)
    clip = rng.integers(0, lib.num_clips, n)
    time = rng.uniform(-0.3, lib.durations[clip] + 0.3)
    for c, d in enumerate(lib.durations):
        clip = np.concatenate([clip, [c] * 5])
        time = np.concatenate([time, [0.0, d, d + 1.0, -1.0, d / 2]])
    return clip, time.astype(np.float32)


# ---------------------------------------------------------------- tests


def test_fk_matches_newton(rig, world, clips):
    import newton

    rng = np.random.default_rng(0)
    q = np.concatenate([clips[0].joint_q[[0, 300]], clips[3].joint_q[[2, 5]]])
    qd = rng.normal(size=(WORLDS, rig.dofs))
    state = world.model.state()
    newton.eval_fk(world.model, wp.array(q.reshape(-1).astype(np.float32), dtype=wp.float32),
                   wp.array(qd.reshape(-1).astype(np.float32), dtype=wp.float32), state)
    body_q = state.body_q.numpy().reshape(WORLDS, rig.num_links, 7)
    body_qd = state.body_qd.numpy().reshape(WORLDS, rig.num_links, 6)
    pos, rot, vel, ang = forward_kinematics(rig, q.astype(np.float32), qd.astype(np.float32))
    assert np.abs(body_q[..., :3] - pos).max() < 1e-5
    assert np.abs(np.abs(np.sum(body_q[..., 3:] * rot, -1)) - 1).max() < 1e-5
    assert np.abs(body_qd[..., :3] - vel).max() < 1e-5
    assert np.abs(body_qd[..., 3:] - ang).max() < 1e-5


def test_device_sampling_matches_numpy(lib):
    clip, time = queries(lib)
    out, facing = lib.body_state(clip, time)
    got = out.numpy()
    assert got.shape == (len(clip), lib.body_state_dim) == (len(clip), 266)
    want = np.stack([numpy_body_state(lib, c, t) for c, t in zip(clip, time)])
    err = np.abs(got - want).max()
    assert err < TOL, err
    # Facing frames sit on the ground under the reference root.
    f = facing.numpy()
    assert np.abs(f[:, 2]).max() == 0.0


def test_future_blocks(lib):
    clip, time = queries(lib, n=16, seed=3)
    fut, _ = lib.future_body_states(clip, time)
    assert fut.shape == (len(clip), 2 * lib.body_state_dim)
    fut = fut.numpy()
    for k, dt in enumerate(lib.config.future_offsets):
        block = fut[:, k * lib.body_state_dim:(k + 1) * lib.body_state_dim]
        now, _ = lib.body_state(clip, time + np.float32(dt))
        assert np.array_equal(block, now.numpy())
        want = np.stack([numpy_body_state(lib, c, t + np.float32(dt)) for c, t in zip(clip, time)])
        assert np.abs(block - want).max() < TOL


def test_joint_state_sampling_and_mask(lib):
    clip, time = queries(lib, n=32, seed=5)
    q, qd = lib.joint_state(clip, time)
    want = [numpy_joint_state(lib, c, t) for c, t in zip(clip, time)]
    assert np.abs(q.numpy() - np.stack([w[0] for w in want])).max() < TOL
    assert np.abs(qd.numpy() - np.stack([w[1] for w in want])).max() < TOL
    mask = np.arange(len(clip)) % 3 == 0
    q2 = wp.full((len(clip), q.shape[1]), 7.0, dtype=wp.float32, device="cpu")
    qd2 = wp.full((len(clip), qd.shape[1]), 7.0, dtype=wp.float32, device="cpu")
    lib.joint_state(clip, time, mask=mask, q_out=q2, qd_out=qd2)
    assert np.array_equal(q2.numpy()[mask], q.numpy()[mask]) and (q2.numpy()[~mask] == 7.0).all()
    assert np.array_equal(qd2.numpy()[mask], qd.numpy()[mask]) and (qd2.numpy()[~mask] == 7.0).all()


def test_reference_equals_simulator_body_state(lib, world, clips):
    """world.reset to a frame's joint state -> the simulator's body-state kernel gives the
    library's reference body state at that frame's time (the two code paths agree)."""
    cases = [(0, 0), (0, 417), (1, 749), (3, 6)]  # (clip, frame); 749 and 6 are last frames
    clip = np.array([c for c, _ in cases])
    time = np.array([f / clips[c].fps for c, f in cases], dtype=np.float32)
    q = np.stack([clips[c].joint_q[f] for c, f in cases])
    qd = np.stack([clips[c].joint_qd[f] for c, f in cases])
    world.reset(np.ones(WORLDS, bool), q[:, None], qd[:, None])
    ref, facing = lib.body_state(clip, time)
    err = np.abs(world.body_state.numpy() - ref.numpy()).max()
    assert err < TOL, err
    assert np.abs(world.facing.numpy() - facing.numpy()).max() < TOL
    # Reference-state init straight from the device sample gives the same state.
    q_dev, qd_dev = lib.joint_state(clip, time)
    world.reset(np.ones(WORLDS, bool), q_dev.numpy()[:, None], qd_dev.numpy()[:, None])
    assert np.abs(world.body_state.numpy() - ref.numpy()).max() < TOL


def test_draws_are_seeded_and_in_range(lib):
    lib.reset_rng(99)
    a = [x.numpy().copy() for x in lib.draw(4000)]
    b = [x.numpy().copy() for x in lib.draw(4000)]
    lib.reset_rng(99)
    a2 = [x.numpy() for x in lib.draw(4000)]
    assert all(np.array_equal(x, y) for x, y in zip(a, a2))
    assert not np.array_equal(a[1], b[1])
    clip, time = a
    assert clip.min() >= 0 and clip.max() < lib.num_clips
    assert (time >= 0).all() and (time < lib.durations[clip] + 1e-6).all()
    assert not (clip == 2).any()  # the one-frame clip has no duration to start in
    share = np.bincount(clip, minlength=lib.num_clips) / len(clip)
    assert np.abs(share - lib.durations / lib.durations.sum()).max() < 0.03
    # A masked draw writes only the masked rows, and those rows get the same values as unmasked.
    lib.reset_rng(5)
    full = [x.numpy().copy() for x in lib.draw(16)]
    lib.reset_rng(5)
    mask = np.arange(16) % 2 == 1
    c_buf = wp.full(16, -1, dtype=wp.int32, device="cpu")
    t_buf = wp.full(16, -1.0, dtype=wp.float32, device="cpu")
    lib.draw(mask=mask, clip=c_buf, time=t_buf)
    assert np.array_equal(c_buf.numpy()[mask], full[0][mask]) and (c_buf.numpy()[~mask] == -1).all()
    assert np.array_equal(t_buf.numpy()[mask], full[1][mask])


def test_library_rejects_foreign_clips(rig, clips):
    bad = Clip("other", 30.0, clips[2].joint_q, clips[2].joint_qd, tuple(reversed(rig.joint_names)))
    with pytest.raises(WarpduelError, match="retarget"):
        MotionLibrary([bad], rig, device="cpu")
    with pytest.raises(WarpduelError, match="clip index"):
        MotionLibrary(clips[:1], rig, device="cpu").body_state([1], [0.0])

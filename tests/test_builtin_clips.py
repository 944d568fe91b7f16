"""The built-in boxing and fencing clips (warpduel.motion.builtin): enough of them, every skill,
legs solved onto the authored feet, feet on the ground, mirrorable, and a jab / lunge that look
like one."""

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

from warpduel.errors import WarpduelError
from warpduel.motion import builtin, clip_solver, leg_ik
from warpduel.motion.keyframes import pchip, sequence
from warpduel.motion.mirror import mirror_clip, with_mirrors
from warpduel.motion.quat import quat_conj, quat_from_matrix, quat_mul, quat_rotate, quat_to_matrix, quat_to_rotvec
from warpduel.motion.retarget import foot_heights
from warpduel.motion.rig import forward_kinematics, load_rig

SPORTS = ("boxing", "fencing")
CHARACTER = {"boxing": "boxer.usda", "fencing": "fencer.usda"}
STANCE_SPEED = 0.2  # m/s: a foot slower than this is standing (as tests/test_retarget.py)


@pytest.fixture(scope="module")
def rigs():
    return {s: load_rig(CHARACTER[s]) for s in SPORTS}  # the USD as Newton imports it


@pytest.fixture(scope="module")
def clips():
    return {s: builtin.builtin_clips(s) for s in SPORTS}


@pytest.fixture(scope="module")
def fk(clips, rigs):
    """(clip, pos, rot) for every clip and its mirrored copy."""
    return {s: [(c, *forward_kinematics(rigs[s], c.joint_q)[:2]) for c in with_mirrors(clips[s])] for s in SPORTS}


def _segments(clip, name):
    return [(int(round(a * clip.fps)), int(round(b * clip.fps))) for n, a, b, *_ in clip.info["skills"] if n == name]


@pytest.mark.parametrize("sport", SPORTS)
def test_builtin_rig_is_the_shipped_character(rigs, sport):
    a, b = builtin.builtin_rig(sport), rigs[sport]
    assert a.link_names == b.link_names and a.joint_types == b.joint_types and a.joint_names == b.joint_names
    for name in ("parents", "parent_pos", "parent_rot", "child_pos", "child_rot", "axes", "coord_start",
                 "dof_start", "body_com", "body_mass", "lower", "upper", "rest_q"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.allclose(x, y, atol=1e-6), name
    assert a.foot_corners.keys() == b.foot_corners.keys()
    for k in a.foot_corners:
        assert np.allclose(a.foot_corners[k], b.foot_corners[k], atol=1e-6)


@pytest.mark.parametrize("sport", SPORTS)
def test_durations_and_skills(clips, rigs, sport):
    cs = clips[sport]
    assert sum(c.duration for c in cs) >= 60.0
    assert all(10.0 <= c.duration <= 30.0 for c in cs)  # as the paper's: clips of 10-30 s
    seconds = builtin.skill_seconds(cs)
    assert set(builtin.SKILLS[sport]) <= set(seconds), seconds
    assert all(seconds[s] > 0.5 for s in builtin.SKILLS[sport])
    for c in cs:
        assert c.fps == 30.0 and c.source == f"builtin:{sport}" and not c.mirrored
        assert c.joint_names == rigs[sport].joint_names
        assert c.joint_q.shape == (c.num_frames, 58) and c.joint_qd.shape == (c.num_frames, 57)
        assert np.isfinite(c.joint_q).all() and np.isfinite(c.joint_qd).all()
        rq = c.joint_q[:, 3:7]
        assert np.allclose(np.linalg.norm(rq, axis=1), 1.0) and (np.sum(rq[1:] * rq[:-1], axis=1) > 0).all()
        # segments tile the clip
        segs = c.info["skills"]
        assert segs[0][1] == 0.0 and abs(segs[-1][2] - c.duration) < 1.0 / c.fps
        assert all(abs(a[2] - b[1]) < 1e-6 for a, b in zip(segs[:-1], segs[1:]))


# The shipped clips: (name, frames, sum |joint_q|, sum |joint_qd|).
FINGERPRINT = {
    "boxing": [("boxing_rounds_a", 577, 9010.901943, 8034.614492), ("boxing_rounds_b", 543, 8309.36259, 7049.633026),
               ("boxing_rounds_c", 572, 8755.73004, 8358.040646), ("boxing_rounds_d", 571, 9011.484362, 5971.723937)],
    "fencing": [("fencing_bout_a", 546, 9323.586265, 4753.47969), ("fencing_bout_b", 549, 9375.772927, 4202.948988),
                ("fencing_bout_c", 642, 10845.123923, 6638.449124), ("fencing_bout_d", 577, 9879.157662, 5179.42025)],
}


@pytest.mark.parametrize("sport", SPORTS)
def test_clips_match_their_fingerprint(clips, sport):
    """Pins the clips, so a change of the keyframe engine or the pose tables that was meant to
    be a refactor fails. Sums with a tolerance, not a hash of the bytes: the same numpy on the
    same machine gives clips ~4e-16 apart when NPY_DISABLE_CPU_FEATURES makes it dispatch to
    other SIMD kernels, as another CPU would. If the motion was changed on purpose (or a numpy
    upgrade changed the seeded programs' random stream), update the numbers."""
    got = [(c.name, c.num_frames, float(np.abs(c.joint_q).sum()), float(np.abs(c.joint_qd).sum()))
           for c in clips[sport]]
    for g, want in zip(got, FINGERPRINT[sport]):
        assert g[:2] == want[:2] and np.allclose(g[2:], want[2:], rtol=1e-9, atol=0.0), (g, want)
    assert len(got) == len(FINGERPRINT[sport])


@pytest.mark.parametrize("sport", SPORTS)
def test_deterministic_and_fast(clips, sport):
    t = time.perf_counter()
    again = builtin.builtin_clips(sport)
    elapsed = time.perf_counter() - t
    assert elapsed < 3.0, elapsed  # ~0.6 s on an idle CPU; generous for a busy test machine
    for a, b in zip(clips[sport], again):
        assert a.name == b.name and np.array_equal(a.joint_q, b.joint_q) and np.array_equal(a.joint_qd, b.joint_qd)
    with pytest.raises(WarpduelError, match="unknown sport"):
        builtin.builtin_clips("curling")


def _ik_residual(rig, targets, q):
    """Largest ankle position (m) and foot rotation (rad) error of the pose ``q`` against the
    solver's foot targets, after the ground correction's per-frame shift (the lowest point of
    the targeted feet goes to z = 0)."""
    legs = leg_ik.legs(rig)
    corners = {s: rig.foot_corners[legs[s].ankle] for s in targets}
    lowest = np.min([(a[:, None] + quat_rotate(fq[:, None], corners[s]))[..., 2].min(axis=1)
                     for s, (a, fq) in targets.items()], axis=0)
    pos, rot = forward_kinematics(rig, q)[:2]
    dp = dr = 0.0
    for s, (ankle, foot_q) in targets.items():
        want = ankle - lowest[:, None] * np.array([0.0, 0.0, 1.0])
        dp = max(dp, np.linalg.norm(pos[:, legs[s].ankle] - want, axis=-1).max())
        dr = max(dr, np.linalg.norm(quat_to_rotvec(quat_mul(rot[:, legs[s].ankle], quat_conj(foot_q))), axis=-1).max())
    return dp, dr


@pytest.mark.parametrize("sport", SPORTS)
def test_leg_ik_reaches_the_authored_feet(clips, sport):
    """The solver's residual. Unclipped, forward kinematics of the solved legs lands every ankle
    on its target and turns every foot to its authored attitude to float precision (got ~1e-15
    m, ~1e-15 rad); so a wrong IK (knee angle, hip frame, root lowering, Euler conversion)
    fails. The shipped clips are clipped to the joint limits, which costs the fencer's feet up
    to ~1.6 cm and 3 degrees: bounded here, and so is the limit excess the swivel choice keeps
    small."""
    rig, motion = builtin.builtin_rig(sport), builtin.MOTIONS[sport]
    for clip, (name, skills) in zip(clips[sport], builtin.builtin_programs(sport)):
        assert clip.name == name
        timeline = sequence(motion.stance, skills)
        targets = clip_solver.foot_targets(rig, timeline, motion.layers)
        q, _, _ = clip_solver.solve_clip(rig, timeline, motion.layers, clip_to_limits=False)
        dp, dr = _ik_residual(rig, targets, q)
        assert dp < 1e-9 and dr < 1e-9, (name, dp, dr)
        dp, dr = _ik_residual(rig, targets, clip.joint_q)
        assert dp < 0.025 and dr < np.radians(4.0), (name, dp, dr)
        excess = clip.info["solve"]["limit_excess_deg"]
        assert max((max(e) for e in excess.values()), default=0.0) < 4.0, (name, excess)


@pytest.mark.parametrize("sport", SPORTS)
def test_feet_on_the_ground(fk, rigs, sport):
    rig = rigs[sport]
    feet = sorted(rig.foot_corners)
    for c, pos, rot in fk[sport]:
        h = foot_heights(rig, pos, rot)  # (F, 2) lowest foot-box point per foot
        speed = np.linalg.norm(np.gradient(pos[:, feet], 1.0 / c.fps, axis=0), axis=-1)
        stance = speed < STANCE_SPEED
        assert stance.mean() > 0.6, c.name
        assert h.min() > -0.01, c.name
        assert np.abs(h[stance]).max() < 0.02, c.name
        assert np.abs(h.min(axis=1)).max() < 0.005, c.name  # always one foot down (no jumps authored)
        # planted feet stay put: a foot on the ground barely moves horizontally
        v_xy = np.linalg.norm(np.gradient(pos[:, feet, :2], 1.0 / c.fps, axis=0), axis=-1)
        assert np.median(v_xy[h < 0.003]) < 0.01, c.name


@pytest.mark.parametrize("sport", SPORTS)
def test_velocities_follow_newton_convention(clips, rigs, sport):
    """As retargeted clips: root COM linear + world angular velocity, then angle rates."""
    rig = rigs[sport]
    c = clips[sport][0]
    pos, rot, vel, ang = forward_kinematics(rig, c.joint_q, c.joint_qd)
    dt = 1.0 / c.fps
    com = pos + quat_rotate(rot, rig.body_com)
    lin_fd = (com[2:] - com[:-2]) / (2 * dt)
    ang_fd = quat_to_rotvec(quat_mul(rot[2:], quat_conj(rot[:-2]))) / (2 * dt)
    assert np.median(np.linalg.norm(lin_fd - vel[1:-1], axis=-1)) < 0.02
    assert np.median(np.linalg.norm(ang_fd - ang[1:-1], axis=-1)) < 0.05
    assert np.allclose(c.joint_qd[1:-1, 6:], (c.joint_q[2:, 7:] - c.joint_q[:-2, 7:]) / (2 * dt))


def _glove(rig, pos, side):
    w, e = pos[:, rig.link_index(f"{side}wrist")], pos[:, rig.link_index(f"{side}elbow")]
    return w + 0.06 * (w - e) / np.linalg.norm(w - e, axis=-1, keepdims=True)


def test_jab_and_cross_reach_forward(fk, rigs):
    """The lead (left) glove moves > 0.3 m forward relative to the chest in a jab; the rear one in
    a cross. Mirrored (southpaw) copies swap the hands."""
    rig = rigs["boxing"]
    jabs = crosses = 0
    for c, pos, _ in fk["boxing"]:
        lead, rear = ("r", "l") if c.mirrored else ("l", "r")
        chest = pos[:, rig.link_index("chest")]
        for skill, side in (("jab", lead), ("cross", rear)):
            fwd = (_glove(rig, pos, side) - chest)[:, 0]  # the boxer faces +X
            for f0, f1 in _segments(c, skill):
                assert fwd[f0:f1 + 1].max() - fwd[f0] > 0.3, (c.name, skill, f0)
                jabs += skill == "jab"
                crosses += skill == "cross"
    assert jabs >= 8 and crosses >= 8


def test_hook_swings_across(fk, rigs):
    """A lead hook: the glove at shoulder height, elbow out, swinging towards the centre line."""
    rig = rigs["boxing"]
    for c, pos, _ in fk["boxing"]:
        if c.mirrored:
            continue
        glove, elbow = _glove(rig, pos, "l"), pos[:, rig.link_index("lelbow")]
        shoulder = pos[:, rig.link_index("lshoulder")]
        for f0, f1 in _segments(c, "hook"):
            k = f0 + int(np.argmin(glove[f0:f1 + 1, 1] - pos[f0:f1 + 1, 0, 1]))  # glove furthest right
            assert abs(elbow[k, 2] - shoulder[k, 2]) < 0.15  # elbow raised to shoulder height
            assert glove[f0, 1] - glove[k, 1] > 0.1  # swung across


def test_lunge_moves_forward_with_front_knee_bent(fk, rigs):
    rig = rigs["fencing"]
    n = 0
    for c, pos, _ in fk["fencing"]:
        front = "lknee" if c.mirrored else "rknee"
        knee = c.angles[:, rig.joint_names.index(front), 1]
        hand = "lwrist" if c.mirrored else "rwrist"
        arm = pos[:, rig.link_index(hand)] - pos[:, rig.link_index(hand.replace("wrist", "elbow"))]
        blade = arm / np.linalg.norm(arm, axis=-1, keepdims=True)  # the blade continues the forearm
        for f0, f1 in _segments(c, "lunge"):
            assert c.joint_q[f1, 0] - c.joint_q[f0, 0] > 0.4, (c.name, f0)
            assert knee[f1] > np.radians(45.0) and knee[f1] > knee[f0] + np.radians(5.0)
            assert blade[f1, 0] > 0.9 and abs(blade[f1, 2]) < 0.35  # arm extended, blade levelled
            n += 1
    assert n >= 8


def test_footwork_travels_and_returns(clips):
    """Advances, retreats and steps move the stance; the clips stay in the ring / on the piste."""
    for sport, box in (("boxing", 1.5), ("fencing", 2.5)):
        for c in clips[sport]:
            x, y = c.joint_q[:, 0], c.joint_q[:, 1]
            assert np.ptp(x) > 0.3 and np.abs(x).max() < box and np.abs(y).max() < box


@pytest.mark.parametrize("sport", SPORTS)
def test_mirrored_copies(clips, sport):
    for c in clips[sport]:
        m = mirror_clip(c)
        assert m.mirrored and m.name == c.name + "_mirror" and m.info["skills"] == c.info["skills"]
        back = mirror_clip(m)
        assert np.array_equal(back.joint_q, c.joint_q) and np.array_equal(back.joint_qd, c.joint_qd)
        assert np.allclose(m.joint_q[:, 1], -c.joint_q[:, 1])


def test_pchip_is_monotone_and_smooth():
    t = np.array([0.0, 0.3, 0.5, 1.0, 1.2])
    v = np.array([[0.0], [0.0], [1.0], [1.0], [0.2]])
    s = np.linspace(0, 1.2, 241)
    y = pchip(t, v, s)[:, 0]
    assert y.min() >= 0.0 and y.max() <= 1.0  # no overshoot
    assert np.all(y[s <= 0.3] == 0.0) and np.allclose(y[(s >= 0.5) & (s <= 1.0)], 1.0)  # holds stay put
    assert np.abs(np.diff(y, 2)).max() < 0.01  # C1: no kinks


def test_quat_from_matrix_inverts_quat_to_matrix():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(2000, 4))
    q[:4] = np.eye(4)  # the axis-aligned cases of each Shepperd branch
    q[4:8] = [[1, 1, 0, 0], [0, 1, 1, 0], [1, 0, 1, 0], [0, 0, 1, -1]]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(q[:, 3:] < 0, -q, q)  # the w >= 0 representative
    back = quat_from_matrix(quat_to_matrix(q))
    assert np.abs(back - q).max() < 1e-12 and (back[:, 3] >= 0).all()

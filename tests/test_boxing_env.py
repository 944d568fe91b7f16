"""Boxing env on CPU: reward terms against numpy references on constructed states, observation
frames (swapping the players swaps their observations), a scripted punch, falls, resume.

One env (3 worlds) is built for the whole module; most tests drive the kernels with constructed
inputs (no physics step), a few step the real simulation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from tests.conftest import PUNCH_DISTANCE
from warpduel.envs.boxing import BoxingEnv
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.kernels import competition as K
from warpduel.motion.clip import Clip
from warpduel.motion.quat import quat_mul, quat_rotate

E = 3
DT = 1.0 / 30.0


JOINTS = ("lhip", "lknee", "lankle", "lowerback", "upperback", "chest", "lclavicle", "lshoulder", "lelbow",
          "lowerneck", "upperneck", "rclavicle", "rshoulder", "relbow", "rhip", "rknee", "rankle")
CLIP_YAW = 1.0  # the clip's actor stands somewhere else, turned: resets must re-place it


def _guard_clip(seconds: float = 4.0) -> Clip:
    """A still reference, rest pose but the left arm half raised, at (3, 2) heading 1 rad."""
    from warpduel.skeleton import ROOT_HEIGHT

    frames = int(seconds * 30)
    q = np.zeros((frames, 58), np.float32)
    q[:, 0:3] = (3.0, 2.0, ROOT_HEIGHT - 0.005)
    q[:, 3:7] = yaw_quat(CLIP_YAW)
    q[:, 7 + 3 * JOINTS.index("lshoulder") + 1] = -0.7
    qd = np.zeros((frames, 57), np.float32)
    qd[:, 0] = 0.3  # root moving along the clip's world +x, i.e. 1 rad right of its heading
    return Clip(name="guard", fps=30.0, joint_q=q, joint_qd=qd, joint_names=JOINTS, source="test")


@pytest.fixture(scope="module")
def env():
    cfg = BoxingConfig(start_distance=PUNCH_DISTANCE, start_jitter_pos=0.0, start_jitter_yaw=0.0, start_pair_yaw=0.0)
    return BoxingEnv(num_envs=E, device="cpu", seed=2, config=cfg, clips=[_guard_clip()])


# ---------------------------------------------------------------- helpers shared with test_fencing_env
def yaw_quat(yaw):
    yaw = np.asarray(yaw, np.float64)
    return np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], -1)


def set_joint_state(env, q, qd):
    env.world.reset(np.ones(env.num_envs, bool), q.astype(np.float32), qd.astype(np.float32))


def place(env, xy, yaw, rng=None, joint_noise=0.0, qd_noise=0.0):
    """Rest pose with roots at ``xy`` (E, 2, 2) and headings ``yaw`` (E, 2); optional random joint
    angles and joint velocities (so links move and point velocities are non-trivial)."""
    q, qd = env.world.default_joint_state()
    q[..., 0:2] = xy
    q[..., 3:7] = yaw_quat(yaw)
    if rng is not None:
        q[..., 7:] += rng.uniform(-joint_noise, joint_noise, q[..., 7:].shape)
        qd[...] = rng.uniform(-qd_noise, qd_noise, qd.shape)
    set_joint_state(env, q, qd)
    return q, qd


def segment_distance_ref(a0, a1, b0, b1, n=401):
    s = np.linspace(0.0, 1.0, n)[:, None]
    pa = a0 + s * (a1 - a0)
    pb = b0 + s * (b1 - b0)
    return np.sqrt(((pa[:, None, :] - pb[None, :, :]) ** 2).sum(-1)).min()


def shape_cores_world(env, shapes):
    """World-frame core segment and radius of each model shape (numpy, from the model arrays)."""
    m = env.world.model
    bq = env.world.state_0.body_q.numpy().astype(np.float64)
    out = {}
    for s in shapes:
        b = m.shape_body.numpy()[s]
        tf = m.shape_transform.numpy()[s].astype(np.float64)
        scale = m.shape_scale.numpy()[s]
        kind = m.shape_type.numpy()[s]
        half = scale[1] if kind == 4 else 0.0  # capsule: half height along its local Z
        ends = [tf[:3] + quat_rotate(tf[3:7], np.array([0.0, 0.0, z])) for z in (-half, half)]
        world = [bq[b, :3] + quat_rotate(bq[b, 3:7], e) for e in ends]
        out[s] = (world[0], world[1], float(scale[0]), b)
    return out


def close_distance_ref(env, w, p):
    """min over own strikers × opponent targets of (segment distance − radii), clamped at 0."""
    lay = env.world.layout
    bpw = lay.bodies_per_world

    def owner(body):
        return body // bpw, (body % bpw) // lay.links

    strikers = shape_cores_world(env, env.world.striker_shapes)
    targets = shape_cores_world(env, env.world.target_shapes)
    d = np.inf
    for a0, a1, ra, ba in strikers.values():
        if owner(ba) != (w, p):
            continue
        for b0, b1, rb, bb in targets.values():
            if owner(bb) != (w, 1 - p):
                continue
            d = min(d, segment_distance_ref(a0, a1, b0, b1) - ra - rb)
    return max(d, 0.0)


def mirror_swap(env):
    """Turn the whole state of every world by π about the arena centre and exchange the two
    players' bodies, so player 0 stands where player 1 stood (seen from its own arena end)."""
    w = env.world
    lay = w.layout
    L, bpw = lay.links, lay.bodies_per_world
    bq = w.state_0.body_q.numpy().astype(np.float64).reshape(env.num_envs, bpw, 7)
    bqd = w.state_0.body_qd.numpy().astype(np.float64).reshape(env.num_envs, bpw, 6)
    rot = np.diag([-1.0, -1.0, 1.0])
    qz = np.array([0.0, 0.0, 1.0, 0.0])
    new_q, new_qd = bq.copy(), bqd.copy()
    for p in range(2):
        src = slice((1 - p) * L, (2 - p) * L)
        dst = slice(p * L, (p + 1) * L)
        new_q[:, dst, :3] = bq[:, src, :3] @ rot.T
        new_q[:, dst, 3:7] = quat_mul(np.broadcast_to(qz, bq[:, src, 3:7].shape), bq[:, src, 3:7])
        new_qd[:, dst, :3] = bqd[:, src, :3] @ rot.T
        new_qd[:, dst, 3:6] = bqd[:, src, 3:6] @ rot.T
    w.state_0.body_q.assign(new_q.reshape(-1, 7).astype(np.float32))
    w.state_0.body_qd.assign(new_qd.reshape(-1, 6).astype(np.float32))
    w.compute_body_state()
    if env.TRIGGER_COL >= 0:
        g = env._game.numpy()
        c = env.TRIGGER_COL
        g[:, [c, c + 1]] = g[:, [c + 1, c]]
        env._game.assign(g)
    env._observe()


def terms(env) -> np.ndarray:
    return env._terms.numpy().reshape(env.num_envs, 2, -1).copy()


def judge(env, force, fallen=None, dist=None, near_edge=None):
    """One judge step on constructed inputs (E, 2) — no physics."""
    R = 2 * env.num_envs
    env.world.strike_force.assign(np.asarray(force, np.float32).reshape(R))
    env.world.fallen.assign(np.zeros(R, np.int32) if fallen is None else np.asarray(fallen, np.int32).reshape(R))
    env._player_dist.assign(np.full(R, 2.0, np.float32) if dist is None else
                            np.repeat(np.asarray(dist, np.float32), 2))
    env._near_edge.assign(np.zeros(R, np.int32) if near_edge is None else
                          np.asarray(near_edge, np.int32).reshape(R))
    env._judge()
    return terms(env)


# ---------------------------------------------------------------- tests
def test_protocol_shapes_and_layout(env):
    obs = env.reset()
    layout = env.obs_layout()
    assert [b for b, _, _ in layout] == ["body_state", "p_arena", "d_arena", "p_op_v_op", "striker_rel", "target_rel"]
    assert [n for _, n, _ in layout] == [266, 2, 2, 120, 2 * (7 + 2) * 6, 7 * 2 * 6]
    assert env.obs_dim == 582 and obs.shape == (E, 2, 582)
    assert env.striker_point_links == ("lwrist", "rwrist")
    assert set(env.target_point_links) == {"lowerback", "upperback", "chest", "lowerneck", "upperneck", "lclavicle",
                                            "rclavicle"}
    obs, r, term, trunc, info = env.step(torch.zeros(E, 2, 51))
    assert r.shape == (E, 2) and term.shape == (E,) and term.dtype == torch.bool and trunc.dtype == torch.bool
    assert info["final_obs"].shape == obs.shape and info["touch"].shape == (E, 2) and info["damage"].shape == (E, 2)
    assert info["winner"].shape == (E,) and info["reason"].shape == (E,) and info["reward_terms"].shape == (E, 2, 5)
    assert torch.isfinite(obs).all() and torch.isfinite(r).all()
    # the first 266 values are the world's body state; the players start facing each other
    np.testing.assert_array_equal(obs.numpy()[..., :266], env.world.body_state.numpy().reshape(E, 2, -1))
    np.testing.assert_allclose(info["reward_terms"][..., K.T_FACING].numpy(), 1.0, atol=1e-2)
    env.consume_stats()


def test_reset_places_reference_poses_facing_each_other(env):
    env.reset()
    q = env.world.state_0.joint_q.numpy().reshape(E, 2, -1)
    qd = env.world.state_0.joint_qd.numpy().reshape(E, 2, -1)
    clip = _guard_clip()
    np.testing.assert_allclose(q[..., 7:], np.broadcast_to(clip.joint_q[0, 7:], q[..., 7:].shape), atol=1e-6)
    np.testing.assert_allclose(q[..., 0], [[-PUNCH_DISTANCE / 2, PUNCH_DISTANCE / 2]] * E, atol=1e-6)
    np.testing.assert_allclose(q[..., 1:3], np.broadcast_to([0.0, clip.joint_q[0, 2]], (E, 2, 2)), atol=1e-6)
    np.testing.assert_allclose(np.abs(q[..., 3:7]), np.abs(yaw_quat(np.array([[0.0, np.pi]] * E))), atol=1e-6)
    # the clip's root velocity (+x of the clip = along its 1 rad heading) turned with the root
    v = 0.3 * np.array([np.cos(-CLIP_YAW), np.sin(-CLIP_YAW)])
    np.testing.assert_allclose(qd[:, 0, 0:2], np.broadcast_to(v, (E, 2)), atol=1e-6)
    np.testing.assert_allclose(qd[:, 1, 0:2], np.broadcast_to(-v, (E, 2)), atol=1e-6)


def _ref_match(forces, cooldown, min_force=1.0, clip=200.0):
    last = np.full(forces.shape[1:], -10**9)
    out = []
    for n, f in enumerate(forces, start=1):
        ok = (f >= min_force) & (n - last >= cooldown)
        d = np.where(ok, np.minimum(f, clip), 0.0)
        last = np.where(ok, n, last)
        out.append(np.stack([d[:, 0] - d[:, 1], d[:, 1] - d[:, 0]], -1))
    return np.stack(out)


def test_r_match_clip_threshold_and_cooldown(env):
    env.reset()
    cd = env.steps_of(env.cfg.touch_cooldown_s)
    assert cd == 15
    zero = np.zeros((E, 2))
    f = zero.copy()
    f[0, 0] = 500.0  # clipped to 200
    f[1, 1] = 0.5  # below the 1 N touch threshold
    f[2] = (80.0, 30.0)  # both hit
    t = judge(env, f)
    np.testing.assert_allclose(t[..., K.T_MATCH], [[200, -200], [0, 0], [50, -50]])
    assert env._info["touch"].numpy().tolist() == [[True, False], [False, False], [True, True]]
    np.testing.assert_allclose(env._info["damage"].numpy(), [[200, 0], [0, 0], [80, 30]])
    again = zero.copy()
    again[0, 0] = 150.0
    for _ in range(2, cd + 1):  # steps 2..15: inside player 0's cool-down, its touches score nothing
        t = judge(env, again)
        assert np.all(t[..., K.T_MATCH] == 0.0) and not env._info["touch"].any()
    t = judge(env, again)  # step 16: 0.5 s after the scoring touch at step 1
    np.testing.assert_allclose(t[..., K.T_MATCH], [[150, -150], [0, 0], [0, 0]])

    # random force sequences against the numpy reference
    env.reset()
    rng = np.random.default_rng(0)
    forces = rng.choice([0.0, 0.5, 1.0, 3.0, 150.0, 500.0], size=(60, E, 2), p=[0.5, 0.1, 0.1, 0.1, 0.1, 0.1])
    got = np.stack([judge(env, f)[..., K.T_MATCH] for f in forces])
    np.testing.assert_allclose(got, _ref_match(forces, cd))
    env.consume_stats()


def test_stuck_and_fall_penalties_end_only_their_world(env):
    env.reset()
    stuck = env.steps_of(env.cfg.too_close_s)
    g = env._game.numpy()
    g[0, 2] = stuck - 1  # world 0 too close for exactly 5 s after this step: not yet "more than"
    g[1, 2] = stuck  # world 1: more than 5 s after this step
    g[2, 4] = env.steps_of(env.cfg.near_ropes_s)  # world 2: player 1 near the ropes too long
    env._game.assign(g)
    near = np.zeros((E, 2), np.int32)
    near[2, 1] = 1
    t = judge(env, np.zeros((E, 2)), dist=[0.3, 0.3, 2.0], near_edge=near)
    np.testing.assert_allclose(t[..., K.T_PENALTY], [[0, 0], [30, 30], [0, 30]])
    assert env.terminated_t.tolist() == [False, True, True] and not env.truncated_t.any()
    assert env._reason.numpy().tolist() == [0, K.REASON_STUCK, K.REASON_STUCK]

    env.reset()
    fallen = np.zeros((E, 2), np.int32)
    fallen[1, 0] = 1
    f = np.zeros((E, 2))
    f[1, 1] = 20.0
    t = judge(env, f, fallen=fallen)
    np.testing.assert_allclose(t[..., K.T_PENALTY], [[0, 0], [30, 0], [0, 0]])
    assert env.terminated_t.tolist() == [False, True, False]
    assert env._reason.numpy().tolist() == [0, K.REASON_FALL, 0]
    assert env._winner.numpy().tolist() == [-1, K.WINNER_P1, -1]  # knock-down

    # reward = r_match + w_close r_close + w_facing r_facing − w_energy r_energy − penalty
    tt = terms(env)
    tt[..., K.T_CLOSE] = [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]
    tt[..., K.T_FACING] = 0.7
    tt[..., K.T_ENERGY] = 100.0
    env._terms.assign(tt.reshape(2 * E, -1).astype(np.float32))
    env._finish()
    c = env.cfg
    ref = tt[..., K.T_MATCH] + c.w_close * tt[..., K.T_CLOSE] + c.w_facing * tt[..., K.T_FACING] \
        - c.w_energy * tt[..., K.T_ENERGY] - tt[..., K.T_PENALTY]
    np.testing.assert_allclose(env.reward_t.numpy(), ref, rtol=1e-6, atol=1e-6)
    stats = env.consume_stats()
    assert stats["episodes"] == 1 and stats["falls_p0"] == 1 and stats["falls_p1"] == 0
    assert stats["damage_dealt_p1"] == 20.0 and stats["damage_received_p0"] == 20.0 and stats["win_p1"] == 1.0


def test_facing_distance_energy_and_close_terms_match_numpy(env):
    env.reset()
    rng = np.random.default_rng(4)
    xy = np.array([[[-0.45, 0.0], [0.45, 0.0]],  # 0.9 m apart, facing each other exactly
                   [[-1.0, 0.5], [1.5, 0.5]],  # 2.5 m apart, player 0 turned away by 0.7 rad
                   [[0.2, -0.3], [0.6, 0.1]]])  # close, glove-to-target distances are small
    yaw = np.array([[0.0, np.pi], [0.7, np.pi], [np.pi / 4, -3 * np.pi / 4]])
    q, qd = place(env, xy, yaw, rng, joint_noise=0.3, qd_noise=0.0)
    prev = rng.uniform(-2, 2, qd.shape)
    qd_now = rng.uniform(-2, 2, qd.shape)
    set_joint_state(env, q, qd_now)
    env._prev_qd.assign(prev.reshape(-1).astype(np.float32))
    env._geometry()
    t = terms(env)

    facing = np.array([[np.cos(a), np.sin(a)] for a in yaw.reshape(-1)]).reshape(E, 2, 2)
    to_op = xy[:, ::-1] - xy
    l = np.linalg.norm(to_op, axis=-1)
    dot = (to_op / l[..., None] * facing).sum(-1)
    np.testing.assert_allclose(t[..., K.T_FACING], np.exp(-5 * np.abs(dot - 1)), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(t[0, :, K.T_FACING], 1.0, atol=1e-5)
    np.testing.assert_allclose(env._player_dist.numpy().reshape(E, 2), l, atol=1e-5)

    kappa = 1 - np.exp(-50 * np.maximum(0, l - 1) ** 2)
    c = env.cfg
    acc2 = (((qd_now - prev)[..., 6:] / (DT if c.energy_per_second else 1.0)) ** 2).sum(-1)
    assert kappa[0, 0] == 0.0 and np.all(t[0, :, K.T_ENERGY] == 0.0)  # 0.9 m apart: κ_dist = 0
    np.testing.assert_allclose(t[..., K.T_ENERGY], kappa * np.maximum(0.0, acc2 - c.energy_deadzone), rtol=1e-4)
    assert t[1, 0, K.T_ENERGY] > 0.0

    d_ref = np.array([[close_distance_ref(env, w, p) for p in range(2)] for w in range(E)])
    d = env._close_dist.numpy().reshape(E, 2)
    np.testing.assert_allclose(d, d_ref, atol=2e-3)
    np.testing.assert_allclose(t[..., K.T_CLOSE], np.exp(-3 * d ** 2), rtol=1e-5)
    assert d_ref[2].max() < 0.8 and d_ref[1].min() > 1.5 and np.all(d_ref > 0)

    # near the ropes: ring half size 3.5 m, margin 0.5 m
    place(env, np.array([[[-3.1, 0.0], [2.9, 0.0]], [[0.0, 3.2], [0.0, -2.0]], [[0.0, 0.0], [1.0, 0.0]]]),
          np.array([[0.0, np.pi]] * E))
    env._geometry()
    assert env._near_edge.numpy().reshape(E, 2).tolist() == [[2, 0], [1, 0], [0, 0]]  # 2: at the end behind its start side


def _observe_random_state(env, seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-2.0, 2.0, (env.num_envs, 2, 2))
    yaw = rng.uniform(-np.pi, np.pi, (env.num_envs, 2))
    place(env, xy, yaw, rng, joint_noise=0.4, qd_noise=1.0)
    env._observe()
    return env.obs_t.numpy().copy()


def test_swapping_players_swaps_observations(env):
    env.reset()
    before = _observe_random_state(env, seed=11)
    assert np.abs(before[..., 270:]).max() > 0.5  # non-trivial relative blocks
    assert np.abs(before[:, 0] - before[:, 1]).max() > 0.1
    mirror_swap(env)
    after = env.obs_t.numpy()
    np.testing.assert_allclose(after[:, 0], before[:, 1], atol=2e-4)
    np.testing.assert_allclose(after[:, 1], before[:, 0], atol=2e-4)


def test_scripted_punch_scores_for_puncher_only(env):
    """Player 0 of world 0 throws a straight left; the others stand (tests/test_world.py _strike)."""
    env.reset()
    env.consume_stats()
    q, qd = env.world.default_joint_state()
    q[:, 1, 1] += 0.21  # receiver shifted so the left arm points at its centre line
    set_joint_state(env, q, qd)
    env._prev_qd.assign(env.world.state_0.joint_qd)
    lay = env.world.layout
    actions = torch.zeros(E, 2, 51)
    actions[0, 0, lay.action_index("lshoulder", 1)] = -1.57
    match = np.zeros((E, 2))
    touches = np.zeros((E, 2))
    contact_steps = 0
    for _i in range(8):  # the glove lands after ~5 steps and stays on the chest for a few
        _obs, _r, term, trunc, info = env.step(actions)
        assert not term.any() and not trunc.any()
        match += info["reward_terms"][..., K.T_MATCH].numpy()
        touches += info["touch"].numpy()
        contact_steps += int(env.world.strike_force.numpy()[0] >= 1.0)
    assert touches[0, 0] == 1 and contact_steps >= 2  # the contact goes on, the cool-down scores it once
    assert match[0, 0] > 1.0 and match[0, 1] == -match[0, 0]
    assert np.all(match[1:] == 0.0) and np.all(touches[1:] == 0) and touches[0, 1] == 0
    stats = env.consume_stats()
    assert stats["step_r_match"] == pytest.approx(0.0, abs=1e-6)  # zero-sum


def test_fall_terminates_only_that_world_and_resets_it(env):
    env.reset()
    env.consume_stats()
    q, qd = env.world.default_joint_state()
    q[1, 1, 2] = 0.12  # world 1, player 1 lies on its back just above the ground
    q[1, 1, 3:7] = [0.0, -np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]
    set_joint_state(env, q, qd)
    env._prev_qd.assign(env.world.state_0.joint_qd)
    ended = None
    for _ in range(6):
        obs, r, term, trunc, info = env.step(torch.zeros(E, 2, 51))
        if term.any():
            ended = (term.clone(), info["reason"].clone(), info["winner"].clone(), info["reward_terms"].clone(),
                     info["final_obs"].clone(), obs.clone())
            break
    assert ended is not None
    term, reason, winner, rt, final_obs, obs = ended
    assert term.tolist() == [False, True, False]
    assert reason.tolist() == [0, K.REASON_FALL, 0] and winner.tolist() == [-1, K.WINNER_P0, -1]
    np.testing.assert_allclose(rt[..., K.T_PENALTY].numpy(), [[0, 0], [0, 30], [0, 0]])
    assert env._steps.numpy().tolist()[1] == 0 and env._steps.numpy()[0] > 0
    assert not torch.equal(final_obs[1], obs[1]) and torch.equal(final_obs[0], obs[0])
    root_z = env.world.link_poses()[1, 1, 0, 2]
    assert root_z > 0.8  # world 1 restarted standing
    stats = env.consume_stats()
    assert stats["episodes"] == 1 and stats["falls_p1"] == 1 and stats["win_p0"] == 1


def test_state_dict_round_trip_continues_identically(env):
    env.reset()
    env.step(torch.zeros(E, 2, 51))
    saved = env.state_dict()
    a = torch.full((E, 2, 51), 0.1)
    first = [env.step(a)[0].clone() for _ in range(2)]
    env.load_state_dict(saved)
    again = [env.step(a)[0].clone() for _ in range(2)]
    for x, y in zip(first, again):
        assert torch.equal(x, y)


def test_config_defaults_follow_spec():
    c = BoxingConfig()
    assert (c.w_close, c.w_facing, c.w_energy, c.w_fall, c.w_stuck) == (0.2, 0.05, 0.001, 30.0, 30.0)
    assert (c.force_clip, c.min_touch_force, c.touch_cooldown_s, c.match_s) == (200.0, 1.0, 0.5, 60.0)
    assert (c.too_close_dist, c.too_close_s, c.near_ropes_s) == (0.4, 5.0, 5.0)
    assert dataclasses.replace(c, w_close=0.5).w_close == 0.5

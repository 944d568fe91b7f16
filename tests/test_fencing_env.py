"""Fencing env on CPU: first-touch / counter-touch rules, penalties, blade geometry against numpy,
observation frames and triggers under a player swap, a scripted thrust that wins a bout, and
out-of-piste ending only its world. One env (3 worlds) for the module.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from tests.conftest import THRUST_DISTANCE
from tests.test_boxing_env import close_distance_ref, judge, mirror_swap, place, set_joint_state, terms
from warpduel.envs.fencing_config import FencingConfig
from warpduel.envs.fencing import FencingEnv
from warpduel.errors import WarpduelError
from warpduel.kernels import competition as K
from warpduel.motion.quat import quat_mul

E = 3
WIN = 9  # 0.3 s counter-touch window in 30 Hz steps


@pytest.fixture(scope="module")
def env():
    cfg = FencingConfig(start_distance=THRUST_DISTANCE, start_jitter_pos=0.0, start_jitter_yaw=0.0)
    return FencingEnv(num_envs=E, device="cpu", seed=5, config=cfg)


def _flags(env):
    return (env._done.numpy().copy(), env.terminated_t.numpy().copy(), env.truncated_t.numpy().copy(),
            env._winner.numpy().copy(), env._reason.numpy().copy())


def _run(env, schedule, steps):
    """Judge ``steps`` steps of constructed touches ``schedule[(world, player)] = [steps]`` (1-based);
    per world: (end step, winner, reason, r_match at the end, terminated, truncated) of its first end."""
    env.reset()
    ends = {}
    for n in range(1, steps + 1):
        f = np.zeros((E, 2))
        for (w, p), when in schedule.items():
            if n in when:
                f[w, p] = 5.0
        t = judge(env, f)
        done, term, trunc, winner, reason = _flags(env)
        for w in range(E):
            if done[w] and w not in ends:
                ends[w] = (n, int(winner[w]), int(reason[w]), tuple(t[w, :, K.T_MATCH]), bool(term[w]), bool(trunc[w]))
    return ends


def test_protocol_shapes_and_layout(env):
    obs = env.reset()
    layout = env.obs_layout()
    assert [b for b, _, _ in layout] == ["body_state", "p_arena", "d_arena", "p_op_v_op", "striker_rel", "target_rel",
                                         "trigger"]
    assert [n for _, n, _ in layout] == [266, 2, 2, 120, 3 * (7 + 3) * 6, 7 * 3 * 6, 2]
    assert env.obs_dim == 698 and obs.shape == (E, 2, 698)
    assert env.striker_point_links == ("rwrist",) * 3
    # blade samples in the wrist frame: the tip (0.6 m blade below the 0.1 m hand), then towards the hilt
    np.testing.assert_allclose(env._spoint_off.numpy(), [[0, 0, -0.7], [0, 0, -0.5], [0, 0, -0.3]], atol=1e-6)
    obs, r, term, trunc, info = env.step(torch.zeros(E, 2, 51))
    assert r.shape == (E, 2) and info["final_obs"].shape == obs.shape and torch.isfinite(obs).all()
    assert not term.any() and (obs[..., -2:] == 0).all()
    # p_arena: each fencer sees itself at -0.6 m on its own half of the piste, heading +x
    np.testing.assert_allclose(obs[..., 266:270].numpy(), np.broadcast_to([-0.6, 0.0, 1.0, 0.0], (E, 2, 4)),
                               atol=0.02)
    env.consume_stats()


def test_first_touch_counter_touch_and_simultaneous(env):
    sched = {(0, 0): [1], (0, 1): [7],  # counter-touch 0.2 s later: draw at once
             (1, 0): [1], (1, 1): [13],  # second touch 0.4 s later: too late, player 0 won at 0.3 s
             (2, 0): [1], (2, 1): [1]}  # simultaneous: draw
    ends = _run(env, sched, 14)
    assert ends[0] == (7, K.WINNER_DRAW, K.REASON_DRAW, (0.0, 0.0), True, False)
    assert ends[1] == (1 + WIN, K.WINNER_P0, K.REASON_TOUCH, (1.0, -1.0), True, False)
    assert ends[2] == (1, K.WINNER_DRAW, K.REASON_DRAW, (0.0, 0.0), True, False)


def test_window_is_inclusive_scale_and_time(env):
    env.cfg = dataclasses.replace(env.cfg, match_scale=10.0)
    try:
        bout = env.steps_of(env.cfg.bout_s)
        sched = {(0, 1): [1], (0, 0): [1 + WIN],  # counter-touch at exactly 0.3 s: still a draw
                 (1, 1): [1]}  # player 1's touch stands
        ends = _run(env, sched, WIN + 2)
        assert ends[0][:3] == (1 + WIN, K.WINNER_DRAW, K.REASON_DRAW)
        assert ends[1] == (1 + WIN, K.WINNER_P1, K.REASON_TOUCH, (-10.0, 10.0), True, False)
        assert 2 not in ends
        # time: no touch → draw, truncated; a touch still in its window at the bell stands
        env.reset()
        env._steps.assign(np.full(E, bout - 3, np.int32))
        f = np.zeros((E, 2))
        f[1, 0] = 5.0
        judge(env, f)  # step bout - 2: world 1 player 0 touches
        judge(env, np.zeros((E, 2)))
        t = judge(env, np.zeros((E, 2)))  # step bout
        done, term, trunc, winner, reason = _flags(env)
        assert done.all() and trunc.tolist() == [True, False, True] and term.tolist() == [False, True, False]
        assert winner.tolist() == [K.WINNER_DRAW, K.WINNER_P0, K.WINNER_DRAW]
        assert reason.tolist() == [K.REASON_TIME, K.REASON_TIME | K.REASON_TOUCH, K.REASON_TIME]
        np.testing.assert_allclose(t[..., K.T_MATCH], [[0, 0], [10, -10], [0, 0]])
    finally:
        env.cfg = dataclasses.replace(env.cfg, match_scale=1.0)


def _ref_fencing(touches, window, bout):
    """Python reference of the rules for one world: (end step, winner) of the first end, or None."""
    first = [-1, -1]
    for n, t in enumerate(touches, start=1):
        result = None
        pending = [p for p in range(2) if first[p] >= 0]
        if pending:
            p = pending[0]
            if t[1 - p]:
                result = K.WINNER_DRAW
            elif n - first[p] >= window:
                result = p
        elif t[0] and t[1]:
            result = K.WINNER_DRAW
        elif t[0] or t[1]:
            first[0 if t[0] else 1] = n
        if result is None and n >= bout:
            pending = [p for p in range(2) if first[p] >= 0]
            result = pending[0] if pending else K.WINNER_DRAW
        if result is not None:
            return n, result
    return None


def test_random_touch_sequences_match_reference(env):
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(3):
        touches = rng.random((20, E, 2)) < 0.08
        env.reset()
        got = {}
        for n in range(1, 21):
            judge(env, np.where(touches[n - 1], 3.0, 0.0))
            done, _, _, winner, _ = _flags(env)
            for w in range(E):
                if done[w] and w not in got:
                    got[w] = (n, int(winner[w]))
        for w in range(E):
            ref = _ref_fencing(touches[:, w].tolist(), WIN, env.steps_of(env.cfg.bout_s))
            assert got.get(w) == ref, (w, touches[:, w])
            ended += ref is not None
    assert ended >= 4
    # the trigger vector is observed as (l_pl, l_op) and stays set
    env.reset()
    f = np.zeros((E, 2))
    f[0, 1] = 2.0
    judge(env, f)
    judge(env, np.zeros((E, 2)))
    env._observe()
    trig = env.obs_t.numpy()[..., -2:]
    assert trig.tolist() == [[[0, 1], [1, 0]], [[0, 0], [0, 0]], [[0, 0], [0, 0]]]


def test_penalties_end_only_their_world(env):
    c = env.cfg
    env.reset()
    fallen = np.zeros((E, 2), np.int32)
    fallen[0, 1] = 1
    out = np.zeros((E, 2), np.int32)
    out[1, 0] = 1
    t = judge(env, np.zeros((E, 2)), fallen=fallen, near_edge=out, dist=[2.0, 2.0, 0.3])
    np.testing.assert_allclose(t[..., K.T_PENALTY], [[0, c.w_fall], [c.w_out, 0], [c.w_too_close] * 2])
    done, term, trunc, winner, reason = _flags(env)
    assert term.tolist() == [True, True, True] and not trunc.any() and winner.tolist() == [-1, -1, -1]
    assert reason.tolist() == [K.REASON_FALL, K.REASON_OUT, K.REASON_TOO_CLOSE]
    np.testing.assert_allclose(t[..., K.T_MATCH], 0.0)
    # a touch waiting out its window when the opponent falls still wins
    env.reset()
    f = np.zeros((E, 2))
    f[0, 0] = 4.0
    judge(env, f)
    fallen = np.zeros((E, 2), np.int32)
    fallen[0, 1] = 1
    t = judge(env, np.zeros((E, 2)), fallen=fallen)
    done, term, _, winner, reason = _flags(env)
    assert done.tolist() == [True, False, False] and winner[0] == K.WINNER_P0
    assert reason[0] == K.REASON_TOUCH | K.REASON_FALL
    np.testing.assert_allclose(t[0, :, K.T_MATCH], [1.0, -1.0])
    np.testing.assert_allclose(t[0, :, K.T_PENALTY], [0.0, c.w_fall])
    env.consume_stats()


def test_a_pending_touch_stands_over_the_rear_limit_and_a_last_step_fall_has_no_winner(env):
    """World 0: player 0 touches, then crosses its own rear limit inside the counter-touch window —
    its touch stands (docs/rules.md), no conceded touch. World 1: a fall on the bout's very last step
    ends with no winner, not a draw. World 2: the bell alone is a draw."""
    c = env.cfg
    env.reset()
    bout = env.steps_of(c.bout_s)
    env._steps.assign(np.full(E, bout - 3, np.int32))
    f = np.zeros((E, 2))
    f[0, 0] = 5.0
    judge(env, f)  # step bout - 2
    rear = np.zeros((E, 2), np.int32)
    rear[0, 0] = 2  # beyond its own end of the piste
    t = judge(env, np.zeros((E, 2)), near_edge=rear)  # step bout - 1
    done, term, _, winner, reason = _flags(env)
    assert done.tolist() == [True, False, False] and winner[0] == K.WINNER_P0
    assert reason[0] == K.REASON_TOUCH | K.REASON_OUT
    np.testing.assert_allclose(t[0, :, K.T_MATCH], [1.0, -1.0])
    np.testing.assert_allclose(t[0, :, K.T_PENALTY], [c.w_out, 0.0])
    fallen = np.zeros((E, 2), np.int32)
    fallen[1, 1] = 1
    t = judge(env, np.zeros((E, 2)), fallen=fallen)  # step bout: world 1's fall and the bell
    done, term, trunc, winner, reason = _flags(env)
    assert winner[1:].tolist() == [K.WINNER_NONE, K.WINNER_DRAW]
    assert term[1:].tolist() == [True, False] and trunc[1:].tolist() == [False, True]
    assert reason[1] == K.REASON_FALL | K.REASON_TIME
    np.testing.assert_allclose(t[1:, :, K.T_MATCH], 0.0)
    env.consume_stats()


def test_blade_distance_and_piste_edges_match_numpy(env):
    env.reset()
    rng = np.random.default_rng(7)
    xy = np.array([[[-0.5, 0.0], [0.5, 0.0]], [[-0.7, 0.2], [0.3, -0.1]], [[-2.0, 0.0], [2.0, 0.0]]])
    yaw = np.array([[0.0, np.pi], [0.3, np.pi - 0.2], [0.0, np.pi]])
    q, qd = place(env, xy, yaw)
    lay = env.world.layout
    q[:, :, 7:] += rng.uniform(-0.2, 0.2, q[:, :, 7:].shape)
    q[:, :, 7 + lay.action_index("rshoulder", 1)] = -1.4  # blades levelled forward
    set_joint_state(env, q, qd)
    env._geometry()
    d_ref = np.array([[close_distance_ref(env, w, p) for p in range(2)] for w in range(E)])
    d = env._close_dist.numpy().reshape(E, 2)
    np.testing.assert_allclose(d, d_ref, atol=2e-3)
    np.testing.assert_allclose(terms(env)[..., K.T_CLOSE], np.exp(-3 * d ** 2), rtol=1e-5)
    assert d_ref[:2].min() < 0.3 and d_ref[2].min() > 2.0
    # piste: 12 m along x, 2 m across
    # (2 = beyond one's own end of the piste: the rear limit; player 0 starts on the -x side)
    place(env, np.array([[[-6.2, 0.0], [6.1, 0.0]], [[-1.0, 1.05], [1.0, -0.95]], [[6.2, 0.0], [5.9, 0.9]]]),
          np.array([[0.0, np.pi]] * E))
    env._geometry()
    assert env._near_edge.numpy().reshape(E, 2).tolist() == [[2, 2], [1, 0], [1, 0]]


def test_swapping_players_swaps_observations(env):
    env.reset()
    rng = np.random.default_rng(3)
    g = env._game.numpy()
    g[:, 2:4] = rng.integers(0, 2, (E, 2))
    g[0, 2:4] = (1, 0)
    env._game.assign(g)
    place(env, rng.uniform([-5, -0.8], [5, 0.8], (E, 2, 2)), rng.uniform(-np.pi, np.pi, (E, 2)), rng,
          joint_noise=0.4, qd_noise=1.0)
    env._observe()
    before = env.obs_t.numpy().copy()
    assert np.abs(before[:, 0] - before[:, 1]).max() > 0.1
    mirror_swap(env)
    after = env.obs_t.numpy()
    np.testing.assert_allclose(after[:, 0], before[:, 1], atol=2e-4)
    np.testing.assert_allclose(after[:, 1], before[:, 0], atol=2e-4)
    assert after[0, 0, -2:].tolist() == [0, 1]


def test_scripted_thrust_wins_the_bout(env):
    """Player 0 of world 0 levels its blade at the opponent's chest (tests/test_world.py _strike)."""
    env.reset()
    env.consume_stats()
    q, qd = env.world.default_joint_state()
    q[:, 1, 1] -= 0.21  # the blade is in the right hand
    set_joint_state(env, q, qd)
    env._prev_qd.assign(env.world.state_0.joint_qd)
    actions = torch.zeros(E, 2, 51)
    actions[0, 0, env.world.layout.action_index("rshoulder", 1)] = -1.57
    first_touch = None
    for n in range(1, 21):
        _obs, r, term, trunc, info = env.step(actions)
        if info["touch"][0, 0] and first_touch is None:
            first_touch = n
            assert info["final_obs"][0, 0, -2:].tolist() == [1.0, 0.0]
        if term.any() or trunc.any():
            break
    assert first_touch is not None and term.tolist() == [True, False, False]
    assert n == first_touch + WIN  # the window passed without a counter-touch
    assert info["winner"][0] == K.WINNER_P0 and info["reason"][0] == K.REASON_TOUCH
    np.testing.assert_allclose(info["reward_terms"][0, :, K.T_MATCH].numpy(), [1.0, -1.0])
    assert env._steps.numpy().tolist() == [0, n, n] and (env.obs_t[0, :, -2:] == 0).all()  # world 0 restarted
    stats = env.consume_stats()
    assert stats["episodes"] == 1 and stats["win_p0"] == 1 and stats["r_match_p0"] == 1.0 and stats["touches_p0"] == 1


def _turned_and_swapped(q, qd):
    """World 0's joint state turned by π about the arena centre with the players exchanged."""
    rot = np.diag([-1.0, -1.0, 1.0])
    qz = np.array([0.0, 0.0, 1.0, 0.0])
    q1, qd1 = q[::-1].astype(np.float64), qd[::-1].astype(np.float64)
    q1[:, :3] = q1[:, :3] @ rot.T
    q1[:, 3:7] = quat_mul(np.broadcast_to(qz, q1[:, 3:7].shape), q1[:, 3:7])
    qd1[:, :3] = qd1[:, :3] @ rot.T
    qd1[:, 3:6] = qd1[:, 3:6] @ rot.T
    return q1, qd1


def test_a_turned_and_swapped_world_plays_the_same_bout_with_the_colours_exchanged(env):
    """World 1 is world 0 turned by π with the players exchanged, and its player 1 makes world 0's
    player 0's thrust: physics, contact sensing, observations, rewards and the judge must then give
    the same bout with red and blue exchanged (so a colour's record reflects its policy only)."""
    env.reset()
    env.consume_stats()
    q, qd = env.world.default_joint_state()
    q[0, 1, 7:] += np.random.default_rng(3).uniform(-0.05, 0.05, q.shape[-1] - 7)  # the two unalike
    q[0, 1, 1] -= 0.21  # the blade is in the right hand
    q[1], qd[1] = _turned_and_swapped(q[0], qd[0])
    set_joint_state(env, q, qd)
    env._prev_qd.assign(env.world.state_0.joint_qd)
    env._observe()
    actions = torch.zeros(E, 2, 51)
    shoulder = env.world.layout.action_index("rshoulder", 1)
    actions[0, 0, shoulder] = actions[1, 1, shoulder] = -1.57
    obs = env.obs_t
    assert (obs[0, 0] - obs[0, 1]).abs().max() > 0.1
    np.testing.assert_allclose(obs[1].flip(0).numpy(), obs[0].numpy(), atol=1e-4)
    touched = False
    for _ in range(40):
        obs, r, term, trunc, info = env.step(actions)
        for key in ("final_obs", "reward_terms"):
            np.testing.assert_allclose(info[key][1].flip(0).numpy(), info[key][0].numpy(), atol=2e-3, err_msg=key)
        np.testing.assert_allclose(r[1].flip(0).numpy(), r[0].numpy(), atol=2e-3)
        for key in ("touch", "scored", "fell"):
            assert info[key][1].flip(0).tolist() == info[key][0].tolist(), key
        touched |= bool(info["touch"][0, 0])
        assert term[0] == term[1] and trunc[0] == trunc[1]
        if term[0]:
            break
    assert touched and term[0]
    assert info["winner"][:2].tolist() == [K.WINNER_P0, K.WINNER_P1]
    assert info["reason"][0] == info["reason"][1] == K.REASON_TOUCH


def test_out_of_piste_terminates_only_that_world_and_the_rear_limit_concedes(env):
    """World 1: player 0 beyond its own end of the piste (its rear limit) concedes a touch; world 2:
    player 1 off the side — a penalty, no result (FIE t.28)."""
    env.reset()
    q, qd = env.world.default_joint_state()
    q[1, 0, 0] = -6.3  # world 1, player 0 stands beyond the piste's end behind it
    q[2, 1, 1] = 1.3  # world 2, player 1 off the side
    set_joint_state(env, q, qd)
    env._prev_qd.assign(env.world.state_0.joint_qd)
    _obs, r, term, trunc, info = env.step(torch.zeros(E, 2, 51))
    assert term.tolist() == [False, True, True] and not trunc.any()
    assert info["reason"].tolist() == [0, K.REASON_OUT | K.REASON_REAR_LIMIT, K.REASON_OUT]
    assert info["winner"].numpy()[1:].tolist() == [K.WINNER_P1, K.WINNER_NONE]
    np.testing.assert_allclose(info["reward_terms"][..., K.T_PENALTY].numpy(),
                               [[0, 0], [env.cfg.w_out, 0], [0, env.cfg.w_out]])
    np.testing.assert_allclose(info["reward_terms"][1, :, K.T_MATCH].numpy(), [-1.0, 1.0])
    assert r[1, 0] < -env.cfg.w_out and r[1, 1] > 0.0
    assert abs(env.world.link_poses()[1, 0, 0, 0]) < 1.0  # restarted on the piste


def test_the_rear_limit_rule_can_be_turned_off():
    cfg = FencingConfig(start_distance=THRUST_DISTANCE, rear_limit_concedes=False)
    off = FencingEnv(num_envs=1, device="cpu", seed=5, config=cfg)
    off.reset()
    q, qd = off.world.default_joint_state()
    q[0, 1, 0] = 6.3  # player 1 beyond its rear limit
    set_joint_state(off, q, qd)
    off._prev_qd.assign(off.world.state_0.joint_qd)
    _obs, _r, term, _trunc, info = off.step(torch.zeros(1, 2, 51))
    assert term.tolist() == [True] and info["reason"].tolist() == [K.REASON_OUT]
    assert info["winner"].numpy().tolist() == [K.WINNER_NONE]


def test_start_distance_range_draws_each_world_its_own_distance(env):
    base = env.cfg
    try:
        dists = []
        env.cfg = dataclasses.replace(base, start_distance=2.0)
        env.set_start_distance_range(1.5)  # what start_distance_range = 1.5 sets at construction
        for _ in range(4):
            env.reset()
            q = env.world.state_0.joint_q.numpy().reshape(E, 2, -1)
            dists.append(np.hypot(*(q[:, 1, :2] - q[:, 0, :2]).T))
        dists = np.concatenate(dists)
        assert dists.min() >= 0.5 - 1e-5 and dists.max() <= 2.0 + 1e-5 and dists.std() > 0.1
        env.set_start_distance_range(0.0)
        env.reset()
        q = env.world.state_0.joint_q.numpy().reshape(E, 2, -1)
        np.testing.assert_allclose(np.hypot(*(q[:, 1, :2] - q[:, 0, :2]).T), 2.0, atol=1e-5)
        with pytest.raises(WarpduelError, match="start-distance range must be in"):
            env.set_start_distance_range(2.0)
    finally:
        env.cfg = base
        env.set_start_distance_range(base.start_distance_range)
        env.reset()
    with pytest.raises(WarpduelError, match="start_distance_range"):
        FencingConfig(start_distance=1.0, start_distance_range=1.0).validate()


def test_config_defaults_follow_spec():
    c = FencingConfig()
    assert (c.match_scale, c.w_close, c.counter_touch_s, c.bout_s, c.too_close_dist) == (1.0, 0.2, 0.3, 20.0, 0.5)
    assert (c.w_facing, c.w_energy, c.min_touch_force) == (0.0, 0.0, 1.0)


def test_a_diverged_bout_is_counted(env):
    env.reset()
    env.consume_stats()
    env.world.batch.state[2, env.world.batch.qvel_columns] = np.nan
    _obs, r, term, _trunc, info = env.step(torch.zeros(E, 2, 51))
    assert term.tolist() == [False, False, True] and (info["reason"][2] & K.REASON_DIVERGED)
    assert (r[2] == 0).all() and np.isfinite(env.world.body_state.numpy()).all()
    assert env.consume_stats()["diverged_worlds"] == 1.0

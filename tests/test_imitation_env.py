"""Imitation env on CPU: protocol shapes, reward 1 on the reference, early termination, resets."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp

from tests.env_cases import standing_clip as _standing_clip
from warpduel.envs.imitation import ImitationConfig, ImitationEnv

ENVS = 4


@pytest.fixture(scope="module")
def env():
    return ImitationEnv([_standing_clip(seconds=60.0)], "boxing", num_envs=ENVS, device="cpu", seed=3,
                        config=ImitationConfig(horizon=12))


def test_protocol_shapes(env):
    obs = env.reset()
    assert obs.shape == (ENVS, 3 * 266) and env.obs_dim == 798 and env.body_dim == 266
    obs, r, term, trunc, info = env.step(torch.zeros(ENVS, 51))
    assert r.shape == (ENVS,) and term.dtype == torch.bool and info["final_obs"].shape == obs.shape
    assert torch.isfinite(obs).all() and torch.isfinite(r).all()


def test_on_reference_reward_is_one(env):
    env.reset()
    w = env.world
    lay = w.layout
    env.library.body_state(env._clip, env._time, out=env._ref_bs, facing=env._ref_facing)
    env.library.joint_state(env._clip, env._time, q_out=env._ref_q, qd_out=env._ref_qd)
    sim_q = w.state_0.joint_q.reshape((ENVS, lay.coords_per_player))
    sim_qd = w.state_0.joint_qd.reshape((ENVS, lay.dofs_per_player))
    r = env.reward_fn.compute(sim_q, sim_qd, env._ref_q, env._ref_qd, w.body_state, env._ref_bs).numpy()
    np.testing.assert_allclose(r, 1.0, atol=1e-3)


def test_future_reference_in_own_facing_frame_when_on_reference(env):
    """Standing still on a still reference: the future blocks equal the own body state."""
    obs = env.reset().numpy()
    np.testing.assert_allclose(obs[:, 266:532], obs[:, :266], atol=1e-4)
    np.testing.assert_allclose(obs[:, 532:], obs[:, :266], atol=1e-4)


def test_standing_reference_tracked_then_truncated_at_horizon(env):
    env.reset()
    rewards, truncs = [], []
    for _ in range(12):
        _, r, term, trunc, _ = env.step(torch.zeros(ENVS, 51))
        assert not term.any()
        rewards.append(r.clone())
        truncs.append(trunc.clone())
    assert torch.stack(rewards).mean() > 0.5  # rest-pose targets on a rest-pose reference
    assert truncs[-1].all() and not torch.stack(truncs[:-1]).any()
    assert (env._steps.numpy() == 0).all()  # every world restarted


def test_low_reward_terminates_and_resets_only_that_world(env):
    env.reset()
    for _ in range(2):
        env.step(torch.zeros(ENVS, 51))
    before = env.world.state_dict()
    # world 2 had a terrible last second: its next step must terminate it
    hist = env._history.numpy()
    hist[2] = 0.0
    env._history.assign(hist)
    steps = env._steps.numpy()
    steps[2] = env.window
    env._steps.assign(steps)
    _, _, term, trunc, _ = env.step(torch.zeros(ENVS, 51))
    assert term.tolist() == [False, False, True, False]
    assert env._steps.numpy()[2] == 0 and (env._steps.numpy()[[0, 1, 3]] == 3).all()
    assert not np.array_equal(before["joint_q"], env.world.state_dict()["joint_q"])


def test_fall_terminates(env):
    env.reset()
    w = env.world
    q, qd = w.default_joint_state()
    q[1, 0, 2] = 0.12
    q[1, 0, 3:7] = [0.0, -np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]
    w.reset(np.array([False, True, False, False]), q, qd)
    terminated = np.zeros(ENVS, bool)
    for _ in range(8):
        _, _, term, _, _ = env.step(torch.zeros(ENVS, 51))
        terminated |= term.numpy()
    assert terminated.tolist() == [False, True, False, False]


def test_state_dict_round_trip_continues_identically(env):
    env.reset()
    env.step(torch.zeros(ENVS, 51))
    saved = env.state_dict()
    a = [env.step(torch.full((ENVS, 51), 0.1))[0].clone() for _ in range(3)]
    env.load_state_dict(saved)
    b = [env.step(torch.full((ENVS, 51), 0.1))[0].clone() for _ in range(3)]
    for x, y in zip(a, b):
        assert torch.equal(x, y)
    assert wp.get_device(env.wp_device).is_cpu


def test_a_diverged_world_is_ended_reset_and_counted():
    """A non-finite simulation state in one world (forced): that world's episode ends with reward 0,
    it restarts from a clean state, the others go on, and the metrics count it."""
    env = ImitationEnv([_standing_clip(seconds=20.0)], "boxing", num_envs=3, device="cpu", seed=1)
    env.reset()
    env.consume_reward_terms()
    env.world.batch.state[1, env.world.batch.qvel_columns] = np.nan  # the physics of world 1 blows up
    _obs, reward, term, trunc, _info = env.step(torch.zeros(3, env.action_dim))
    assert term.tolist() == [False, True, False] and float(reward[1]) == 0.0
    assert np.isfinite(env.world.body_state.numpy()).all()  # world 1 restarted clean
    terms = env.consume_reward_terms()
    assert terms["diverged_worlds"] == 1.0
    assert all(np.isfinite(v) for v in terms.values()), terms  # the iteration's error metrics too
    env.step(torch.zeros(3, env.action_dim))
    assert env.consume_reward_terms()["diverged_worlds"] == 0.0

"""The reward and start-state options that make falling and hovering lose (docs/rewards.md):
boxing's zero-sum knock-down, the potential-based close term, and starts at rest."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from tests.test_boxing_env import _guard_clip, judge, place, terms
from warpduel.envs.boxing import BoxingEnv
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.envs.fencing_config import FencingConfig
from warpduel.errors import WarpduelError
from warpduel.kernels import competition as K

E = 3


@pytest.fixture(scope="module")
def env():
    cfg = BoxingConfig(start_distance=1.0, start_jitter_pos=0.0, start_jitter_yaw=0.0, start_pair_yaw=0.0,
                       w_knockdown=50.0, close_shaping="potential", start_velocity_scale=0.0)
    return BoxingEnv(num_envs=E, device="cpu", seed=2, config=cfg, clips=[_guard_clip()])


def test_knockdown_is_zero_sum_and_only_for_a_lone_faller(env):
    env.reset()
    fallen = np.zeros((E, 2), np.int32)
    fallen[0, 0] = 1  # world 0: red falls alone
    fallen[1] = 1  # world 1: both fall (no knock-down)
    force = np.zeros((E, 2))
    force[2, 1] = 40.0  # world 2: nobody falls, blue lands a punch
    t = judge(env, force, fallen=fallen)
    np.testing.assert_allclose(t[..., K.T_MATCH], [[-50, 50], [0, 0], [-40, 40]])
    np.testing.assert_allclose(t[..., K.T_MATCH].sum(-1), 0.0)
    np.testing.assert_allclose(t[..., K.T_PENALTY], [[30, 0], [30, 30], [0, 0]])  # w_fall is unchanged


def test_received_damage_weighs_w_received_and_the_paper_is_zero_sum(env):
    env.reset()
    force = np.zeros((E, 2))
    force[0, 1] = 40.0  # world 0: blue lands 40
    force[1, 0] = 250.0  # world 1: red lands, clipped at 200
    env.cfg = dataclasses.replace(env.cfg, w_received=0.25)
    try:
        t = judge(env, force)
    finally:
        env.cfg = dataclasses.replace(env.cfg, w_received=1.0)
    np.testing.assert_allclose(t[..., K.T_MATCH], [[-10, 40], [200, -50], [0, 0]])
    assert BoxingConfig().w_received == 1.0


def test_the_paper_reward_has_no_knockdown():
    assert BoxingConfig().w_knockdown == 0.0 and BoxingConfig().close_shaping == "dense"
    assert FencingConfig().close_shaping == "dense" and FencingConfig().start_velocity_scale == 1.0


def test_potential_close_term_is_the_change_of_exp_minus_k_d2(env):
    env.reset()
    phis = []
    for xy in ([[-0.8, 0.0], [0.8, 0.0]], [[-0.5, 0.0], [0.5, 0.0]], [[-0.5, 0.0], [0.5, 0.0]]):
        place(env, np.broadcast_to(np.asarray(xy), (E, 2, 2)), np.broadcast_to([0.0, np.pi], (E, 2)))
        env._geometry()
        t = terms(env)[..., K.T_CLOSE]
        d = env._close_dist.numpy().reshape(E, 2)
        phis.append(np.exp(-env.cfg.close_k * d * d))
        if len(phis) == 1:  # the first step of an episode (steps == 0) has no previous potential
            np.testing.assert_allclose(t, 0.0)
            env._steps.assign(np.ones(E, np.int32))  # what the judge does after the first step
        else:
            np.testing.assert_allclose(t, phis[-1] - phis[-2], atol=1e-6)
    assert (phis[1] > phis[0] + 1e-3).all()  # closing in earned, standing still (step 3) earned ~0
    np.testing.assert_allclose(terms(env)[..., K.T_CLOSE], 0.0, atol=1e-6)

    env._steps.assign(np.ones(E, np.int32))
    env.cfg = dataclasses.replace(env.cfg, close_shaping="dense")
    try:
        env._geometry()
        np.testing.assert_allclose(terms(env)[..., K.T_CLOSE], phis[-1], atol=1e-6)
    finally:
        env.cfg = dataclasses.replace(env.cfg, close_shaping="potential")


def test_a_hovering_pair_earns_nothing_from_the_potential_over_an_episode(env):
    """Zero actions from a standing start: the dense term pays every step, the potential only
    the (bounded) change since the first step."""
    env.reset()
    total = torch.zeros(E, 2)
    for _ in range(20):
        _, _, term, _, info = env.step(torch.zeros(E, 2, 51))
        total += info["reward_terms"][..., K.T_CLOSE]
        assert not term.any()
    d = env._close_dist.numpy().reshape(E, 2)
    assert (total.abs() <= 1.0 + 1e-5).all()  # |Φ_T − Φ_1| ≤ 1, however long they stand
    assert np.isfinite(d).all()


def test_starts_at_rest_zero_the_clips_velocities():
    base = dict(start_distance=1.0, start_jitter_pos=0.0, start_jitter_yaw=0.0, start_pair_yaw=0.0)
    moving = BoxingEnv(num_envs=1, device="cpu", seed=2, config=BoxingConfig(**base), clips=[_guard_clip()])
    still = BoxingEnv(num_envs=1, device="cpu", seed=2, config=BoxingConfig(**base, start_velocity_scale=0.0),
                      clips=[_guard_clip()])
    moving.reset()
    still.reset()
    root_v = moving._reset_qd.numpy()[0, :3]
    np.testing.assert_allclose(np.linalg.norm(root_v), 0.3, rtol=1e-4)  # the guard clip's root speed, turned
    np.testing.assert_array_equal(still._reset_qd.numpy(), 0.0)
    np.testing.assert_allclose(still._reset_q.numpy(), moving._reset_q.numpy())  # the same pose


@pytest.mark.parametrize("key, value, words", [
    ("close_shaping", "telescoped", "close_shaping must be one of dense, potential"),
    ("start_velocity_scale", 1.5, "start_velocity_scale must be in [0, 1]"),
    ("w_knockdown", -1.0, "w_knockdown must be ≥ 0"),
])
def test_bad_settings_are_refused_in_one_line(key, value, words):
    with pytest.raises(WarpduelError, match=words.replace("[", r"\[").replace("]", r"\]")):
        dataclasses.replace(BoxingConfig(), **{key: value}).validate()


def test_the_potential_term_s_previous_closeness_is_checkpointed(env):
    env.reset()
    env.step(torch.zeros(E, 2, 51))
    state = env.state_dict()
    assert "prev_close" in state
    old = {k: v for k, v in state.items() if k != "prev_close"}  # the old layout: warpduel.convert adds it
    with pytest.raises(KeyError):
        env.load_state_dict(old)
    env.load_state_dict(state)

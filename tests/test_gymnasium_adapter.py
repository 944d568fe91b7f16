"""The imitation env behind Gymnasium's vector-env interface (warpduel/adapters/gymnasium_env.py):
the same steps as warpduel's own env for the same actions, in Gymnasium's shapes and spaces."""

from __future__ import annotations

import numpy as np
import pytest
import torch

gymnasium = pytest.importorskip("gymnasium", reason="the adapter's optional extra: pip install -e '.[gym]'")

from warpduel.adapters.gymnasium_env import ImitationVectorEnv  # noqa: E402
from warpduel.envs.imitation import ImitationEnv  # noqa: E402
from warpduel.errors import WarpduelError  # noqa: E402
from warpduel.motion.builtin import builtin_clips  # noqa: E402


def test_it_steps_what_warpduels_own_env_steps_for_the_same_actions():
    envs = ImitationVectorEnv("boxing", num_envs=3, seed=3)
    own = ImitationEnv(builtin_clips("boxing"), "boxing", num_envs=3, device="cpu", seed=3)
    assert isinstance(envs, gymnasium.vector.VectorEnv)
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, info = envs.reset(seed=3)
    np.testing.assert_array_equal(obs, own.reset().numpy())
    assert obs.shape == envs.observation_space.shape and obs.dtype == np.float32 and info == {}
    rng = np.random.default_rng(0)
    restarted = 0
    for _ in range(45):
        a = rng.normal(0.0, 0.3, envs.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(a)
        o, r, te, tr, i = own.step(torch.from_numpy(a))
        np.testing.assert_array_equal(obs, o.numpy())
        np.testing.assert_array_equal(reward, r.numpy())
        np.testing.assert_array_equal(terminated, te.numpy())
        np.testing.assert_array_equal(truncated, tr.numpy())
        np.testing.assert_array_equal(info["final_obs"], i["final_obs"].numpy())
        done = terminated | truncated
        np.testing.assert_array_equal(info["_final_obs"], done)
        # the same step restarts an ended episode: what it ended in is the final observation
        restarted += int(done.sum())
        assert np.isfinite(obs).all() and reward.dtype == np.float32 and envs.observation_space.contains(obs)
    assert restarted > 0  # random actions topple some worlds within 1.5 s


def test_it_takes_gymnasium_actions_and_refuses_what_it_cannot_do():
    envs = ImitationVectorEnv("fencing", num_envs=2)
    envs.reset()
    envs.step(envs.action_space.sample())  # a sample of its own action space
    with pytest.raises(WarpduelError, match="actions must have shape"):
        envs.step(np.zeros((3, envs.single_action_space.shape[0]), np.float32))
    with pytest.raises(WarpduelError, match="cannot reseed"):
        envs.reset(seed=7)
    envs.close()

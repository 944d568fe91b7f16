"""A bout behind PettingZoo's parallel interface (warpduel/adapters/pettingzoo_env.py): PettingZoo's own
API test, and the same steps as warpduel's own competition env for the same actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pettingzoo = pytest.importorskip("pettingzoo", reason="the adapter's optional extra: pip install -e '.[marl]'")

from pettingzoo.test import parallel_api_test  # noqa: E402

from warpduel.adapters.pettingzoo_env import DuelParallelEnv  # noqa: E402
from warpduel.envs.factory import make_competition_env  # noqa: E402
from warpduel.errors import WarpduelError  # noqa: E402


def test_it_passes_pettingzoos_own_api_test():
    parallel_api_test(DuelParallelEnv("fencing", seed=2), num_cycles=40)


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_a_bout_steps_what_warpduels_own_env_steps_and_ends_for_both(sport):
    env = DuelParallelEnv(sport, seed=5)
    own = make_competition_env(sport, 1, seed=5)
    own.auto_reset = False
    obs, infos = env.reset()
    first = own.reset().numpy()
    for i, agent in enumerate(("red", "blue")):
        np.testing.assert_array_equal(obs[agent], first[0, i])
        assert env.observation_space(agent).contains(obs[agent])
    rng = np.random.default_rng(1)
    steps = 0
    while env.agents:
        a = rng.normal(0.0, 0.5, (2, env.env.action_dim)).astype(np.float32)
        obs, rewards, terminations, truncations, infos = env.step({"red": a[0], "blue": a[1]})
        o, r, te, tr, _ = own.step(torch.from_numpy(a[None]))
        for i, agent in enumerate(("red", "blue")):
            np.testing.assert_array_equal(obs[agent], o.numpy()[0, i])
            assert rewards[agent] == float(r.numpy()[0, i])
            assert terminations[agent] == bool(te[0]) and truncations[agent] == bool(tr[0])
        steps += 1
        assert steps < 30 * 30  # random players fall long before the bell
    assert infos["red"]["winner"] == infos["blue"]["winner"] in ("red", "blue", "draw")
    assert infos["red"]["reason"] and "fall" in infos["red"]["reason"]  # random actions topple a player
    with pytest.raises(WarpduelError, match="the bout is over"):
        env.step({"red": a[0], "blue": a[1]})
    obs, _ = env.reset()  # the next bout
    assert env.agents == ["red", "blue"]


def test_it_refuses_actions_it_cannot_take():
    env = DuelParallelEnv("boxing")
    env.reset()
    with pytest.raises(WarpduelError, match="no action for blue"):
        env.step({"red": env.action_space("red").sample()})
    with pytest.raises(WarpduelError, match="must have shape"):
        env.step({"red": np.zeros(3, np.float32), "blue": np.zeros(3, np.float32)})

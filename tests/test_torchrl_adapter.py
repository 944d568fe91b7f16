"""The TorchRL adapter: TorchRL's own spec check, the same steps as warpduel's env for the same
actions (rewards, ends, restarts), and a few iterations of TorchRL's collector and PPO loss."""

from __future__ import annotations

import pytest
import torch

pytest.importorskip("torchrl")

from tensordict.nn import TensorDictModule  # noqa: E402
from tensordict.nn.distributions import NormalParamExtractor  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from warpduel.adapters.torchrl_env import DuelTorchRLEnv  # noqa: E402
from warpduel.envs.factory import make_competition_env  # noqa: E402
from warpduel.errors import WarpduelError  # noqa: E402


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_torchrl_checks_the_specs_and_each_step_is_warpduels_own(sport):
    E, seed = 3, 5
    env = DuelTorchRLEnv(sport, num_envs=E, seed=seed)
    check_env_specs(env)  # TorchRL's own: every key, shape, dtype and bound of a short rollout
    own = make_competition_env(sport, E, device="cpu", seed=seed)
    env = DuelTorchRLEnv(sport, num_envs=E, seed=seed)  # fresh: check_env_specs stepped the first
    td = env.reset()
    torch.testing.assert_close(td["agents", "observation"], own.reset())
    gen = torch.Generator().manual_seed(0)
    ends = 0
    for t in range(45):
        actions = (torch.rand((E, 2, env.env.action_dim), generator=gen) * 2 - 1) * 2.5  # flailing: bouts end
        td["agents", "action"] = actions
        stepped, td = env.step_and_maybe_reset(td)
        obs, reward, terminated, truncated, info = own.step(actions)
        ended = terminated | truncated
        nxt = stepped["next"]
        torch.testing.assert_close(nxt["agents", "reward"][..., 0], reward)
        assert torch.equal(nxt["done"][:, 0], ended) and torch.equal(nxt["terminated"][:, 0], terminated)
        # the step's observation is the one the bout ended in; the next step starts from the restart
        torch.testing.assert_close(nxt["agents", "observation"], torch.where(ended[:, None, None], info["final_obs"], obs))
        torch.testing.assert_close(td["agents", "observation"], obs)
        finished = ended.nonzero().flatten()
        assert torch.equal(nxt["winner"][finished, 0], info["winner"][finished].long())
        ends += len(finished)
    assert ends >= 2  # restarts were exercised


def test_a_partial_reset_with_no_finished_bout_is_refused():
    env = DuelTorchRLEnv("boxing", num_envs=2, seed=1)
    td = env.reset()
    td["_reset"] = torch.tensor([[True], [False]])
    with pytest.raises(WarpduelError, match="none did"):
        env.reset(td)


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_torchrl_collector_and_ppo_train_on_bouts(sport):
    """TorchRL's multi-agent recipe (its MARL PPO tutorial's modules) on warpduel's bouts: the
    collector's batches have the env's shapes and TorchRL's PPO loss moves the policy."""
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    torch.manual_seed(0)
    E, T, iterations = 4, 12, 2
    env = DuelTorchRLEnv(sport, num_envs=E, seed=2)
    D, A = env.env.obs_dim, env.env.action_dim
    limit = float(env.env.world.sim.action_range)
    net = nn.Sequential(MultiAgentMLP(n_agent_inputs=D, n_agent_outputs=2 * A, n_agents=2, centralized=False,
                                      share_params=True, depth=1, num_cells=32), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=[("agents", "observation")], out_keys=[("agents", "loc"), ("agents", "scale")]),
        spec=env.full_action_spec["agents", "action"], in_keys=[("agents", "loc"), ("agents", "scale")],
        out_keys=[("agents", "action")], distribution_class=TanhNormal,
        distribution_kwargs={"low": -limit, "high": limit}, return_log_prob=True)
    critic = TensorDictModule(MultiAgentMLP(n_agent_inputs=D, n_agent_outputs=1, n_agents=2, centralized=True,
                                            share_params=True, depth=1, num_cells=32),
                              in_keys=[("agents", "observation")], out_keys=[("agents", "state_value")])
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, entropy_coeff=0.0)
    loss.set_keys(reward=("agents", "reward"), action=("agents", "action"), value=("agents", "state_value"),
                  done=("agents", "done"), terminated=("agents", "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.95, lmbda=0.95)
    opt = torch.optim.Adam(loss.parameters(), 1e-3)
    before = [p.detach().clone() for p in actor.parameters()]
    collector = Collector(env, actor, frames_per_batch=E * T, total_frames=E * T * iterations,
                          auto_register_policy_transforms=False)
    batches = 0
    for data in collector:
        assert data.batch_size == (E, T)
        assert data["agents", "observation"].shape == (E, T, 2, D) and data["agents", "action"].shape == (E, T, 2, A)
        assert data["agents", "action"].abs().max() <= limit
        shape = data.get_item_shape(("next", "agents", "reward"))
        for key in ("done", "terminated"):  # per agent, as TorchRL's multi-agent losses read them
            data.set(("next", "agents", key), data.get(("next", key)).unsqueeze(-1).expand(shape))
        with torch.no_grad():
            loss.value_estimator(data, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
        out = loss(data.reshape(-1))
        total = out["loss_objective"] + out["loss_critic"]
        assert torch.isfinite(total)
        opt.zero_grad()
        total.backward()
        opt.step()
        batches += 1
    collector.shutdown()
    assert batches == iterations
    assert any(not torch.equal(b, p) for b, p in zip(before, actor.parameters()))


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_torchrl_gym_wrapper_collector_and_ppo_on_the_imitation_vector_env(sport):
    """The single-agent side: TorchRL's own GymWrapper takes the Gymnasium imitation vector env
    (same-step restarts: a finished episode's step returns the state it ended in), and its
    collector and PPO loss train on it."""
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.envs import GymWrapper
    from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    from warpduel.adapters.gymnasium_env import ImitationVectorEnv

    torch.manual_seed(0)
    E, T = 4, 10
    gym_env = ImitationVectorEnv(sport, num_envs=E, seed=3)
    env = GymWrapper(gym_env, device="cpu")
    check_env_specs(env)
    D, A = gym_env.single_observation_space.shape[0], gym_env.single_action_space.shape[0]
    limit = float(gym_env.single_action_space.high[0])
    actor = ProbabilisticActor(
        TensorDictModule(nn.Sequential(MLP(in_features=D, out_features=2 * A, depth=1, num_cells=32), NormalParamExtractor()),
                         in_keys=["observation"], out_keys=["loc", "scale"]),
        spec=env.full_action_spec["action"], in_keys=["loc", "scale"], out_keys=["action"],
        distribution_class=TanhNormal, distribution_kwargs={"low": -limit, "high": limit}, return_log_prob=True)
    critic = ValueOperator(MLP(in_features=D, out_features=1, depth=1, num_cells=32), in_keys=["observation"])
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, entropy_coeff=0.0)
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.95, lmbda=0.95)
    opt = torch.optim.Adam(loss.parameters(), 1e-3)
    before = [p.detach().clone() for p in actor.parameters()]
    collector = Collector(env, actor, frames_per_batch=E * T, total_frames=E * T * 2, auto_register_policy_transforms=False)
    for data in collector:
        assert data.batch_size == (E, T) and data["observation"].shape == (E, T, D)
        assert torch.isfinite(data["next", "reward"]).all()
        with torch.no_grad():
            loss.value_estimator(data, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
        out = loss(data.reshape(-1))
        opt.zero_grad()
        (out["loss_objective"] + out["loss_critic"]).backward()
        opt.step()
    collector.shutdown()
    assert any(not torch.equal(b, p) for b, p in zip(before, actor.parameters()))

"""The rollout's policy and bookkeeping steps, written to be replayed as CUDA graphs, collect exactly
what eager collection does — checked on the CPU with CUDA graph semantics emulated
(tests/graph_emulator.py: a replay re-runs the captured ops on the captured tensors and no Python).
The same comparison on a real GPU: tests/test_cuda_graph.py."""

from __future__ import annotations

import warnings

import pytest
import torch

from tests.graph_emulator import emulate_cuda_graphs
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.learn import PPOConfig, Trainer
from warpduel.learn.cuda_graph import GraphedStep
from warpduel.learn.rollout import _FIELDS
from warpduel.policy import Policy, PolicyConfig

POLICY = PolicyConfig(num_experts=4, body_dim=4, action_dim=2, encoder_hidden=(32,), expert_hidden=(32,),
                      value_hidden=(32,))
PPO = PPOConfig(lr=3e-3, epochs=2, minibatch_size=128, steps_per_env=12, cuda_graph=True)


def _trainer(graphed: bool) -> Trainer:
    torch.manual_seed(0)
    env = ToyReachEnv(ToyConfig(num_envs=16, horizon=7, seed=3))  # episodes end inside an iteration
    tr = Trainer(env, Policy(env.obs_dim, POLICY), PPO, seed=5)
    tr.collector.graphed = graphed
    return tr


def test_the_emulator_replays_stale_python_and_refuses_host_syncs(monkeypatch):
    """The emulator is faithful where it matters: Python run at capture is not run at replay."""
    emulate_cuda_graphs(monkeypatch)
    x, k = torch.zeros(3), {"v": 1.0}
    g = GraphedStep(lambda: x.add_(k["v"] * torch.ones(3)), what="a test step")
    for v in (1.0, 1.0, 1.0, 1.0, 5.0, 5.0):  # three warm-ups, the capture (run by its replay), replays
        k["v"] = v
        g("key")
    assert g.captures == 1 and torch.equal(x, torch.full((3,), 6.0))  # the captured 1.0, not 5.0
    y = torch.zeros(())
    sync = GraphedStep(lambda: y.add_(float(y) + 1.0), what="a syncing step")
    with pytest.warns(UserWarning, match="a syncing step could not be captured"):
        for _ in range(5):
            sync("key")
    assert sync.failed and float(y) == 2.0 ** 5 - 1  # every call ran, eagerly


def test_graphed_collection_is_eager_collection(monkeypatch):
    emulate_cuda_graphs(monkeypatch)
    eager, graphed = _trainer(False), _trainer(True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no capture may fail
        for _ in range(3):  # captured in the first iteration, replayed in the next ones
            m_e, m_g = eager.train_iteration(), graphed.train_iteration()
            for name in _FIELDS:
                assert torch.equal(getattr(eager.buffer, name), getattr(graphed.buffer, name)), name
            for k in ("reward_mean", "episodes", "episode_return", "episode_length", "policy_loss"):
                assert m_e[k] == m_g[k] or (m_e[k] != m_e[k] and m_g[k] != m_g[k]), (k, m_e[k], m_g[k])
    c = graphed.collector
    assert c._act_graph.captures == 1 and c._record_graph.captures == 1  # params are updated in place
    assert m_g["episodes"] > 0
    for a, b in zip(eager.policy.state_dict().values(), graphed.policy.state_dict().values()):
        assert torch.equal(a, b)


def test_a_resumed_graphed_collector_reads_the_loaded_state(monkeypatch, tmp_path):
    """Loading a checkpoint writes into the tensors a captured step reads, so the replays go on
    from the loaded state (and a new policy storage is a new graph)."""
    emulate_cuda_graphs(monkeypatch)
    eager, graphed = _trainer(False), _trainer(True)
    for tr in (eager, graphed):
        tr.train_iteration()
    eager.save(tmp_path / "a.pt")
    eager.train_iteration()  # eager moves on; graphed jumps to where eager was
    graphed.load(tmp_path / "a.pt")
    eager.load(tmp_path / "a.pt")
    for tr in (eager, graphed):
        tr.train_iteration()
    for name in _FIELDS:
        assert torch.equal(getattr(eager.buffer, name), getattr(graphed.buffer, name)), name
    graphed.policy.critic[0].weight = torch.nn.Parameter(graphed.policy.critic[0].weight.detach().clone())
    graphed.train_iteration()
    assert graphed.collector._act_graph.captures == 2  # the new storage was seen

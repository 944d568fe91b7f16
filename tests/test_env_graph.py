"""An env's whole control step replayed as one Warp graph (envs/captured.py) gives the eager step's
results bit for bit — episodes ending and worlds restarting inside the replayed steps included.
Checked on the CPU, where Warp captures too when the physics runs on MuJoCo-Warp's kernels."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.test_imitation_env import _standing_clip
from warpduel.config import SimConfig
from warpduel.envs.boxing import BoxingEnv
from warpduel.envs.competition_config import BoxingConfig, FencingConfig
from warpduel.envs.fencing import FencingEnv
from warpduel.envs.imitation import ImitationConfig, ImitationEnv


def _imitation(sim):
    return ImitationEnv([_standing_clip(60.0)], "boxing", num_envs=3, device="cpu", seed=3, sim=sim,
                        config=ImitationConfig(horizon=4))


def _boxing(sim):
    return BoxingEnv(num_envs=2, device="cpu", seed=1, sim=sim, config=dataclasses.replace(BoxingConfig(), match_s=0.1))


def _fencing(sim):
    return FencingEnv(num_envs=2, device="cpu", seed=2, sim=sim, config=dataclasses.replace(FencingConfig(), bout_s=0.1))


def _rollout(env, steps: int, load_at: int | None = None):
    env.reset()
    g = torch.Generator().manual_seed(0)
    shape = env.actions_t.shape
    rows, saved = [], None
    for i in range(steps):
        if i == load_at:
            saved = env.state_dict()
        obs, reward, term, trunc, info = env.step(torch.randn(shape, generator=g) * 0.5)
        rows.append([x.clone() for x in (obs, reward, term, trunc, info["final_obs"])])
    return rows, saved


@pytest.mark.parametrize("make", [_imitation, _boxing, _fencing], ids=["imitation", "boxing", "fencing"])
def test_the_captured_step_is_the_eager_step(make):
    eager = make(SimConfig(cpu_solver="mujoco-warp", graph=False))
    graphed = make(SimConfig(cpu_solver="mujoco-warp"))
    steps = 7
    want, state = _rollout(eager, steps, load_at=3)
    got, _ = _rollout(graphed, steps)
    assert eager._captured.captures == 0 and graphed._captured.captures == 1
    assert sum(int((r[2] | r[3]).sum()) for r in got) >= 2  # episodes ended and restarted in the replays
    for i, (a, b) in enumerate(zip(want, got)):
        for x, y in zip(a, b):
            assert torch.equal(x, y), i
    # a loaded state: the next replays (recaptured, the seed being a launch argument) go on from it
    graphed.load_state_dict(state)
    g = torch.Generator().manual_seed(0)
    for _ in range(3):
        torch.randn(graphed.actions_t.shape, generator=g)
    for i in range(3, steps):
        obs, reward, *_ = graphed.step(torch.randn(graphed.actions_t.shape, generator=g) * 0.5)
        assert torch.equal(obs, want[i][0]) and torch.equal(reward, want[i][1]), i
    assert graphed._captured.captures == 2


def test_the_default_cpu_physics_is_not_captured():
    env = _boxing(SimConfig())  # MuJoCo's C library, stepped from Python
    env.reset()
    for _ in range(3):
        env.step(torch.zeros(env.actions_t.shape))
    assert not env._captured.enabled and env._captured.captures == 0

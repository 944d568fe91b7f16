"""An env's whole control step replayed as one Warp graph (envs/captured.py) gives the eager step's
results bit for bit — episodes ending and worlds restarting inside the replayed steps included.
Checked on the CPU, where Warp captures too when the physics runs on MuJoCo-Warp's kernels."""

from __future__ import annotations

import pytest
import torch

from tests.env_cases import boxing, fencing, imitation, rollout
from warpduel.config import SimConfig


@pytest.mark.parametrize("make", [imitation, boxing, fencing], ids=["imitation", "boxing", "fencing"])
def test_the_captured_step_is_the_eager_step(make):
    eager = make(SimConfig(cpu_solver="mujoco-warp", graph=False))
    graphed = make(SimConfig(cpu_solver="mujoco-warp"))
    steps = 7
    want, state = rollout(eager, steps, load_at=3)
    got, _ = rollout(graphed, steps)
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
    env = boxing(SimConfig())  # MuJoCo's C library, stepped from Python
    env.reset()
    for _ in range(3):
        env.step(torch.zeros(env.actions_t.shape))
    assert not env._captured.enabled and env._captured.captures == 0

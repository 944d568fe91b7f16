"""Small envs and rollouts the tests share (no pytest here: the GPU check runs them bare)."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from warpduel.envs.boxing import BoxingEnv
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.envs.fencing_config import FencingConfig
from warpduel.envs.fencing import FencingEnv
from warpduel.envs.imitation import ImitationConfig, ImitationEnv
from warpduel.motion.clip import Clip


def standing_clip(seconds: float = 3.0) -> Clip:
    """A still standing reference in the rest pose (root at the rest height)."""
    from warpduel.skeleton import ROOT_HEIGHT

    frames = int(seconds * 30)
    q = np.zeros((frames, 58), np.float32)
    q[:, 2] = ROOT_HEIGHT - 0.005
    q[:, 6] = 1.0
    joints = ("lhip", "lknee", "lankle", "lowerback", "upperback", "chest", "lclavicle", "lshoulder", "lelbow",
              "lowerneck", "upperneck", "rclavicle", "rshoulder", "relbow", "rhip", "rknee", "rankle")
    return Clip(name="stand", fps=30.0, joint_q=q, joint_qd=np.zeros((frames, 57), np.float32),
                joint_names=joints, source="test")


def imitation(sim, device="cpu"):
    return ImitationEnv([standing_clip(60.0)], "boxing", num_envs=3, device=device, seed=3, sim=sim,
                        config=ImitationConfig(horizon=4))


def boxing(sim, device="cpu"):
    return BoxingEnv(num_envs=2, device=device, seed=1, sim=sim, config=dataclasses.replace(BoxingConfig(), match_s=0.1))


def fencing(sim, device="cpu"):
    return FencingEnv(num_envs=2, device=device, seed=2, sim=sim, config=dataclasses.replace(FencingConfig(), bout_s=0.1))


def rollout(env, steps: int, load_at: int | None = None):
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

"""GPU smoke test of the imitation env: N worlds track a synthetic swaying clip with random
actions; prints env steps/s (all worlds) and whether every tensor stayed finite."""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import torch

from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.clip import Clip
from warpduel.skeleton import ROOT_HEIGHT

JOINTS = ("lhip", "lknee", "lankle", "lowerback", "upperback", "chest", "lclavicle", "lshoulder", "lelbow",
          "lowerneck", "upperneck", "rclavicle", "rshoulder", "relbow", "rhip", "rknee", "rankle")


def sway_clip(seconds=20.0) -> Clip:
    t = np.arange(int(seconds * 30)) / 30.0
    q = np.zeros((len(t), 58), np.float32)
    q[:, 2] = ROOT_HEIGHT - 0.005
    q[:, 6] = 1.0
    q[:, 7 + 3 * JOINTS.index("lshoulder") + 1] = -0.8 * (1 + np.sin(2 * np.pi * 0.5 * t)) / 2
    qd = np.gradient(q, 1 / 30.0, axis=0)[:, 1:].astype(np.float32)
    qd[:, :6] = 0
    return Clip(name="sway", fps=30.0, joint_q=q, joint_qd=qd, joint_names=JOINTS, source="synthetic")


def main(envs: int, steps: int) -> None:
    t_start = time.perf_counter()
    env = ImitationEnv([sway_clip()], "boxing", num_envs=envs, device="cuda:0", seed=0)
    print(f"built in {time.perf_counter() - t_start:.1f} s", flush=True)
    env.reset()
    gen = torch.Generator(device=env.device).manual_seed(0)
    finite = True
    for _ in range(3):
        env.step(torch.randn(envs, 51, device=env.device, generator=gen) * 0.2)
    torch.cuda.synchronize()
    print(f"first steps done at {time.perf_counter() - t_start:.1f} s", flush=True)
    t0 = time.perf_counter()
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(torch.randn(envs, 51, device=env.device, generator=gen) * 0.2)
        rewards.append(r.mean())
    torch.cuda.synchronize()
    dt = time.perf_counter() - t0
    finite = bool(torch.isfinite(obs).all() and torch.isfinite(torch.stack(rewards)).all())
    print(json.dumps({"check": "imitation_env_gpu", "envs": envs, "steps": steps,
                      "env_steps_per_s": envs * steps / dt, "finite": finite,
                      "mean_reward": float(torch.stack(rewards).mean())}))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4096, int(sys.argv[2]) if len(sys.argv) > 2 else 60)

"""How many solver iterations does MuJoCo's C library need per substep at a training rollout's states?
Rolls 64 one-boxer imitation worlds out under exploration noise (σ 0.05 around the clips' mean
pose), then replays one control step of every world from its state, at every 5th step of the last
two seconds, on one MjData, and prints the distribution of the most iterations any substep took.
    python3 bench/solver_iterations_cpu.py [SPORT]      (CPU only: the worlds' MuJoCo C batch)"""
import json
import sys

import mujoco
import numpy as np
import torch

from warpduel import sports
from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.builtin import builtin_clips

sport = sys.argv[1] if len(sys.argv) > 1 else "boxing"
n = 64
env = ImitationEnv(builtin_clips(sports.get(sport).clips), sport, num_envs=n, device="cpu", seed=0)
batch = env.world.batch
m = batch.mj_model
g = torch.Generator().manual_seed(0)
env.reset()
rest = env.actions_t.clone()
d = mujoco.MjData(m)
most = []
for k in range(90):
    env.step(rest + 0.05 * torch.randn(rest.shape, generator=g))
    if k < 30 or k % 5:
        continue
    for w in range(n):  # replay this world's next control step from its state and warm start
        mujoco.mj_setState(m, d, batch.state[w], batch._state_spec)
        d.qacc_warmstart[:] = batch.warmstart[w]
        d.ctrl[:] = batch.ctrl[w, 0]
        worst = 0
        for _ in range(batch.substeps):
            mujoco.mj_step(m, d)
            worst = max(worst, int(d.solver_niter.max()))
        most.append(worst)
a = np.array(most)
print(json.dumps({"sport": sport, "limit": [int(m.opt.iterations), int(m.opt.ls_iterations)],
                  "control_steps": len(a), "mean": float(a.mean()), "p50": float(np.percentile(a, 50)),
                  "p99": float(np.percentile(a, 99)), "max": int(a.max()), "share_over_5": float((a > 5).mean())}))

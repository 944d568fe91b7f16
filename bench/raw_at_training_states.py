"""Is the physics of a training rollout dearer than the benchmark's raw step (worlds standing at rest)?
Times, in one process: the raw step of standing worlds (what `bench` and `bench --train` divide by), then
the same raw step on worlds whose states come from an imitation rollout (reference-state starts,
exploration noise), then the env step itself; on MuJoCo-Warp also the solver's iterations per world at
those states (the last substep of each of the rollout's control steps) and of the slowest world per step
(the solver loop of a batch runs until its slowest world converges or hits the limit). On a CPU,
``--set sim.cpu_solver=mujoco-warp`` counts MuJoCo-Warp's (float32) iterations with its CPU kernels.
    python3 bench/raw_at_training_states.py [WORLDS] [STEPS] [--set sim.iterations=10 ...]"""
import argparse
import json
import time

import numpy as np
import torch
import warp as wp

from warpduel import sports
from warpduel.config import SimConfig, parse_overrides, replace_from_mapping
from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.builtin import builtin_clips

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("worlds", type=int, nargs="?", default=4096)
ap.add_argument("steps", type=int, nargs="?", default=24)
ap.add_argument("--set", action="append", default=[], help="a sim setting, e.g. sim.iterations=10")
args = ap.parse_args()
n, steps = args.worlds, args.steps
sim = replace_from_mapping(SimConfig(), parse_overrides(args.set).get("sim", {}), "--set sim")
dev = "cuda:0" if torch.cuda.is_available() else "cpu"
env = ImitationEnv(builtin_clips(sports.get("boxing").clips), "boxing", num_envs=n, device=dev, seed=0, sim=sim)
w = env.world


def timed(fn, k):
    fn()
    wp.synchronize()
    t = time.perf_counter()
    for _ in range(k):
        fn()
    wp.synchronize()
    return k * n / (time.perf_counter() - t)


def last_substep_iterations() -> np.ndarray | None:
    """Per world, the solver iterations of the control step's last substep (MuJoCo-Warp only)."""
    data = getattr(getattr(w, "solver", None), "mjw_data", None)
    if data is None or w.batch is not None:
        return None
    return data.solver_niter.numpy().reshape(-1).copy()


def solver_iterations(samples: list[np.ndarray]) -> dict:
    """Over the rollout's control steps: per world and per step (``niter_*``), and per step the batch's
    slowest world (``batch_max_*``: what the batch's solver loop waits for)."""
    if not samples:
        return {}
    it = np.stack(samples)  # (control steps, worlds)
    slowest = it.max(axis=1)
    return {"niter_mean": float(it.mean()), "niter_p99": float(np.percentile(it, 99)), "niter_max": int(it.max()),
            "at_limit": float((it >= sim.iterations).mean()), "batch_max_mean": float(slowest.mean()),
            "batch_max_steps_at_limit": float((slowest >= sim.iterations).mean()), "niter_samples": int(it.size)}


g = torch.Generator(device=env.device).manual_seed(0)
obs = env.reset()
rest = env.actions_t.clone()
noise = lambda: env.step(rest + 0.05 * torch.randn(rest.shape, generator=g, device=env.device))  # noqa: E731
standing = timed(w.raw_step, steps)  # straight after reset: the reference-state starts (moving poses)
samples = []
for _ in range(60):
    noise()  # two seconds of rollout: worlds in motion, some falling and restarting
    if (last := last_substep_iterations()) is not None:
        samples.append(last)
rows = {"worlds": n, "device": dev, "iterations": sim.iterations, "ls_iterations": sim.ls_iterations,
        "physics_hz": sim.physics_hz, "raw_after_reset": standing, "env_step": timed(noise, steps)}
rows.update(solver_iterations(samples))
rows["raw_at_rollout_states"] = timed(w.raw_step, steps)
from warpduel.bench import bench_one
from warpduel.config import sport_config

rows["raw_bench_standing"] = bench_one(sport_config("boxing"), n, dev, steps, players=1, repeats=2, sim=sim).raw_steps_per_s
print(json.dumps(rows))

"""Is the physics of a training rollout dearer than the benchmark's raw step (worlds standing at rest)?
Times, in one process: the raw step of standing worlds (what `bench` and `bench --train` divide by), then
the same raw step on worlds whose states come from an imitation rollout (reference-state starts,
exploration noise), then the env step itself.   python3 bench/raw_at_training_states.py [WORLDS] [STEPS]"""
import json, sys, time

import torch
import warp as wp

from warpduel import sports
from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.builtin import builtin_clips

n, steps = (int(a) for a in (sys.argv[1:] + ["4096", "24"])[:2])
dev = "cuda:0" if torch.cuda.is_available() else "cpu"
env = ImitationEnv(builtin_clips(sports.get("boxing").clips), "boxing", num_envs=n, device=dev, seed=0)
w = env.world


def timed(fn, k):
    fn()
    wp.synchronize()
    t = time.perf_counter()
    for _ in range(k):
        fn()
    wp.synchronize()
    return k * n / (time.perf_counter() - t)


g = torch.Generator(device=env.device).manual_seed(0)
obs = env.reset()
rest = env.actions_t.clone()
noise = lambda: env.step(rest + 0.05 * torch.randn(rest.shape, generator=g, device=env.device))  # noqa: E731
standing = timed(w.raw_step, steps)  # straight after reset: the reference-state starts (moving poses)
for _ in range(60):
    noise()  # two seconds of rollout: worlds in motion, some falling and restarting
rows = {"worlds": n, "device": dev, "raw_after_reset": standing, "env_step": timed(noise, steps)}
rows["raw_at_rollout_states"] = timed(w.raw_step, steps)
from warpduel.bench import bench_one
from warpduel.config import sport_config

rows["raw_bench_standing"] = bench_one(sport_config("boxing"), n, dev, steps, players=1, repeats=2).raw_steps_per_s
print(json.dumps(rows))

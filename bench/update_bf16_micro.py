"""Wall time of 20 PPO-like minibatch steps (256 rows, the boxing policy, one torch thread) in float32 and
under torch.autocast(bfloat16) on the CPU.  python3 bench/update_bf16_micro.py"""
import time

import torch

from update_micro_setup import minibatch_setup

p, opt, obs, om, act = minibatch_setup(1)


def step(bf):
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf):
        out = p.evaluate(obs, om, act)
        loss = -(out.log_prob.float().mean()) + out.value.float().pow(2).mean()
    opt.zero_grad()
    loss.backward()
    opt.step()


for bf in (False, True, False, True):
    for _ in range(3):
        step(bf)
    t = time.perf_counter()
    for _ in range(20):
        step(bf)
    print("bf16" if bf else "fp32", round(time.perf_counter() - t, 3))

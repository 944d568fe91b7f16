"""Wall time of 30 PPO-like minibatch steps (256 rows, the boxing policy) at THREADS torch threads:
how the update's thread count fares on a shared CPU.  python3 bench/update_threads_micro.py THREADS"""
import os
import sys
import time

import torch

from update_micro_setup import minibatch_setup

p, opt, obs, om, act = minibatch_setup(int(sys.argv[1]))


def step():
    out = p.evaluate(obs, om, act)
    loss = -(out.log_prob.mean()) + out.value.pow(2).mean()
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(p.parameters(), 1.0)
    opt.step()


for _ in range(5):
    step()
t = time.perf_counter()
for _ in range(30):
    step()
wait = f"{os.environ.get('OMP_WAIT_POLICY', 'default')}/{os.environ.get('GOMP_SPINCOUNT', '-')}"
print(f"{wait} threads {sys.argv[1]}: {time.perf_counter() - t:.3f} s per 30 steps")

"""Wall time of 30 PPO-like minibatch steps (256 rows, the boxing policy) at THREADS torch threads:
how the update's thread count fares on a shared CPU.  python3 bench/update_threads_micro.py THREADS"""
import os
import sys
import time

import torch

from warpduel.policy import Policy, PolicyConfig

torch.set_num_threads(int(sys.argv[1]))
torch.manual_seed(0)
p = Policy(700, PolicyConfig.for_sport("boxing"))
opt = torch.optim.Adam(p.parameters(), lr=1e-5, fused=True)
obs = torch.randn(256, 700)
om = torch.full((256, 8), 1 / 8)
act = torch.randn(256, 51)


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

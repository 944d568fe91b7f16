"""Wall time of 20 PPO-like minibatch steps (256 rows, the boxing policy, one torch thread) in float32 and
under torch.autocast(bfloat16) on the CPU.  python3 bench/update_bf16_micro.py"""
import time

import torch

from warpduel.policy import Policy, PolicyConfig

torch.set_num_threads(1)
torch.manual_seed(0)
p = Policy(700, PolicyConfig.for_sport("boxing"))
opt = torch.optim.Adam(p.parameters(), lr=1e-5, fused=True)
obs = torch.randn(256, 700)
om = torch.full((256, 8), 1 / 8)
act = torch.randn(256, 51)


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

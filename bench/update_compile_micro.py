"""Wall time of 20 PPO-like minibatch steps (256 rows, the boxing policy, one torch thread), eager and
with the loss under torch.compile (CPU inductor), twice each.  python3 bench/update_compile_micro.py"""
import time

import torch

from update_micro_setup import minibatch_setup

p, opt, obs, om, act = minibatch_setup(1)


def loss_fn(obs, om, act):
    out = p.evaluate(obs, om, act)
    return -(out.log_prob.mean()) + out.value.pow(2).mean()


def step(f):
    opt.zero_grad()
    f(obs, om, act).backward()
    opt.step()


compiled = torch.compile(loss_fn)
for name, f in (("eager", loss_fn), ("compiled", compiled), ("eager", loss_fn), ("compiled", compiled)):
    for _ in range(3):
        step(f)
    t = time.perf_counter()
    for _ in range(20):
        step(f)
    print(name, round(time.perf_counter() - t, 3))

"""What the update micro-benchmarks (update_*_micro.py) share: the boxing policy, its Adam and one
minibatch of 256 rows, at a given number of torch threads."""
import torch

from warpduel.policy import Policy, PolicyConfig


def minibatch_setup(threads: int = 1):
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    policy = Policy(700, PolicyConfig.for_sport("boxing"))
    opt = torch.optim.Adam(policy.parameters(), lr=1e-5, fused=True)
    return policy, opt, torch.randn(256, 700), torch.full((256, 8), 1 / 8), torch.randn(256, 51)

"""Tracking warm start: behaviour cloning of reference-replaying PD targets before PPO.

Not in the paper, which runs PPO from a random policy for days. A fresh policy holds the clips'
mean pose and earns little imitation reward (fencing ~0.15); simply using the next reference
frame as PD target earns about twice that (``bench/open_loop_tracking.py``). So before PPO the
policy is regressed onto those targets, DAgger style: each iteration rolls the *current* policy out
(with its exploration noise, so the states are the ones PPO will see), labels every state with the
reference joint angles ``lead`` control steps ahead, and fits the action mean to them (MSE) while
the critic fits the rollout's λ-returns, so PPO starts with a critic of the policy it improves.
The observation normaliser is updated from the same rollouts. Under DD-PPO gradients and
normaliser moments are averaged over ranks, so every rank ends with the same policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from warpduel.errors import WarpduelError
from warpduel.learn.distributed import Communicator
from warpduel.learn.rollout import Collector, RolloutBuffer, compute_gae


@dataclass(frozen=True)
class WarmStartConfig:
    iterations: int = 0  # 0: off (the paper's PPO from scratch)
    steps: int = 8  # control steps per env per iteration
    epochs: int = 4
    minibatch_size: int = 4096
    lr: float = 1e-3
    # label = the reference this many control steps ahead: PD targets lag, and open loop (noise 0.05)
    # lead 1/2/3/4/6 earn boxing 0.28/0.33/0.36/0.32/0.23, fencing 0.31/0.35/0.36/0.35/0.30
    lead: int = 3
    value_coef: float = 0.5

    def validate(self) -> None:
        if self.iterations < 0 or self.steps < 1 or self.epochs < 1 or self.minibatch_size < 1 or self.lead < 0:
            raise WarpduelError("warm_start: iterations must be ≥ 0; steps, epochs, minibatch_size ≥ 1; lead ≥ 0")
        if self.lr <= 0:
            raise WarpduelError("warm_start.lr must be positive")


def tracking_warm_start(policy, env, cfg: WarmStartConfig, *, gamma: float, lam: float, seed: int,
                        comm: Communicator | None = None,
                        on_iteration: Callable[[int, dict], None] | None = None) -> list[dict]:
    """Run ``cfg.iterations`` rounds; ``env`` needs ``reference_actions(lead)`` (the imitation env).
    Returns one metrics dict per round: ``bc_loss`` (mean squared action error, rad²),
    ``value_loss`` and ``reward_mean`` (of the round's rollout, i.e. of the policy before the fit)."""
    cfg.validate()
    comm = comm or Communicator()
    comm.broadcast_module_(policy)
    device = torch.device(env.device)
    E, T = env.num_envs, cfg.steps
    params = [p for name, p in policy.named_parameters() if p.requires_grad and name != "log_std"]
    opt = torch.optim.Adam(params, lr=cfg.lr)
    shuffle = torch.Generator()
    shuffle.manual_seed(seed)
    # the PPO collector, so the rounds explore exactly as PPO's iterations will
    buf = RolloutBuffer(T, E, env.obs_dim, env.action_dim, policy.cfg.num_experts, device)
    collector = Collector(env, policy, seed)
    target = torch.zeros(T, E, env.action_dim, device=device, dtype=torch.float32)
    history = []
    for it in range(cfg.iterations):
        collector.begin(buf)
        for t in range(T):
            target[t].copy_(env.reference_actions(cfg.lead))
            obs, reward, term, trunc, info = env.step(collector.act(t))
            collector.record(t, obs, reward, term, trunc, info["final_obs"])
        collector.finish()
        _, ret = compute_gae(buf.rewards, buf.values, buf.terminated, buf.truncated, buf.final_values,
                             buf.last_values, gamma, lam)
        policy.obs_norm.update(comm.all_reduce_moments(collector.take_moments()))

        flat = lambda x: x.reshape(T * E, *x.shape[2:])  # noqa: E731 - sample order does not matter here
        data = (flat(buf.obs), flat(buf.omega_prev), flat(target), flat(ret))
        n = T * E
        mb = max(1, min(n, cfg.minibatch_size // comm.world_size))
        sums = torch.zeros(2, device=device, dtype=torch.float64)
        steps = 0
        policy.train()
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=shuffle)[: (n // mb) * mb].reshape(-1, mb).to(device)
            for idx in perm:
                o, w, a, r = (x[idx] for x in data)
                mean = policy(o, w)[0]
                bc = ((mean - a) ** 2).mean()
                vl = ((policy.value(o) - r) ** 2).mean()
                opt.zero_grad(set_to_none=True)
                (bc + cfg.value_coef * vl).backward()
                comm.all_reduce_gradients(params)
                opt.step()
                sums += torch.stack([bc, vl]).detach().double()
                steps += 1
        policy.eval()
        bc_loss, value_loss = (sums / max(steps, 1)).tolist()
        row = comm.reduce_metrics({"bc_loss": bc_loss, "value_loss": value_loss, "reward_mean": float(buf.rewards.mean())})
        history.append(row)
        if on_iteration is not None:
            on_iteration(it + 1, row)
    return history

"""DD-PPO plumbing on torch.distributed (paper §4.4: every worker computes gradients on its own samples,
gradients are averaged by all-reduce, no central learner).

Launch with ``torchrun --nproc-per-node=G ...``: :func:`init_distributed` reads the torchrun
environment, pins one CUDA device per rank (torch *and* Warp, before any model or env is built)
and picks NCCL on GPU, gloo on CPU. Without a torchrun environment it is a single process and
:class:`Communicator` is a no-op, so the learner code has one path.

What is all-reduced, and why each is needed for ranks to stay identical:
- gradients (mean) before every optimiser step, with the minibatch's approximate KL riding along
  in the same buffer so a KL-adaptive learning rate changes identically on every rank;
- advantage mean/variance (the whole batch is normalised with global statistics);
- observation-normaliser moments once per iteration;
- logged metrics (mean over ranks; episode returns as sums and counts).
Parameters are broadcast from rank 0 once at start; after that the identical updates keep them
equal.

Per rank, in this order::

    ctx = init_distributed()                      # before building any env or model
    seed_everything(rank_seed(seed, ctx.rank))
    env = SomeEnv(..., device=ctx.device)         # Warp's current device is already this rank's GPU
    policy = Policy(env.obs_dim, policy_cfg).to(ctx.device)
    trainer = Trainer(env, policy, ppo_cfg, seed=seed, comm=Communicator())
    for _ in range(ppo_cfg.iterations):
        metrics = trainer.train_iteration()       # already reduced over ranks
        if ctx.is_main: log(metrics)
"""

from __future__ import annotations

import datetime
import os
import random
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist

from warpduel.errors import WarpduelError
from warpduel.learn.normalizer import Moments


@dataclass(frozen=True)
class DistContext:
    rank: int
    world_size: int
    local_rank: int
    device: torch.device
    backend: str | None  # None: single process, no process group

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def select_device(local_rank: int = 0, device: str | None = None) -> torch.device:
    """``cuda:local_rank`` when CUDA is there (unless ``device="cpu"``), else CPU; sets both torch's
    and Warp's current device, so later Warp arrays and torch tensors land on this rank's GPU."""
    import warp as wp

    if device == "cpu" or (device is None and not torch.cuda.is_available()):
        wp.set_device("cpu")
        return torch.device("cpu")
    torch.cuda.set_device(local_rank)
    wp.set_device(f"cuda:{local_rank}")
    return torch.device(f"cuda:{local_rank}")


def init_distributed(
    device: str | None = None,
    backend: str | None = None,
    *,
    rank: int | None = None,
    world_size: int | None = None,
    local_rank: int | None = None,
    init_method: str = "env://",
    timeout_s: float = 600.0,
) -> DistContext:
    """Join the process group described by torchrun's env vars (or by the explicit arguments).

    A world size of 1 creates no process group. ``timeout_s`` bounds every collective, so a rank
    that died makes the others fail instead of hanging forever.
    """
    rank = int(os.environ.get("RANK", 0)) if rank is None else rank
    world_size = int(os.environ.get("WORLD_SIZE", 1)) if world_size is None else world_size
    local_rank = int(os.environ.get("LOCAL_RANK", rank)) if local_rank is None else local_rank
    dev = select_device(local_rank, device)
    if world_size == 1:
        return DistContext(0, 1, 0, dev, None)
    backend = backend or ("nccl" if dev.type == "cuda" else "gloo")
    if not dist.is_initialized():
        dist.init_process_group(
            backend,
            init_method=init_method,
            rank=rank,
            world_size=world_size,
            timeout=datetime.timedelta(seconds=timeout_s),
            device_id=dev if dev.type == "cuda" else None,
        )
    return DistContext(rank, world_size, local_rank, dev, backend)


def shutdown(*, wait_for_peers: bool = True) -> None:
    """Leave the process group. On a normal exit every rank first waits for the others: a rank
    that tears its gloo connections down while a peer is still using them can abort that peer
    (SIGABRT, "terminate called without an active exception"). After an error, ``wait_for_peers
    = False`` leaves at once (a peer that died would make the barrier wait for its timeout)."""
    if not dist.is_initialized():
        return
    if wait_for_peers:
        dist.barrier()
    dist.destroy_process_group()


def rank_seed(seed: int, rank: int) -> int:
    """Per-rank seed: ranks must explore differently (different env draws and action noise)."""
    return seed + rank


def seed_everything(seed: int) -> None:
    """Python ``random``, numpy and torch (CPU and every CUDA device) from one seed."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


class Communicator:
    """Collectives used by the learner; a no-op for a single process."""

    def __init__(self, group: dist.ProcessGroup | None = None):
        self.group = group
        self.active = dist.is_available() and dist.is_initialized()
        self.world_size = dist.get_world_size(group) if self.active else 1
        self.rank = dist.get_rank(group) if self.active else 0
        if self.world_size == 1:
            self.active = False

    def all_reduce_sum_(self, t: torch.Tensor) -> torch.Tensor:
        if self.active:
            dist.all_reduce(t, op=dist.ReduceOp.SUM, group=self.group)
        return t

    def all_reduce_mean_(self, t: torch.Tensor) -> torch.Tensor:
        if self.active:
            dist.all_reduce(t, op=dist.ReduceOp.SUM, group=self.group)
            t.div_(self.world_size)
        return t

    def all_reduce_gradients(
        self, params: list[torch.Tensor], extra: torch.Tensor | None = None
    ) -> torch.Tensor | None:
        """Average the gradients of ``params`` (and the 1-D ``extra`` statistics) over ranks in one
        flat all-reduce. A parameter without a gradient contributes zeros (same on every rank)."""
        if not self.active:
            return extra
        flat = [
            p.grad.reshape(-1) if p.grad is not None else torch.zeros(p.numel(), device=p.device) for p in params
        ]
        if extra is not None:
            flat.append(extra.reshape(-1).to(flat[0].dtype) if flat else extra.reshape(-1))
        buf = torch.cat(flat)
        self.all_reduce_mean_(buf)
        offset = 0
        for p in params:
            n = p.numel()
            if p.grad is None:
                p.grad = torch.zeros_like(p)
            p.grad.copy_(buf[offset : offset + n].view_as(p))
            offset += n
        return buf[offset:] if extra is not None else None

    def all_reduce_moments(self, m: Moments) -> Moments:
        """Moments of all ranks' samples together (exact: two passes, mean then M2 about it)."""
        if not self.active:
            return m
        c = m.count.reshape(-1)  # scalar or per-entry counts
        first = torch.cat([c, m.mean * m.count])
        self.all_reduce_sum_(first)
        count = first[: c.numel()].reshape(m.count.shape)
        mean = first[c.numel() :] / torch.clamp(count, min=1.0)
        m2 = m.m2 + m.count * (m.mean - mean) ** 2
        self.all_reduce_sum_(m2)
        return Moments(count, mean, m2)

    def batch_mean_var(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and (population) variance of ``x`` over all ranks' elements."""
        m = self.all_reduce_moments(Moments.of_batch(x.reshape(-1, 1)))
        return m.mean[0].to(x.dtype), m.var[0].to(x.dtype)

    def broadcast_module_(self, module: torch.nn.Module, src: int = 0) -> None:
        """Rank ``src``'s parameters and buffers everywhere (ranks were seeded differently)."""
        if not self.active:
            return
        with torch.no_grad():
            for t in list(module.parameters()) + list(module.buffers()):
                dist.broadcast(t.data, src=src, group=self.group)

    def reduce_metrics(self, metrics: dict[str, float], sums: dict[str, float] | None = None) -> dict[str, float]:
        """Mean of each metric over ranks (one collective); keys in ``sums`` are summed instead."""
        sums = sums or {}
        keys, skeys = sorted(metrics), sorted(sums)
        if not self.active:
            return {**metrics, **sums}
        t = torch.tensor([float(metrics[k]) for k in keys] + [float(sums[k]) for k in skeys], dtype=torch.float64)
        if dist.get_backend(self.group) == "nccl":
            t = t.cuda()
        self.all_reduce_sum_(t)
        t = t.cpu()
        out = {k: float(t[i]) / self.world_size for i, k in enumerate(keys)}
        out.update({k: float(t[len(keys) + i]) for i, k in enumerate(skeys)})
        return out

    def assert_same(self, value: int, what: str, device: torch.device | str = "cpu") -> None:
        """Fail loudly (instead of deadlocking in a later collective) when ranks disagree on a
        count that fixes how many collectives follow, e.g. minibatches per epoch."""
        if not self.active:
            return
        t = torch.tensor([value, -value], dtype=torch.int64, device=device)
        dist.all_reduce(t, op=dist.ReduceOp.MAX, group=self.group)
        if int(t[0]) != value or int(-t[1]) != value:
            raise WarpduelError(
                f"DD-PPO ranks disagree on {what}: this rank has {value}, the ranks {int(-t[1])}..{int(t[0])}",
                hint="give every rank the same number of envs",
            )

    def barrier(self) -> None:
        if self.active:
            dist.barrier(group=self.group)

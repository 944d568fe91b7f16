"""Running observation normalisation with mergeable statistics.

Statistics are kept as (count, mean, M2) "moments" so that two sets computed on different data can
be merged exactly (Chan et al.'s parallel variance). That is what lets DD-PPO ranks all-reduce the
statistics of their own samples (see ``distributed.Communicator.all_reduce_moments``) and end up
with identical normalisers, equal to the statistics of all ranks' samples taken together.

Everything is float64: a run merges ~4000 iterations × 100k samples, and float32 means drift.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class Moments:
    """Count, mean and sum of squared deviations (M2) of a set of D-dimensional samples."""

    count: torch.Tensor  # () or (D,) float64 (per-entry counts after partial freezing/loading)
    mean: torch.Tensor  # (D,) float64
    m2: torch.Tensor  # (D,) float64

    @staticmethod
    def zeros(dim: int, device: torch.device | str = "cpu") -> Moments:
        z = torch.zeros(dim, dtype=torch.float64, device=device)
        return Moments(torch.zeros((), dtype=torch.float64, device=device), z, z.clone())

    @staticmethod
    def of_batch(x: torch.Tensor) -> Moments:
        """Moments of the rows of ``x`` (..., D)."""
        x = x.reshape(-1, x.shape[-1]).to(torch.float64)
        mean = x.mean(0)
        m2 = ((x - mean) ** 2).sum(0)
        # a fill, not torch.tensor(): that is a blocking host-to-device copy, once per control step
        return Moments(torch.full((), float(x.shape[0]), dtype=torch.float64, device=x.device), mean, m2)

    def merge(self, other: Moments) -> Moments:
        """Moments of the union of both sample sets (exact, order-independent up to rounding)."""
        n = self.count + other.count
        safe_n = torch.clamp(n, min=1.0)  # both empty: stay at zero without dividing by zero
        delta = other.mean - self.mean
        mean = self.mean + delta * (other.count / safe_n)
        m2 = self.m2 + other.m2 + delta**2 * (self.count * other.count / safe_n)
        return Moments(n, mean, m2)

    @property
    def var(self) -> torch.Tensor:
        return self.m2 / torch.clamp(self.count, min=1.0)


class RunningNormalizer(nn.Module):
    """``(x - mean) / std`` clipped to ±clip, with statistics of every sample merged so far.

    The statistics are buffers, so they travel with ``state_dict()`` (checkpoints, decoder files).
    ``frozen`` marks entries whose statistics no longer change: after transfer the body-state
    entries keep the pre-training statistics the motor decoder was trained with.
    Before any update the normaliser is the identity (mean 0, var 1).
    """

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8, enabled: bool = True):
        super().__init__()
        self.dim = dim
        self.clip = clip
        # Added to the variance: a (nearly) constant feature would otherwise be scaled by a huge
        # factor and saturate the clip on the first float-noise deviation.
        self.eps = eps
        self.enabled = enabled
        # Per-entry counts: loading pre-trained body statistics into part of a new, larger
        # observation (transfer) leaves the other entries at zero samples.
        self.register_buffer("count", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("frozen", torch.zeros(dim, dtype=torch.bool))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        mean = self.mean.to(x.dtype)
        inv_std = torch.rsqrt(self.var + self.eps).to(x.dtype)
        return torch.clamp((x - mean) * inv_std, -self.clip, self.clip)

    def moments(self) -> Moments:
        return Moments(self.count.clone(), self.mean.clone(), self.var * self.count)

    @torch.no_grad()
    def update(self, batch: Moments) -> None:
        """Merge the moments of new samples (already all-reduced across ranks under DD-PPO)."""
        if not self.enabled:
            return
        merged = self.moments().merge(batch)
        keep = self.frozen | (merged.count == 0)  # no samples yet: stay the identity
        self.mean.copy_(torch.where(keep, self.mean, merged.mean))
        self.var.copy_(torch.where(keep, self.var, merged.var))
        self.count.copy_(torch.where(keep, self.count, merged.count))

    def freeze(self, index: slice | torch.Tensor, frozen: bool = True) -> None:
        """Stop (or resume) updating the statistics of the given entries."""
        self.frozen[index] = frozen

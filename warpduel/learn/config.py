"""PPO hyper-parameters (authors' cfg; docs/training.md#ppo) as a frozen dataclass."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from warpduel.errors import WarpduelError


@dataclass(frozen=True)
class PPOConfig:
    """The rollout length is per world (``steps_per_env``, the rsl_rl / rl_games convention): an
    iteration collects worlds × steps_per_env samples per rank, so a CPU run of a few worlds takes
    a few seconds per iteration, not the cfg's 100k samples (4096 worlds × 24 steps ≈ 100k).
    ``minibatch_size`` is *global*: under DD-PPO each of W ranks uses minibatches of
    minibatch_size / W (gradients are averaged, so W equal local minibatches = one global minibatch)."""

    gamma: float = 0.95
    lam: float = 0.95
    clip: float = 0.2
    lr: float = 2e-5
    epochs: int = 20
    minibatch_size: int = 1000
    steps_per_env: int = 24  # control steps per world per iteration (0.8 s at 30 Hz)
    iterations: int = 4000

    # Not given by the paper or cfg; conventional values.
    value_coef: float = 0.5
    value_clip: float | None = None  # PPO2-style clip of V around the stored value; None = off
    entropy_coef: float = 0.0  # constant std ⇒ entropy is constant; matters only with learn_std
    max_grad_norm: float | None = 1.0
    normalize_advantages: bool = True  # over the whole (all-ranks) batch, not per minibatch
    # The critic fits returns scaled by their running mean and std (PopArt: V stays continuous when
    # the statistics move); boxing's returns are in newtons (docs/training.md#value-normalisation).
    value_norm: bool = True
    value_norm_rate: float = 0.1  # weight of each iteration's returns in the running statistics
    adam_eps: float = 1e-5
    # KL-adaptive learning rate (rsl_rl rule): lr /= factor when KL > 2·target, ×= when < target/2.
    adaptive_lr: bool = False
    target_kl: float = 0.01
    lr_factor: float = 1.5
    lr_min: float = 1e-6
    lr_max: float = 1e-2
    # How training runs on a GPU, not what it computes (docs/training.md#speed): each PPO minibatch
    # step (one process only) and each half of a rollout step (the policy's action, the
    # transition's bookkeeping) replayed as one CUDA graph, and TF32 tensor cores for float32 matmuls.
    cuda_graph: bool = True
    tf32: bool = True
    # A learning change, off by default (docs/training.md#overlapped-update): each iteration's update
    # learns from the previous iteration's samples while this iteration's rollout runs beside it.
    overlap_update: bool = False
    # After a resume without Adam's moments (a compact campaign store), the first updates, until this
    # many minibatch steps have run, only re-estimate the moments (learning rate 0): Adam's first steps
    # from fresh moments move every weight by about the full rate (docs/training.md#resuming-a-compact-store).
    moment_warmup_steps: int = 100

    def samples_per_iter(self, num_envs: int, world_size: int = 1) -> int:
        """Samples one iteration collects on all ranks together."""
        return self.steps_per_env * num_envs * world_size

    def validate(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise WarpduelError(f"ppo.{f.name} must be a finite number, got {v}")
        if not (0 <= self.gamma <= 1 and 0 <= self.lam <= 1):
            raise WarpduelError("ppo.gamma and ppo.lam must be in [0, 1]")
        if self.clip <= 0 or self.lr <= 0:
            raise WarpduelError("ppo.clip and ppo.lr must be positive")
        if self.epochs < 1 or self.minibatch_size < 1 or self.steps_per_env < 1:
            raise WarpduelError("ppo.epochs, ppo.minibatch_size and ppo.steps_per_env must be ≥ 1")
        if self.moment_warmup_steps < 0:
            raise WarpduelError(f"ppo.moment_warmup_steps must be ≥ 0 (0 = off), got {self.moment_warmup_steps}")
        if not 0.0 < self.value_norm_rate <= 1.0:
            raise WarpduelError(f"ppo.value_norm_rate must be in (0, 1], got {self.value_norm_rate}")
        for name in ("value_clip", "max_grad_norm"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise WarpduelError(f"ppo.{name} must be positive (or left out: off), got {v}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> PPOConfig:
        names = {f.name for f in dataclasses.fields(PPOConfig)}
        unknown = set(d) - names
        if unknown:
            raise WarpduelError(f"ppo config: unknown keys {sorted(unknown)}")
        return PPOConfig(**d)


"""Learning: PPO / DD-PPO on batched device envs.

Modules, one concern each: ``config`` (PPOConfig), ``normalizer`` (mergeable running statistics),
``rollout`` (env protocol, buffer, GAE, collector), ``ppo`` (the update), ``trainer`` (one rank's
iteration: collect, learn, normalise), ``selfplay`` (two-player trainer), ``loop`` and ``runner``
(the iteration loop and the stage setup both training stages share), ``distributed``
(torch.distributed helpers), ``checkpoint`` (atomic, exact-resume files). The toy env the tests
learn on is ``tests/toy_env.py``.
"""

from warpduel.learn.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from warpduel.learn.config import PPOConfig
from warpduel.learn.distributed import Communicator, DistContext, init_distributed, rank_seed, seed_everything
from warpduel.learn.normalizer import Moments, RunningNormalizer
from warpduel.learn.ppo import PPO
from warpduel.learn.trainer import Trainer
from warpduel.learn.rollout import Collector, RolloutBuffer, VecEnv, compute_gae

__all__ = [
    "PPO",
    "Collector",
    "Communicator",
    "DistContext",
    "Moments",
    "PPOConfig",
    "RolloutBuffer",
    "RunningNormalizer",
    "Trainer",
    "VecEnv",
    "compute_gae",
    "init_distributed",
    "load_checkpoint",
    "rank_seed",
    "read_checkpoint",
    "save_checkpoint",
    "seed_everything",
]

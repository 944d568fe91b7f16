"""One rank's training iteration: collect with the current policy, learn with PPO, update the
observation normaliser — and the phase timer that says where an iteration's time went. The PPO
update itself is :class:`warpduel.learn.ppo.PPO`; the iteration loop that checkpoints and logs,
:mod:`warpduel.learn.loop`."""

from __future__ import annotations

import copy
import time
from typing import Any

import torch

from warpduel.errors import WarpduelError
import warpduel.learn.cpu_threads as cpu_threads
from warpduel.learn.checkpoint import load_checkpoint, save_checkpoint
from warpduel.learn.config import PPOConfig
from warpduel.learn.distributed import Communicator, rank_seed
from warpduel.learn.overlap import Pipeline, copy_module_
from warpduel.learn.ppo import PPO
from warpduel.learn.rollout import Collector, RolloutBuffer, VecEnv, summarize


class phase_timer:
    """Seconds per phase of an iteration (``lap(name)`` ends one), waiting for the device's queued
    work at each lap so that a phase is charged its own GPU time — one host sync per phase."""

    def __init__(self, device):
        self.device = torch.device(device)
        self.times: dict[str, float] = {}

    def __enter__(self):
        self._t = time.perf_counter()
        return self

    def __call__(self, name: str) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        now = time.perf_counter()
        self.times[name] = now - self._t
        self._t = now

    def __exit__(self, *exc) -> None:
        pass


class Trainer:
    """Collector + buffer + PPO for one rank. ``seed`` is the run seed: the collector uses
    ``seed + rank`` (different exploration per rank), the minibatch order uses ``seed``."""

    def __init__(
        self,
        env: VecEnv,
        policy: torch.nn.Module,
        cfg: PPOConfig = PPOConfig(),
        *,
        seed: int = 0,
        comm: Communicator | None = None,
        keep_experts: bool = False,
    ):
        """``keep_experts``: the rollout stores every expert's output, for updates while the decoder is
        frozen (a transfer; not with ``ppo.overlap_update``, whose samples an older policy drew)."""
        self.comm = comm or Communicator()
        self.comm.broadcast_module_(policy)  # ranks built their models from different seeds
        self.env, self.policy, self.cfg = env, policy, cfg
        self.buffer = RolloutBuffer(
            cfg.steps_per_env, env.num_envs, env.obs_dim, env.action_dim, policy.cfg.num_experts, torch.device(env.device),
            keep_experts=keep_experts and not cfg.overlap_update,
        )
        # ppo.overlap_update: the collector acts with a copy of the policy while the update changes
        # the policy itself (warpduel/learn/overlap.py)
        self.behaviour = copy.deepcopy(policy) if cfg.overlap_update else policy
        self.collector = Collector(env, self.behaviour, seed=rank_seed(seed, self.comm.rank), graph=cfg.cuda_graph)
        self.ppo = PPO(policy, cfg, self.comm, seed=seed)
        self.pipeline = Pipeline(self.ppo, self.buffer, torch.device(env.device)) if cfg.overlap_update else None
        if self.pipeline is not None and self.comm.world_size > 1:
            # a checkpoint's flush would run collectives inside a save that one rank may make alone,
            # and an eager DD-PPO update syncs the host anyway (nothing to overlap)
            raise WarpduelError("ppo.overlap_update runs in one process, not under DD-PPO (torchrun)",
                                hint="drop --set ppo.overlap_update=true, or run one process")
        self.iteration = 0

    def set_lr(self, lr: float) -> None:
        self.ppo.set_lr(lr)

    @property
    def samples_per_iter(self) -> int:
        """Samples PPO learns from per iteration, all ranks together."""
        return self.buffer.steps * self.env.num_envs * self.comm.world_size

    def train_iteration(self) -> dict[str, float]:
        with phase_timer(self.env.device) as lap:
            if self.pipeline is None:
                stats = self.collector.collect(self.buffer)
                lap("collect_s")
                metrics = self.learn(stats)
            else:  # the last iteration's samples learnt beside this rollout: collect_s includes that update
                self.sync_behaviour()
                self.start_update()
                stats = self.collector.collect(self.buffer)
                lap("collect_s")
                metrics = self.finish_update() or self.pipeline.take_carried() or {}
                self.hand_over()
                metrics.update(self.rollout_metrics(stats))
            lap("update_s")
        metrics.update(lap.times)
        self.iteration += 1
        metrics["iteration"] = float(self.iteration)
        return metrics

    def learn(self, stats) -> dict[str, float]:
        """PPO on the filled buffer; with the rollout's episode statistics ``stats`` (all ranks)."""
        with cpu_threads.for_update(self.env.device):
            metrics = self.ppo.update(self.buffer, self.collector.take_moments())
        metrics.update(self.rollout_metrics(stats))
        return metrics

    def rollout_metrics(self, stats) -> dict[str, float]:
        return summarize(self.comm.reduce_metrics({}, sums=stats.as_sums()))

    # ppo.overlap_update (warpduel/learn/overlap.py): the steps of an iteration, for the two-player trainer too
    def sync_behaviour(self) -> None:
        """The collector's policy ← the learner's (no update in flight), unless a checkpoint's flush
        (or the checkpoint loaded) already gave it the weights this rollout acts with."""
        if self.behaviour is self.policy:
            return
        if self.pipeline.behaviour_set:
            self.pipeline.behaviour_set = False
            return
        copy_module_(self.behaviour, self.policy)

    def start_update(self, before=lambda: None, after=lambda: None) -> bool:
        with cpu_threads.for_update(self.env.device):
            return self.pipeline.start(before, after)

    def finish_update(self) -> dict[str, float] | None:
        with cpu_threads.for_update(self.env.device):
            return self.pipeline.finish()

    def hand_over(self, tag: Any = None) -> None:
        """The samples just collected wait for the next iteration's update."""
        self.pipeline.hand_over(self.buffer, self.collector.take_moments(), tag)

    def flush(self, before=lambda: None, after=lambda: None) -> dict[str, float] | None:
        """Learn from the samples still waiting, so that a checkpoint holds none; their update's
        metrics (None if none waited). First the behaviour policy takes the learner's weights, which
        the next rollout would have acted with had the run not stopped here, and the metrics go out
        with the next iteration's: a run that checkpoints learns what one that does not learns."""
        pipe = self.pipeline
        if pipe is None or not pipe.waiting:
            return None
        copy_module_(self.behaviour, self.policy)
        pipe.behaviour_set = True
        with cpu_threads.for_update(self.env.device):
            pipe.carried = pipe.flush(before, after)
        return pipe.carried

    def overlap_parts(self, suffix: str = "") -> dict[str, Any]:
        """What an overlapped learner adds to a checkpoint (after a flush): the behaviour policy and
        the pipeline's flags."""
        return {} if self.pipeline is None else {f"behaviour{suffix}": self.behaviour, f"pipeline{suffix}": self.pipeline}

    def restore_overlap(self, state: dict[str, Any], suffix: str = "") -> None:
        """After a checkpoint's other parts are loaded: its behaviour policy and flags, or — a
        checkpoint without them (the update did not overlap, a compact campaign store) — the learner's
        weights to act with."""
        if self.pipeline is None:
            return
        self.pipeline.discard()
        behaviour, pipe = state.get(f"behaviour{suffix}"), state.get(f"pipeline{suffix}")
        if behaviour is not None and pipe is not None:
            self.behaviour.load_state_dict(behaviour)
            self.pipeline.load_state_dict(pipe)
        else:
            copy_module_(self.behaviour, self.policy)

    def parts(self) -> dict[str, Any]:
        """The stateful pieces a checkpoint stores (the env only if it can save its state)."""
        parts = {"policy": self.policy, "ppo": self.ppo, "collector": self.collector}
        if hasattr(self.env, "state_dict") and hasattr(self.env, "load_state_dict"):
            parts["env"] = self.env
        return {**parts, **self.overlap_parts()}

    def save(self, path, config: dict[str, Any] | None = None):
        """Atomic checkpoint of everything needed to continue bit for bit.

        Under DD-PPO the learner state (policy, optimiser, normaliser) is identical on every rank
        but the collector and env state are not: either every rank saves to its own path (exact
        resume) or rank 0 saves and all ranks resume with ``load(path, learner_only=True)``."""
        self.flush()
        return save_checkpoint(path, self.parts(), iteration=self.iteration, config=config)

    def load(self, path, *, learner_only: bool = False, restore_rng: bool | None = None) -> dict[str, Any]:
        """Continue from ``path``. ``learner_only``: take policy and PPO state only, keep this
        rank's freshly seeded collector and env (and RNGs) — for resuming every rank from rank 0's
        file, where loading rank 0's exploration state everywhere would make all ranks identical."""
        parts = {k: v for k, v in self.parts().items() if k not in self.overlap_parts()}
        if learner_only:
            parts = {k: parts[k] for k in ("policy", "ppo")}
        if restore_rng is None:
            restore_rng = not learner_only
        # Loaded on the CPU: generator states must be CPU tensors; each part moves its own
        # tensors to its device.
        payload = load_checkpoint(path, parts, restore_rng_state=restore_rng)
        self.iteration = payload["iteration"]
        self.restore_overlap({} if learner_only else payload["state"])
        return payload

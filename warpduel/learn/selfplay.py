"""Two-player self-play PPO: both players learn at the same time from their own experience.

A two-player env steps ``actions (E, 2, A)`` and returns ``obs (E, 2, D)``, ``reward (E, 2)``,
``terminated (E,)``, ``truncated (E,)`` and ``info["final_obs"] (E, 2, D)``. Each *seat* is a
standard :class:`~warpduel.learn.rollout.Collector` over a view of that env:

* separate policies (default): two seats, red = player 0 and blue = player 1, E rows each, each
  with its own buffer and PPO (its own optimiser and normaliser);
* ``shared``: one seat over all 2E player rows (row e·2 + p), one policy learning from both sides.

Per iteration the schedule freezes or unfreezes each policy's motor decoder (Enc-only / e2e).
With an opponent pool (:mod:`warpduel.learn.pool`) each seat plays only its learner worlds and the
pool's snapshots fill in the other player's actions in the rest.
"""

from __future__ import annotations

from typing import Any

import torch

from warpduel.errors import WarpduelError
from warpduel.learn.checkpoint import load_checkpoint, save_checkpoint
from warpduel.learn.config import PPOConfig
from warpduel.learn.distributed import Communicator, rank_seed
from warpduel.learn.phase_clock import phase as clocked
from warpduel.learn.pool import OpponentPool, PoolConfig
from warpduel.learn.trainer import Trainer, phase_timer
from warpduel.learn.schedule import TransferSchedule

SEAT_NAMES = ("red", "blue")


class _SeatView:
    """What a Collector needs of an env (sizes, device, first observation) for one seat."""

    def __init__(self, env, obs0: torch.Tensor, rows: int | None, worlds: torch.Tensor | None = None):
        self.rows = rows  # player index (separate) or None (shared: all player rows)
        self.worlds = worlds  # the worlds this seat plays in (None: all; the opponent pool takes some)
        n = env.num_envs if worlds is None else len(worlds)
        self.num_envs = n if rows is not None else 2 * n
        self.obs_dim, self.action_dim, self.body_dim, self.device = env.obs_dim, env.action_dim, env.body_dim, env.device
        self._obs0 = self.pick(obs0)

    def pick(self, x: torch.Tensor) -> torch.Tensor:
        """This seat's rows of an (E, 2, ...) tensor."""
        if self.rows is None:
            return x.reshape(-1, *x.shape[2:])
        return x[:, self.rows] if self.worlds is None else x[self.worlds, self.rows]

    def pick_flags(self, flags: torch.Tensor) -> torch.Tensor:
        """Per-world flags (E,) → this seat's rows."""
        if self.rows is None:
            return flags.repeat_interleave(2)
        return flags if self.worlds is None else flags[self.worlds]

    def reset(self) -> torch.Tensor:
        return self._obs0


class SelfPlayTrainer:
    def __init__(self, env, policies: list, cfg: PPOConfig = PPOConfig(), schedule: TransferSchedule = TransferSchedule(),
                 *, seed: int = 0, comm: Communicator | None = None, pool: PoolConfig = PoolConfig()):
        if len(policies) not in (1, 2):
            raise ValueError("one shared policy or one per player")
        self.comm = comm or Communicator()
        self.env, self.cfg, self.schedule = env, cfg, schedule
        self.policies = policies
        self.shared = len(policies) == 1
        if schedule.frozen_seat and (self.shared or cfg.overlap_update):
            raise WarpduelError(f"schedule.frozen_seat = {schedule.frozen_seat!r} needs two seats learning in turn, "
                                f"not {'one shared policy' if self.shared else 'ppo.overlap_update'}",
                                hint="drop schedule.frozen_seat, or train separate policies without ppo.overlap_update")
        obs0 = env.reset()
        # each rank draws its own opponents for its worlds
        self.pool = OpponentPool(pool, policies, obs0, seed=rank_seed(seed, self.comm.rank)) if pool.enabled else None
        if self.shared:
            self.seats = [_SeatView(env, obs0, None)]
        else:
            self.seats = [_SeatView(env, obs0, p, self.pool.learner_worlds(p) if self.pool else None) for p in (0, 1)]
        # one standard Trainer per seat (its own buffer, collector and PPO); the seats step the
        # shared env in lockstep, so this class runs the rollout and each Trainer learns from its part
        self.learners = [Trainer(seat, policy, cfg, seed=seed + 1000 * i, comm=self.comm,
                                 keep_experts=schedule.freezes_decoder())
                         for i, (seat, policy) in enumerate(zip(self.seats, policies))]
        # the decoders as built from the pretrained one, before any checkpoint is loaded: what
        # schedule.decoder_anchor pulls back toward
        self.anchors = [[p.detach().clone() for p in policy.decoder.parameters()] for policy in policies] \
            if schedule.decoder_anchor > 0 else None
        self.iteration = 0

    @property
    def collectors(self) -> list:
        return [t.collector for t in self.learners]

    @property
    def buffers(self) -> list:
        return [t.buffer for t in self.learners]

    @property
    def ppos(self) -> list:
        return [t.ppo for t in self.learners]

    def set_lr(self, lr: float) -> None:
        for learner in self.learners:
            learner.set_lr(lr)

    @property
    def steps(self) -> int:
        return self.cfg.steps_per_env

    @property
    def samples_per_iter(self) -> int:
        """The samples PPO learns from, all ranks (the opponent pool's snapshot moves are simulated, not learnt)."""
        return self.steps * sum(seat.num_envs for seat in self.seats) * self.comm.world_size

    def names(self) -> tuple[str, ...]:
        return ("shared",) if self.shared else SEAT_NAMES

    @property
    def overlapped(self) -> bool:
        return self.cfg.overlap_update

    def _update_steps(self, i: int, iteration: int):
        """What runs around learner ``i``'s update of samples collected at ``iteration``: the
        schedule's phase of that iteration before it, the decoder anchor after it."""
        learner = self.learners[i]
        anchor = self.anchors[i] if self.anchors else None
        phase = self.schedule.phase(iteration)

        def before():
            self.schedule.apply(learner.policy, iteration, learner.ppo)

        def after():
            if anchor is not None:
                self.schedule.pull_decoder(learner.policy, anchor, phase)
        return before, after

    def train_iteration(self) -> dict[str, float]:
        lap = phase_timer(self.env.device).__enter__()
        if self.schedule.start_widen_iters:  # a function of the iteration: a resumed run continues it exactly
            self.env.set_start_distance_range(self.schedule.start_range(self.iteration, self.env.cfg.start_distance_range))
        if self.overlapped:  # last iteration's samples learnt beside this rollout (warpduel/learn/overlap.py)
            phases = [None] * len(self.learners)  # None: no update beside this rollout
            for i, learner in enumerate(self.learners):
                learner.sync_behaviour()
                self.schedule.set_noise(learner.behaviour, self.iteration)  # this rollout's σ (annealing)
                if learner.pipeline.waiting:
                    phases[i] = self.schedule.phase(learner.pipeline.tag)
                    learner.start_update(*self._update_steps(i, learner.pipeline.tag))
        else:
            phases = [self.schedule.apply(p, self.iteration, ppo) for p, ppo in zip(self.policies, self.ppos)]
        for c, buf in zip(self.collectors, self.buffers):
            c.begin(buf)
        if self.pool is not None:
            self.pool.begin(self.iteration, [learner.behaviour for learner in self.learners])
        for t in range(self.steps):
            acts = [c.act(t) for c in self.collectors]
            if self.shared:
                actions = acts[0].reshape(-1, 2, acts[0].shape[-1])
            elif self.pool is None:
                actions = torch.stack(acts, dim=1)
            else:
                actions = torch.empty((self.env.num_envs, 2, acts[0].shape[-1]), device=acts[0].device)
                for p, (seat, a) in enumerate(zip(self.seats, acts)):
                    actions[seat.worlds, p] = a
                with clocked("policy"):  # the pool's snapshots acting in the worlds they play
                    self.pool.act(actions)
            obs, reward, terminated, truncated, info = self.env.step(actions)
            for seat, c in zip(self.seats, self.collectors):
                c.record(t, seat.pick(obs), seat.pick(reward), seat.pick_flags(terminated),
                         seat.pick_flags(truncated), seat.pick(info["final_obs"]))
            if self.pool is not None:
                self.pool.record(obs, terminated | truncated, info["winner"])
        lap("collect_s")
        metrics: dict[str, float] = {}
        anchors = self.anchors or [None] * len(self.learners)
        for name, learner, phase, anchor in zip(self.names(), self.learners, phases, anchors):
            if self.overlapped:
                stats = learner.collector.finish()
                seat_metrics = learner.finish_update() or learner.pipeline.take_carried() or {}
                learner.hand_over(self.iteration)
                seat_metrics.update(learner.rollout_metrics(stats))
            elif name == self.schedule.frozen_seat:  # plays, learns nothing (its normaliser stays too)
                seat_metrics = learner.rollout_metrics(learner.collector.finish())
                learner.collector.take_moments()
            else:
                seat_metrics = learner.learn(learner.collector.finish())
                if anchor is not None:
                    self.schedule.pull_decoder(learner.policy, anchor, phase)
            usage = learner.buffer.omega_prev.mean(dim=(0, 1))
            self.comm.all_reduce_mean_(usage)
            seat_metrics.update({f"expert_{i}": float(u) for i, u in enumerate(usage)})
            if self.schedule.explore_std_final > 0:  # the σ this iteration's rollout explored with
                seat_metrics["explore_std"] = float(learner.behaviour.log_std.exp().mean())
            if phase is not None:  # (overlapped: the phase of the update that ran, if one did)
                seat_metrics["decoder_frozen"] = float(phase == "enc-only")
            metrics.update({f"{name}/{k}": v for k, v in seat_metrics.items()})
        lap("update_s")
        metrics.update(lap.times)
        self.iteration += 1
        metrics["iteration"] = float(self.iteration)
        if self.schedule.start_widen_iters:
            metrics["start_distance_range"] = self.schedule.start_range(self.iteration - 1, self.env.cfg.start_distance_range)
        if self.pool is not None:
            metrics["pool_snapshots"] = float(len(self.pool.snapshots[0]))
            # does each learner beat its opponent's past selves? (rates of the episodes that ended)
            sums = self.comm.reduce_metrics({}, sums=self.pool.take_results())
            for side in SEAT_NAMES:
                n = max(sums[f"{side}/vs_pool_episodes"], 1.0)
                metrics[f"{side}/vs_pool_episodes"] = sums[f"{side}/vs_pool_episodes"]
                metrics[f"{side}/vs_pool_win_rate"] = sums[f"{side}/vs_pool_wins"] / n
                metrics[f"{side}/vs_pool_loss_rate"] = sums[f"{side}/vs_pool_losses"] / n
            if self.pool.cfg.priority == "pfsp":
                metrics.update(self.pool.hardest_scores())
            if self.pool.cfg.join_score > 0.0:
                metrics.update(self.pool.gate_metrics())
        return metrics

    # ------------------------------------------------------------------ checkpoints
    def parts(self) -> dict[str, Any]:
        parts: dict[str, Any] = {}
        for name, policy, ppo, c in zip(self.names(), self.policies, self.ppos, self.collectors):
            parts.update({f"policy_{name}": policy, f"ppo_{name}": ppo, f"collector_{name}": c})
        if hasattr(self.env, "state_dict") and hasattr(self.env, "load_state_dict"):
            parts["env"] = self.env
        if self.pool is not None:
            parts["pool"] = self.pool
        for learner, name in zip(self.learners, self.names()):
            parts.update(learner.overlap_parts(f"_{name}"))
        return parts

    def flush(self) -> None:
        """Learn from the samples still waiting (overlapped updates), so that a checkpoint holds none."""
        for i, learner in enumerate(self.learners):
            if learner.pipeline is not None and learner.pipeline.waiting:
                tag = learner.pipeline.tag
                learner.flush(*self._update_steps(i, tag))["decoder_frozen"] = float(self.schedule.phase(tag) == "enc-only")

    def save(self, path, config: dict[str, Any] | None = None):
        self.flush()  # overlapped: nothing stays pending in a checkpoint
        return save_checkpoint(path, self.parts(), iteration=self.iteration, config=config)

    def load(self, path) -> dict[str, Any]:
        overlap = {k for learner, name in zip(self.learners, self.names()) for k in learner.overlap_parts(f"_{name}")}
        payload = load_checkpoint(path, {k: v for k, v in self.parts().items() if k not in overlap}, restore_rng_state=True)
        self.iteration = payload["iteration"]
        for learner, name in zip(self.learners, self.names()):
            learner.restore_overlap(payload["state"], f"_{name}")
        return payload

"""Stage 1: imitation pretraining (one policy tracks the motion library with PPO / DD-PPO).

:class:`warpduel.learn.runner.Runner` drives the run. A run directory holds the resolved
``config.toml``, ``metrics.jsonl``, TensorBoard events and ``checkpoints/`` (``latest.pt`` plus
every ``checkpoint_every`` iterations, and ``decoder.pt``, the motor decoder alone, which transfer
loads). ``resume`` continues from ``latest.pt`` exactly.
Under torchrun each rank simulates its own worlds (seeded seed + rank) and writes its own
``latest.rank{r}.pt``, so every rank resumes its exact exploration state; rank 0 logs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


from warpduel.config import SimConfig, check_seed, check_worlds, read_toml, replace_from_mapping, sport_config
from warpduel.envs.imitation import ImitationConfig, ImitationEnv
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.learn.rundir import config_to_dict
from warpduel.learn.warm_start import WarmStartConfig, tracking_warm_start
from warpduel.motion.inputs import BUILTIN_PREFIX
from warpduel.policy import Policy, PolicyConfig


@dataclass(frozen=True)
class PretrainConfig:
    sport: str = "boxing"
    worlds: int = 4096  # per rank
    iterations: int = 4000
    seed: int = 0
    motion: tuple[str, ...] = ()  # files, directories or .npz; empty = the sport's built-in clips
    mirror: bool = False
    checkpoint_every: int = 50
    init_mean_pose: bool = True  # experts start at the clips' mean pose (see MotorDecoder.init_output_bias)
    sim: SimConfig = field(default_factory=SimConfig)
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    warm_start: WarmStartConfig = field(default_factory=WarmStartConfig)  # off by default (the paper: PPO only)
    policy: PolicyConfig | None = None  # None: PolicyConfig.for_sport(sport)

    def resolved(self) -> PretrainConfig:
        cfg = self if self.policy is not None else dataclasses.replace(self, policy=PolicyConfig.for_sport(self.sport))
        cfg.validate()
        return cfg

    def validate(self) -> None:
        sport_config(self.sport)
        check_seed(self.seed)
        check_worlds(self.worlds)
        if self.worlds < 1 or self.iterations < 0 or self.checkpoint_every < 1:
            raise WarpduelError("worlds and checkpoint_every must be positive, iterations non-negative")
        self.sim.validate()
        if self.policy is not None:  # resolved: before any world is built, not when the policy is
            self.policy.validate()
        self.ppo.validate()
        self.warm_start.validate()
        self.imitation.validate()


def config_from_toml(path: Path, base: PretrainConfig = PretrainConfig()) -> PretrainConfig:
    return apply_overrides(base, read_toml(path), str(path))


def apply_overrides(cfg: PretrainConfig, data: dict, where: str) -> PretrainConfig:
    """Nested settings; ``policy`` may still be None (sport default), so it is resolved first."""
    data = dict(data)
    policy = data.pop("policy", None)
    cfg = replace_from_mapping(cfg, data, where)
    if policy is not None:
        base = cfg.policy or PolicyConfig.for_sport(cfg.sport)
        cfg = dataclasses.replace(cfg, policy=replace_from_mapping(base, policy, f"{where}.policy"))
    return cfg


def with_absolute_motion(cfg: PretrainConfig) -> PretrainConfig:
    """``--motion`` paths as absolute ones, so the saved config finds them from any directory
    (``track``, ``--resume`` elsewhere); ``builtin:SPORT`` stays as it is."""
    motion = tuple(m if m.startswith(BUILTIN_PREFIX) else str(Path(m).expanduser().resolve()) for m in cfg.motion)
    return dataclasses.replace(cfg, motion=motion)


def _builtin_clips(cfg: PretrainConfig) -> list:
    """The sport's built-in clips (with their mirrors under ``mirror``)."""
    from warpduel import sports
    from warpduel.motion.builtin import builtin_clips

    clips = builtin_clips(sports.get(cfg.sport).clips)
    if cfg.mirror:
        from warpduel.motion.mirror import with_mirrors

        clips = with_mirrors(clips)
    return list(clips)


def load_motion(cfg: PretrainConfig):
    """The clips to imitate: user motion (retargeted; ``builtin:SPORT`` for a sport's built-in
    clips among them), or the sport's built-in clips."""
    if not cfg.motion:
        clips = _builtin_clips(cfg)
    else:
        from warpduel import sports
        from warpduel.motion.sources import load_clip_sources

        builtin = [m[len(BUILTIN_PREFIX):] for m in cfg.motion if m.startswith(BUILTIN_PREFIX)]
        files = [Path(m) for m in cfg.motion if not m.startswith(BUILTIN_PREFIX)]
        clips = list(load_clip_sources(files, mirror=cfg.mirror)) if files else []
        for name in builtin:
            if name != cfg.sport:
                sports.get(name)  # an unknown sport's own message
                raise WarpduelError(f"{BUILTIN_PREFIX}{name}: those clips are made for the {name} character, "
                                    f"this run imitates on {cfg.sport}'s", hint=f"use {BUILTIN_PREFIX}{cfg.sport}")
            clips += _builtin_clips(cfg)
    if not clips:
        raise WarpduelError("no motion clips to imitate", hint="pass --motion FILE|DIR|NPZ")
    return clips


def mean_pose(clips):
    """Mean joint angles over every frame of ``clips`` — in action order (joint_q after the root)."""
    import numpy as np
    import torch

    return torch.as_tensor(np.concatenate([c.joint_q[:, 7:] for c in clips]).mean(0), dtype=torch.float32)


def imitation_policy(cfg: PretrainConfig, env: ImitationEnv) -> Policy:
    """A fresh policy of a (resolved) pretrain config, sized for ``env``, on its device."""
    policy_cfg = dataclasses.replace(cfg.policy, body_dim=env.body_dim, action_dim=env.action_dim)
    return Policy(env.obs_dim, policy_cfg).to(env.device)


@dataclass
class PretrainResult:
    run_dir: Path
    iterations: int
    last_metrics: dict


def pretrain(cfg: PretrainConfig, run_dir: str | Path, *, device: str = "cpu", resume: bool = False,
             on_iteration: Callable[[int, dict], None] | None = None,
             time_limit_s: float | None = None,
             on_warm_start: Callable[[int, dict], None] | None = None,
             resume_changes: dict | None = None) -> PretrainResult:
    """``resume_changes``: settings a resumed run changes (see warpduel.learn.runner.resumed_config)."""
    from warpduel.learn.trainer import Trainer
    from warpduel.learn.runner import Runner, resumed_config

    from warpduel.learn.checkpoint import is_compact

    # a compact store keeps no env state: it may continue at another number of worlds (a CPU store on a GPU)
    also = ("worlds",) if resume and is_compact(Path(run_dir) / "checkpoints" / "latest.pt") else ()
    cfg = resumed_config(cfg, run_dir, resume, config_from_toml, resume_changes, apply_overrides,
                         also=also).resolved()
    if not resume:
        cfg = with_absolute_motion(cfg)
    with Runner(cfg, run_dir, device=device, resume=resume, resume_changes=resume_changes) as runner:
        comm = runner.comm
        clips = load_motion(cfg)
        env = ImitationEnv(clips, cfg.sport, num_envs=cfg.worlds, device=runner.device, seed=runner.seed,
                           sim=cfg.sim, config=cfg.imitation)
        runner.open_run_dir()
        policy = imitation_policy(cfg, env)
        if cfg.init_mean_pose:
            policy.decoder.init_output_bias(mean_pose(clips))  # a resumed run then loads its own weights
        if not resume and cfg.warm_start.iterations > 0:
            try:
                rows = tracking_warm_start(policy, env, cfg.warm_start, gamma=cfg.ppo.gamma, lam=cfg.ppo.lam,
                                           seed=runner.seed, comm=comm,
                                           on_iteration=on_warm_start if runner.is_main else None)
            except KeyboardInterrupt:
                runner.discard_run_dir()  # nothing is kept before PPO's first checkpoint
                raise
            if runner.is_main:
                import json

                (runner.run_path / "warm_start.jsonl").write_text(
                    "".join(json.dumps({"round": i + 1, **r}) + "\n" for i, r in enumerate(rows)))
        trainer = Trainer(env, policy, cfg.ppo, seed=cfg.seed, comm=comm)
        ckpt_dir = runner.checkpoints

        def add_metrics(metrics: dict) -> None:
            metrics.update(env.consume_reward_terms())
            usage = trainer.buffer.omega_prev.mean(dim=(0, 1))
            comm.all_reduce_mean_(usage)
            metrics.update({f"expert_{i}": float(u) for i, u in enumerate(usage)})
            metrics["mean_reward"] = metrics.get("reward_mean", float("nan"))

        def save_extra() -> None:
            trainer.save(ckpt_dir / f"iter_{trainer.iteration:06d}.pt", config=config_to_dict(cfg))
            policy.save_decoder(ckpt_dir / "decoder.pt", sport=cfg.sport, sim=cfg.sim.dynamics(),
                                meta={"iteration": trainer.iteration})

        metrics = runner.train(trainer, save_extra=save_extra, extra_metrics=add_metrics,
                               on_iteration=on_iteration, time_limit_s=time_limit_s)
    return PretrainResult(runner.run_path, trainer.iteration, metrics)

"""``warpduel bench --train``: training samples per second against the raw physics step, in one run.

Each stage runs a short real training (the shipped recipes' PPO settings, ``steps`` control steps
per world per iteration) in a temporary run directory, then times the raw Newton control step of
worlds of the same size and player count in the same process, twice: on fresh worlds standing at
rest (``raw_steps_per_s``) and on the trained worlds at the states their rollout left
(``raw_rollout_steps_per_s``: moving, falling, in contact — dearer). ``ratio`` and ``ratio_rollout``
= world control steps per second while training ÷ each: the share of the physics rate that the
training loop (policy inference, rewards, PPO update) keeps. ``collect_s`` / ``update_s`` split an
iteration into the rollout (physics, rewards, policy inference) and the PPO update. ``phases``: the
seconds per iteration of each marked phase (warpduel/learn/phase_clock.py) — the physics, the rest
of the env step (rewards, observations, restarts), policy inference, the rollout's bookkeeping, the
update, and the other — timed over as many further iterations with the device synchronised at each
phase edge (so that the samples/s above are not slowed by it). ``profile`` writes torch.profiler's
table of the second iteration (CUDA kernels, Warp's included, on a GPU).
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from warpduel.config import SimConfig, replace_from_mapping, sport_config
from warpduel.learn.config import PPOConfig
from warpduel.learn.phase_clock import PHASES, PhaseClock
from warpduel.stages import STAGES


@dataclass
class TrainBenchRow:
    stage: str  # pretrain | transfer
    sport: str
    worlds: int
    players: int  # per world
    device: str
    iterations: int  # timed iterations (the first, which compiles and warms up, is left out)
    samples_per_s: float  # PPO samples (one per learning player per control step)
    world_steps_per_s: float
    raw_steps_per_s: float
    ratio: float
    collect_s: float  # per iteration: the rollout (physics, rewards, policy inference)
    update_s: float  # per iteration: the PPO update
    physics_hz: int  # what the stage trained under and the raw step was timed at (a transfer: its decoder's)
    raw_rollout_steps_per_s: float = float("nan")  # the raw step at the states the training's rollout left
    ratio_rollout: float = float("nan")
    phases: dict = field(default_factory=dict)  # seconds per iteration: PHASES + "other"

    def shares(self) -> dict[str, float]:
        """Each phase's share of an iteration."""
        total = sum(self.phases.values())
        return {k: v / total for k, v in self.phases.items()} if total > 0 else {}

    def as_dict(self) -> dict:
        return {**self.__dict__, "phase_shares": self.shares()}


def _ppo(worlds: int, steps: int, changes: dict | None = None) -> PPOConfig:
    """pretrain-short's PPO settings at ``steps`` per world: 5 epochs of 6 minibatches (per
    learning player: in transfer each player's PPO learns from its own worlds × steps samples),
    with ``changes`` (``--set ppo.…``, e.g. cuda_graph=false to time the eager update)."""
    samples = worlds * steps
    cfg = PPOConfig(steps_per_env=steps, minibatch_size=max(1, samples // 6), epochs=5, lr=5e-5,
                    adaptive_lr=True, target_kl=0.05, lr_min=5e-6, lr_max=2e-4)
    return replace_from_mapping(cfg, changes or {}, "--set ppo") if changes else cfg


def _rates(rows: list[dict], timed: int) -> dict[str, float]:
    rows = rows[1:timed + 1] or rows  # the first iteration compiles and warms up; the phased ones come after
    return {k: statistics.median(r[k] for r in rows) for k in ("samples_per_s", "collect_s", "update_s")}


class _Phases:
    """The phase clock over the iterations after the ``timed`` ones, and the wall time they took."""

    def __init__(self, device: str, timed: int):
        self.clock, self.timed, self.start, self.wall, self.iterations = PhaseClock(device), timed, None, 0.0, 0
        self.seconds: dict[str, float] = {}

    def __call__(self, iteration: int) -> None:
        now = time.perf_counter()
        if iteration == self.timed + 1:  # the clock runs from here (its syncs would slow the timed ones)
            self.clock.start()
            self.start = now
        elif iteration > self.timed + 1:
            self.wall, self.iterations = now - self.start, iteration - self.timed - 1
            self.seconds = dict(self.clock.seconds)

    def per_iteration(self) -> dict[str, float]:
        if not self.iterations:
            return {}
        out = {k: self.seconds.get(k, 0.0) / self.iterations for k in PHASES}
        out["other"] = max(0.0, self.wall / self.iterations - sum(out.values()))
        return out

    def raw_rollout(self, steps: int, repeats: int = 2) -> float:
        """Control steps per second of the raw step of the last world trained, from its states."""
        from warpduel.bench import _timed

        world = self.clock.world
        if world is None:
            return float("nan")
        best = min(_timed(world.raw_step, steps, world.device) for _ in range(repeats))
        return world.worlds * steps / best


class _Profile:
    """torch.profiler over the second iteration (the first compiles and warms up)."""

    def __init__(self, path: Path | None, title: str, device: str):
        self.path, self.title, self.prof = path, title, None
        if path is not None:
            import torch
            from torch.profiler import ProfilerActivity, profile

            acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.startswith("cuda") else [])
            self.prof = profile(activities=acts)
            self.sort = "self_cuda_time_total" if device.startswith("cuda") and torch.cuda.is_available() \
                else "self_cpu_time_total"

    def __call__(self, iteration: int, rows: list[dict], metrics: dict) -> None:
        rows.append(dict(metrics))
        if self.prof is None:
            return
        if iteration == 1:
            self.prof.start()
        elif iteration == 2:
            self.prof.stop()
            table = self.prof.key_averages().table(sort_by=self.sort, row_limit=25)
            from warpduel.atomic import disk_full_as_error

            with disk_full_as_error(self.path), open(self.path, "a") as f:
                f.write(f"## {self.title}\n{table}\n")


def bench_pretrain(sport: str, worlds: int, device: str, iterations: int, steps: int, sim: SimConfig,
                   profile: Path | None = None, ppo: dict | None = None) -> dict[str, float]:
    from warpduel.pretrain import PretrainConfig, pretrain
    from warpduel.policy import PolicyConfig

    cfg = PretrainConfig(sport=sport, worlds=worlds, iterations=2 * iterations + 1, checkpoint_every=10**6,
                         sim=sim, ppo=_ppo(worlds, steps, ppo),
                         policy=dataclasses.replace(PolicyConfig.for_sport(sport), action_std=0.05))
    return _run(lambda run_dir, on_iteration: pretrain(cfg, run_dir, device=device, on_iteration=on_iteration),
                _Profile(profile, f"pretrain {sport}, {worlds} worlds, {device}", device), device, iterations, sim)


def _run(train, hook: _Profile, device: str, iterations: int, sim: SimConfig) -> dict:
    """``train(run_dir, on_iteration)`` for 1 + 2 × ``iterations`` iterations: the warm-up, the timed
    ones, then the phased ones."""
    rows: list[dict] = []
    phases = _Phases(device, iterations)

    def on_iteration(i: int, metrics: dict) -> None:
        hook(i, rows, metrics)
        phases(i)

    try:
        with tempfile.TemporaryDirectory(prefix="warpduel-bench-") as tmp:
            train(Path(tmp) / "run", on_iteration)
    finally:
        phases.clock.stop()
    return {**_rates(rows, iterations), "sim": sim, "phases": phases}


def _transfer_config(sport: str, worlds: int, iterations: int, steps: int, sim: SimConfig, ppo: dict | None):
    """The short transfer from the shipped decoder; self-play simulates the decoder's physics (the
    default settings take them), and other settings are refused here, before any stage runs."""
    from importlib import resources

    from warpduel.players import read_decoder
    from warpduel.transfer import TransferConfig, physics_of_decoder

    decoder = Path(str(resources.files("warpduel.assets").joinpath(f"policies/{sport}_imitation.pt")))
    cfg = TransferConfig(sport=sport, source=str(decoder), worlds=worlds, iterations=2 * iterations + 1,
                         checkpoint_every=10**6, sim=sim, ppo=_ppo(worlds, steps, ppo))
    return physics_of_decoder(cfg, decoder, read_decoder(decoder), resume=False)


def bench_transfer(sport: str, worlds: int, device: str, iterations: int, steps: int, sim: SimConfig,
                   profile: Path | None = None, ppo: dict | None = None) -> dict[str, float]:
    from warpduel.transfer import transfer

    cfg = _transfer_config(sport, worlds, iterations, steps, sim, ppo)
    return _run(lambda run_dir, on_iteration: transfer(cfg, run_dir, device=device, on_iteration=on_iteration),
                _Profile(profile, f"transfer {sport}, {worlds} worlds, {device}", device), device, iterations, cfg.sim)


def bench_training(sport: str, worlds: int, device: str, *, stages=tuple(STAGES), iterations: int = 3,
                   steps: int = 24, raw_steps: int = 5, sim: SimConfig | None = None, profile: Path | None = None,
                   ppo: dict | None = None):
    """Yield one :class:`TrainBenchRow` per stage; ``profile``: append each stage's profile table there;
    ``ppo``: changes to the PPO settings (a mapping of PPOConfig fields)."""
    from warpduel.bench import bench_one

    sim = sim or SimConfig()
    if "transfer" in stages:
        _transfer_config(sport, worlds, iterations, steps, sim, ppo)  # physics the decoder refuses: before any stage
    for stage in stages:
        players = STAGES[stage].players
        run = {"pretrain": bench_pretrain, "transfer": bench_transfer}[stage]
        rates = run(sport, worlds, device, iterations, steps, sim, profile, ppo)
        # the raw step of the physics the stage trained under (a transfer takes its decoder's)
        phases = rates["phases"]
        rollout_raw = phases.raw_rollout(raw_steps)  # first: the trained worlds are still at their rollout's states
        raw = bench_one(sport_config(sport), worlds, device, raw_steps, sim=rates["sim"], players=players, repeats=2)
        world_steps = rates["samples_per_s"] / players  # every player of a transfer world learns
        yield TrainBenchRow(stage, sport, worlds, players, raw.device, iterations, rates["samples_per_s"],
                            world_steps, raw.raw_steps_per_s, world_steps / raw.raw_steps_per_s,
                            rates["collect_s"], rates["update_s"], rates["sim"].physics_hz,
                            rollout_raw, world_steps / rollout_raw, phases.per_iteration())

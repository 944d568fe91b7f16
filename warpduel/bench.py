"""Benchmark: raw Newton control step vs the full world step, timed in one run.

raw  = the physics substeps of a control step (MuJoCo-Warp solver, contacts), nothing else;
env  = actions → PD targets → substeps with contact-force sampling → body state.
Both run on the same DuelWorld, so the ratio env/raw is the cost of warpduel's own kernels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import warp as wp

from warpduel.config import SimConfig, SportConfig, WorldConfig
from warpduel.world import DuelWorld


@dataclass
class BenchRow:
    sport: str
    worlds: int
    players: int
    device: str
    steps: int
    raw_steps_per_s: float  # control steps per second summed over worlds
    env_steps_per_s: float
    ratio: float
    build_s: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _timed(fn, steps: int, device) -> float:
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    wp.synchronize_device(device)
    return time.perf_counter() - t0


def bench_one(sport: SportConfig, worlds: int, device: str, steps: int, warmup: int = 3,
              sim: SimConfig | None = None, repeats: int = 3, players: int = 2) -> BenchRow:
    t0 = time.perf_counter()
    world = DuelWorld(WorldConfig(sport=sport, sim=sim or SimConfig(), worlds=worlds, players=players),
                      device=device)
    build_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    actions = wp.array(rng.uniform(-0.3, 0.3, size=world.actions.shape).astype(np.float32), device=world.device)
    wp.copy(world.actions, actions)
    for _ in range(warmup):
        world.raw_step()
        world.step()
    # Interleave raw and env timings so drift (clocks, thermals) hits both alike.
    raw_t, env_t = [], []
    for _ in range(repeats):
        raw_t.append(_timed(world.raw_step, steps, world.device))
        env_t.append(_timed(world.step, steps, world.device))
    raw = worlds * steps / min(raw_t)
    env = worlds * steps / min(env_t)
    return BenchRow(sport.name, worlds, players, str(world.device), steps, raw, env, env / raw, build_s)

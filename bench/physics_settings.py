"""Physics settings compared on what the sports need (issue: samples per second).

For each setting (physics rate, MuJoCo solver iterations / line-search iterations) prints one JSON
line with: open-loop tracking of the built-in clips (PD targets = the reference 3 steps ahead, the
imitation reward per step, both sports), a 10 s stand at the rest pose (root height kept), the peak
strike force of a scripted jab and of a scripted lunge (N), stability under exploration-sized
noise around the clips' mean pose (non-finite worlds in the world-seconds simulated), and raw
control steps/s of two-boxer worlds on this device.

    python3 bench/physics_settings.py --device cpu                     # the default grid
    python3 bench/physics_settings.py --settings 480:100:50 240:100:50  # hz:iterations:ls_iterations
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch
import warp as wp

from warpduel.config import SimConfig, WorldConfig
from warpduel.sports import BOXING as _BOXING, FENCING as _FENCING

BOXING, FENCING = _BOXING.world, _FENCING.world
from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.builtin import builtin_clips
from warpduel.pretrain import mean_pose
from warpduel.world import DuelWorld

DEFAULT_GRID = ("480:100:50", "240:100:50", "240:10:5", "120:100:50", "120:10:5")
PUNCH, THRUST = 0.65, 1.2  # start distances at which a straight arm / levelled blade reaches (tests)


def tracking(sport: str, sim: SimConfig, device: str, worlds: int = 16, steps: int = 45, lead: int = 3) -> float:
    env = ImitationEnv(builtin_clips(sport), sport, num_envs=worlds, device=device, seed=0, sim=sim)
    env.reset()
    dt, rewards = env.world.sim.control_dt, []
    for _ in range(steps):
        ahead = wp.array(env._time.numpy() + lead * dt, dtype=wp.float32, device=device)
        q, _ = env.library.joint_state(env._clip, ahead)
        env.step(torch.as_tensor(q.numpy()[:, 7:]))
        rewards.append(float(env.reward_fn.reward.numpy().mean()))
    return float(np.mean(rewards))


def _world(sport, sim, device, worlds=2, distance=None):
    if distance is not None:
        sport = dataclasses.replace(sport, start_distance=distance)
    return DuelWorld(WorldConfig(sport=sport, sim=sim, worlds=worlds, players=2, seed=1), device=device)


def stand(sim: SimConfig, device: str, seconds: float = 10.0) -> float:
    """Lowest root height over the stand as a share of the start height (1.0 = perfectly still)."""
    w = _world(BOXING, sim, device)
    z0 = w.state_0.body_q.numpy()[:: w.layout.links, 2]
    low = 1.0
    for _ in range(int(seconds * sim.control_hz)):
        w.step(np.zeros(w.actions.shape, np.float32))
        low = min(low, float((w.state_0.body_q.numpy()[:: w.layout.links, 2] / z0).min()))
    return low


def strike(sport, side: str, lateral: float, distance: float, sim: SimConfig, device: str, steps: int = 30) -> float:
    w = _world(sport, sim, device, worlds=1, distance=distance)
    q, qd = w.default_joint_state()
    q[:, 1, 1] += lateral
    w.reset(np.ones(1, bool), q, qd)
    actions = np.zeros(w.actions.shape, np.float32).reshape(1, 2, -1)
    actions[0, 0, w.layout.action_index(f"{side}shoulder", 1)] = -1.57
    peak = 0.0
    for _ in range(steps):
        w.step(actions)
        peak = max(peak, float(w.strike_force.numpy()[0]))
    return peak


def stability(sim: SimConfig, device: str, worlds: int, seconds: float, noise: float = 0.05) -> tuple[int, float]:
    """Non-finite worlds under mean-pose + noise actions (a fresh policy's exploration)."""
    w = _world(BOXING, sim, device, worlds=worlds)
    pose = mean_pose(builtin_clips("boxing")).numpy()
    rng = np.random.default_rng(0)
    bad = np.zeros(worlds, bool)
    steps = int(seconds * sim.control_hz)
    for _ in range(steps):
        a = pose[None] + noise * rng.standard_normal((worlds * 2, pose.shape[0]))
        w.step(a.astype(np.float32))
        bad |= ~np.isfinite(w.state_0.body_q.numpy().reshape(worlds, -1)).all(1)
    return int(bad.sum()), worlds * steps / sim.control_hz


def raw_rate(sim: SimConfig, device: str, worlds: int, steps: int = 10) -> float:
    w = _world(BOXING, sim, device, worlds=worlds)
    w.raw_step()
    t = time.perf_counter()
    for _ in range(steps):
        w.raw_step()
    wp.synchronize_device(w.device)
    return worlds * steps / (time.perf_counter() - t)


def measure(sim: SimConfig, device: str, stability_worlds: int = 64, stability_seconds: float = 30.0,
            rate_worlds: int = 64) -> dict:
    """One setting's row: tracking, stand, strikes, stability and raw rate."""
    nonfinite, world_s = stability(sim, device, stability_worlds, stability_seconds)
    return {"track_boxing": round(tracking("boxing", sim, device), 4),
            "track_fencing": round(tracking("fencing", sim, device), 4),
            "stand_min_height": round(stand(sim, device), 4),
            "jab_peak_n": round(strike(BOXING, "l", 0.21, PUNCH, sim, device), 1),
            "lunge_peak_n": round(strike(FENCING, "r", -0.21, THRUST, sim, device), 1),
            "nonfinite_worlds": nonfinite, "world_seconds": world_s,
            "raw_steps_per_s": round(raw_rate(sim, device, rate_worlds), 1), "device": device}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--settings", nargs="*", default=list(DEFAULT_GRID), help="hz:iterations:ls_iterations")
    ap.add_argument("--stability-worlds", type=int, default=64)
    ap.add_argument("--stability-seconds", type=float, default=30.0)
    ap.add_argument("--rate-worlds", type=int, default=64)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for text in args.settings:
        hz, it, ls = (int(v) for v in text.split(":"))
        sim = SimConfig(physics_hz=hz, iterations=it, ls_iterations=ls)
        row = {"physics_hz": hz, "iterations": it, "ls_iterations": ls,
               **measure(sim, args.device, args.stability_worlds, args.stability_seconds, args.rate_worlds)}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

"""Build the two-player env of a registered sport (start poses from its clip set's table,
warpduel/motion/start_poses.py)."""

from __future__ import annotations

from warpduel.config import SimConfig
from warpduel.sports import get


def make_competition_env(sport: str, num_envs: int, device: str = "cpu", seed: int = 0,
                         sim: SimConfig | None = None, config=None, clips=None):
    entry = get(sport)  # one-line error for an unknown sport
    if clips is None:
        from warpduel.motion.start_poses import start_clips

        clips = start_clips(entry.clips)
    return entry.env_class()(num_envs, device=device, seed=seed, clips=clips, config=config, sim=sim,
                             sport=entry.world)

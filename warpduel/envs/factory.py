"""Build the two-player env of a sport (start poses from the sport's built-in clips)."""

from __future__ import annotations

from warpduel.config import SimConfig, sport_config


def make_competition_env(sport: str, num_envs: int, device: str = "cpu", seed: int = 0,
                         sim: SimConfig | None = None, config=None, clips=None):
    from warpduel.envs.boxing import BoxingEnv
    from warpduel.envs.fencing import FencingEnv

    sport_config(sport)  # one-line error for an unknown sport
    if clips is None:
        from warpduel.motion.builtin import builtin_clips

        clips = builtin_clips(sport)
    cls = BoxingEnv if sport == "boxing" else FencingEnv
    return cls(num_envs, device=device, seed=seed, clips=clips, config=config, sim=sim)

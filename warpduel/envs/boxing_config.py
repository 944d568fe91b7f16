"""Boxing's rules and reward settings (docs/rules.md#boxing, docs/rewards.md#boxing): the
official rules are the defaults (the paper's, the authors' cfg where marked), warp-free so that the
CLI reads them without Warp."""

from __future__ import annotations

import math
from dataclasses import dataclass

from warpduel.envs.competition_config import CompetitionConfig


@dataclass(frozen=True)
class BoxingConfig(CompetitionConfig):
    POSITIVE = ("match_s",)

    w_close: float = 0.2
    w_facing: float = 0.05
    w_energy: float = 0.001
    w_stuck: float = 30.0
    # Zero-sum knock-down: a player who falls while the opponent stays up pays w_knockdown to the
    # opponent (on top of w_fall). 0 is the paper's reward; docs/rewards.md#knock-down says why >0.
    w_knockdown: float = 0.0
    # r_match = damage dealt − w_received · damage received: 1 is the paper's zero-sum eq. 2; below 1
    # a touch gains the pair more than it costs (docs/rewards.md#received-damage says why one would)
    w_received: float = 1.0
    touch_cooldown_s: float = 0.5  # cfg: no scoring touch within this time of the last one
    match_s: float = 60.0  # → truncated
    too_close_dist: float = 0.4  # m: "stuck" when closer than this ...
    too_close_s: float = 5.0  # ... for more than this
    # "near the ropes": the root is within rope_margin of the ring's edge (ropes at ±3.5 m) ...
    rope_margin: float = 0.5
    near_ropes_s: float = 5.0  # ... for more than this
    start_distance: float = 2.0
    start_pair_yaw: float = math.pi  # any orientation of the pair in the square ring

"""Fencing's rules and reward settings (docs/rules.md#fencing, docs/rewards.md#fencing): the
official rules are the defaults (the paper's, the authors' cfg where marked), warp-free so that the
CLI reads them without Warp."""

from __future__ import annotations

from dataclasses import dataclass

from warpduel.envs.competition_config import CompetitionConfig


@dataclass(frozen=True)
class FencingConfig(CompetitionConfig):
    POSITIVE = ("bout_s", "blade_points")

    # r_match = ±match_scale to the winner / loser, 0 on a draw, once when the bout ends. The
    # paper's ±1 is the default; the authors' configs use ±10 (match_scale=10).
    match_scale: float = 1.0
    w_close: float = 0.2
    w_facing: float = 0.0  # not in the fencing reward (paper eq. 7)
    w_energy: float = 0.0
    w_out: float = 30.0  # leaving the 2 x 12 m piste
    # FIE rule t.28: crossing the rear limit of the piste (the end behind one's start) concedes a
    # touch; leaving by the side or a fall decides nothing (docs/rules.md#fencing)
    rear_limit_concedes: bool = True
    w_too_close: float = 30.0
    too_close_dist: float = 0.5  # cfg: closer than this is a penalty ...
    too_close_terminates: bool = True  # ... and, like every penalty, ends the episode
    counter_touch_s: float = 0.3  # cfg: a counter-touch within this time of the first touch draws
    bout_s: float = 20.0  # cfg: then a draw (truncated)
    piste_margin: float = 0.0  # m: out when the root is further out than the piste's edge - margin
    blade_points: int = 3  # observation samples along the blade, tip first
    start_distance: float = 4.0
    start_pair_yaw: float = 0.0  # the piste is a strip: keep the bout along it

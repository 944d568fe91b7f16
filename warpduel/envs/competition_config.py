"""Competitive env settings (docs/rules.md, docs/rewards.md#competitive-rewards; authors' cfg where marked).

Frozen dataclasses with the paper's defaults; override with ``dataclasses.replace`` or
``warpduel.config.replace_from_mapping`` (TOML). Times are in seconds and converted to control
steps (30 Hz) with ``round``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from warpduel.errors import WarpduelError


CLOSE_SHAPINGS = ("dense", "potential")


@dataclass(frozen=True)
class CompetitionConfig:
    """What both sports share: the dense shaping terms, touch detection, start placement."""

    # r = r_match + w_close r_close + w_facing r_facing − w_energy r_energy − Σ w_penalty r_penalty
    w_close: float = 0.2
    w_facing: float = 0.0
    w_energy: float = 0.0
    close_k: float = 3.0  # r_close = exp(−close_k d²)
    # "dense": r_close = Φ(s') = exp(−close_k d²) every step (the paper); "potential": r_close =
    # Φ(s') − Φ(s), potential-based shaping whose sum over an episode telescopes, so standing close
    # earns nothing and only closing in pays (docs/rewards.md#close-shaping).
    close_shaping: str = "dense"
    facing_k: float = 5.0  # r_facing = exp(−facing_k |v̄·v̂ − 1|)
    # r_energy = κ_dist · max(0, Σ_j ‖a_j‖² − energy_deadzone), κ_dist = 1 − exp(−k max(0, l − free)²)
    kappa_k: float = 50.0
    kappa_free_dist: float = 1.0  # m: the energy term is off while the players are closer than this
    # a_j = Δqd_j / dt (paper: angular acceleration). The authors' code uses the velocity change
    # per control step with a dead zone: energy_per_second=False, energy_deadzone=100 (cfg).
    # Scale check (CPU, built-in clips, zero actions, 10 steps after reference-state init): mean
    # Σ‖a_j‖² ≈ 8e4 rad²/s⁴, i.e. w_energy·r_energy ≈ 80 per step beyond 1 m with the paper's
    # form, against ≈ 0 with the authors' (Σ Δqd² ≈ 90 < 100). w_energy = 0.001 is the authors'
    # weight for their form, so the default follows it (the paper's form: energy_per_second=True,
    # energy_deadzone=0).
    energy_per_second: bool = False
    energy_deadzone: float = 100.0
    min_touch_force: float = 1.0  # N (cfg): weaker contacts are not touches
    force_clip: float = 200.0  # N: a touch's damage is its normal force clipped here
    w_fall: float = 30.0  # cfg
    # Start: players face each other across the centre, ``start_distance`` apart, the pair turned
    # by a uniform random yaw in ±start_pair_yaw about the centre, each root jittered (seeded).
    start_distance: float = 2.0
    # > 0: each restart draws the distance uniformly from [start_distance - range, start_distance]
    # (training only: bouts keep the official distance). The paper's close term exp(-3 d²) is
    # ~1e-8 at the fencers' 4 m, so without closer starts no gradient pulls them together.
    start_distance_range: float = 0.0
    start_pair_yaw: float = 0.0
    start_jitter_pos: float = 0.05
    start_jitter_yaw: float = 0.05
    # Reference-state init: start poses from the motion library when clips are given, else the
    # rest pose.
    use_reference_init: bool = True
    # The start pose's velocities (a clip frame's) times this: 1 keeps them (the paper's reference-state
    # init), 0 starts both players at rest in the sampled pose (docs/rewards.md#start-states).
    start_velocity_scale: float = 1.0

    def section(self) -> str:
        """The TOML table / --set prefix of these rules (``boxing``, ``fencing``)."""
        return type(self).__name__.removesuffix("Config").lower()

    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not v >= 0:  # every number of the rules is a length, time, force or weight
                raise WarpduelError(f"{self.section()}.{f.name} must be ≥ 0, got {v}")
        if self.close_shaping not in CLOSE_SHAPINGS:
            raise WarpduelError(f"{self.section()}.close_shaping must be one of {', '.join(CLOSE_SHAPINGS)}, "
                                f"got {self.close_shaping!r}")
        if self.start_velocity_scale > 1.0:
            raise WarpduelError(f"{self.section()}.start_velocity_scale must be in [0, 1], got {self.start_velocity_scale}")
        if self.force_clip < self.min_touch_force:
            raise WarpduelError(f"{self.section()}.force_clip ({self.force_clip} N) must be at least min_touch_force "
                                f"({self.min_touch_force} N)")
        for name in ("match_s", "bout_s"):
            if hasattr(self, name) and not getattr(self, name) > 0:
                raise WarpduelError(f"{self.section()}.{name} must be positive, got {getattr(self, name)}")
        if getattr(self, "blade_points", 1) < 1:
            raise WarpduelError(f"{self.section()}.blade_points must be at least 1, got {self.blade_points}")
        if self.start_distance <= 0:
            raise WarpduelError(f"start_distance must be positive, got {self.start_distance}")
        if not 0 <= self.start_distance_range < self.start_distance:
            raise WarpduelError(f"start_distance_range must be in [0, start_distance), got "
                                f"{self.start_distance_range} with start_distance {self.start_distance}",
                                hint="the closest start is start_distance - start_distance_range")


@dataclass(frozen=True)
class BoxingConfig(CompetitionConfig):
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


@dataclass(frozen=True)
class FencingConfig(CompetitionConfig):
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

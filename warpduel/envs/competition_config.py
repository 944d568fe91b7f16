"""What every two-player sport's rules share (docs/rules.md, docs/rewards.md#competitive-rewards;
authors' cfg where marked); each sport's own rules subclass it in its home (envs/boxing_config.py,
envs/fencing_config.py).

Frozen dataclasses with the paper's defaults; override with ``dataclasses.replace`` or
``warpduel.config.replace_from_mapping`` (TOML). Times are in seconds and converted to control
steps (30 Hz) with ``round``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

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

    # fields of a sport's rules that must be > 0, not only ≥ 0 (its bout length, sample counts)
    POSITIVE: ClassVar[tuple[str, ...]] = ()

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
        for name in self.POSITIVE:
            if not getattr(self, name) > 0:
                raise WarpduelError(f"{self.section()}.{name} must be positive, got {getattr(self, name)}")
        if self.start_distance <= 0:
            raise WarpduelError(f"start_distance must be positive, got {self.start_distance}")
        if not 0 <= self.start_distance_range < self.start_distance:
            raise WarpduelError(f"start_distance_range must be in [0, start_distance), got "
                                f"{self.start_distance_range} with start_distance {self.start_distance}",
                                hint="the closest start is start_distance - start_distance_range")

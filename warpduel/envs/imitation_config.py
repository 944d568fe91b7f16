"""Imitation reward and termination settings (docs/rewards.md#imitation; authors' cfg)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from warpduel.errors import WarpduelError


# Won et al. 2020's per-joint weights of e_pose / e_vel (their public code, the character this one
# follows): the root weighs 1 and the wrists (fixed joints there) 0 in their sum of 6.3 ...
AUTHORS_JOINT_WEIGHTS: tuple[tuple[str, float], ...] = (
    ("lhip", 0.5), ("lknee", 0.3), ("lankle", 0.2), ("rhip", 0.5), ("rknee", 0.3), ("rankle", 0.2),
    ("lowerback", 0.4), ("upperback", 0.4), ("chest", 0.3), ("lowerneck", 0.3), ("upperneck", 0.3),
    ("lclavicle", 0.3), ("lshoulder", 0.3), ("lelbow", 0.2), ("rclavicle", 0.3), ("rshoulder", 0.3),
    ("relbow", 0.2))
# ... and they divide the weighted sum by that 6.3 and by their 19 joints (wrists included), so
# their k_pose 40 and k_vel 1 act on errors ~23 times smaller than a weighted mean (docs/rewards.md).
AUTHORS_JOINT_ERROR_NORM = 6.3 * 19


@dataclass(frozen=True)
class ImitationRewardConfig:
    """r = exp(-k_pose e_pose) exp(-k_vel e_vel) exp(-k_ee e_ee) exp(-k_root e_root) exp(-k_com e_com)."""

    k_pose: float = 40.0
    k_vel: float = 1.0
    k_ee: float = 5.0
    k_root: float = 2.5
    k_com: float = 2.5
    # e_root = w_p Δp² + w_θ Δθ² + w_v Δv² + w_ω Δω²
    root_w_pos: float = 1.0
    root_w_rot: float = 0.1
    root_w_vel: float = 0.01
    root_w_angvel: float = 0.001
    # e_com = w_p Δp² + w_v Δv²
    com_w_pos: float = 1.0
    com_w_vel: float = 0.1
    end_effectors: tuple[str, ...] = ("lwrist", "rwrist", "lankle", "rankle")
    # Per-joint weights of e_pose / e_vel, by joint name; joints not listed weigh 1.
    joint_weights: tuple[tuple[str, float], ...] = AUTHORS_JOINT_WEIGHTS
    # e_pose, e_vel = Σ_j w_j x_j² / joint_error_norm; 0 = the weighted mean Σ_j w_j x_j² / Σ_j w_j
    joint_error_norm: float = AUTHORS_JOINT_ERROR_NORM
    # e_ee at each end-effector link's centre of mass (the authors'); off: at the link's origin,
    # the wrist or ankle joint
    ee_at_com: bool = True

    def validate(self) -> None:
        """Shapes and signs; the names are checked against the character when the reward is built."""
        for name in ("k_pose", "k_vel", "k_ee", "k_root", "k_com", "root_w_pos", "root_w_rot", "root_w_vel",
                     "root_w_angvel", "com_w_pos", "com_w_vel", "joint_error_norm"):
            if not getattr(self, name) >= 0:
                raise WarpduelError(f"imitation.reward.{name} must be ≥ 0, got {getattr(self, name)}")
        if not self.end_effectors or not all(isinstance(n, str) for n in self.end_effectors):
            raise WarpduelError("imitation.reward.end_effectors must name at least one link, e.g. [\"lwrist\"]",
                                hint="without one, e_ee is the mean of nothing and every reward 0")
        for item in self.joint_weights:
            if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)
                    and isinstance(item[1], (int, float)) and not isinstance(item[1], bool)
                    and math.isfinite(item[1]) and item[1] >= 0):
                raise WarpduelError(f"imitation.reward.joint_weights: {item!r} is not a [joint, weight ≥ 0] pair",
                                    hint='e.g. joint_weights = [["lhip", 2.0], ["rhip", 2.0]]')


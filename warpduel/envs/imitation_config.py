"""Imitation reward and termination settings (docs/rewards.md#imitation; authors' cfg)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from warpduel.errors import WarpduelError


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
    joint_weights: tuple[tuple[str, float], ...] = ()

    def validate(self) -> None:
        """Shapes and signs; the names are checked against the character when the reward is built."""
        for name in ("k_pose", "k_vel", "k_ee", "k_root", "k_com", "root_w_pos", "root_w_rot", "root_w_vel",
                     "root_w_angvel", "com_w_pos", "com_w_vel"):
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

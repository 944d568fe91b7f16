"""Numbers of the motion pipeline (retargeting, mirroring, the device motion library)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MotionConfig:
    # Clips are resampled to the control rate (SPEC: 30 Hz) so one reference frame = one step.
    fps: float = 30.0
    # Imitation task state: the reference body state this far in the future (SPEC: 0.05, 0.15 s).
    future_offsets: tuple[float, ...] = (0.05, 0.15)
    # Height of the lowest foot-box point over a clip above the ground (m). 0 = touching.
    ground_clearance: float = 0.0
    # |cos(y angle)| below which an XYZ Euler decomposition is at gimbal lock: only x ± z is
    # defined there, so the split is taken closest to the previous frame instead.
    gimbal_epsilon: float = 1e-4
    # Clip retargeted angles to the character's joint limits (the PD targets are clipped anyway;
    # a reference outside the limits is one the character can never reach).
    clip_to_limits: bool = True
    # An angle counts as "at a limit" in the retarget report when clipped by more than this (rad).
    limit_tolerance: float = 1e-6
    # Random reference-state starts: clip drawn with probability proportional to its duration
    # (uniform over all the data) when True, uniform over clips when False.
    sample_by_duration: bool = True

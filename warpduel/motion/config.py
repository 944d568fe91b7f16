"""Numbers of the motion pipeline (retargeting, mirroring, the device motion library)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MotionConfig:
    # Clips are resampled to the control rate (paper: 30 Hz) so one reference frame = one step.
    fps: float = 30.0
    # Gaussian low-pass of the capture before resampling (σ, seconds; 0 = off). Decimating 120 Hz
    # mocap to 30 Hz unfiltered aliases jitter into the finite-difference velocities the imitation
    # reward compares against (see retarget.resample).
    smooth_s: float = 0.0
    # Imitation task state: the reference body state this far in the future (paper §4.2: 0.05, 0.15 s).
    future_offsets: tuple[float, ...] = (0.05, 0.15)
    # The root height is set so that the lowest foot-box point of the character is at
    # ``ground_clearance`` (m) in all but ``ground_percentile`` % of a clip's frames. 0 % = the
    # strict lowest point over the clip; 1 % ignores a few frames where differences of
    # proportions (a deep crouch, a steeply pointed foot) would otherwise lift the whole clip
    # (CMU 14_02: stance feet 9 cm up with 0 %, 3 cm with 1 %, at most 6 cm deep in 0.3 % of frames).
    ground_clearance: float = 0.0
    ground_percentile: float = 1.0
    # no frame's feet deeper than this below ground_clearance (m): the frames the percentile's lift
    # leaves deeper are lifted as well, with a Gaussian of floor_lift_s (s) so the root does not jump
    floor_tolerance: float = 0.01
    floor_lift_s: float = 0.1
    # |cos(y angle)| below which an XYZ Euler decomposition is at gimbal lock: only x ± z is
    # defined there, so the split is taken closest to the previous frame instead.
    gimbal_epsilon: float = 1e-4
    # Switch between the two Euler solutions of a joint only when that lowers its limit violation
    # by more than this (rad); below it continuity wins (see euler.py).
    branch_switch_gain: float = 0.35
    # Clip retargeted angles to the character's joint limits (the PD targets are clipped anyway;
    # a reference outside the limits is one the character can never reach).
    clip_to_limits: bool = True
    # An angle counts as "at a limit" in the retarget report when clipped by more than this (rad).
    limit_tolerance: float = 1e-6
    # Random reference-state starts: clip drawn with probability proportional to its duration
    # (uniform over all the data) when True, uniform over clips when False.
    sample_by_duration: bool = True

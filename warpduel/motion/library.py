"""Many clips as flat device arrays, sampled at any (clip, time) by one kernel launch.

Built once on the host: every clip's frames are concatenated (``clip_start``, ``clip_frames``);
per frame the character's link world poses and COM twists come from forward kinematics of the
clip's joint_q / joint_qd (rig.forward_kinematics, which reproduces ``newton.eval_fk``), plus the
whole-body COM and its velocity. On the device (kernels/motion.py):

* :meth:`MotionLibrary.body_state` — the reference body state at (clip, time), in exactly the
  simulator's body-state layout and facing frame (same wp.funcs);
* :meth:`MotionLibrary.future_body_states` — the imitation task state: body states at
  ``t + MotionConfig.future_offsets`` (0.05 s, 0.15 s), one block each;
* :meth:`MotionLibrary.joint_state` — reference joint_q / joint_qd for reference-state init;
* :meth:`MotionLibrary.draw` — seeded random (clip, time) starts, optionally for masked rows.

Times are clamped to [0, duration] of each clip. All calls take and return Warp arrays (numpy
inputs are copied), never loop over worlds on the host, and allocate nothing when given
``out`` buffers, so they can sit inside a captured CUDA graph.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import WarpduelError
from ..kernels import body_state as bs_kernels
from ..kernels import motion as kernels
from .clip import Clip
from .config import MotionConfig
from .rig import CharacterRig, center_of_mass, forward_kinematics, load_rig


class MotionLibrary:
    def __init__(
        self,
        clips: list[Clip],
        rig: CharacterRig | None = None,
        device=None,
        config: MotionConfig = MotionConfig(),
        seed: int = 0,
    ):
        if not clips:
            raise WarpduelError("a motion library needs at least one clip")
        self.rig = rig or load_rig()
        self.config = config
        self.clips = list(clips)
        self.device = wp.get_device(device)
        names = self.rig.joint_names
        for c in self.clips:
            if c.joint_names != names:
                raise WarpduelError(f"clip {c.name!r} was made for joints {c.joint_names}, the character has {names}",
                                    hint="retarget the motion to this character")
        self.names = [c.name for c in self.clips]
        self.frames = np.array([c.num_frames for c in self.clips], dtype=np.int32)
        self.starts = np.concatenate([[0], np.cumsum(self.frames)[:-1]]).astype(np.int32)
        self.fps = np.array([c.fps for c in self.clips], dtype=np.float32)
        self.durations = np.array([c.duration for c in self.clips], dtype=np.float64)
        weights = self.durations if config.sample_by_duration else np.ones(len(self.clips))
        if not weights.sum() > 0:
            raise WarpduelError("every clip has a single frame: nothing to sample a start time from")

        q = np.concatenate([c.joint_q for c in self.clips])
        qd = np.concatenate([c.joint_qd for c in self.clips])
        pos, rot, vel, ang = forward_kinematics(self.rig, q, qd)
        com, com_vel = center_of_mass(self.rig, pos, rot, vel)
        self.host = {"joint_q": q, "joint_qd": qd, "pos": pos, "rot": rot, "vel": vel, "ang": ang,
                     "com": com, "com_vel": com_vel}  # float64, for checks and plots

        f32 = np.float32
        with wp.ScopedDevice(self.device):
            self.clip_start = wp.array(self.starts, dtype=wp.int32)
            self.clip_frames = wp.array(self.frames, dtype=wp.int32)
            self.clip_fps = wp.array(self.fps, dtype=wp.float32)
            self.cum_weight = wp.array(np.cumsum(weights).astype(f32), dtype=wp.float32)
            self.link_x = wp.array(np.concatenate([pos, rot], axis=-1).astype(f32), dtype=wp.transform)
            self.link_qd = wp.array(np.concatenate([vel, ang], axis=-1).astype(f32), dtype=wp.spatial_vector)
            self.com = wp.array(com.astype(f32), dtype=wp.vec3)
            self.com_vel = wp.array(com_vel.astype(f32), dtype=wp.vec3)
            self.joint_q = wp.array(q.astype(f32), dtype=wp.float32)
            self.joint_qd = wp.array(qd.astype(f32), dtype=wp.float32)
            self.future_offsets = wp.array(np.asarray(config.future_offsets, dtype=f32), dtype=wp.float32)
            self._zero_offset = wp.zeros(1, dtype=wp.float32)
            self._counter = wp.zeros(1, dtype=wp.int32)
        self.seed = int(seed)

    # ------------------------------------------------------------------ facts
    @property
    def num_clips(self) -> int:
        return len(self.clips)

    @property
    def num_frames(self) -> int:
        return int(self.frames.sum())

    @property
    def links(self) -> int:
        return self.rig.num_links

    @property
    def body_state_dim(self) -> int:
        return bs_kernels.body_state_dim(self.links)

    # ------------------------------------------------------------------ helpers
    def _ints(self, x) -> wp.array:
        if isinstance(x, wp.array):
            return x
        a = np.asarray(x, dtype=np.int64).reshape(-1)
        if a.size and (a.min() < 0 or a.max() >= self.num_clips):
            raise WarpduelError(f"clip index out of range 0..{self.num_clips - 1}")
        return wp.array(a.astype(np.int32), dtype=wp.int32, device=self.device)

    def _floats(self, x) -> wp.array:
        if isinstance(x, wp.array):
            return x
        return wp.array(np.asarray(x, dtype=np.float32).reshape(-1), dtype=wp.float32, device=self.device)

    def _sample(self, clip, time, offsets: wp.array, out, facing):
        n = clip.shape[0]
        rows = n * offsets.shape[0]
        if out is None:
            out = wp.zeros((rows, self.body_state_dim), dtype=wp.float32, device=self.device)
        if facing is None:
            facing = wp.zeros(rows, dtype=wp.transform, device=self.device)
        wp.launch(kernels.sample_body_state, dim=(n, offsets.shape[0]), device=self.device,
                  inputs=[self.clip_start, self.clip_frames, self.clip_fps, self.link_x, self.link_qd,
                          self.com, self.com_vel, clip, time, offsets],
                  outputs=[out, facing])
        return out, facing

    # ------------------------------------------------------------------ sampling
    def body_state(self, clip, time, out: wp.array | None = None, facing: wp.array | None = None):
        """Reference body state (N, body_state_dim) and facing frames (N,) at (clip, time)."""
        clip, time = self._ints(clip), self._floats(time)
        return self._sample(clip, time, self._zero_offset, out, facing)

    def future_body_states(self, clip, time, out: wp.array | None = None, facing: wp.array | None = None):
        """Body states at ``time + future_offsets``: (N, K * body_state_dim), block k = offset k.

        ``out`` may be given as (N * K, body_state_dim) (the kernel's row layout, same memory).
        """
        clip, time = self._ints(clip), self._floats(time)
        k = self.future_offsets.shape[0]
        out, facing = self._sample(clip, time, self.future_offsets, out, facing)
        return out.reshape((clip.shape[0], k * self.body_state_dim)), facing

    def joint_state(self, clip, time, mask=None, q_out: wp.array | None = None, qd_out: wp.array | None = None):
        """Reference joint_q (N, coords) and joint_qd (N, dofs) at (clip, time); with ``mask``
        only the rows where it is true are written (for partial resets)."""
        clip, time = self._ints(clip), self._floats(time)
        n = clip.shape[0]
        if q_out is None:
            q_out = wp.zeros((n, self.rig.coords), dtype=wp.float32, device=self.device)
        if qd_out is None:
            qd_out = wp.zeros((n, self.rig.dofs), dtype=wp.float32, device=self.device)
        if mask is not None and not isinstance(mask, wp.array):
            mask = wp.array(np.asarray(mask, dtype=bool).reshape(-1), dtype=wp.bool, device=self.device)
        wp.launch(kernels.sample_joint_state, dim=n, device=self.device,
                  inputs=[self.clip_start, self.clip_frames, self.clip_fps, self.joint_q, self.joint_qd,
                          clip, time, mask],
                  outputs=[q_out, qd_out])
        return q_out, qd_out

    # ------------------------------------------------------------------ random starts
    def rng_state(self) -> dict:
        """Seed and draw counter: enough to continue the draw sequence exactly (checkpoints)."""
        import torch

        return {"library_seed": int(self.seed), "library_counter": torch.from_numpy(self._counter.numpy().copy())}

    def load_rng_state(self, state: dict) -> None:
        self.seed = int(state["library_seed"])
        self._counter.assign(wp.array(state["library_counter"].cpu().numpy(), dtype=self._counter.dtype,
                                      device=self.device))

    def reset_rng(self, seed: int | None = None) -> None:
        """Restart the draw sequence (same seed -> same draws)."""
        if seed is not None:
            self.seed = int(seed)
        self._counter.zero_()

    def draw(self, n: int | None = None, mask=None, clip: wp.array | None = None, time: wp.array | None = None):
        """Random (clip, time) for ``n`` rows (or into ``clip``/``time``, rows where ``mask``).

        Clip drawn by duration (``MotionConfig.sample_by_duration``) or uniformly, time uniform in
        [0, duration). Each call uses a fresh stream of the seeded Warp RNG, so a run is
        reproducible and the draws of a row do not depend on which other rows are masked.
        """
        if clip is None or time is None:
            if n is None:
                raise WarpduelError("draw needs n or the clip/time buffers")
            clip = wp.zeros(n, dtype=wp.int32, device=self.device)
            time = wp.zeros(n, dtype=wp.float32, device=self.device)
        if mask is not None and not isinstance(mask, wp.array):
            mask = wp.array(np.asarray(mask, dtype=bool).reshape(-1), dtype=wp.bool, device=self.device)
        wp.launch(kernels.draw_clip_times, dim=clip.shape[0], device=self.device,
                  inputs=[self.seed, self._counter, self.cum_weight, self.clip_frames, self.clip_fps, mask],
                  outputs=[clip, time])
        wp.launch(kernels.advance_counter, dim=1, device=self.device, inputs=[self._counter])
        return clip, time

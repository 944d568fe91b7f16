"""Imitation env (pretraining): one character per world tracks the motion library.

Observation (per world): own body state (266) | reference body state 0.05 s ahead | 0.15 s ahead,
both references re-expressed in the simulated character's facing frame → 798 values; the first
266 are the body state the motor decoder sees. Reward: the multiplicative imitation reward.
Episodes start at a random (clip, time) of the library (reference-state init), terminate on a
fall or a mean reward over the last second below 0.1, and are truncated (bootstrapped) at the
clip's end or the 900-step horizon. Finished worlds are reset in place; the others are untouched.

Implements the learner's env protocol (warpduel.learn): ``reset() -> obs``,
``step(actions) -> obs, reward, terminated, truncated, info`` with ``info["final_obs"]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import warp as wp

from warpduel.config import SimConfig, SportConfig, WorldConfig, sport_config
from warpduel.envs.captured import CapturedSteps
from warpduel.envs.imitation_config import ImitationRewardConfig
from warpduel.envs.imitation_reward import ImitationReward
from warpduel.envs.state import arrays_state, load_arrays
from warpduel.learn.phase_clock import phase
from warpduel.kernels import imitation_episode as K
from warpduel.motion.clip import Clip
from warpduel.motion.library import MotionLibrary
from warpduel.motion.rig import load_rig
from warpduel.world import DuelWorld


@dataclass(frozen=True)
class ImitationConfig:
    reward: ImitationRewardConfig = field(default_factory=ImitationRewardConfig)
    horizon: int = 900  # control steps (30 s)
    early_termination_window_s: float = 1.0
    early_termination_min_reward: float = 0.1
    terminate_on_fall: bool = True

    def validate(self) -> None:
        from warpduel.errors import WarpduelError

        if self.horizon < 1:
            raise WarpduelError(f"imitation.horizon must be at least 1 control step, got {self.horizon}")
        if not self.early_termination_window_s > 0:
            raise WarpduelError(f"imitation.early_termination_window_s must be positive, got "
                                f"{self.early_termination_window_s}")
        self.reward.validate()


class ImitationEnv:
    def __init__(self, clips: list[Clip], sport: SportConfig | str = "boxing", num_envs: int = 16,
                 device: str = "cpu", seed: int = 0, sim: SimConfig | None = None,
                 config: ImitationConfig = ImitationConfig()):
        sport = sport_config(sport) if isinstance(sport, str) else sport
        self.cfg = config
        self.num_envs = num_envs
        self.world = DuelWorld(WorldConfig(sport=sport, sim=sim or SimConfig(), worlds=num_envs, players=1,
                                           seed=seed), device=device)
        w = self.world
        self.wp_device = w.device
        self.device = torch.device("cuda", w.device.ordinal) if w.device.is_cuda else torch.device("cpu")
        lay = w.layout
        self.rig = load_rig(str(sport.character_path()))
        self.library = MotionLibrary(clips, rig=self.rig, device=w.device, seed=seed)
        self.future = len(self.library.config.future_offsets)
        self.body_dim = lay.body_state_dim
        self.obs_dim = self.body_dim * (1 + self.future)
        self.action_dim = lay.action_dim
        self.window = max(1, int(round(config.early_termination_window_s * w.sim.control_hz)))
        if tuple(self.rig.link_names) != tuple(lay.link_names):
            raise AssertionError("rig and world disagree on the link order")
        self.reward_fn = ImitationReward(config.reward, lay.joint_names, lay.link_names, self.rig.parents,
                                         self.rig.body_com, num_envs, w.device)
        E, d = num_envs, w.device
        with wp.ScopedDevice(d):
            self._clip = wp.zeros(E, dtype=wp.int32)
            self._time = wp.zeros(E, dtype=wp.float32)
            self._steps = wp.zeros(E, dtype=wp.int32)
            self._history = wp.zeros((E, self.window), dtype=wp.float32)
            self._durations = wp.array(self.library.durations.astype(np.float32), dtype=wp.float32)
            self._ref_bs = wp.zeros((E, self.body_dim), dtype=wp.float32)
            self._ref_facing = wp.zeros(E, dtype=wp.transform)
            self._ref_q = wp.zeros((E, lay.coords_per_player), dtype=wp.float32)
            self._ref_qd = wp.zeros((E, lay.dofs_per_player), dtype=wp.float32)
            self._future_bs = wp.zeros((E * self.future, self.body_dim), dtype=wp.float32)
            self._future_facing = wp.zeros(E * self.future, dtype=wp.transform)
            self._obs = wp.zeros((E, self.obs_dim), dtype=wp.float32)
            self._final_obs = wp.zeros((E, self.obs_dim), dtype=wp.float32)
            self._terminated = wp.zeros(E, dtype=wp.bool)
            self._truncated = wp.zeros(E, dtype=wp.bool)
            self._done = wp.zeros(E, dtype=wp.bool)
            self._lead_time = wp.zeros(E, dtype=wp.float32)
            self._lead_q = wp.zeros((E, lay.coords_per_player), dtype=wp.float32)
            self._lead_qd = wp.zeros((E, lay.dofs_per_player), dtype=wp.float32)
        self.obs_t = wp.to_torch(self._obs)
        self.final_obs_t = wp.to_torch(self._final_obs)
        self.reward_t = wp.to_torch(self.reward_fn.reward)
        self.terms_t = wp.to_torch(self.reward_fn.terms)
        self.terminated_t = wp.to_torch(self._terminated)
        self.truncated_t = wp.to_torch(self._truncated)
        self.actions_t = wp.to_torch(w.actions)
        self._terms_sum = torch.zeros(self.terms_t.shape[1], dtype=torch.float64, device=self.device)
        self._terms_count = 0
        self._diverged = wp.zeros(1, dtype=wp.int32, device=self.wp_device)
        self._captured = CapturedSteps(self.wp_device, w.sim.graph and w.batch is None, "the imitation env's step")
        if self.wp_device.is_cuda:
            # One stream for everything: torch (the policy) runs on Warp's stream, so actions
            # written by torch are ordered before the kernels that read them, with no syncs,
            # and the world's CUDA graph is captured on a stream Warp owns.
            torch.cuda.set_stream(wp.stream_to_torch(self.wp_device.stream))

    # ------------------------------------------------------------------ protocol
    def reset(self) -> torch.Tensor:
        with wp.ScopedDevice(self.wp_device):
            self._done.fill_(True)
            self._restart(self._done)
            self._observe()
        return self.obs_t

    def step(self, actions: torch.Tensor):
        with wp.ScopedDevice(self.wp_device), phase("env"):
            self.actions_t.copy_(actions.reshape(self.actions_t.shape))
            self._captured(self._advance)
        self._terms_sum += self.terms_t.sum(dim=0, dtype=torch.float64)
        self._terms_count += self.num_envs
        info = {"final_obs": self.final_obs_t, "reward_terms": self.terms_t}
        return self.obs_t, self.reward_t, self.terminated_t, self.truncated_t, info

    def _advance(self) -> None:
        """The device work of one step after the actions are in: one graph when captured."""
        w = self.world
        lay = w.layout
        w.step()
        wp.launch(K.advance_clock, dim=self.num_envs, inputs=[self._time, self._steps, w.sim.control_dt])
        self.library.body_state(self._clip, self._time, out=self._ref_bs, facing=self._ref_facing)
        self.library.joint_state(self._clip, self._time, q_out=self._ref_q, qd_out=self._ref_qd)
        sim_q = w.state_0.joint_q.reshape((self.num_envs, lay.coords_per_player))
        sim_qd = w.state_0.joint_qd.reshape((self.num_envs, lay.dofs_per_player))
        self.reward_fn.compute(sim_q, sim_qd, self._ref_q, self._ref_qd, w.body_state, self._ref_bs)
        c = self.cfg
        wp.launch(K.episode_flags, dim=self.num_envs,
                  inputs=[self.reward_fn.reward, self.reward_fn.terms, w.body_state, w.fallen, self._clip, self._time,
                          self._steps, self._durations, self._history, self.window, c.early_termination_min_reward,
                          c.horizon, int(c.terminate_on_fall)],
                  outputs=[self._terminated, self._truncated, self._done, self._diverged])
        self._observe()
        wp.copy(self._final_obs, self._obs)  # what a truncated episode bootstraps from
        self._restart(self._done)
        self._observe()

    def reference_actions(self, lead_steps: int = 1) -> torch.Tensor:
        """(E, action_dim) PD targets that replay the reference: its joint angles ``lead_steps``
        control steps after the current time (the labels of the tracking warm start). A view of
        an env buffer that the next call overwrites."""
        lay = self.world.layout
        with wp.ScopedDevice(self.wp_device):
            wp.launch(K.time_ahead, dim=self.num_envs,
                      inputs=[self._time, float(lead_steps) * self.world.sim.control_dt], outputs=[self._lead_time])
            self.library.joint_state(self._clip, self._lead_time, q_out=self._lead_q, qd_out=self._lead_qd)
        return wp.to_torch(self._lead_q)[:, lay.coords_per_player - lay.action_dim:]

    TERM_NAMES = ("e_pose", "e_vel", "e_ee", "e_root", "e_com")

    def consume_reward_terms(self) -> dict[str, float]:
        """Mean of each reward error term since the last call, and ``diverged_worlds``: worlds whose
        simulation turned non-finite (ended and reset) — one host sync, once per iteration."""
        if self._terms_count == 0:
            return {}
        means = (self._terms_sum / self._terms_count).tolist()
        self._terms_sum.zero_()
        self._terms_count = 0
        diverged = int(self._diverged.numpy()[0])
        self._diverged.zero_()
        return {**dict(zip(self.TERM_NAMES, means)), "diverged_worlds": float(diverged)}

    # ------------------------------------------------------------------ internals
    def _restart(self, mask: wp.array) -> None:
        """Reference-state init of the masked worlds at fresh random (clip, time)."""
        self.library.draw(mask=mask, clip=self._clip, time=self._time)
        self.library.joint_state(self._clip, self._time, mask=mask, q_out=self._ref_q, qd_out=self._ref_qd)
        self.world.reset(mask, self._ref_q, self._ref_qd)
        wp.launch(K.restart_episodes, dim=(self.num_envs, self.window), inputs=[mask, self._steps, self._history])

    def _observe(self) -> None:
        self.library.future_body_states(self._clip, self._time, out=self._future_bs, facing=self._future_facing)
        wp.launch(K.assemble_observation, dim=(self.num_envs, 1 + self.future),
                  inputs=[self.world.body_state, self.world.facing, self._future_bs, self._future_facing,
                          self.world.layout.links, self.future],
                  outputs=[self._obs])

    # ------------------------------------------------------------------ checkpoints
    _STATE = ("_clip", "_time", "_steps", "_history", "_obs")

    def state_dict(self) -> dict[str, Any]:
        state = arrays_state(self, self._STATE)
        state["world"] = self.world.state_dict()
        state.update(self.library.rng_state())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_arrays(self, self._STATE, state, self.wp_device)
        self.world.load_state_dict(state["world"])
        self.library.load_rng_state(state)
        self._captured.invalidate()  # the library's seed is a launch argument

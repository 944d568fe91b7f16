"""The imitation env as a Gymnasium vector env, for single-agent learners written against Gymnasium
(CleanRL-style scripts, and libraries that take a ``gymnasium.vector.VectorEnv``):
``pip install -e '.[gym]'``.

    from warpduel.adapters.gymnasium_env import ImitationVectorEnv
    envs = ImitationVectorEnv("boxing", num_envs=64)
    obs, _ = envs.reset()
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

One world per sub-env, stepped together as warpduel's own trainer steps them: 30 Hz control steps,
actions the PD targets' offsets from the character's rest pose (rad, clipped at ``sim.action_range``),
observations the body state and the reference motion's future (docs/model.md#observations), the
reward the imitation reward (docs/rewards.md#imitation). Episodes end and restart in the same step
(Gymnasium's ``AutoresetMode.SAME_STEP``): the observation returned is the new episode's first, and
``info["final_obs"]`` (with the mask ``info["_final_obs"]``) the one the episode ended in. Arrays are
numpy on the host, as Gymnasium's spaces are; a GPU env copies them each step.
"""

from __future__ import annotations

import numpy as np
import torch

try:
    from gymnasium import spaces
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError as e:  # an optional extra: say how to get it, not a bare ModuleNotFoundError
    from warpduel.errors import WarpduelError

    raise WarpduelError("the Gymnasium adapter needs gymnasium", hint="pip install -e '.[gym]'") from e

from warpduel.envs.imitation import ImitationEnv
from warpduel.errors import WarpduelError


def _host(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy().copy()  # a copy: the env's buffers are overwritten by its next step


class ImitationVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}
    autoreset_mode = AutoresetMode.SAME_STEP  # as Gymnasium's own vector envs say it (TorchRL's GymWrapper reads it)

    def __init__(self, sport: str = "boxing", num_envs: int = 16, *, device: str = "cpu", seed: int = 0,
                 clips=None, sim=None, config=None):
        """``clips``: the motion to imitate (default: the sport's built-in clips); ``sim`` a SimConfig,
        ``config`` an ImitationConfig (default: warpduel's)."""
        from warpduel.config import check_worlds
        from warpduel.envs.imitation import ImitationConfig
        from warpduel.motion.builtin import builtin_clips

        check_worlds(num_envs, "num_envs")
        self.env = ImitationEnv(clips if clips is not None else builtin_clips(sport), sport, num_envs=num_envs,
                                device=device, seed=seed, sim=sim, config=config or ImitationConfig())
        self.num_envs, self.seed = num_envs, seed
        limit = float(self.env.world.sim.action_range)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float32)
        self.single_action_space = spaces.Box(-limit, limit, (self.env.action_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and seed != self.seed:
            # the worlds' restarts draw from generators seeded when the env was built
            raise WarpduelError(f"this env was built with seed {self.seed}; reset(seed={seed}) cannot reseed it",
                                hint="build another ImitationVectorEnv(..., seed=N)")
        return _host(self.env.reset()), {}

    def step(self, actions):
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32), device=self.env.device)
        if tuple(a.shape) != (self.num_envs, self.env.action_dim):
            raise WarpduelError(f"actions must have shape ({self.num_envs}, {self.env.action_dim}), got {tuple(a.shape)}")
        obs, reward, terminated, truncated, info = self.env.step(a)
        done = _host(terminated | truncated)
        infos = {"final_obs": _host(info["final_obs"]), "_final_obs": done}
        return _host(obs), _host(reward), _host(terminated), _host(truncated), infos

    def close_extras(self, **kwargs) -> None:
        self.env = None

"""A bout as a PettingZoo ``ParallelEnv``, for multi-agent learners written against PettingZoo
(and the libraries that wrap it: TorchRL's ``PettingZooWrapper``, RLlib, SuperSuit's vectorisers):
``pip install -e '.[marl]'``.

    from warpduel.adapters.pettingzoo_env import DuelParallelEnv
    env = DuelParallelEnv("fencing")
    obs, infos = env.reset()
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(
            {agent: env.action_space(agent).sample() for agent in env.agents})

Agents ``red`` and ``blue``; each observes its own body state and the sport's task features in its
own facing frame (docs/model.md#observations), acts with the PD targets' offsets from the rest pose
(rad, clipped at ``sim.action_range``) at 30 Hz, and is rewarded with the sport's reward
(docs/rewards.md). A bout ends for both at once (a fall, a touch, the bell: docs/rules.md); its
result is in both agents' ``infos`` (``winner``: red, blue or draw; ``reason``). Each step's events
(``touch``, ``damage``, ``fell``) are in ``infos`` too.

PettingZoo's parallel API is one world; warpduel's own trainer steps thousands at once
(``warpduel.envs.factory.make_competition_env(sport, num_envs)``, docs/training.md), which is the way
to train at scale. Arrays are numpy on the host.
"""

from __future__ import annotations

import numpy as np
import torch

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as e:  # an optional extra: say how to get it, not a bare ModuleNotFoundError
    from warpduel.errors import WarpduelError

    raise WarpduelError("the PettingZoo adapter needs pettingzoo", hint="pip install -e '.[marl]'") from e

from warpduel.errors import WarpduelError

AGENTS = ("red", "blue")


class DuelParallelEnv(ParallelEnv):
    metadata = {"name": "warpduel_duel_v0", "render_modes": []}

    def __init__(self, sport: str = "boxing", *, device: str = "cpu", seed: int = 0, config=None, sim=None):
        """``config``: the sport's competition config (its rules and reward; default: warpduel's);
        ``sim`` a SimConfig."""
        self.sport, self.device, self.config, self.sim = sport, device, config, sim
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._build(seed)
        limit = float(self.env.world.sim.action_range)
        self._observation_space = spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float32)
        self._action_space = spaces.Box(-limit, limit, (self.env.action_dim,), np.float32)

    def _build(self, seed: int) -> None:
        from warpduel.envs.factory import make_competition_env

        self.env = make_competition_env(self.sport, 1, device=self.device, seed=seed, sim=self.sim,
                                        config=self.config)
        self.env.auto_reset = False  # a bout ends; reset() starts the next
        self.seed = seed

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_space

    def _obs(self, obs: torch.Tensor) -> dict[str, np.ndarray]:
        host = obs.detach().cpu().numpy()
        return {agent: host[0, i].copy() for i, agent in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None and seed != self.seed:
            self._build(seed)  # the worlds' start draws come from generators seeded when they are built
        self.agents = list(self.possible_agents)
        return self._obs(self.env.reset()), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise WarpduelError("the bout is over: call reset() to start the next one")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise WarpduelError(f"no action for {', '.join(missing)}: step() takes one for each of {self.agents}")
        a = np.stack([np.asarray(actions[agent], dtype=np.float32) for agent in self.possible_agents])
        if a.shape != (2, self.env.action_dim):
            raise WarpduelError(f"each action must have shape ({self.env.action_dim},), got {a.shape[1:]}")
        obs, reward, terminated, truncated, info = self.env.step(torch.as_tensor(a[None], device=self.env.device))
        r = reward.detach().cpu().numpy()[0]
        term, trunc = bool(terminated[0]), bool(truncated[0])
        touch, damage, fell = (info[k].detach().cpu().numpy()[0] for k in ("touch", "damage", "fell"))
        infos = {agent: {"touch": bool(touch[i]), "damage": float(damage[i]), "fell": bool(fell[i])}
                 for i, agent in enumerate(self.possible_agents)}
        if term or trunc:
            from warpduel.bout import reason_names
            from warpduel.envs.competition import WINNER_P0, WINNER_P1

            winner = {WINNER_P0: "red", WINNER_P1: "blue"}.get(int(info["winner"][0]), "draw")
            result = {"winner": winner, "reason": reason_names(int(info["reason"][0]))}
            for agent in self.possible_agents:
                infos[agent].update(result)
        observations = self._obs(obs)
        rewards = {agent: float(r[i]) for i, agent in enumerate(self.possible_agents)}
        terminations = {agent: term for agent in self.possible_agents}
        truncations = {agent: trunc for agent in self.possible_agents}
        if term or trunc:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def close(self) -> None:
        self.env = None

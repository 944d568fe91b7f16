"""Bouts as a batched multi-agent TorchRL env (``EnvBase``), for learners written with TorchRL's
collectors, losses and multi-agent modules: ``pip install -e '.[torchrl]'``.

    from warpduel.adapters.torchrl_env import DuelTorchRLEnv
    env = DuelTorchRLEnv("boxing", num_envs=64)
    td = env.rollout(30, break_when_any_done=False)   # random actions, (64, 30) steps
    td["next", "agents", "reward"].shape              # (64, 30, 2, 1)

Why TorchRL: it is the torch-native RL library (warpduel's tensors stay torch tensors on the
device, no host copies), and its multi-agent convention (a group key, here ``"agents"``, with the
agents as a dimension of the batch) matches warpduel's envs, which step all worlds and both
players at once. PettingZoo users have :mod:`warpduel.adapters.pettingzoo_env` (one world).

Keys (``E`` = ``num_envs``, 2 agents: red then blue):
    ``("agents", "observation")`` (E, 2, D): each player's observation in its own facing frame
    (docs/model.md#observations); ``("agents", "action")`` (E, 2, 51): PD targets' offsets from
    the rest pose (rad, within ``sim.action_range``); ``("agents", "reward")`` (E, 2, 1): the
    sport's reward (docs/rewards.md); ``done`` / ``terminated`` / ``truncated`` (E, 1): a bout ends
    for both players at once (docs/rules.md); ``("agents", "winner")`` is not a key: the result of a
    finished bout is ``winner`` (E, 1; -1 while running, 0 red, 1 blue, 2 draw) and ``reason``
    (E, 1; docs/rules.md's bit flags).

warpduel's env restarts a finished world inside its step; this adapter returns the observation the
bout ended in (as TorchRL expects of a step) and hands the restarted world's first observation to
the ``_reset`` TorchRL calls next for the worlds that are done, so a collector sees ordinary
episodes. Worlds that are not done are not touched by a partial reset.
"""

from __future__ import annotations

import torch

try:
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as e:  # an optional extra: say how to get it, not a bare ModuleNotFoundError
    from warpduel.errors import WarpduelError

    raise WarpduelError("the TorchRL adapter needs torchrl", hint="pip install -e '.[torchrl]'") from e

from warpduel.errors import WarpduelError

GROUP = "agents"  # TorchRL's multi-agent group key (red = index 0, blue = 1)


class DuelTorchRLEnv(EnvBase):
    def __init__(self, sport: str = "boxing", num_envs: int = 1, *, device: str = "cpu", seed: int = 0,
                 config=None, sim=None):
        """``num_envs`` bouts stepped at once; ``config``: the sport's competition config (its rules and
        reward; default: warpduel's); ``sim`` a SimConfig."""
        from warpduel.envs.factory import make_competition_env

        self.sport, self._seed = sport, int(seed)
        self.env = make_competition_env(sport, num_envs, device=device, seed=self._seed, sim=sim, config=config)
        super().__init__(batch_size=torch.Size([num_envs]), device=torch.device(self.env.device))
        E, D, A = num_envs, self.env.obs_dim, self.env.action_dim
        limit = float(self.env.world.sim.action_range)
        dev = self.device
        self.observation_spec = Composite(
            {GROUP: Composite({"observation": Unbounded((E, 2, D), device=dev)}, shape=(E, 2), device=dev),
             "winner": Unbounded((E, 1), dtype=torch.int64, device=dev),
             "reason": Unbounded((E, 1), dtype=torch.int64, device=dev)},
            shape=(E,), device=dev)
        self.action_spec = Composite(
            {GROUP: Composite({"action": Bounded(-limit, limit, (E, 2, A), device=dev)}, shape=(E, 2), device=dev)},
            shape=(E,), device=dev)
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((E, 2, 1), device=dev)}, shape=(E, 2), device=dev)},
            shape=(E,), device=dev)
        self.done_spec = Composite(
            {k: Categorical(2, (E, 1), dtype=torch.bool, device=dev) for k in ("done", "terminated", "truncated")},
            shape=(E,), device=dev)
        self._restarted: torch.Tensor | None = None  # the restarted worlds' first observations (E, 2, D)

    def _results(self, winner: torch.Tensor, reason: torch.Tensor) -> dict:
        return {"winner": winner.to(torch.int64).reshape(-1, 1), "reason": reason.to(torch.int64).reshape(-1, 1)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        E = self.batch_size[0]
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            obs = self.env.reset()  # every world
        elif self._restarted is None:
            raise WarpduelError("a partial reset restarts the worlds whose bout just ended, and none did",
                                hint="reset() with no mask restarts every world")
        else:
            # only finished worlds are reset, and warpduel restarted those inside the step that ended them
            obs = self._restarted
            self._restarted = None
        none = torch.full((E,), -1, device=self.device)
        zeros = torch.zeros((E, 1), dtype=torch.bool, device=self.device)
        return TensorDict({GROUP: TensorDict({"observation": obs.clone()}, batch_size=(E, 2)),
                           **self._results(none, torch.zeros(E, device=self.device)),
                           "done": zeros, "terminated": zeros.clone(), "truncated": zeros.clone()},
                          batch_size=(E,), device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        E = self.batch_size[0]
        actions = tensordict.get((GROUP, "action"))
        if actions.shape != (E, 2, self.env.action_dim):
            raise WarpduelError(f"actions must have shape ({E}, 2, {self.env.action_dim}), got {tuple(actions.shape)}")
        obs, reward, terminated, truncated, info = self.env.step(actions)
        ended = terminated | truncated
        # a finished world's observation is the one its bout ended in; its restart waits for _reset
        self._restarted = obs.clone() if bool(ended.any()) else None
        seen = torch.where(ended[:, None, None], info["final_obs"], obs)
        return TensorDict({GROUP: TensorDict({"observation": seen.clone(), "reward": reward[..., None].clone()},
                                             batch_size=(E, 2)),
                           **self._results(info["winner"], info["reason"]),
                           "done": ended[:, None].clone(), "terminated": terminated[:, None].clone(),
                           "truncated": truncated[:, None].clone()},
                          batch_size=(E,), device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None and int(seed) != self._seed:
            raise WarpduelError("the worlds' start draws are seeded when the env is built",
                                hint=f"build DuelTorchRLEnv(..., seed={seed}) instead of set_seed({seed})")

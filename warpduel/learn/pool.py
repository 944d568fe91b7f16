"""Opponent pool for two-player self-play: past snapshots of each player's policy.

With the pool on, a share of the worlds pits a learner against a frozen past version of its
opponent, so a player cannot win by exploiting only the current opponent's latest habits. The
worlds are split once (E worlds per rank, k = round(fraction · E / 2), at least 1):

* [0, k): red learns, blue is a snapshot;
* [k, 2k): blue learns, red is a snapshot;
* [2k, E): both current policies, both learn.

So red learns from every world but [k, 2k) and blue from every world but [0, k) — each seat is an
ordinary rollout over its own worlds, no per-sample masks. Every ``every`` iterations (from
iteration 0) each player's policy is copied into its pool, which keeps the last ``size``; each
iteration draws, per player, the snapshot that plays that iteration (uniformly, from a generator
seeded by (seed, iteration): nothing to carry across a resume). Snapshots act with their mean
action and never learn; their expert-weight state ω̂ lives here and is checkpointed, and starts
afresh when another snapshot is loaded (a drawn snapshot takes over bouts in progress).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import torch

from warpduel.errors import WarpduelError


@dataclass(frozen=True)
class PoolConfig:
    size: int = 0  # snapshots kept per player; 0 = no pool (each player only meets the current opponent)
    every: int = 50  # iterations between snapshots
    fraction: float = 0.25  # share of worlds where a learner meets a snapshot (half for each side)

    @property
    def enabled(self) -> bool:
        return self.size > 0

    def validate(self) -> None:
        if self.size < 0 or self.every < 1:
            raise WarpduelError(f"pool.size must be >= 0 and pool.every >= 1 (got {self.size}, {self.every})")
        if not 0.0 < self.fraction <= 1.0:
            raise WarpduelError(f"pool.fraction must be in (0, 1], got {self.fraction}")

    def worlds_per_side(self, num_envs: int) -> int:
        k = max(1, round(self.fraction * num_envs / 2))
        if 2 * k > num_envs:
            raise WarpduelError(f"the opponent pool needs at least 2 worlds per process, got {num_envs}",
                                hint="raise --worlds or set pool.size = 0")
        return k


class OpponentPool:
    def __init__(self, cfg: PoolConfig, policies: list, obs0: torch.Tensor, seed: int = 0):
        if len(policies) != 2:
            raise WarpduelError("the opponent pool needs one policy per player", hint="drop --shared-policy")
        self.cfg, self.seed, self.device = cfg, int(seed), obs0.device
        self.num_envs = obs0.shape[0]
        self.k = cfg.worlds_per_side(self.num_envs)
        self.snapshots: list[list[dict[str, torch.Tensor]]] = [[], []]
        self.players = [copy.deepcopy(p).requires_grad_(False) for p in policies]
        self.active = [-1, -1]  # which snapshot each player holds (-1: none loaded yet)
        self.omega = [p.initial_state(self.k, self.device) for p in self.players]
        self.obs = [obs0[self.snapshot_worlds(p), p].clone() for p in (0, 1)]
        self._results = torch.zeros(2, 3, device=self.device)  # per learner: episodes, wins, losses

    # worlds -------------------------------------------------------------------------------------
    def snapshot_worlds(self, player: int) -> slice:
        """The worlds where ``player`` is played by its snapshot."""
        return slice(self.k, 2 * self.k) if player == 0 else slice(0, self.k)

    def learner_worlds(self, player: int) -> torch.Tensor:
        """The worlds where ``player``'s current policy plays (and learns)."""
        skip = self.snapshot_worlds(player)
        idx = torch.arange(self.num_envs, device=self.device)
        return idx[(idx < skip.start) | (idx >= skip.stop)]

    # per iteration --------------------------------------------------------------------------------
    def begin(self, iteration: int, policies: list) -> None:
        """Snapshot on schedule (called once per iteration, resumed or not) — or now, if a pool is
        empty (a compact campaign restart keeps no snapshots) — then load this iteration's
        snapshot of each player."""
        if iteration % self.cfg.every == 0 or not all(self.snapshots):
            for p, (pool, policy) in enumerate(zip(self.snapshots, policies)):
                pool.append({k: v.detach().clone() for k, v in policy.state_dict().items()})
                dropped = max(0, len(pool) - self.cfg.size)
                del pool[:dropped]
                # the list moved: the snapshot playing keeps its place unless it was dropped
                self.active[p] = self.active[p] - dropped if self.active[p] >= dropped else -1
        gen = torch.Generator().manual_seed(self.seed * 1_000_003 + iteration)
        for p in (0, 1):
            pick = int(torch.randint(len(self.snapshots[p]), (1,), generator=gen))
            if pick != self.active[p]:
                self.players[p].load_state_dict(self.snapshots[p][pick])
                self.active[p] = pick
                # another policy's expert weights: its own filter state starts afresh (uniform)
                self.omega[p] = self.players[p].initial_state(self.k, self.device)

    def act(self, actions: torch.Tensor) -> None:
        """Write the snapshots' actions into ``actions`` (E, 2, A)."""
        self._omega_hat = []
        for p, player in enumerate(self.players):
            out = player.act(self.obs[p], self.omega[p], deterministic=True)
            actions[self.snapshot_worlds(p), p] = out.actions
            self._omega_hat.append(out.omega_hat)

    def record(self, obs: torch.Tensor, done: torch.Tensor, winner: torch.Tensor) -> None:
        """After an env step: the snapshots' next observations and ω̂, and how the episodes that
        ended in pool worlds went for their learner (``winner`` (E,): 0 red, 1 blue, else none)."""
        for p, player in enumerate(self.players):
            w = self.snapshot_worlds(p)
            self.omega[p] = player.reset_state(self._omega_hat[p], done[w])
            self.obs[p] = obs[w, p].clone()
            learner = 1 - p  # the learner of the worlds where p is a snapshot
            d, won = done[w], winner[w].to(torch.long)
            self._results[learner, 0] += d.sum()
            self._results[learner, 1] += (d & (won == learner)).sum()
            self._results[learner, 2] += (d & (won == p)).sum()

    def take_results(self) -> dict[str, float]:
        """Sums since the last call, per learner: episodes against a snapshot, wins, losses."""
        r, self._results = self._results.cpu(), torch.zeros_like(self._results)
        return {f"{side}/vs_pool_{k}": float(r[i, j]) for i, side in enumerate(("red", "blue"))
                for j, k in enumerate(("episodes", "wins", "losses"))}

    # checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"snapshots": self.snapshots, "active": list(self.active), "omega": [o.clone() for o in self.omega],
                "obs": [o.clone() for o in self.obs]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        d = self.device
        self.snapshots = [[{k: v.to(d) for k, v in s.items()} for s in pool] for pool in state["snapshots"]]
        self.active = [-1, -1]
        self.omega = [o.to(d).clone() for o in state["omega"]]
        self.obs = [o.to(d).clone() for o in state["obs"]]
        for p, pick in enumerate(state["active"]):
            if pick >= 0:
                self.players[p].load_state_dict(self.snapshots[p][pick])
                self.active[p] = pick

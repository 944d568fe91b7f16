"""Opponent pool for two-player self-play: past snapshots of each player's policy.

With the pool on, a share of the worlds pits a learner against a frozen past version of its
opponent, so a player cannot win by exploiting only the current opponent's latest habits. The
worlds are split once (E worlds per rank, k = round(fraction · E / 2), at least 1):

* [0, k): red learns, blue is a snapshot;
* [k, 2k): blue learns, red is a snapshot;
* [2k, E): both current policies, both learn.

So red learns from every world but [k, 2k) and blue from every world but [0, k) — each seat is an
ordinary rollout over its own worlds, no per-sample masks. Every ``every`` iterations (from
iteration 0) each player's policy is copied into its pool, which keeps the last ``size``. Each pool
world draws, uniformly, the snapshot it plays when its episode starts and keeps it to the episode's
end (a bout is against one opponent); the draws come from a generator seeded by the run's seed
(and rank) and checkpointed with it. ``priority = "pfsp"`` draws instead in proportion to
(1 − s)^p, where s is the learner's recent score against that snapshot (win 1, draw ½, loss 0;
prioritised fictitious self-play, Vinyals et al. 2019): the learner meets most often the past
opponents it does not beat, so it cannot forget how to beat them while it chases the latest one
(a bout without a winner, e.g. a fencer's fall, scores as a draw). ``join_score`` > 0 freezes a
player's pool until it is beaten: its scheduled snapshot joins only once the opponent's learner
scores at least that against the pool (decayed like pfsp's scores), and the score then starts
afresh; with ``fraction = 1`` no world pits the two learners against each other, so each learns
a best response to frozen opponents and self-play cannot chase its own tail. Under DD-PPO each rank scores and
draws from its own worlds' bouts (checkpointed per rank). Only a world whose snapshot leaves the
pool draws mid-bout. Snapshots act with their mean action and never learn; their expert-weight
state ω̂ lives here (per world), is checkpointed, and starts afresh with every draw.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import torch

from warpduel.errors import WarpduelError


PRIORITIES = ("uniform", "pfsp")


@dataclass(frozen=True)
class PoolConfig:
    size: int = 0  # snapshots kept per player; 0 = no pool (each player only meets the current opponent)
    every: int = 50  # iterations between snapshots
    fraction: float = 0.25  # share of worlds where a learner meets a snapshot (half for each side)
    priority: str = "uniform"  # how a pool world draws its snapshot: "uniform" or "pfsp" (by the learner's score)
    pfsp_power: float = 2.0  # pfsp: weight (1 - score)^power; higher favours the hardest snapshots more
    pfsp_memory: float = 0.95  # pfsp: the scores' per-iteration decay (older bouts count less: the learner changes)
    # > 0: a player's new snapshot joins (on schedule) only once its opponent's learner scores at least
    # this against that player's pool (win 1, draw ½, loss 0, decayed by pfsp_memory): opponents stay
    # frozen until they are beaten (TimeChamber's rule; docs/training.md#opponent-pool). 0: always join.
    join_score: float = 0.0

    @property
    def enabled(self) -> bool:
        return self.size > 0

    def validate(self) -> None:
        if self.size < 0 or self.every < 1:
            raise WarpduelError(f"pool.size must be >= 0 and pool.every >= 1 (got {self.size}, {self.every})")
        if not 0.0 < self.fraction <= 1.0:
            raise WarpduelError(f"pool.fraction must be in (0, 1], got {self.fraction}")
        if self.priority not in PRIORITIES:
            raise WarpduelError(f"pool.priority must be one of {', '.join(PRIORITIES)}, got {self.priority!r}")
        if not 0.0 <= self.join_score < 1.0:
            raise WarpduelError(f"pool.join_score must be in [0, 1) (0: snapshots join on schedule), got {self.join_score}")
        if self.pfsp_power < 0 or not 0.0 <= self.pfsp_memory <= 1.0:
            raise WarpduelError(f"pool.pfsp_power must be >= 0 and pool.pfsp_memory in [0, 1] "
                                f"(got {self.pfsp_power}, {self.pfsp_memory})")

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
        self._frozen = [copy.deepcopy(p).requires_grad_(False) for p in policies]  # the networks' shape
        self.players: list[list] = [[], []]  # one frozen network per snapshot, oldest first
        # per pool world: the snapshot it plays (-1: none drawn yet) and that snapshot's ω̂
        self.choice = [torch.full((self.k,), -1, dtype=torch.long, device=self.device) for _ in (0, 1)]
        self.omega = [p.initial_state(self.k, self.device) for p in self._frozen]
        self.obs = [obs0[self.snapshot_worlds(p), p].clone() for p in (0, 1)]
        self._rows = torch.arange(self.k, device=self.device)
        self.generator = torch.Generator(device=self.device)  # on the device: no host sync per step
        self.generator.manual_seed(self.seed * 1_000_003 + 17)
        self._results = torch.zeros(2, 3, device=self.device)  # per learner: episodes, wins, losses
        # per snapshot of each player, its learner's decayed (episodes, score) against it: pfsp's weights
        self.scores = [torch.zeros(0, 2, device=self.device) for _ in (0, 1)]
        # per learner, its decayed (episodes, score) against the opponent's whole pool: join_score's gate
        self.gate = torch.zeros(2, 2, device=self.device)

    @property
    def snapshots(self) -> list[list[dict[str, torch.Tensor]]]:
        """Each player's kept snapshots' weights, oldest first (the frozen networks hold them)."""
        return [[net.state_dict() for net in players] for players in self.players]

    # worlds -------------------------------------------------------------------------------------
    def snapshot_worlds(self, player: int) -> slice:
        """The worlds where ``player`` is played by its snapshot."""
        return slice(self.k, 2 * self.k) if player == 0 else slice(0, self.k)

    def learner_worlds(self, player: int) -> torch.Tensor:
        """The worlds where ``player``'s current policy plays (and learns)."""
        skip = self.snapshot_worlds(player)
        idx = torch.arange(self.num_envs, device=self.device)
        return idx[(idx < skip.start) | (idx >= skip.stop)]

    def _network(self, player: int, state: dict[str, torch.Tensor]):
        net = copy.deepcopy(self._frozen[player])  # a copy of its own: the snapshot must not follow the learner
        net.load_state_dict(state)
        return net

    def weights(self, player: int) -> torch.Tensor:
        """pfsp's draw weights of ``player``'s snapshots: (1 − s)^p, s the learner's score against
        each, counted from half a point in one pseudo-bout (a new snapshot starts at s = ½)."""
        episodes, score = self.scores[player].unbind(-1)
        s = (score + 0.5) / (episodes + 1.0)
        return (1.0 - s).clamp_min(1e-6) ** self.cfg.pfsp_power

    def hardest_scores(self) -> dict[str, float]:
        """pfsp: each learner's lowest score against its opponent's snapshots (this rank's bouts):
        how far it is from beating every past opponent; one host sync, once per iteration."""
        lows = [float(((s[:, 1] + 0.5) / (s[:, 0] + 1.0)).min()) if len(s) else 0.5 for s in self.scores]
        return {f"{side}/vs_pool_lowest_score": lows[1 - i] for i, side in enumerate(("red", "blue"))}

    def gate_scores(self) -> torch.Tensor:
        """Each learner's (red, blue) score against its opponent's pool, counted from half a
        point in one pseudo-bout; one host sync."""
        return ((self.gate[:, 1] + 0.5) / (self.gate[:, 0] + 1.0)).cpu()

    def beaten(self, player: int) -> bool:
        """Whether ``player``'s pool may take a new snapshot: always without a gate, else once the
        opponent's learner scores at least join_score against it."""
        return self.cfg.join_score <= 0.0 or float(self.gate_scores()[1 - player]) >= self.cfg.join_score

    def _draw(self, player: int, where: torch.Tensor) -> None:
        """Worlds ``where`` (k,) start playing a drawn snapshot (uniformly, or by pfsp's weights), with a fresh ω̂."""
        if self.cfg.priority == "pfsp":
            drawn = torch.multinomial(self.weights(player), self.k, replacement=True, generator=self.generator)
        else:
            drawn = torch.randint(len(self.players[player]), (self.k,), generator=self.generator, device=self.device)
        self.choice[player] = torch.where(where, drawn, self.choice[player])
        self.omega[player] = self._frozen[player].reset_state(self.omega[player], where)

    # per iteration --------------------------------------------------------------------------------
    def begin(self, iteration: int, policies: list) -> None:
        """Snapshot on schedule (called once per iteration, resumed or not) — or now, if a pool is
        empty (a compact campaign restart keeps no snapshots); worlds without a snapshot draw one."""
        if self.cfg.priority == "pfsp":
            for scores in self.scores:
                scores.mul_(self.cfg.pfsp_memory)
        self.gate.mul_(self.cfg.pfsp_memory)
        if iteration % self.cfg.every == 0 or not all(self.players):
            for p, policy in enumerate(policies):
                if self.players[p] and not self.beaten(p):
                    continue  # p's snapshots stay as they are until its opponent's learner beats them
                self.gate[1 - p].zero_()  # a new opponent: its learner's score starts afresh
                self.players[p].append(self._network(p, policy.state_dict()))
                dropped = max(0, len(self.players[p]) - self.cfg.size)
                del self.players[p][:dropped]
                self.scores[p] = torch.cat([self.scores[p], self.scores[p].new_zeros(1, 2)])[dropped:]
                # the list moved: a world's snapshot keeps playing unless it was dropped (then -1)
                self.choice[p] = torch.where(self.choice[p] >= dropped, self.choice[p] - dropped, -1)
        for p in (0, 1):
            self._draw(p, self.choice[p] < 0)

    def act(self, actions: torch.Tensor) -> None:
        """Write the snapshots' actions into ``actions`` (E, 2, A): each pool world gets its own
        snapshot's (every snapshot acts on all k worlds — a handful of small batches, no host sync)."""
        self._omega_hat = []
        rows = self._rows
        for p, players in enumerate(self.players):
            outs = [player.act(self.obs[p], self.omega[p], deterministic=True) for player in players]
            acts = torch.stack([o.actions for o in outs])[self.choice[p], rows]
            actions[self.snapshot_worlds(p), p] = acts
            self._omega_hat.append(torch.stack([o.omega_hat for o in outs])[self.choice[p], rows])

    def record(self, obs: torch.Tensor, done: torch.Tensor, winner: torch.Tensor) -> None:
        """After an env step: the snapshots' next observations and ω̂ (a world whose episode ended
        draws its next opponent), and how the episodes that ended in pool worlds went for their
        learner (``winner`` (E,): 0 red, 1 blue, else none)."""
        for p in (0, 1):
            w = self.snapshot_worlds(p)
            self.omega[p] = self._omega_hat[p]
            learner = 1 - p  # the learner of the worlds where p is a snapshot
            d, won = done[w], winner[w].to(torch.long)
            self._results[learner, 0] += d.sum()
            self._results[learner, 1] += (d & (won == learner)).sum()
            self._results[learner, 2] += (d & (won == p)).sum()
            # the learner's score of each ended bout (win 1, draw ½, loss 0): the gate's and pfsp's
            ended = d.to(self.gate.dtype)
            score = torch.where(won == learner, 1.0, torch.where(won == p, 0.0, 0.5)) * ended
            self.gate[learner, 0] += ended.sum()
            self.gate[learner, 1] += score.sum()
            if self.cfg.priority == "pfsp":  # booked to the snapshot the bout was against, before the next draw
                # summed apart first: multiples of ½ add up exactly in any order (CUDA's index_add_ has none)
                step = torch.zeros_like(self.scores[p]).index_add_(0, self.choice[p].clamp_min(0),
                                                                    torch.stack([ended, score], -1))
                self.scores[p].add_(step)
            self._draw(p, d)
            self.obs[p] = obs[w, p].clone()

    def take_results(self) -> dict[str, float]:
        """Sums since the last call, per learner: episodes against a snapshot, wins, losses."""
        r, self._results = self._results.cpu(), torch.zeros_like(self._results)
        return {f"{side}/vs_pool_{k}": float(r[i, j]) for i, side in enumerate(("red", "blue"))
                for j, k in enumerate(("episodes", "wins", "losses"))}

    def gate_metrics(self) -> dict[str, float]:
        """join_score's gate: each learner's score against its opponent's pool (this rank's bouts)."""
        return {f"{side}/vs_pool_gate_score": float(g) for side, g in zip(("red", "blue"), self.gate_scores())}

    # checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        # the snapshots are views of the frozen networks' weights, which nothing changes in place
        return {"snapshots": self.snapshots, "choice": [c.clone() for c in self.choice],
                "omega": [o.clone() for o in self.omega], "obs": [o.clone() for o in self.obs],
                "generator": self.generator.get_state(), "scores": [s.clone() for s in self.scores],
                "gate": self.gate.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        d = self.device
        self.players = [[self._network(p, {k: v.to(d) for k, v in s.items()}) for s in pool]
                        for p, pool in enumerate(state["snapshots"])]
        self.omega = [o.to(d).clone() for o in state["omega"]]
        self.scores = [s.to(d).clone() for s in state["scores"]]
        self.obs = [o.to(d).clone() for o in state["obs"]]
        self.gate = state["gate"].to(d).clone()
        self.choice = [c.to(d).clone() for c in state["choice"]]
        self.generator.set_state(state["generator"].cpu())

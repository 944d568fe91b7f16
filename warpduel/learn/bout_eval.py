"""Bouts inside training: every ``eval.every`` iterations the learners play bouts with their mean
action, and the statistics go into that iteration's metrics row (issue 38).

Self-play's training metrics can stay flat while what the players do in a bout changes (the
campaign's fencers kept their reward while their share of bouts decided by a touch fell from 64 %
to 1 %), so a run is judged by its bouts. What is played, each time the same bouts (``eval.seed``):

* red vs blue (a shared policy: against itself), ``eval.bouts`` bouts;
* each learner in its own seat against each anchor in the other (``eval.anchors``: fixed
  opponents; a shared policy plays red), ``eval.bouts`` bouts per pairing;

from the sport's official start distance, for ``eval.duration_s`` (0: the official bout length),
in the worlds of one env built at the start and kept (building worlds takes seconds), apart from
the training env. The training's RNG streams, env, policies' mode and recurrent state are left as
they were, so a run learns the same with the evaluation on or off.

Anchor specs: ``imitation`` (the decoder this run started from under a fresh task encoder, as
`warpduel fight --red imitation` builds it: the motor skills without tactics, where transfer
begins), ``random``, ``shipped`` (assets/policies' player of the anchor's seat, e.g.
boxing_blue.pt against the red learner) or a player ``.pt`` file. Anchors play under the
learners' physics; one learnt under other physics is refused at the start.

Elo (``eval/elo/NAME``): a Bradley–Terry fit (:func:`warpduel.tournament.fit_elo`) of this
evaluation's bouts, learners and anchors jointly, shifted so that the anchors average 1500 — with
the one default anchor, the anchor is 1500 and a learner's rating says how it does against a fixed
opponent, comparable from one evaluation to the next. A bout without a winner counts as a draw.
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from warpduel.errors import WarpduelError
from warpduel.learn.rundir import BEST_PLAYERS

ANCHOR_IMITATION, ANCHOR_RANDOM, ANCHOR_SHIPPED = "imitation", "random", "shipped"
BEST = BEST_PLAYERS  # checkpoints/best/: the players of the best evaluation so far, and best.json
BEST_JSON = "best.json"
# the per-pairing statistics (warpduel.bout_stats.summarize) that go into the metrics row
PAIRING_STATS = ("decisive_share", "red_wins", "blue_wins", "draw_share", "fall_share", "out_share",
                 "damage_share", "touches_per_bout", "mean_closest_m", "met_share")
# what a best score depends on: another setting makes it another number
SCORE_SETTINGS = ("bouts", "duration_s", "seed", "as_shipped", "start_skill", "score")


@dataclass(frozen=True)
class EvalConfig:
    """``[eval]`` of a transfer config; a resumed run may turn it on or change it."""

    every: int = 0  # iterations between evaluations; 0 = off
    bouts: int = 16  # bouts per pairing
    duration_s: float = 0.0  # 0 = the sport's official bout length
    anchors: tuple[str, ...] = (ANCHOR_IMITATION,)
    keep_best: bool = True  # checkpoints/best/player_SEAT.pt: the players of the best eval/score
    seed: int = 12345  # the same bouts at every evaluation, so two evaluations differ by the players only
    as_shipped: bool = True  # the learners play with their weights rounded as a shipped float16 file's

    @property
    def enabled(self) -> bool:
        return self.every > 0

    def length_s(self, sport: str) -> float:
        from warpduel.bout import official_length_s

        return float(self.duration_s) if self.duration_s > 0 else official_length_s(sport)

    def validate(self) -> None:
        from warpduel.bout import MAX_DURATION_S
        from warpduel.config import SEED_MAX

        if self.every < 0:
            raise WarpduelError(f"eval.every must be 0 (off) or a number of iterations, got {self.every}")
        if self.bouts < 1:
            raise WarpduelError(f"eval.bouts must be at least 1, got {self.bouts}")
        if not (math.isfinite(self.duration_s) and 0 <= self.duration_s <= MAX_DURATION_S):
            raise WarpduelError(f"eval.duration_s must be 0 (the official length) or up to {MAX_DURATION_S:.0f} "
                                f"seconds, got {self.duration_s}")
        if not 0 <= self.seed <= SEED_MAX:
            raise WarpduelError(f"eval.seed must be between 0 and {SEED_MAX}, got {self.seed}")
        if any(not isinstance(a, str) or not a.strip() for a in self.anchors):
            raise WarpduelError(f"eval.anchors takes player specs (imitation, random, shipped or a player .pt), "
                                f"got {list(self.anchors)!r}")
        if len(set(self.anchors)) < len(self.anchors):
            raise WarpduelError(f"eval.anchors names a player twice: {list(self.anchors)!r}")


def score(sport: str, stats: dict) -> float:
    """``eval/score``, what a run maximises, from the red-vs-blue statistics
    (docs/training.md#bouts-inside-training-not-in-the-paper). Boxing: the share of bouts in which
    a punch landed, less the share with a fall (the boxers' failure: from the official 2 m they
    rarely land one and fall in 4 bouts of 10; a fall decides a bout too, so the decisive share
    would reward falling). Fencing (and a sport scored by touches): the share decided, less falls
    and exits of the piste, which also decide bouts — what is left is, near enough, the share
    decided by a touch."""
    from warpduel import sports

    if sports.get(sport).scored_by == "damage":
        return float(stats["damage_share"] - stats["fall_share"])
    return float(stats["decisive_share"] - stats["fall_share"] - stats["out_share"])


def net_wins(stats: dict, learner: str) -> float:
    """``eval/score`` of a run whose other seat is frozen (``schedule.frozen_seat``): the learner's
    wins less its losses in the red-vs-blue bouts (draws 0; a fall or an exit of the piste decides a
    bout, so it counts here as a loss or a win). The pair's score would let a best response improve by
    losing: a fencer touched without a counter-touch makes the bout decided (campaign/LOG.md, session 32)."""
    other = "blue" if learner == "red" else "red"
    return float(stats[f"{learner}_wins"] - stats[f"{other}_wins"])


@dataclass
class Anchor:
    spec: str
    players: dict  # seat index (0 red, 1 blue) -> warpduel.bout.Player


def load_anchors(cfg: EvalConfig, sport: str, decoder_path: Path, physics: dict) -> list[Anchor]:
    """Every anchor, read and checked against the learners' ``physics`` before any world is built."""
    from warpduel.bout import SIDES, Player, imitation_player, load_player, shipped_policy
    from warpduel.config import describe_dynamics_difference

    anchors, names = [], set()
    for spec in cfg.anchors:
        if spec == ANCHOR_RANDOM:
            player = Player(ANCHOR_RANDOM)
            seats = {0: player, 1: player}
        elif spec == ANCHOR_IMITATION:
            player = imitation_player(sport, Path(decoder_path))
            seats = {0: player, 1: player}
        elif spec == ANCHOR_SHIPPED:
            seats = {s: load_player(str(shipped_policy(sport, side)), sport, f"{ANCHOR_SHIPPED}_{side}")
                     for s, side in enumerate(SIDES)}
        else:
            player = _renamed(load_player(spec, sport), names)
            seats = {0: player, 1: player}
        for player in seats.values():
            names.add(player.name)
            if player.sim is not None and describe_dynamics_difference(player.sim, physics):
                raise WarpduelError(f"eval.anchors: {spec} learnt under other physics than this run "
                                    f"({describe_dynamics_difference(player.sim, physics)})",
                                    hint="drop it from eval.anchors, or pass a player trained under this run's physics")
        anchors.append(Anchor(spec, seats))
    return anchors


def _renamed(player, taken: set[str]):
    """Metric keys carry the player's name: a second anchor file called player_red.pt gets #2."""
    base, k = player.name.replace("/", "_"), 1
    while player.name in taken or player.name in ("red", "blue", "shared") or player.name in (
            ANCHOR_IMITATION, ANCHOR_RANDOM):
        k += 1
        player.name = f"{base}#{k}"
    return player


@contextlib.contextmanager
def training_untouched(policies: list, device: str):
    """Whatever the evaluation draws from the global generators (bouts seed torch's) is given back,
    and the policies keep their mode: the training run goes on as if nothing had run."""
    dev = torch.device(device)
    modes = [p.training for p in policies]
    np_state, py_state = np.random.get_state(), random.getstate()
    with torch.random.fork_rng(devices=[dev] if dev.type == "cuda" else []):
        try:
            yield
        finally:
            for p, mode in zip(policies, modes):
                p.train(mode)
            np.random.set_state(np_state)
            random.setstate(py_state)


class BoutEvaluator:
    """Plays the evaluation of ``cfg`` for the live ``policies`` (named ``names``, as the trainer
    names its seats) on rank 0, and keeps the best players under ``checkpoints/best/``."""

    def __init__(self, cfg: EvalConfig, sport: str, names: tuple[str, ...], policies: list, anchors: list[Anchor],
                 *, sim, device: str, obs_dim: int, checkpoints: Path, learner: str = ""):
        from warpduel.bout import Player, competition_config
        from warpduel.envs.factory import make_competition_env

        self.cfg, self.sport, self.device, self.obs_dim, self.sim = cfg, sport, device, obs_dim, sim
        self.policies, self.names = policies, names
        self.learner = learner  # the seat that learns against a frozen one ('' = both learn): scored by net_wins
        self.duration = cfg.length_s(sport)
        learners = [Player(name, policy, sim=sim.dynamics()) for name, policy in zip(names, policies)]
        for anchor in anchors:
            for player in anchor.players.values():
                if player.policy is not None:
                    player.policy.to(device)
        # players in run_bouts' list: the learners first, then each anchor player once
        self.players = list(learners)
        index = {id(p): k for k, p in enumerate(self.players)}

        def at(player) -> int:
            if id(player) not in index:
                index[id(player)] = len(self.players)
                self.players.append(player)
            return index[id(player)]

        # (label, red index, blue index): the learners' own bout, then each learner against each anchor
        self.pairings = [(f"{names[0]}_vs_{names[-1]}", 0, len(names) - 1)]
        for anchor in anchors:
            for seat, learner in enumerate(learners if len(learners) == 2 else learners[:1]):
                other = anchor.players[1 - seat]
                red, blue = (learner, other) if seat == 0 else (other, learner)
                self.pairings.append((f"{red.name}_vs_{blue.name}", at(red), at(blue)))
        self.anchor_names = [p.name for p in self.players[len(learners):]]
        self.pairs = [(r, b) for _, r, b in self.pairings for _ in range(cfg.bouts)]
        with training_untouched(policies, device):
            self.env = make_competition_env(sport, len(self.pairs), device=device, seed=cfg.seed, sim=sim,
                                            config=competition_config(sport, self.duration))
            # the env's start draws (jitter, clip frames) advance with every reset: each evaluation
            # starts from this state so that it plays the same bouts as the last
            self._start = self.env.state_dict()
        self.best_dir = Path(checkpoints) / BEST
        self.best = read_best(self.best_dir)
        if self.best is not None and any(self.best.get("settings", {}).get(k) != v
                                         for k, v in self.score_settings().items()):
            self.best = None  # scored under other settings: not comparable, the next evaluation replaces it

    def score_settings(self) -> dict:
        from warpduel import sports
        from warpduel.motion.builtin import MOTIONS

        motion = MOTIONS.get(sports.get(self.sport).clips)  # bouts start in its start skill (docs/rules.md#start)
        settings = {"bouts": self.cfg.bouts, "duration_s": self.duration, "seed": self.cfg.seed,
                    "as_shipped": self.cfg.as_shipped, "start_skill": motion.start_skill if motion else ""}
        if self.learner:  # another number than the pair's score (a best kept before is not comparable)
            settings["score"] = f"{self.learner} net wins"
        return settings

    def __call__(self, iteration: int, metrics: dict) -> None:
        if iteration % self.cfg.every:
            return
        metrics.update(self.evaluate(iteration))

    def play(self):
        from warpduel.bout import run_bouts

        from warpduel.ship import played_as_shipped

        rounded = played_as_shipped(self.policies) if self.cfg.as_shipped else contextlib.nullcontext()
        with training_untouched(self.policies, self.device), rounded:
            self.env.load_state_dict(self._start)
            return run_bouts(self.sport, self.players, self.pairs, duration=self.duration, seed=self.cfg.seed,
                             device=self.device, env=self.env)

    def evaluate(self, iteration: int) -> dict[str, float]:
        """The ``eval/`` metrics of one evaluation (and the best players kept, if better)."""
        from warpduel.bout_stats import summarize

        t0 = time.perf_counter()
        run = self.play()
        out: dict[str, float] = {}
        stats = {}
        n = self.cfg.bouts
        for k, (label, _, _) in enumerate(self.pairings):
            rows = [{"sport": self.sport, **b.as_dict()} for b in run.bouts[k * n:(k + 1) * n]]
            stats[label] = s = summarize(rows)
            out.update({f"eval/{label}/{key}": float(s[key]) for key in PAIRING_STATS if s.get(key) is not None})
        own = stats[self.pairings[0][0]]
        out["eval/score"] = net_wins(own, self.learner) if self.learner else score(self.sport, own)
        out.update({f"eval/elo/{name}": elo for name, elo in self.elo(run).items()})
        if self.cfg.keep_best and (self.best is None or out["eval/score"] > self.best["score"]):
            self.keep_best(iteration, out["eval/score"], out)
        if self.best is not None:
            out["eval/best_score"] = float(self.best["score"])
        out["eval/seconds"] = time.perf_counter() - t0
        return out

    def elo(self, run) -> dict[str, float]:
        from warpduel.tournament import Table, fit_elo

        names = [p.name for p in self.players]
        table = Table.empty(names)
        for bout, (red, blue) in zip(run.bouts, self.pairs):
            if red == blue:  # a shared policy against itself says nothing of its strength
                continue
            won = {"red": red, "blue": blue}.get(bout.winner)
            if won is None:
                table.add(red, blue, 0, 0, 1)
            else:
                table.add(red, blue, int(won == red), int(won == blue), 0)
        elo = fit_elo(table.wins, table.draws)
        anchors = [names.index(n) for n in self.anchor_names]
        if anchors:  # the fixed opponents average 1500: a learner's rating is comparable over the run
            elo = elo - elo[anchors].mean() + 1500.0
        return {name: float(e) for name, e in zip(names, elo)}

    def keep_best(self, iteration: int, value: float, metrics: dict) -> None:
        from warpduel.atomic import atomic_output
        from warpduel.learn.rundir import strict_json
        from warpduel.players import save_player

        self.best_dir.mkdir(parents=True, exist_ok=True)
        for name, policy in zip(self.names, self.policies):
            save_player(self.best_dir / f"player_{name}.pt", self.sport, self.obs_dim, policy, sim=self.sim.dynamics())
        # the players first, best.json last: what best.json says is always on disk
        self.best = {"iteration": int(iteration), "score": float(value), "settings": self.score_settings(),
                     "anchors": list(self.cfg.anchors), "stats": {k: v for k, v in metrics.items()}}
        with atomic_output(self.best_dir / BEST_JSON) as tmp:
            Path(tmp).write_text(json.dumps(strict_json(self.best), indent=1, allow_nan=False) + "\n")


def read_best(best_dir: Path) -> dict | None:
    """best.json of a run (None: no evaluation kept yet, or a file this code cannot read)."""
    path = Path(best_dir) / BEST_JSON
    try:
        best = json.loads(path.read_text())
        float(best["score"])
        return best
    except (OSError, ValueError, KeyError, TypeError):
        return None

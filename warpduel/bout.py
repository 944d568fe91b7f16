"""Running bouts between two players (checkpoints or the ``random`` baseline) and scoring them.

``run_bouts`` simulates one world per bout, every world in one env: world w is bout w, played by
``pairs[w] = (red player index, blue player index)`` into ``players``. Only each world's first
episode counts (later auto-reset episodes are ignored); the bout's length is the sport's official
match time unless ``duration`` shortens it (the env's time limit is set to it, so a bout that runs
out of time ends with reason "time" exactly as a full-length one). World 0 can be recorded
(link poses every control step, strike forces, touch events) for the USD exporter and previews.

Everything that can be checked without simulating (player files, sport, duration) is checked by
``load_player`` / ``check_duration`` so the CLI fails before building any world.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from warpduel import sports as registry
from warpduel.errors import WarpduelError
from warpduel.kernels import competition as K
from warpduel.config import SimConfig, describe_dynamics_difference, dynamics_of, with_dynamics

RANDOM = "random"
IMITATION = "imitation"  # the shipped imitation decoder under an untrained task encoder (ω ≈ uniform)
SIDES = ("red", "blue")
RANDOM_ACTION_STD = 0.5  # the random baseline: clipped Gaussian actions, N(0, 0.5²) clipped to ±1
WINNERS = {int(K.WINNER_P0): "red", int(K.WINNER_P1): "blue", int(K.WINNER_DRAW): "draw"}  # else "none"


def check_sport(sport: str) -> str:
    registry.get(sport)  # one-line error for an unknown sport
    return sport


def official_length_s(sport: str) -> float:
    return registry.get(sport).official_length_s()


MAX_DURATION_S = 3600.0  # control steps are counted in 32-bit kernel arguments; an hour is plenty


def check_duration(duration: float | None, sport: str) -> float:
    if duration is None:
        return official_length_s(sport)
    if not math.isfinite(duration) or not 0 < duration <= MAX_DURATION_S:
        raise WarpduelError(f"--duration must be more than 0 and at most {MAX_DURATION_S:.0f} seconds, got {duration}")
    return float(duration)


def reason_names(mask: int) -> list[str]:
    return [name for bit, name in K.REASON_NAMES.items() if int(mask) & bit]


@dataclass
class Player:
    """A policy from a transfer checkpoint, or the random baseline (``policy is None``)."""

    name: str
    policy: torch.nn.Module | None = None
    path: str | None = None
    note: str | None = None  # provenance written by ``warpduel.ship --note`` (how it was trained)
    sim: dict | None = None  # the physics settings its skills were learnt under (None: random)

    @property
    def is_random(self) -> bool:
        return self.policy is None


def policy_dir() -> Path:
    """Where the shipped policies live; ``WARPDUEL_POLICY_DIR`` points elsewhere (your own set)."""
    import os

    from warpduel.config import asset_path

    env = os.environ.get("WARPDUEL_POLICY_DIR")
    return Path(env) if env else Path(asset_path("boxer.usda")).parent.parent / "policies"


def shipped_policy(sport: str, side: str, root: Path | None = None) -> Path:
    """``side`` red / blue (competitive players) or imitation (the pretrained motor decoder)."""
    return (root if root is not None else policy_dir()) / f"{sport}_{side}.pt"


def imitation_player(sport: str, path: Path | None = None, seed: int = 0) -> Player:
    """The motor skills without tactics: the imitation decoder under a fresh task encoder, which
    starts close to uniform expert weights — where transfer begins (an eval baseline)."""
    from warpduel.players import build_player_policy, read_decoder

    path = path or shipped_policy(sport, IMITATION)
    if not path.is_file():
        raise WarpduelError(f"no imitation decoder for {sport} ({path} is missing)",
                            hint=f"pretrain one, then: python3 -m warpduel.ship RUN/checkpoints/decoder.pt {path}")
    decoder = read_decoder(path)
    body_dim = decoder["decoder"]["body_dim"]  # checked against the character by build_player_policy
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        entry = registry.get(sport)
        policy = build_player_policy(sport, entry.obs_dim, body_dim, entry.action_dim, path, decoder, "cpu")
    policy.eval()
    return Player(IMITATION, policy, str(path), sim=dynamics_of(decoder["meta"]))


def load_player(spec: str, sport: str, name: str | None = None) -> Player:
    """``random`` or a ``player_*.pt`` checkpoint written by ``warpduel transfer`` for ``sport``."""
    check_sport(sport)
    if spec == RANDOM:
        return Player(name or RANDOM)
    if spec == IMITATION:
        return imitation_player(sport)
    if spec.startswith(IMITATION + ":"):  # another decoder: a pretrain run, campaign store, checkpoint or decoder.pt
        from warpduel.players import resolve_decoder

        where = spec.split(":", 1)[1]
        player = imitation_player(sport, resolve_decoder(where))
        return dataclasses.replace(player, name=name or f"{IMITATION}:{Path(where).name}")
    from warpduel.players import read_player

    path = Path(spec)
    entry = registry.get(sport)
    policy, meta = read_player(path, sport, entry.obs_dim, entry.action_dim)
    note = meta.get("note")
    return Player(name or path.stem, policy, str(path), str(note) if note else None, sim=dynamics_of(meta))


def players_physics(players: list[Player], mixed: bool = False) -> dict | None:
    """The physics settings the players learnt under (None: all random). Players that learnt
    under different settings are refused unless ``mixed``: then the first one's settings hold."""
    learnt = [p for p in players if p.sim is not None]
    if not learnt:
        return None
    first = learnt[0]
    for p in learnt[1:]:
        if p.sim != first.sim and not mixed:
            raise WarpduelError(f"{first.name} and {p.name} learnt under different physics "
                                f"({describe_dynamics_difference(first.sim, p.sim)})",
                                hint=f"pass --mixed-physics to play every bout under {first.name}'s")
    return first.sim


@dataclass
class BoutResult:
    """One world's first episode."""

    world: int
    red: str
    blue: str
    winner: str  # "red", "blue", "draw" or "none" (ended without a result, e.g. a fencing penalty)
    reasons: list[str]
    end_s: float
    steps: int
    damage: list[float]  # dealt by red, blue
    touches: list[list[float]]  # times (s) of each player's touches
    fell: list[bool]
    closest_m: float  # smallest horizontal distance between the two roots during the bout

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def summary(self) -> str:
        why = ", ".join(self.reasons) or "unfinished"
        return f"{self.winner} ({why})"


@dataclass
class Recording:
    """World 0 of a run: what the USD exporter and the previews need."""

    body_q: np.ndarray  # (frames, 2, links, 7)
    strike_force: np.ndarray  # (frames, 2)
    events: list[dict] = field(default_factory=list)
    fps: float = 30.0


@dataclass
class RunResult:
    sport: str
    duration_s: float
    seed: int
    bouts: list[BoutResult]
    recording: Recording | None
    link_names: tuple[str, ...]
    character: Path
    arena: Path

    def rates(self) -> dict:
        n = max(len(self.bouts), 1)
        count = {k: sum(b.winner == k for b in self.bouts) for k in ("red", "blue", "draw", "none")}
        return {"bouts": len(self.bouts), **{f"{k}_wins" if k in SIDES else k: v for k, v in count.items()},
                **{f"{k}_rate": v / n for k, v in count.items()}}


MIN_START_DISTANCE = 0.5  # m between the roots: closer, the two bodies would start inside each other


def competition_config(sport: str, duration: float, start_distance: float | None = None):
    """The sport's official rules with the bout length ``duration`` (and, for drills, another
    start distance between the roots; None keeps the official one)."""
    entry = registry.get(sport)
    cfg = entry.rules_with_length(entry.official_rules(), duration)
    if start_distance is not None:
        from warpduel.envs.competition import arena_size

        size = arena_size(entry.world.arena_path())
        # the pair lies along the arena's x axis, or at any yaw (then the narrower side bounds it);
        # half a metre to each edge
        room = (size[0] if cfg.start_pair_yaw == 0 else min(size)) - 1.0
        if not MIN_START_DISTANCE <= start_distance <= room:
            raise WarpduelError(f"--start-distance {start_distance:g} m: a {sport} start needs "
                                f"{MIN_START_DISTANCE:g} to {room:g} m", hint=f"the official one is {cfg.start_distance:g} m")
        cfg = dataclasses.replace(cfg, start_distance=float(start_distance))
    return cfg


def run_bouts(sport: str, players: list[Player], pairs: list[tuple[int, int]], *, duration: float | None = None,
              seed: int = 0, device: str = "cpu", record: bool = False, env=None,
              on_step: Callable[[float], None] | None = None, start_distance: float | None = None,
              mixed_physics: bool = False, explore: bool = False) -> RunResult:
    """Play ``len(pairs)`` bouts in parallel worlds; see the module docstring. ``on_step(seconds)``
    is called after every control step with the simulated time (progress bars);
    ``start_distance`` (m) replaces the official one (drills). The worlds simulate the physics the
    players learnt under (see :func:`players_physics`). ``explore``: players sample their actions
    with the exploration noise they trained with (seeded), instead of playing their mean action."""
    from warpduel.envs.factory import make_competition_env

    check_sport(sport)
    duration = check_duration(duration, sport)
    rules = competition_config(sport, duration, start_distance)
    if not pairs:
        raise WarpduelError("no bouts to run")
    E = len(pairs)
    torch.manual_seed(seed)
    dev = torch.device(device)
    physics = players_physics(players, mixed_physics)
    if env is None:
        sim = with_dynamics(SimConfig(), physics) if physics else None
        env = make_competition_env(sport, E, device=device, seed=seed, config=rules, sim=sim)
    max_steps = env.steps_of(duration) + 2  # the env truncates at duration; a margin for safety
    gen = torch.Generator(device=dev)
    gen.manual_seed(int(seed) * 7919 + 17)
    pair_t = torch.tensor(pairs, dtype=torch.long, device=dev)  # (E, 2)
    # (player, side) -> world indices and the recurrent state ω̂ of those rows
    groups = []
    for k, pl in enumerate(players):
        for side in (0, 1):
            idx = torch.nonzero(pair_t[:, side] == k).flatten()
            if len(idx):
                pl_policy = pl.policy.to(dev) if pl.policy is not None else None
                state = pl_policy.initial_state(len(idx), dev) if pl_policy is not None else None
                groups.append([pl_policy, side, idx, state])

    env.auto_reset = False  # keep each finished bout's last state (see the frame recording below)
    try:
        return _play(env, sport, players, pairs, groups, duration, seed, record, dev, gen, max_steps, on_step, explore)
    finally:
        env.auto_reset = True


def _play(env, sport, players, pairs, groups, duration, seed, record, dev, gen, max_steps, on_step,
          explore: bool = False) -> RunResult:
    E = len(pairs)
    world = env.world
    obs = env.reset()
    done = np.zeros(E, bool)
    winner = np.full(E, -1, np.int64)
    reason = np.zeros(E, np.int64)
    end_step = np.zeros(E, np.int64)
    damage = np.zeros((E, 2))
    touches = [[[], []] for _ in range(E)]
    fell = np.zeros((E, 2), bool)
    poses = world.link_poses()
    closest = _root_distance(poses)
    views = world.torch_views()
    frames, forces, events = [], [], []
    if record:
        frames.append(poses[0].copy())
        forces.append(np.zeros(2, np.float32))
    dt = float(env.dt)
    action_dim = env.action_dim
    for t in range(1, max_steps + 1):
        actions = torch.zeros((E, 2, action_dim), device=dev)
        for g in groups:
            policy, side, idx, state = g
            o = obs[idx, side]
            if policy is None:
                a = torch.randn((len(idx), action_dim), generator=gen, device=dev) * RANDOM_ACTION_STD
                a = a.clamp(-1.0, 1.0)
            else:
                out = policy.act(o, state, generator=gen) if explore else policy.act(o, state, deterministic=True)
                a, g[3] = out.actions, out.omega_hat
            actions[idx, side] = a
        obs, _, term, trunc, info = env.step(actions)
        # the judge's scoreboard: a fencer's blade resting on (or bouncing on) the target through the
        # 0.3 s counter-touch window is its one touch; boxing's cool-down spaces its touches
        touch = info["scored"].cpu().numpy() > 0
        dmg = info["damage"].cpu().numpy().astype(np.float64)
        force = views["strike_force"].cpu().numpy().reshape(E, 2).astype(np.float64)
        fin = (term | trunc).cpu().numpy().astype(bool)
        win = info["winner"].cpu().numpy()
        rea = info["reason"].cpu().numpy()
        live = ~done
        damage[live] += dmg[live]
        poses = world.link_poses()  # one host copy per step: closest approach and the recording
        closest[live] = np.minimum(closest[live], _root_distance(poses)[live])
        for e, p in zip(*np.nonzero(touch & live[:, None])):  # touches are rare: a short list
            touches[e][p].append(round(t * dt, 6))
            if record and e == 0:
                f = force[e, p] if force[e, p] > 0 else dmg[e, p]
                events.append({"kind": "touch", "time": round(t * dt, 6), "frame": t, "player": SIDES[p],
                               "force": float(f)})
        ended = live & fin
        done |= ended
        winner[ended], reason[ended], end_step[ended] = win[ended], rea[ended], t
        # the judge's own fall flags: the penalty term also carries out / too-close / stuck penalties
        fell[ended] = info["fell"].cpu().numpy()[ended] > 0
        if record and live[0]:  # the finishing step too: no auto-reset has moved world 0 away
            frames.append(poses[0].copy())
            forces.append(force[0].astype(np.float32))
        # ω̂ back to uniform where an episode ended (later episodes are ignored, but keep it sane)
        fin_t = torch.as_tensor(fin, device=dev)
        for g in groups:
            if g[0] is not None:
                g[3] = g[0].reset_state(g[3], fin_t[g[2]])
        if on_step is not None:
            on_step(t * dt)
        if done.all():
            break
    end_step[~done] = max_steps
    names = [p.name for p in players]
    bouts = []
    for e in range(E):
        w = int(winner[e])
        wname = WINNERS.get(w, "none")
        bouts.append(BoutResult(world=e, red=names[pairs[e][0]], blue=names[pairs[e][1]], winner=wname,
                                reasons=reason_names(reason[e]), end_s=round(float(end_step[e]) * dt, 6),
                                steps=int(end_step[e]), damage=[round(float(x), 6) for x in damage[e]],
                                touches=touches[e], fell=[bool(x) for x in fell[e]],
                                closest_m=round(float(closest[e]), 4)))
    rec = None
    if record:
        rec = Recording(np.stack(frames).astype(np.float32), np.stack(forces).astype(np.float32), events,
                        fps=round(1.0 / dt, 6))
    return RunResult(sport, duration, seed, bouts, rec, tuple(world.layout.link_names),
                     Path(world.sport.character_path()), Path(world.sport.arena_path()))


def _root_distance(poses: np.ndarray) -> np.ndarray:
    """(E,) horizontal distance between the two players' root links of ``world.link_poses()``."""
    root = poses[:, :, 0, :2].astype(np.float64)  # (E, 2, xy)
    return np.hypot(*(root[:, 1] - root[:, 0]).T)


def bout_recording(run: RunResult):
    """World 0 of ``run`` as the USD exporter's BoutRecording."""
    from warpduel.export.usd_bout import BoutRecording

    if run.recording is None:
        raise ValueError("run_bouts(..., record=True) records world 0")
    b = run.bouts[0]
    result = {"winner": b.winner, "reason": ",".join(b.reasons), "end_s": b.end_s, "red": b.red, "blue": b.blue,
              "damage_red": b.damage[0], "damage_blue": b.damage[1], "seed": int(run.seed),
              "duration_s": float(run.duration_s)}
    return BoutRecording(sport=run.sport, character=run.character, arena=run.arena, link_names=run.link_names,
                         body_q=run.recording.body_q, strike_force=run.recording.strike_force,
                         fps=run.recording.fps, result=result, events=list(run.recording.events))

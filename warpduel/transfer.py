"""Stage 2: transfer. Keep the imitation policy's motor decoder, give each player a new task
encoder sized for the sport's observation, and train both by two-player self-play PPO under
the Enc-only / e2e / alternating schedule. Run directories and checkpoints as in pretraining.
"""

from __future__ import annotations

import dataclasses
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from warpduel.atomic import atomic_output
from warpduel.config import SimConfig, check_seed, check_worlds, read_toml, replace_from_mapping, sport_config
from warpduel.envs.competition_config import CompetitionConfig
from warpduel.errors import WarpduelError
from warpduel.learn.bout_eval import EvalConfig, load_anchors
from warpduel.learn.checkpoint import is_compact, read_checkpoint
from warpduel.learn.config import PPOConfig
from warpduel.learn.pool import PoolConfig
from warpduel.learn.rundir import KEPT_PLAYERS
from warpduel.learn.schedule import TransferSchedule, learning_seat
from warpduel.players import build_player_policy, check_decoder, decoder_origin, read_decoder, resolve_decoder, save_player


def _official_rules() -> dict[str, CompetitionConfig]:
    from warpduel import sports

    return {name: sports.get(name).official_rules() for name in sports.names()}


def _official_rules_of(sport: str) -> CompetitionConfig:
    """A section's default (a registered sport's official rules); an unknown name is refused."""
    from warpduel.sports import get

    return get(sport).official_rules()


@dataclass(frozen=True)
class TransferConfig:
    sport: str = "boxing"
    source: str = ""  # imitation run dir, checkpoint or decoder.pt (--from)
    worlds: int = 4096
    iterations: int = 2000
    seed: int = 0
    shared_policy: bool = False
    # a new run's players start from these player files instead of a fresh encoder over --from's decoder:
    # one file for every seat (or the shared policy), or red's then blue's (--init-players; ignored on resume,
    # whose checkpoint holds the players). Optimiser, schedule and pool start afresh (docs/training.md#
    # starting-from-players).
    init_players: tuple[str, ...] = ()
    checkpoint_every: int = 50
    # every this many iterations (a multiple of checkpoint_every) also keep the players as
    # checkpoints/players/ITERATION/player_SEAT.pt, to bout past iterations: self-play's training
    # metrics can stay flat while what the players do in a bout changes (docs/training.md#keeping-past-players)
    keep_players_every: int = 0  # 0 = off
    schedule: TransferSchedule = field(default_factory=TransferSchedule)
    sim: SimConfig = field(default_factory=SimConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    pool: PoolConfig = field(default_factory=PoolConfig)  # past opponents (off by default)
    # bouts every eval.every iterations into the metrics, the best players kept (off by default,
    # docs/training.md#bouts-inside-training-not-in-the-paper); a config without [eval] reads as off
    eval: EvalConfig = field(default_factory=EvalConfig)
    # the training env's rules and shaping of every registered sport, each its own section in TOML
    # ([boxing], [fencing], a plugin's [SPORT]; --set fencing.start_distance_range=2.5): only the
    # section of --sport is used. Defaults: each sport's official rules (warpduel.sports).
    sport_rules: dict[str, CompetitionConfig] = field(default_factory=_official_rules,
                                                      metadata={"sections": _official_rules_of})

    def __getattr__(self, name: str):
        """``cfg.boxing``: a sport's rules, as the TOML section and ``--set boxing.x=…`` name them."""
        rules = self.__dict__.get("sport_rules")
        if rules is not None and name in rules:
            return rules[name]
        raise AttributeError(name)

    def rules(self) -> CompetitionConfig:
        """The [SPORT] section of --sport; a sport registered after this config was made plays its
        official rules."""
        return self.sport_rules.get(self.sport) or _official_rules_of(self.sport)

    def validate(self) -> None:
        sport_config(self.sport)
        check_seed(self.seed)
        check_worlds(self.worlds)
        if not self.source:
            raise WarpduelError("transfer needs the imitation policy to start from",
                                hint="pass --from RUN_DIR (or its checkpoints/decoder.pt)")
        if self.worlds < 1 or self.iterations < 0 or self.checkpoint_every < 1:
            raise WarpduelError("worlds and checkpoint_every must be positive, iterations non-negative")
        if self.keep_players_every < 0 or (self.keep_players_every and self.keep_players_every % self.checkpoint_every):
            raise WarpduelError(f"keep_players_every must be 0 (off) or a multiple of checkpoint_every "
                                f"({self.checkpoint_every}), got {self.keep_players_every}",
                                hint="players are saved at checkpoints, e.g. --set keep_players_every="
                                     f"{self.checkpoint_every * 2}")
        self.schedule.validate()
        self.pool.validate()
        self.eval.validate()
        if len(self.init_players) > (1 if self.shared_policy else 2):
            raise WarpduelError(f"init_players: {len(self.init_players)} player files for "
                                f"{'the shared policy' if self.shared_policy else 'two seats'}",
                                hint="pass one file (every seat starts from it) or, without --shared-policy, red's and blue's")
        if self.pool.enabled:
            if self.shared_policy:
                raise WarpduelError("the opponent pool needs one policy per player",
                                    hint="drop --shared-policy or set pool.size = 0")
            self.pool.worlds_per_side(self.worlds)
        self.rules().validate()
        self.sim.validate()
        self.ppo.validate()


def physics_of_decoder(cfg: TransferConfig, decoder_path: Path, decoder: dict, resume: bool) -> TransferConfig:
    """Self-play simulates what the motor skills were learnt under: a run left at the default
    physics takes the decoder's; one set to other physics (or resumed with them) is refused."""
    from warpduel.config import describe_dynamics_difference, dynamics_of, with_dynamics

    learnt = dynamics_of(decoder["meta"])
    wanted = cfg.sim.dynamics()
    if learnt == wanted:
        return cfg
    if not resume and wanted == SimConfig().dynamics():
        return dataclasses.replace(cfg, sim=with_dynamics(cfg.sim, learnt))
    difference = describe_dynamics_difference(learnt, wanted)
    raise WarpduelError(f"{decoder_origin(decoder_path, decoder)}: learnt under other physics than this run ({difference})",
                        hint="leave sim.* at the defaults to take the decoder's, or pretrain under these settings")


def config_from_toml(path: Path, base: TransferConfig = TransferConfig()) -> TransferConfig:
    return apply_overrides(base, read_toml(path), str(path))


def apply_overrides(cfg: TransferConfig, data: dict, where: str) -> TransferConfig:
    return replace_from_mapping(cfg, data, where)


@dataclass
class TransferResult:
    run_dir: Path
    iterations: int
    last_metrics: dict


STARTING_DECODER = "decoder_source.pt"


def starting_decoder(cfg: TransferConfig, run_dir: Path, resume: bool) -> Path:
    """The decoder a run starts from: ``--from``'s; a resumed run's own copy (``STARTING_DECODER``,
    kept at its start), so that a run or a campaign store resumes after its pretrain run is gone."""
    if not resume:
        return resolve_decoder(cfg.source)
    kept = run_dir / STARTING_DECODER
    if not kept.is_file():
        from warpduel.formats import CONVERTER

        raise WarpduelError(f"{run_dir}: written by an older warpduel (no {STARTING_DECODER}, the decoder the run "
                            "started from)", hint=f"convert it: {CONVERTER} {run_dir} --decoder PRETRAIN_RUN (the "
                                                  "pretrain run, store or decoder.pt it started from)")
    return kept


def keep_starting_decoder(decoder_path: Path, run_dir: Path, resume: bool) -> None:
    """A copy of the decoder in the run directory at its start (its provenance, and what
    ``--resume`` reads)."""
    if not resume:
        shutil.copyfile(decoder_path, run_dir / STARTING_DECODER)


def transfer(cfg: TransferConfig, run_dir: str | Path, *, device: str = "cpu", resume: bool = False,
             on_iteration: Callable[[int, dict], None] | None = None,
             time_limit_s: float | None = None, resume_changes: dict | None = None) -> TransferResult:
    """``resume_changes``: settings a resumed run changes (see warpduel.learn.runner.resumed_config)."""
    from warpduel.envs.factory import make_competition_env
    from warpduel.learn.runner import Runner, resumed_config
    from warpduel.learn.selfplay import SelfPlayTrainer

    # a compact store keeps no opponent snapshots (its pool starts afresh) and no env state, so it may
    # change the pool's settings and its number of worlds (a GPU store continued on a CPU)
    also = ("pool", "worlds") if resume and is_compact(Path(run_dir) / "checkpoints" / "latest.pt") else ()
    cfg = resumed_config(cfg, run_dir, resume, config_from_toml, resume_changes, apply_overrides, also=also)
    cfg.validate()
    decoder_path = starting_decoder(cfg, Path(run_dir), resume)
    decoder = read_decoder(decoder_path)
    check_decoder(cfg.sport, decoder_path, decoder)  # before anything is written or simulated
    cfg = physics_of_decoder(cfg, decoder_path, decoder, resume)
    # read and checked before any world is built: a bad anchor fails now, not at the first evaluation
    anchors = load_anchors(cfg.eval, cfg.sport, decoder_path, cfg.sim.dynamics()) if cfg.eval.enabled else None
    starting_players = read_starting_players(cfg, decoder_path, decoder) if cfg.init_players and not resume else []
    with Runner(cfg, run_dir, device=device, resume=resume, resume_changes=resume_changes) as runner:
        env = make_competition_env(cfg.sport, num_envs=cfg.worlds, device=runner.device, seed=runner.seed,
                                   sim=cfg.sim, config=cfg.rules())
        runner.open_run_dir(lambda path: keep_starting_decoder(decoder_path, path, resume))
        n_policies = 1 if cfg.shared_policy else 2
        policies = [build_player_policy(cfg.sport, env.obs_dim, env.body_dim, env.action_dim, decoder_path,
                                        decoder, env.device) for _ in range(n_policies)]
        for policy, state in zip(policies, starting_players):
            policy.load_state_dict(state)  # (a float16 player widens to float32 here)
        trainer = SelfPlayTrainer(env, policies, cfg.ppo, cfg.schedule, seed=cfg.seed, comm=runner.comm,
                                  pool=cfg.pool)
        evaluate = None
        if anchors is not None and runner.is_main:  # DD-PPO: every rank trains the same players
            from warpduel.learn.bout_eval import BoutEvaluator

            evaluate = BoutEvaluator(cfg.eval, cfg.sport, trainer.names(), policies, anchors, sim=cfg.sim,
                                     device=runner.device, obs_dim=env.obs_dim, checkpoints=runner.checkpoints,
                                     learner=learning_seat(cfg.schedule.frozen_seat))

        def save_players() -> None:
            keep = cfg.keep_players_every and trainer.iteration % cfg.keep_players_every == 0
            for name, policy in zip(trainer.names(), policies):
                path = runner.checkpoints / f"player_{name}.pt"
                save_player(path, cfg.sport, env.obs_dim, policy, sim=cfg.sim.dynamics())
                if keep:
                    kept = runner.checkpoints / KEPT_PLAYERS / str(trainer.iteration) / path.name
                    kept.parent.mkdir(parents=True, exist_ok=True)
                    with atomic_output(kept) as tmp:  # a kill mid-copy leaves no truncated player
                        shutil.copyfile(path, tmp)

        metrics = runner.train(trainer, save_extra=save_players, extra_metrics=lambda m: m.update(env.consume_stats()),
                               on_iteration=on_iteration, time_limit_s=time_limit_s, evaluate=evaluate)
    return TransferResult(runner.run_path, trainer.iteration, metrics)


def read_starting_players(cfg: TransferConfig, decoder_path: Path, decoder: dict) -> list[dict]:
    """The weights ``cfg.init_players`` give each policy (one per seat, or the shared one), read and
    checked before any world is built: each file must be a player of this sport and architecture
    that learnt under this run's physics."""
    from warpduel.config import describe_dynamics_difference, dynamics_of
    from warpduel.players import read_player
    from warpduel.sports import get

    sport = get(cfg.sport)  # the sizes as the worlds will have them (no world needed)
    expected = build_player_policy(cfg.sport, sport.obs_dim, decoder["decoder"]["body_dim"], sport.action_dim,
                                   decoder_path, decoder, "cpu").cfg
    paths = [Path(p) for p in cfg.init_players]
    states = []
    for path in paths * (1 if cfg.shared_policy else 3 - len(paths)):
        player, meta = read_player(path, cfg.sport, sport.obs_dim, sport.action_dim)
        learnt, wanted = dynamics_of(meta), cfg.sim.dynamics()
        if learnt != wanted:
            raise WarpduelError(f"{path}: learnt under other physics than this run "
                                f"({describe_dynamics_difference(learnt, wanted)})",
                                hint="pass the --from decoder the players were trained on")
        if player.cfg != expected:
            mine, theirs = player.cfg.to_dict(), expected.to_dict()
            differ = ", ".join(f"{k} {mine[k]} vs {theirs[k]}" for k in mine if mine[k] != theirs.get(k))
            raise WarpduelError(f"{path}: another policy than --from's decoder gives ({differ})",
                                hint="pass the --from decoder the players were trained on")
        states.append(player.state_dict())
    return states


def export_players(run_dir: str | Path, dest: str | Path | None = None) -> list[Path]:
    """Write the player files (``player_SEAT.pt``, as a live run saves them) of a transfer run's
    or campaign store's latest checkpoint into ``dest`` (default: the run's checkpoints/), so that
    `fight` and `eval` can play a store, whose compact checkpoint keeps only the learners."""
    from warpduel.learn.runner import resumed_config
    from warpduel.sports import get

    run = Path(run_dir)
    ckpts = run / "checkpoints"
    out = Path(dest) if dest is not None else ckpts
    # as every other output: the folder may be new, the folder it goes in must exist (a typo in
    # the path would otherwise create a tree of folders)
    if dest is not None and not out.is_dir() and not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise WarpduelError(f"{out}: the output folder {out.parent} does not exist")
    # a DD-PPO run saves one latest per rank; every rank holds the same policies
    latest = next((p for p in (ckpts / "latest.pt", ckpts / "latest.rank0.pt") if p.is_file()), None)
    if not (run / "config.toml").is_file() or latest is None:
        raise WarpduelError(f"{run}: not a transfer run or store (config.toml, checkpoints/latest.pt)")
    state = read_checkpoint(latest)["state"]
    seats = [k.removeprefix("policy_") for k in state if k.startswith("policy_")]
    if not seats:  # before the config: a pretrain run's config.toml is not a transfer's
        raise WarpduelError(f"{latest}: holds no player policy (a pretrain run's?)",
                            hint="pass a `warpduel transfer` run directory or its campaign store")
    cfg = resumed_config(TransferConfig(), run, True, config_from_toml)
    decoder_path = starting_decoder(cfg, run, True)
    decoder = read_decoder(decoder_path)
    check_decoder(cfg.sport, decoder_path, decoder)
    cfg = physics_of_decoder(cfg, decoder_path, decoder, True)
    if out.exists() and not out.is_dir():
        raise WarpduelError(f"{out}: a file, not a folder for the player files")
    # the sizes as `fight` builds its imitation baseline: no world needed (build_player_policy checks them)
    sport, body_dim = get(cfg.sport), decoder["decoder"]["body_dim"]
    out.mkdir(exist_ok=True)  # RUN_DIR/checkpoints exists (latest.pt is in it); DEST's parent was checked
    written = []
    for seat in seats:
        policy = build_player_policy(cfg.sport, sport.obs_dim, body_dim, sport.action_dim, decoder_path, decoder, "cpu")
        try:  # (a store's float16 weights widen to the policy's float32 as they load)
            policy.load_state_dict(state[f"policy_{seat}"])
        except RuntimeError as e:
            raise WarpduelError(f"{latest}: the {seat} policy does not fit {decoder_path.name} "
                                f"({str(e).splitlines()[0]})") from None
        written.append(save_player(out / f"player_{seat}.pt", cfg.sport, sport.obs_dim, policy, sim=cfg.sim.dynamics()))
    return written

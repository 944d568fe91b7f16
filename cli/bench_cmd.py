"""`warpduel bench`: the raw Newton control step against the env step, or (--train) training samples/s."""

from __future__ import annotations

import json
from contextlib import nullcontext
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from warpduel.cli.options import Sport, Device
from warpduel.errors import WarpduelError
from warpduel.stages import STAGES, parse_stages

console = Console()


def _parse_worlds(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise WarpduelError(f"--worlds must be a comma-separated list of integers, got {text!r}") from None
    if not values or any(v < 1 for v in values):
        raise WarpduelError(f"--worlds needs positive world counts, got {text!r}")
    return values


def bench_command(
    sport: Sport = "boxing",
    worlds: Optional[str] = typer.Option(None, help="Comma-separated world counts "
                                         "(default: 1024,4096,8192 on a GPU, 2,8 on the CPU)."),
    players: int = typer.Option(2, help="Characters per world: 2 for bouts, 1 as in imitation pretraining."),
    device: Device = None,
    steps: int = typer.Option(0, help="Timed control steps per measurement (default: 200 on GPU, 5 on CPU).",
                               show_default=False),
    character: Optional[Path] = typer.Option(
        None, help="A character USD of your own (same conventions as assets/usd/boxer.usda)."),
    config: Optional[Path] = typer.Option(None, help="TOML file with [sim] / [sport] overrides."),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE",
                                   help="Override one setting, e.g. --set sim.use_mujoco_contacts=false "
                                   "(with --train also ppo.KEY=VALUE, e.g. --set ppo.cuda_graph=false)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per row instead of a table."),
    train: bool = typer.Option(False, "--train", help="Instead: a short pretraining and transfer on this device "
                               "(default 4096 worlds on a GPU, 64 on the CPU); samples/s, the raw step rate "
                               "measured in the same process, and their ratio."),
    iterations: int = typer.Option(3, help="--train: timed PPO iterations per stage (one more warms up)."),
    profile: Optional[Path] = typer.Option(None, help="--train: write torch.profiler's table of each stage's "
                                           "second iteration to this text file (CUDA kernels on a GPU)."),
    stages: str = typer.Option(",".join(STAGES), help="--train: which short trainings to time, comma-separated "
                               "(a transfer simulates its decoder's physics: time other --set sim.KEY=VALUE on pretrain alone)."),
) -> None:
    """Time the raw Newton control step and the full world step in one run; print both and their ratio.

    raw = the physics substeps of a 30 Hz control step (8 at the default 240 Hz) (MuJoCo-Warp on a GPU, MuJoCo's C library
    on the CPU); env = the whole world step (actions -> PD targets -> substeps with contact sensing
    -> body state). ratio = env / raw. With --train: pretrain and transfer samples/s instead, with
    ratio = world control steps/s while training / raw control steps/s.
    """
    import dataclasses

    from warpduel.bench import bench_one
    from warpduel.cli.main import _check_device, _default_device
    from warpduel.character import inspect_character
    from warpduel.config import SimConfig, WorldConfig, load_toml, parse_overrides, replace_from_mapping, sport_config

    cfg = WorldConfig(sport=sport_config(sport), sim=SimConfig())
    if config is not None:
        cfg = load_toml(cfg, config)
    overrides = parse_overrides(set_)
    ppo_changes = overrides.pop("ppo", None)  # --train only: how the short trainings learn
    if ppo_changes is not None and not train:
        raise WarpduelError("--set ppo.… changes the PPO update of --train", hint="add --train")
    if ppo_changes is not None and not isinstance(ppo_changes, dict):
        raise WarpduelError("--set ppo must name a field, e.g. --set ppo.cuda_graph=false")
    cfg = replace_from_mapping(cfg, overrides, "--set")
    cfg.sim.validate()
    sport_cfg = cfg.sport
    if character is not None:
        inspect_character(character)  # fail fast, before any compile
        sport_cfg = dataclasses.replace(sport_cfg, character=str(character))
    device = _check_device(device or _default_device())
    counts = _parse_worlds(worlds or ("1024,4096,8192" if device.startswith("cuda") else "2,8"))
    steps_given = steps != 0
    steps = steps or (200 if device.startswith("cuda") else 5)
    if steps < 1:
        raise WarpduelError("--steps must be positive")
    if players not in (1, 2):
        raise WarpduelError(f"--players must be 1 or 2, got {players}")
    if profile is not None and not train:
        raise WarpduelError("--profile profiles a training iteration", hint="add --train")
    ignored = [flag for flag, given in (("--character", character is not None), ("--steps", steps_given),
                                        ("--players", players != 2), ("sport.… settings", "sport" in overrides
                                                                        or cfg.sport != sport_config(sport)))
               if given]
    chosen = parse_stages(stages)
    if chosen != tuple(STAGES) and not train:
        raise WarpduelError("--stages chooses the trainings of --train", hint="add --train")
    if train and ignored:
        raise WarpduelError(f"--train trains the shipped {sport} character with its own rollouts; "
                            f"{', '.join(ignored)} would be ignored", hint="drop them, or drop --train")
    if train:
        if profile is not None:
            from warpduel.atomic import check_output_path

            check_output_path(profile, (".txt",))
            profile.write_text("")
        _bench_train(cfg.sport.name, worlds, device, iterations, cfg.sim, as_json, profile, ppo_changes, tuple(chosen))
        return
    rows = []
    with console.status("benchmarking…", spinner="dots") if not as_json else nullcontext():
        for n in counts:
            row = bench_one(sport_cfg, n, device, steps, sim=cfg.sim, players=players)
            rows.append(row)
            if as_json:
                print(json.dumps(row.as_dict()), flush=True)
    if not as_json:
        table = Table(title=f"warpduel bench — {sport}, {players} player(s)/world, {device}, {steps} control steps "
                              f"({cfg.sim.substeps} substeps each)")
        for col in ("worlds", "raw steps/s", "env steps/s", "ratio", "build s"):
            table.add_column(col, justify="right")
        for r in rows:
            table.add_row(str(r.worlds), f"{r.raw_steps_per_s:,.0f}", f"{r.env_steps_per_s:,.0f}",
                          f"{r.ratio:.3f}", f"{r.build_s:.1f}")
        console.print(table)


def _bench_train(sport: str, worlds: Optional[str], device: str, iterations: int, sim, as_json: bool,
                 profile: Optional[Path] = None, ppo: Optional[dict] = None,
                 stages: tuple = tuple(STAGES)) -> None:
    from warpduel.bench_train import _ppo, bench_training
    from warpduel.cli.main import _limit_cpu_threads

    if iterations < 1:
        raise WarpduelError(f"--iterations must be at least 1, got {iterations}")
    if ppo:
        _ppo(1, 1, ppo)  # refuse an unknown field before anything is built
    _limit_cpu_threads(device)  # torch threads as `pretrain` / `transfer` set them: their rate, not another
    counts = _parse_worlds(worlds or ("4096" if device.startswith("cuda") else "64"))
    rows = []
    for n in counts:
        with console.status(f"training {sport} on {n} worlds…", spinner="dots") if not as_json else nullcontext():
            for row in bench_training(sport, n, device, stages=stages, iterations=iterations, sim=sim, profile=profile,
                                      ppo=ppo):
                rows.append(row)
                if as_json:
                    print(json.dumps(row.as_dict()), flush=True)
    if not as_json:
        table = Table(title=f"warpduel bench --train — {sport}, {device}, {iterations} timed iterations per stage",
                      box=None, padding=(0, 1))
        # short headers: the table fits 80 columns (rest/s, roll/s: the raw step at rest, at the rollout's states)
        for col in ("stage", "Hz", "worlds", "samples/s", "world/s", "rest/s", "ratio", "roll/s", "ratio"):
            table.add_column(col, justify="right", no_wrap=True)
        for r in rows:
            table.add_row(r.stage, str(r.physics_hz), str(r.worlds), f"{r.samples_per_s:,.0f}", f"{r.world_steps_per_s:,.0f}",
                          f"{r.raw_steps_per_s:,.0f}", f"{r.ratio:.3f}", f"{r.raw_rollout_steps_per_s:,.0f}",
                          f"{r.ratio_rollout:.3f}")
        console.print(table)
        _print_phases(rows)


def _print_phases(rows) -> None:
    """One line per phase: seconds per iteration and share, per stage (docs/training.md#where-the-time-goes)."""
    from warpduel.learn.phase_clock import PHASES

    table = Table(title="seconds per iteration, by phase (share)", box=None, padding=(0, 1))
    table.add_column("phase", no_wrap=True)
    for r in rows:
        table.add_column(f"{r.stage} {r.worlds}", justify="right", no_wrap=True)
    for name in (*PHASES, "other"):
        table.add_row(name, *(f"{r.phases.get(name, 0.0):.3f} ({r.shares().get(name, 0.0):.0%})" for r in rows))
    console.print(table)

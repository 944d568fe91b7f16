"""The ``warpduel`` command line (typer). Thin: parse, build configs, call the library."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from warpduel.cli.options import Sport, Device, SEED_RANGE
from warpduel import __version__
from warpduel.errors import WarpduelError

app = typer.Typer(
    name="warpduel",
    help="Physically simulated humanoids that box and fence (Won et al. 2021) on Warp + Newton.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # click's plain help, not rich's boxed panels: at 80 columns the panels' type column left the
    # descriptions ~20 characters and cut option names; the plain layout gives them ~50
    rich_markup_mode=None,
)
console = Console()
err_console = Console(stderr=True)

from warpduel.cli.motion_cmd import motion_app  # noqa: E402  (sub-commands live in their own modules)

app.add_typer(motion_app, name="motion")
from warpduel.cli.campaign_cmd import campaign_app  # noqa: E402

app.add_typer(campaign_app, name="campaign")
from warpduel.cli.fight_cmd import eval_command, fight_command  # noqa: E402

app.command("fight")(fight_command)
app.command("eval")(eval_command)
from warpduel.cli.track_cmd import track_command  # noqa: E402
from warpduel.cli.bench_cmd import bench_command  # noqa: E402

app.command("track")(track_command)
app.command("bench")(bench_command)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"warpduel {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """warpduel: pretrain imitation policies, transfer them to two-player bouts, export USD."""


def _warp():
    """Warp, configured by warpduel.kernels to log warnings only (no start-up banner)."""
    import warpduel.kernels  # noqa: F401
    import warp as wp

    return wp


def _default_device() -> str:
    wp = _warp()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def _check_device(device: str) -> str:
    wp = _warp()

    try:
        return str(wp.get_device(device))
    except Exception:
        raise WarpduelError(f"device {device!r} is not available",
                            hint="use cpu, or cuda:N on a machine with an NVIDIA GPU") from None


@app.command()
def plot(
    run_dir: Path = typer.Argument(..., help="A run directory written by pretrain or transfer."),
    output: Path = typer.Option(Path("curves.png"), "-o", "--output", help="Image to write (.png, .pdf, .svg)."),
) -> None:
    """Draw a run's learning curves (reward, episode length, samples/s, reward terms, losses, KL)."""
    from warpduel.atomic import check_output_path
    from warpduel.plot import plot_run

    check_output_path(output, (".png", ".pdf", ".svg"))
    console.print(f"wrote {plot_run(run_dir, output)}", soft_wrap=True, markup=False)


_TIME_LIMIT_HELP = "Stop after the iteration that ends past this many minutes (checkpointed; continue with --resume)."


@app.command()
def pretrain(
    ctx: typer.Context,
    sport: Sport = "boxing",
    motion: list[Path] = typer.Option([], "--motion", metavar="FILE", help="Motion to imitate: .bvh, .amc, .npz, a directory or "
                                      "builtin:SPORT (repeatable). Default: the sport's built-in clips."),
    mirror: bool = typer.Option(False, help="Add left/right mirrored copies of every clip."),
    worlds: int = typer.Option(4096, help="Simulated worlds (one character each) per process."),
    iterations: int = typer.Option(4000, help="PPO iterations (the authors' ~4000); with --resume, the new total."),
    device: Device = None,
    run_dir: Path = typer.Option(Path("runs/pretrain"), help="Run directory (config, metrics, checkpoints)."),
    resume: bool = typer.Option(False, help="Continue the run in --run-dir from its latest checkpoint."),
    seed: int = typer.Option(0, **SEED_RANGE, help="Seed for worlds, policy and PPO (ranks use seed + rank)."),
    config: Optional[Path] = typer.Option(None,
                                          help="TOML file with overrides ([sim], [ppo], [policy], [imitation], [warm_start])."),
    time_limit: Optional[float] = typer.Option(None, "--time-limit", help=_TIME_LIMIT_HELP),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE", help="Override one setting, e.g. --set ppo.lr=1e-4."),
) -> None:
    """Stage 1: learn one imitation policy that tracks the motion clips (PPO; DD-PPO under torchrun).

    Launch on several GPUs with: torchrun --nproc-per-node K -m warpduel.cli pretrain ...
    """
    from warpduel.config import layered_settings, read_toml
    from warpduel.pretrain import PretrainConfig, apply_overrides, pretrain as run_pretrain

    # the sport first (the flag's, else the file's), so that a [policy] table starts from that
    # sport's defaults (fencing: 4 experts)
    given = _given(ctx, sport=sport, worlds=worlds, iterations=iterations, seed=seed,
                   motion=tuple(str(m) for m in motion), mirror=mirror)
    from_file = read_toml(config) if config is not None else {}
    base = PretrainConfig(sport=given.get("sport", from_file.get("sport", PretrainConfig.sport)))
    cfg = layered_settings(base, apply_overrides, file=from_file, file_name=str(config), flags=given, sets=set_)
    changes = _resume_changes(ctx, resume, config, set_, cfg, sport="sport", worlds="worlds", seed="seed",
                              motion="motion", mirror="mirror")
    if not resume:
        cfg.resolved()  # check values before any simulation starts
    limit_s = _minutes(time_limit)
    device = _check_device(device or _default_device())
    _limit_cpu_threads(device)
    result = _train_with_progress(
        "pretrain", cfg.iterations, run_dir,
        lambda m: (f"warm start {m['round']}/{cfg.warm_start.iterations}  reward {m['reward_mean']:.3f}  "
                   f"action error {m['bc_loss']:.4f} rad²" if "round" in m else
                   f"{m['samples_per_s']:,.0f} samples/s  reward {m['mean_reward']:.3f}  "
                   f"ep len {m.get('episode_length', float('nan')):.0f}"),
        lambda show: run_pretrain(cfg, run_dir, device=device, resume=resume, on_iteration=show,
                                  time_limit_s=limit_s, resume_changes=changes,
                                  on_warm_start=lambda i, row: show(0, {"round": i, **row})))
    decoder = Path(result.run_dir) / "checkpoints" / "decoder.pt"
    console.print(f"done: {result.iterations} iterations in {result.run_dir} "
                  + (f"(decoder: {decoder})" if decoder.is_file() else "(no checkpoint yet: no decoder)"))


@app.command()
def transfer(
    ctx: typer.Context,
    sport: Sport = "boxing",
    source: Optional[Path] = typer.Option(None, "--from", help="The pretrain run (directory, checkpoint or decoder.pt)."),
    worlds: int = typer.Option(4096, help="Simulated bouts (two players each) per process."),
    iterations: int = typer.Option(2000, help="PPO iterations; with --resume, the new total."),
    device: Device = None,
    run_dir: Path = typer.Option(Path("runs/transfer"), help="Run directory (config, metrics, checkpoints)."),
    resume: bool = typer.Option(False, help="Continue the run in --run-dir from its latest checkpoint."),
    schedule: str = typer.Option("alternating", help="enc-only, e2e or alternating (the paper's)."),
    enc_only_iters: int = typer.Option(300, help="Alternating: decoder frozen for this many iterations first."),
    alternate_every: int = typer.Option(50, help="Alternating: then switch e2e/enc-only every this many iterations."),
    shared_policy: bool = typer.Option(False, help="One policy for both players instead of one each."),
    init_players: list[Path] = typer.Option([], "--init-players", metavar="FILE", help="Start a new run's players from player "
                                            "files (e.g. the shipped ones) instead of a fresh encoder: one for "
                                            "every seat, or red's then blue's; --from names their decoder."),
    pool_size: int = typer.Option(0, help="Opponent pool: keep this many past snapshots of each player (every "
                                  "pool.every = 50 iterations) and let them play a quarter of the worlds "
                                  "(pool.fraction); 0 = off."),
    seed: int = typer.Option(0, **SEED_RANGE, help="Seed for worlds, policies and PPO."),
    config: Optional[Path] = typer.Option(None, help="TOML file with overrides ([sim], [ppo], [schedule], "
                                          "[pool], [eval], [SPORT] rules, e.g. [boxing])."),
    time_limit: Optional[float] = typer.Option(None, "--time-limit", help=_TIME_LIMIT_HELP),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE", help="Override one setting, e.g. --set ppo.lr=1e-4; --set "
                                   "eval.every=50 plays bouts every 50 iterations into the metrics."),
) -> None:
    """Stage 2: reuse the imitation motor decoder; train a task encoder per player by self-play."""
    from warpduel.config import layered_settings, read_toml
    from warpduel.transfer import TransferConfig, apply_overrides, transfer as run_transfer

    flags = _given(ctx, sport=sport, source=str(source or ""), worlds=worlds, iterations=iterations, seed=seed,
                   shared_policy=shared_policy, init_players=tuple(str(p) for p in init_players))
    pool = _given(ctx, pool_size=pool_size)
    plan = _given(ctx, schedule=schedule, enc_only_iters=enc_only_iters, alternate_every=alternate_every)
    plan = {("mode" if k == "schedule" else k): v for k, v in plan.items()}  # as TransferSchedule names them
    flags.update({"pool": {"size": v for v in pool.values()}} if pool else {}, **({"schedule": plan} if plan else {}))
    cfg = layered_settings(TransferConfig(), apply_overrides, file=read_toml(config) if config is not None else None,
                           file_name=str(config), flags=flags, sets=set_)
    # the schedule flags are changes a resume may make (below --set, as for a new run); a constant
    # schedule drops the alternation's saved numbers, which only apply to alternating
    if plan.get("mode", "alternating") != "alternating":
        plan = {"enc_only_iters": enc_only_iters, "alternate_every": alternate_every, **plan}
    schedule_flags = {"schedule": plan} if plan else {}
    changes = _resume_changes(ctx, resume, config, set_, cfg, sport="sport", source="source", worlds="worlds",
                              seed="seed", shared_policy="shared_policy", init_players="init_players", pool_size="pool.size",
                              flag_changes=schedule_flags)
    if not resume:
        cfg.validate()
    limit_s = _minutes(time_limit)
    device = _check_device(device or _default_device())
    _limit_cpu_threads(device)
    first = "shared" if cfg.shared_policy else "red"
    result = _train_with_progress(
        "transfer", cfg.iterations, run_dir,
        lambda m: f"{m['samples_per_s']:,.0f} samples/s  {first} reward {m.get(first + '/reward_mean', float('nan')):.3f}",
        lambda show: run_transfer(cfg, run_dir, device=device, resume=resume, on_iteration=show,
                                  time_limit_s=limit_s, resume_changes=changes))
    console.print(f"done: {result.iterations} iterations in {result.run_dir}")


def _resume_changes(ctx: typer.Context, resume: bool, config: Optional[Path], set_: list[str], cfg,
                    flag_changes: dict | None = None, **fixed: str) -> dict | None:
    """With --resume: the settings --config, the flags in ``flag_changes`` ({section: {field:
    value}}) and --set change, in that order of precedence (the run's saved ones hold otherwise;
    warpduel.learn.runner says which may change), plus ``_fixed``: the flags given that fix what
    the run simulates ({flag: (setting, value)}), refused if they differ from the saved ones
    rather than silently ignored."""
    if not resume:
        return None
    from functools import reduce

    from warpduel.config import parse_overrides, read_toml

    changes = read_toml(config) if config is not None else {}
    for key, value in [*(flag_changes or {}).items(), *parse_overrides(set_).items()]:
        if isinstance(value, dict) and isinstance(changes.get(key), dict):
            changes[key] = {**changes[key], **value}
        else:
            changes[key] = value
    typed = _given(ctx, **{name: None for name in fixed})
    if typed:
        changes["_fixed"] = {"--" + ("from" if n == "source" else n.replace("_", "-")):
                             (fixed[n], reduce(getattr, fixed[n].split("."), cfg)) for n in typed}
    return changes or None


def _given(ctx: typer.Context, **values):
    """The options the user typed on the command line (not their defaults)."""
    def typed(name):
        source = ctx.get_parameter_source(name)
        return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")
    return {k: v for k, v in values.items() if typed(k)}


def _minutes(value: float | None) -> float | None:
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):  # nan compares false both ways: it would set no limit at all
        raise WarpduelError(f"--time-limit must be a positive number of minutes (got {value})",
                            hint="minutes, e.g. --time-limit 30")
    return 60.0 * value


def _train_with_progress(label: str, total: int, run_dir: Path, describe, train):
    """Run ``train(on_iteration)`` under a progress bar (iteration, samples/s, reward, ETA)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    progress = Progress(TextColumn(f"[bold]{label}[/] it {{task.completed:.0f}}/{{task.total:.0f}}"), BarColumn(),
                        TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TextColumn("ETA"),
                        TimeRemainingColumn(), console=console)
    with progress:
        task = progress.add_task(label, total=total, info="building worlds…")
        try:
            return train(lambda it, m: progress.update(task, completed=it, info=describe(m)))
        except KeyboardInterrupt:
            console.print(_interrupted_message(run_dir))
            raise


def _interrupted_message(run_dir: Path) -> str:
    # Ctrl-C before the first checkpoint (e.g. during the warm start) leaves nothing to resume:
    # the fresh run directory is removed, so point at a new start instead of --resume.
    if (run_dir / "checkpoints" / "latest.pt").is_file():
        return f"interrupted; the last checkpoint is in {run_dir}/checkpoints — continue with --resume"
    return f"interrupted before the first checkpoint; nothing was saved — start {run_dir} again without --resume"


def _limit_cpu_threads(device: str) -> None:
    """Small policies on the CPU: one torch thread for per-step inference (more only spin); training
    runs its PPO update on the process's cores (warpduel.learn.cpu_threads, set up by the runner)."""
    if device == "cpu":
        import torch

        torch.set_num_threads(1)


def run() -> None:
    """Console-script entry: user errors become one line on stderr and exit code 2."""
    try:
        rc = app(standalone_mode=False)  # typer.Exit(n) inside a command comes back as n
        sys.exit(rc if isinstance(rc, int) else 0)
    except WarpduelError as e:
        # plain print: rich would wrap a long path over several lines
        print(f"warpduel error: {e}", file=sys.stderr)
        sys.exit(2)
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except typer.Abort:
        err_console.print("aborted")
        sys.exit(130)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)
    except OSError as e:
        from warpduel.atomic import DISK_FULL

        if e.errno not in DISK_FULL:
            if e.filename is None:
                raise
            # a file the command had checked went away or became unreadable while it ran (moved,
            # deleted, permissions changed): one line naming it, not a traceback
            print(f"warpduel error: {os.strerror(e.errno).lower() if e.errno else e.strerror} ({e.filename})",
                  file=sys.stderr)
            sys.exit(2)
        # the results went to a full disk through stdout (e.g. --json > FILE): one line, and no
        # second traceback when Python flushes stdout at exit
        print(f"warpduel error: writing the output: {os.strerror(e.errno).lower()}", file=sys.stderr)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(2)
    except Exception as e:  # usage errors: click's, or the click that typer vendors (typer._click)
        if callable(getattr(e, "show", None)) and isinstance(getattr(e, "exit_code", None), int):
            e.show()
            sys.exit(e.exit_code)
        raise


if __name__ == "__main__":
    run()

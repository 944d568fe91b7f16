"""`warpduel track`: how well a pretrained imitation policy follows its motion clips."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from warpduel.cli.options import Device, SEED_RANGE
from warpduel.cli.fight_cmd import _bout_progress, _device

console = Console()


def track_command(
    source: Path = typer.Argument(..., help="A `warpduel pretrain` run directory (its latest checkpoint) or a "
                                  "checkpoints/iter_*.pt of one."),
    worlds: int = typer.Option(64, help="Worlds, each starting one episode at a random (clip, time)."),
    seconds: float = typer.Option(20.0, help="Simulated seconds per world (episodes are censored here)."),
    noise: bool = typer.Option(False, "--noise/--no-noise",
                               help="Add the training exploration noise (default: the mean action)."),
    seed: int = typer.Option(0, **SEED_RANGE, help="Seed for the start states (and the noise)."),
    device: Device = None,
    as_json: bool = typer.Option(False, "--json", help="Print the result as one JSON object."),
) -> None:
    """Play an imitation policy from reference-state starts: per-step imitation reward, its error
    terms and episode lengths (training metrics include the exploration noise; this by default does not)."""
    from warpduel.track import evaluate_tracking

    device = _device(device)
    with _bout_progress(f"tracking {source}", seconds, enabled=not as_json) as on_seconds:
        on_step = None if on_seconds is None else (lambda t, n: on_seconds(seconds * t / n))
        r = evaluate_tracking(source, worlds=worlds, seconds=seconds, device=device, deterministic=not noise,
                              seed=seed, on_step=on_step)
    if as_json:
        print(json.dumps(r))
        return
    table = Table(title=f"{r['sport']} imitation policy, iteration {r['iteration']} — {r['worlds']} worlds × "
                        f"{r['seconds']:g} s, {'mean action' if r['deterministic'] else 'with exploration noise'}")
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [("mean reward per step", f"{r['reward_mean']:.3f}"),
            *((f"  {k} (error)", f"{r[k]:.4f}") for k in ("e_pose", "e_vel", "e_ee", "e_root", "e_com") if k in r),
            ("episode length, mean (censored)", f"{r['episode_length_s']:.2f} s"),
            ("episode length, median", f"{r['episode_length_median_s']:.2f} s"),
            ("still tracking at the end", f"{100 * r['survived_window']:.0f} %"),
            ("first episode ended by fall / low reward", f"{100 * r['first_ended_terminated']:.0f} %"),
            ("first episode ended by clip end / horizon", f"{100 * r['first_ended_timed_out']:.0f} %"),
            ("terminations per world-minute", f"{r['terminations_per_minute']:.1f}"),
            ("world-seconds per termination", "none ended" if r["seconds_per_termination"] is None
             else f"{r['seconds_per_termination']:.1f} s")]
    for row in rows:
        table.add_row(*row)
    console.print(table)

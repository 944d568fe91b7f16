"""``warpduel fight`` and ``warpduel eval``: bouts between trained players (or the random baseline)."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table as RichTable

from warpduel.cli.options import Sport, Device, SEED_RANGE
from warpduel import sports
from warpduel.config import check_worlds
from warpduel.errors import WarpduelError

console = Console()


def _resolve_player(spec: Optional[str], sport: str, side: str):
    from warpduel.bout import load_player, shipped_policy

    if spec is None:
        path = shipped_policy(sport, side)
        if not path.is_file():
            raise WarpduelError(f"no trained {sport} policy ships yet ({path} is missing)",
                                hint="pass --red/--blue checkpoints from `warpduel transfer`, or `random`")
        spec = str(path)
    return load_player(spec, sport)


@contextmanager
def _bout_progress(label: str, duration: float, enabled: bool = True):
    """A progress bar over the bout's simulated seconds (on stderr: stdout keeps the results);
    yields the ``on_step`` callback for ``run_bouts``. Bouts that all end early stop it short."""
    if not enabled:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:.1f} / {task.total:g} s"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=duration)
        yield lambda seconds: bar.update(task, completed=min(seconds, duration))


def _device(device: Optional[str]) -> str:
    from warpduel.cli.main import _check_device, _default_device, _limit_cpu_threads

    device = _check_device(device or _default_device())
    _limit_cpu_threads(device)
    return device


def fight_command(
    sport: Sport = "boxing",
    red: Optional[str] = typer.Option(None, help="Red player: a player_*.pt from `warpduel transfer`, `random` or "
                                      "`imitation` (motor skills without tactics: the shipped decoder under an "
                                      "untrained task encoder; `imitation:RUN` takes RUN's decoder, a pretrain run, "
                                      "campaign store or decoder.pt) (default: the shipped policy)."),
    blue: Optional[str] = typer.Option(None, help="Blue player, as --red."),
    export: Optional[Path] = typer.Option(None, help="Write the first bout as USD (.usd, .usda, .usdc), BVH "
                                          "(bout.bvh -> bout_red.bvh + bout_blue.bvh, Y-up metres) or a "
                                          "browser replay (bout.viser + bout.html, which plays it from disk; "
                                          "needs the viewer extra)."),
    skeleton: bool = typer.Option(False, "--skeleton", help="Export players as UsdSkel characters (skeleton, "
                                  "animation, rigidly skinned meshes) instead of one animated Xform per link."),
    preview: Optional[Path] = typer.Option(None, help="Write a preview of the first bout (.png filmstrip, .gif, .mp4)."),
    duration: Optional[float] = typer.Option(None, help="Bout length in seconds (default: the sport's official one)."),
    bouts: int = typer.Option(1, help="Bouts, simulated in parallel worlds."),
    start_distance: Optional[float] = typer.Option(None, help="Metres between the players at the start, for "
                                                   "drills at close range (default: the sport's official "
                                                   "distance, boxing 2, fencing 4)."),
    seed: int = typer.Option(0, **SEED_RANGE, help="Seed for start poses and the random baseline."),
    device: Device = None,
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per bout."),
    mixed_physics: bool = typer.Option(False, "--mixed-physics", help="Play players that learnt under different "
                                       "physics settings anyway (under red's); refused otherwise."),
    explore: bool = typer.Option(False, "--explore", help="Players sample their actions with the exploration "
                                 "noise they trained with (seeded by --seed) instead of playing their mean "
                                 "action: how they played in training."),
) -> None:
    """Run bouts between two players; print the scoreboard, optionally export USD and a preview."""
    from warpduel.bout import bout_recording, check_duration, check_sport, competition_config, run_bouts
    from warpduel.export.preview import check_preview_path
    from warpduel.export.usd_bout import check_export_path

    # every check before any world is built
    check_sport(sport)
    duration = check_duration(duration, sport)
    competition_config(sport, duration, start_distance)  # a bad --start-distance fails here
    check_worlds(bouts, "--bouts (one world each)")
    if export is not None:
        check_export_path(export, suffixes=(".usd", ".usda", ".usdc", ".bvh", ".viser"))
        for written_too in _derived_export_paths(export):  # the files an export writes besides (or instead of) it
            check_export_path(written_too, suffixes=())
        if skeleton and export.suffix.lower() == ".bvh":
            raise WarpduelError("--skeleton is for USD exports; a BVH is a skeleton already")
        if skeleton and export.suffix.lower() == ".viser":
            raise WarpduelError("--skeleton is for USD exports; a .viser replay draws the collision capsules")
        if export.suffix.lower() == ".viser":
            from warpduel.export.viser_bout import require_viser

            require_viser()  # a missing optional extra fails before the bout, not after
    elif skeleton:
        raise WarpduelError("--skeleton changes the USD export; it needs --export FILE.usd")
    if preview is not None:
        check_preview_path(preview)
    players = [_resolve_player(red, sport, "red"), _resolve_player(blue, sport, "blue")]
    if players[0].name == players[1].name:
        players[0].name, players[1].name = f"{players[0].name} (red)", f"{players[1].name} (blue)"
    if export is not None:  # a bout is not played for a file its disk could not take
        from warpduel.atomic import check_free_space
        from warpduel.bout import players_physics
        from warpduel.config import SimConfig
        from warpduel.export import export_bytes

        control_hz = (players_physics(players, mixed_physics) or {}).get("control_hz", SimConfig().control_hz)
        check_free_space(export, export_bytes(export, int(duration * control_hz) + 1, skeleton), f"a {duration:g} s export")
    device = _device(device)

    with _bout_progress(f"{sport}: {bouts} bout(s)", duration, enabled=not as_json) as on_step:
        result = run_bouts(sport, players, [(0, 1)] * bouts, duration=duration, seed=seed, device=device,
                           record=export is not None or preview is not None, on_step=on_step,
                           start_distance=start_distance, mixed_physics=mixed_physics, explore=explore)
    # the results first: a file that cannot be written (a full disk) does not lose the bouts' outcome
    if as_json:
        for b in result.bouts:
            print(json.dumps({"sport": sport, "seed": seed, "duration_s": duration, **b.as_dict()}), flush=True)
    else:
        console.print(scoreboard(sport, result.bouts, bouts, seed))
        _print_notes(players)
        if bouts > 1:
            r = result.rates()
            console.print(f"red {players[0].name}: {r['red_rate']:.0%} wins, blue {players[1].name}: "
                          f"{r['blue_rate']:.0%} wins, draws {r['draw_rate']:.0%}, no result {r['none_rate']:.0%}")
    written = []
    if export is not None and export.suffix.lower() == ".bvh":
        from warpduel.export.bvh_bout import write_bout_bvh

        written += write_bout_bvh(bout_recording(result), export)
    elif export is not None and export.suffix.lower() == ".viser":
        from warpduel.export.viser_bout import write_bout_viser

        written += write_bout_viser(bout_recording(result), export)
    elif export is not None:
        from warpduel.export.usd_bout import write_bout_usd

        written.append(write_bout_usd(bout_recording(result), export, skeleton=skeleton))
    if preview is not None:
        from warpduel.export.preview import write_preview

        first = result.bouts[0]
        score = (f"damage {first.damage[0]:.0f} : {first.damage[1]:.0f}" if sports.get(sport).scored_by == "damage"
                 else f"touches {len(first.touches[0])} : {len(first.touches[1])}")
        write_preview(result.recording.body_q, result.link_names, preview, fps=result.recording.fps,
                      title=f"{sport}: {first.red} vs {first.blue}", result=f"{first.summary}, {score}",
                      events=result.recording.events, character=result.character, arena=result.arena)
    if as_json:
        return
    for path in written:
        console.print(f"wrote {path}", soft_wrap=True, markup=False)
    if preview is not None:
        console.print(f"wrote {preview}", soft_wrap=True, markup=False)


def scoreboard(sport: str, bouts_list, bouts: int, seed: int) -> RichTable:
    """One row per bout, short enough for an 80-column terminal (red : blue in each cell)."""
    table = RichTable(title=f"warpduel fight — {sport}, {bouts} bout(s), seed {seed}")
    by_damage = sports.get(sport).scored_by == "damage"
    score_col = "damage N" if by_damage else "touches"
    for col in ("bout", "winner", "why", "end s", score_col, "1st hit s", "falls", "closest m"):
        table.add_column(col, no_wrap=col in ("winner", score_col, "end s", "1st hit s", "closest m"))
    for b in bouts_list:
        n = [len(b.touches[p]) for p in (0, 1)]
        score = f"{b.damage[0]:.0f}:{b.damage[1]:.0f} ({n[0]}:{n[1]})" if by_damage else f"{n[0]}:{n[1]}"
        times = " / ".join(f"{b.touches[p][0]:.1f}" if b.touches[p] else "-" for p in (0, 1)) if any(n) else "-"
        falls = ", ".join(s for s, f in zip(("red", "blue"), b.fell) if f) or "-"
        table.add_row(str(b.world), b.winner, ", ".join(b.reasons) or "-", f"{b.end_s:.1f}", score, times, falls,
                      f"{b.closest_m:.2f}")
    return table


def _derived_export_paths(export: Path) -> tuple[Path, ...]:
    """BVH writes one file per player (bout_red.bvh, bout_blue.bvh); a .viser replay its page."""
    if export.suffix.lower() == ".bvh":
        from warpduel.export.bvh_bout import bvh_paths

        return bvh_paths(export)
    if export.suffix.lower() == ".viser":
        from warpduel.export.viser_bout import html_path

        return (html_path(export),)
    return ()


def _print_notes(players) -> None:
    """How the players were trained, once per distinct note, whole (the terminal wraps it)."""
    notes: dict[str, list[str]] = {}
    for side, p in zip(("red", "blue"), players):
        if p.note:
            notes.setdefault(p.note, []).append(f"{side} {p.name}")
    for note, who in notes.items():
        console.print(f"{' and '.join(who)}: {note}", style="dim")


def _without_a_baseline_of_other_physics(players, specs, checkpoints, mixed_physics: bool, quiet: bool):
    """The shipped imitation baseline learnt under its own physics; a checkpoint trained under other
    settings would refuse to meet it, so it sits out (said) instead of blocking the whole eval."""
    from warpduel.bout import IMITATION
    from warpduel.config import describe_dynamics_difference

    if mixed_physics or IMITATION in checkpoints:
        return players
    learnt = [p for p, s in zip(players, specs) if p.sim is not None and s != IMITATION]
    base = [p for p, s in zip(players, specs) if s == IMITATION]
    if not learnt or not base or base[0].sim == learnt[0].sim:
        return players
    msg = (f"the shipped imitation baseline sits out: it learnt under other physics than {learnt[0].name} "
           f"({describe_dynamics_difference(base[0].sim, learnt[0].sim)}; --mixed-physics plays it anyway)")
    if quiet:
        print(msg, file=sys.stderr)
    else:
        console.print(msg, style="dim")
    return [p for p in players if p is not base[0]]


def eval_command(
    checkpoints: list[str] = typer.Argument(..., help="player_*.pt checkpoints, or folders of them: a run directory "
                                            "(its kept players and its latest), its checkpoints/players folder, one "
                                            "kept iteration's folder or checkpoints/, each player named "
                                            "SEAT@ITERATION (with the run's path when several runs are given). Every "
                                            "pairing plays at once: pick a few iterations of a long run. The random "
                                            "baseline and, when the sport ships one, the imitation-only policy are added."),
    sport: Sport = "boxing",
    bouts: int = typer.Option(10, help="Bouts per pairing (sides swap after half), in parallel worlds."),
    duration: Optional[float] = typer.Option(None, help="Bout length in seconds (default: the sport's official one)."),
    start_distance: Optional[float] = typer.Option(None, help="Metres between the players at the start, e.g. boxers "
                                                   "at close range (default: the sport's official distance)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Plot the table and Elo ratings (.png, .pdf, .svg)."),
    seed: int = typer.Option(0, **SEED_RANGE, help="Seed for start poses and the random baseline."),
    device: Device = None,
    as_json: bool = typer.Option(False, "--json", help="Print the table and ratings as one JSON object."),
    mixed_physics: bool = typer.Option(False, "--mixed-physics", help="Pit players that learnt under different "
                                       "physics settings anyway (under the first one's); refused otherwise."),
) -> None:
    """Round robin between checkpoints and the baselines (random; imitation-only when shipped):
    W/D/L matrix and Elo with 95% CIs."""
    from warpduel.atomic import check_output_path
    from warpduel.bout import IMITATION, RANDOM, check_duration, check_sport, competition_config, load_player, \
        run_bouts, shipped_policy
    from warpduel.tournament import decided_by, round_robin_pairs, tournament_table
    from warpduel.player_specs import expand
    from warpduel.tournament import FEW_BOUTS, elo_with_intervals, plot_table

    check_sport(sport)
    duration = check_duration(duration, sport)
    if bouts < 1:
        raise WarpduelError(f"--bouts must be at least 1, got {bouts}")
    competition_config(sport, duration, start_distance)  # a bad --start-distance fails before any player loads
    if output is not None:
        check_output_path(output, (".png", ".pdf", ".svg"))
    baselines = [RANDOM] + ([IMITATION] if shipped_policy(sport, IMITATION).is_file() else [])
    named = expand([c for c in checkpoints if c not in baselines]) + [(b, None) for b in baselines]
    specs = [s for s, _ in named]
    players = [load_player(s, sport, name) for s, name in named]
    players = _without_a_baseline_of_other_physics(players, specs, checkpoints, mixed_physics, quiet=as_json)
    seen: dict[str, int] = {}
    for p in players:  # unique names for the table
        n = seen.get(p.name, 0)
        seen[p.name] = n + 1
        if n:
            p.name = f"{p.name}#{n + 1}"
    if len(players) < 2:
        raise WarpduelError("eval needs at least one checkpoint")
    device = _device(device)
    pairs, pairing = round_robin_pairs(len(players), bouts)
    check_worlds(len(pairs), f"--bouts {bouts} × {len(pairing)} pairings (one world each)")
    with _bout_progress(f"{len(pairs)} bouts", duration, enabled=not as_json) as on_step:
        run = run_bouts(sport, players, pairs, duration=duration, seed=seed, device=device, on_step=on_step,
                        mixed_physics=mixed_physics, start_distance=start_distance)
    names = [p.name for p in players]
    table = tournament_table(names, run, pairs, pairing)
    elo, low, high = elo_with_intervals(table, seed=seed)
    decided = decided_by(run.bouts)
    if as_json:
        print(json.dumps({"sport": sport, "bouts_per_pairing": bouts, "duration_s": duration, "seed": seed,
                          "start_distance_m": start_distance,
                          "mean_closest_m": sum(b.closest_m for b in run.bouts) / len(run.bouts),
                          **table.as_dict(), "elo": elo.tolist(), "elo_low": low.tolist(), "elo_high": high.tolist(),
                          "decided_by": decided}))
        if output is not None:
            plot_table(table, elo, low, high, output, f"{sport}: {bouts} bouts per pairing")
        return
    m = RichTable(title=f"warpduel eval — {sport}: row vs column W/D/L")
    m.add_column("")
    for n in names:
        m.add_column(n)
    for i, n in enumerate(names):
        m.add_row(n, *["-" if i == j else f"{table.wins[i, j]}/{table.draws[i, j]}/{table.losses[i, j]}"
                       for j in range(len(names))])
    console.print(m)
    r = RichTable(title="Elo (95% CI)")
    for col in ("player", "Elo", "low", "high", "bouts"):
        r.add_column(col)
    played = table.games().sum(axis=1)
    for k in sorted(range(len(names)), key=lambda k: -elo[k]):
        r.add_row(names[k], f"{elo[k]:.0f}", f"{low[k]:.0f}", f"{high[k]:.0f}", str(int(played[k])))
    console.print(r)
    if played.min() < FEW_BOUTS:
        console.print(f"few bouts (fewer than {FEW_BOUTS} for a player): the intervals are wide because the "
                      "ratings are barely measured; --bouts N plays more per pairing")
    console.print("decided by: " + "; ".join(
        f"{why.replace('_', ' ')} " + ", ".join(f"{n} {kind}{'s' if n > 1 else ''}" for kind, n in kinds.items())
        for why, kinds in decided.items()) + " (a bout without a winner counts as a draw)")
    if output is not None:  # after the tables: a plot that fails to write loses nothing printed
        plot_table(table, elo, low, high, output, f"{sport}: {bouts} bouts per pairing")
        console.print(f"wrote {output}", soft_wrap=True, markup=False)

"""``warpduel motion ...``: inspect, preview and import motion capture."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from warpduel.errors import WarpduelError

motion_app = typer.Typer(help="Inspect, preview and import motion capture (BVH, ASF/AMC) for the character.",
                         no_args_is_help=True, rich_markup_mode=None)

_INPUT_HELP = ("A .bvh file, a CMU .amc (its .asf next to it), a .npz clip file, or builtin:boxing / "
               "builtin:fencing.")


def _err(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _check_output(path: Path, suffixes: tuple[str, ...]) -> None:
    from warpduel.atomic import check_output_path

    check_output_path(path, suffixes)


@motion_app.command("inspect")
def inspect_cmd(
    files: list[str] = typer.Argument(..., help=_INPUT_HELP, metavar="FILE..."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per file instead of a table."),
    joint_map: Optional[Path] = typer.Option(None, "--joint-map", help="TOML [joints] table: character joint = source joint."),
) -> None:
    """Frames, fps, duration and joints of each file, and after retargeting: foot and root heights and
    the joints at a limit (with frame counts)."""
    from rich.console import Console
    from rich.table import Table

    from warpduel.motion.inputs import inspect_input, load_input

    rows, failed = [], []
    for spec in files:
        try:
            summary = inspect_input(load_input(spec, joint_map))
        except WarpduelError as e:
            if len(files) == 1:
                raise
            failed.append(spec)
            _err(f"warpduel error: {e}")
            continue
        rows.append(summary)
        if as_json:
            print(json.dumps(summary), flush=True)
    if not as_json and rows:
        table = Table(title="warpduel motion inspect")
        for col, just in (("file", "left"), ("frames", "right"), ("fps", "right"), ("duration s", "right"),
                          ("joints", "right"), ("clips", "right"), ("foot min/max m", "right"),
                          ("root z min/max m", "right"), ("joints at a limit (frames)", "left")):
            table.add_column(col, justify=just, overflow="fold")
        for r in rows:
            lim = ", ".join(f"{k} {v}" for k, v in list(r["joints_at_limit"].items())[:6])
            more = len(r["joints_at_limit"]) - 6
            table.add_row(
                r["file"], str(r["frames"]), f"{r['fps']:g}", f"{r['duration_s']:.2f}", str(r["joints"]),
                str(r["clips"]), f"{r['foot_height_min_m']:+.3f} / {r['foot_height_max_m']:+.3f}",
                f"{r['root_height_min_m']:.3f} / {r['root_height_max_m']:.3f}",
                (lim + (f", +{more} more" if more > 0 else "")) or "none")
        Console(width=max(120, Console().width)).print(table)
    if failed:
        # sys.exit, not typer.Exit: run() calls the app with standalone_mode=False, which turns
        # typer.Exit into a return value that run() does not pass on.
        sys.exit(2)


@motion_app.command("preview")
def preview_cmd(
    file: str = typer.Argument(..., help=_INPUT_HELP, metavar="FILE"),
    output: Path = typer.Option(Path("preview.png"), "-o", "--output", help="Image to write (.png, .pdf, .svg)."),
    frames: int = typer.Option(8, "--frames", help="Number of time steps (columns)."),
    clip: Optional[str] = typer.Option(None, "--clip", help="Which clip of a .npz / builtin set (default: the first)."),
    start: Optional[float] = typer.Option(None, "--start", help="First time, seconds (default 0)."),
    end: Optional[float] = typer.Option(None, "--end", help="Last time, seconds (default: the clip's end)."),
    views: str = typer.Option("side,top", "--views", help="Comma-separated rows: side, top, front, 34."),
    joint_map: Optional[Path] = typer.Option(None, "--joint-map", help="TOML [joints] table for the retargeting."),
) -> None:
    """Draw a filmstrip of the retargeted character (stick figure) at evenly spaced times."""
    from warpduel.motion.inputs import load_input, pick_clip
    from warpduel.motion.preview import render_filmstrip

    _check_output(output, (".png", ".pdf", ".svg"))
    if frames < 1 or frames > 64:
        raise WarpduelError(f"--frames must be between 1 and 64, got {frames}")
    loaded = load_input(file, joint_map)
    c = pick_clip(loaded, clip)
    rows = tuple(v.strip() for v in views.split(",") if v.strip())
    if not rows:
        raise WarpduelError("--views needs at least one of side, top, front, 34")
    path = render_filmstrip(c, loaded.rig, output, frames=frames, start=start, end=end, views=rows,
                            blade=c.info.get("sport", loaded.sport) == "fencing")
    print(f"wrote {path} ({c.name}, {c.duration:.2f} s, {frames} frames)")


@motion_app.command("import")
def import_cmd(
    inputs: list[str] = typer.Argument(..., help="Motion files (.bvh, .amc) or folders of them.",
                                       metavar="FILE_OR_DIR..."),
    output: Path = typer.Option(..., "-o", "--output", help="Clip file to write (.npz)."),
    mirror: bool = typer.Option(False, "--mirror", help="Also store a left/right mirrored copy of every clip."),
    joint_map: Optional[Path] = typer.Option(None, "--joint-map", help="TOML [joints] table: character joint = source joint."),
    smooth: float = typer.Option(0.0, "--smooth", help="Gaussian low-pass of the capture before resampling to 30 Hz "
                                 "(σ in seconds, e.g. 0.03; 0 = off): less jitter in the reference velocities."),
) -> None:
    """Retarget motion files onto the character and save them as one clip file. A folder imports every
    .bvh / .amc inside it; files that fail are listed (one line each) and skipped."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from warpduel.errors import MotionError
    from warpduel.motion.clip import save_clips
    from warpduel.atomic import atomic_output
    from warpduel.motion.inputs import load_input, motion_files
    from warpduel.motion.mirror import with_mirrors

    _check_output(output, (".npz",))
    if not 0.0 <= smooth <= 0.5:
        raise WarpduelError(f"--smooth must be between 0 and 0.5 s, got {smooth}", hint="e.g. --smooth 0.03")
    if joint_map is not None:
        from warpduel.motion.joint_map import load_joint_map

        load_joint_map(joint_map)  # once, not once per file
    paths: list[str] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = motion_files(p)
            if not found:
                raise MotionError(item, "folder holds no .bvh or .amc files")
            paths += [str(f) for f in found]
        else:
            paths.append(item)
    single = len(paths) == 1
    good, bad, names = [], [], set()
    err_console = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err_console, transient=True, disable=single) as progress:
        task = progress.add_task("retargeting", total=len(paths))
        for path in paths:
            progress.update(task, description=f"retargeting {Path(path).name}")
            name = Path(path).stem
            while name in names:
                name += "_" + Path(path).suffix.lstrip(".").lower()
            try:
                loaded = load_input(path, joint_map, name=name, smooth_s=smooth)
                # a clip of one frame has no motion to imitate (no velocity, no start time to
                # sample): pretrain would refuse the file only after it was imported
                short = [c for c in loaded.clips if c.num_frames < 2]
                if short:
                    raise MotionError(path, f"{short[0].num_frames} frame(s) at {short[0].fps:g} Hz: a clip "
                                            "needs at least 2 frames to imitate")
            except WarpduelError as e:
                if single:
                    raise
                bad.append((path, str(e)))
            else:
                names.add(name)
                good.append(loaded)
            progress.advance(task)
    for path, reason in bad:
        _err(f"skipped {reason}" if reason.startswith(path) else f"skipped {path}: {reason}")
    if not good:
        raise WarpduelError(f"no motion imported ({len(bad)} file(s) failed); {output} not written")
    clips = [c for g in good for c in g.clips]
    if mirror:
        clips = with_mirrors(clips)
    with atomic_output(output) as tmp:
        save_clips(tmp, clips)
    for g in good:
        for c, limits in zip(g.clips, g.limit_frames):
            lim = ", ".join(f"{k} {v}" for k, v in sorted(limits.items(), key=lambda kv: -kv[1])[:4])
            print(f"imported {g.spec}: {c.name}, {c.num_frames} frames ({c.duration:.2f} s at {c.fps:g} Hz)"
                  + (f"; frames at a joint limit: {lim}" if lim else ""))
    total = sum(c.duration for c in clips)
    print(f"wrote {output}: {len(clips)} clip(s), {total:.1f} s" + (" (with mirrored copies)" if mirror else "")
          + (f"; {len(bad)} file(s) skipped" if bad else ""))

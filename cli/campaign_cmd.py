"""`warpduel campaign`: compact run stores that a training campaign carries across sessions."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

campaign_app = typer.Typer(help="Compact, resumable run stores for a campaign that continues across machines.",
                           no_args_is_help=True, rich_markup_mode=None)
console = Console()


@campaign_app.command("pack")
def pack_command(
    run_dir: Path = typer.Argument(..., help="A pretrain or transfer run directory with checkpoints/latest.pt."),
    dest: Path = typer.Argument(..., help="The store to (over)write, e.g. campaign/gpu/boxing-pretrain."),
    optimizer: bool = typer.Option(False, "--optimizer/--no-optimizer",
                                   help="Keep Adam's moments too (3x the size; resume is then closer to exact)."),
    float32: bool = typer.Option(False, "--float32", help="Keep the weights in float32 (twice the size)."),
    force: bool = typer.Option(False, "--force", help="Replace a full run in DEST (its checkpoints are deleted)."),
) -> None:
    """Copy a run's config and metrics with a compact latest.pt (float16 policies, normalisers, lr) into DEST.

    `warpduel pretrain|transfer --run-dir DEST --resume` continues it with fresh worlds; `transfer
    --from DEST` and `track DEST` read it like a run directory.
    """
    from warpduel.campaign import pack

    written = pack(run_dir, dest, keep_optimizer=optimizer, half=not float32, force=force)
    total = sum(written.values())
    console.print(f"packed {run_dir} into {dest}: " + ", ".join(f"{k} {v / 1e6:.1f} MB" for k, v in written.items())
                  + f" ({total / 1e6:.1f} MB)")


@campaign_app.command("players")
def players_command(
    run_dir: Path = typer.Argument(..., help="A transfer run directory or campaign store (checkpoints/latest.pt)."),
    dest: Path = typer.Option(None, "--out", "-o",
                              help="Folder for the player files (default: RUN_DIR/checkpoints, where a live run keeps them)."),
) -> None:
    """Write player_red.pt / player_blue.pt from a transfer run's or store's latest checkpoint.

    A store keeps only the learners in its compact latest.pt: these are the files `fight` and `eval` play.
    """
    from warpduel.transfer import export_players

    for path in export_players(run_dir, dest):
        console.print(f"wrote {path}", soft_wrap=True, markup=False)

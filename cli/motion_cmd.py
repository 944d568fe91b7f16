"""``warpduel motion ...``: inspect, preview and import motion capture."""

from __future__ import annotations

import typer

motion_app = typer.Typer(help="Inspect, preview and import motion capture (BVH, ASF/AMC) for the character.",
                         no_args_is_help=True)

"""Options that several commands share, defined once (typer's ``Annotated`` form): a command names
the type, and gives the default in its own signature."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from warpduel import sports

Sport = Annotated[str, typer.Option(help=sports.help_text())]
Device = Annotated[Optional[str], typer.Option(help="cpu or cuda:N (default: the GPU when present, else cpu).")]
SEED_RANGE = {"min": 0, "max": 2**31 - 1}  # what Warp, torch and numpy all take as a seed

"""The training stages, listed once: what `bench --train --stages` accepts and times, with the
characters each stage's worlds hold (docs/training.md)."""

from __future__ import annotations

from dataclasses import dataclass

from warpduel.errors import WarpduelError


@dataclass(frozen=True)
class Stage:
    name: str
    players: int  # characters per world
    what: str  # one line for help texts


STAGES: dict[str, Stage] = {s.name: s for s in (
    Stage("pretrain", 1, "imitation of the motion clips by one character (paper §4.2)"),
    Stage("transfer", 2, "two-player self-play from the imitation policy's motor decoder (paper §4.4)"),
)}


def parse_stages(text: str) -> tuple[str, ...]:
    """``"pretrain,transfer"`` → the stage names, in the order given; each known and named once."""
    chosen = tuple(x.strip() for x in text.split(",") if x.strip())
    if not chosen or any(x not in STAGES for x in chosen) or len(set(chosen)) < len(chosen):
        raise WarpduelError(f"--stages takes {' and/or '.join(STAGES)}, comma-separated, got {text!r}")
    return chosen

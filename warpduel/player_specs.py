"""Which player files a ``warpduel eval`` argument names: a player file, or a folder of them.

A transfer with ``keep_players_every`` keeps past players as
``RUN/checkpoints/players/ITERATION/player_SEAT.pt`` (docs/training.md#keeping-past-players);
self-play metrics stay flat while bouts change, so the best iteration is found by bouting them.
These folders may be passed whole instead of one file at a time:

* a run directory: its kept players, or, if it kept none, its latest ones;
* its ``checkpoints/players`` folder: every kept iteration;
* one iteration's folder (``checkpoints/players/1320``) or ``checkpoints/``: the players in it.

Each player found in a folder is named ``SEAT@ITERATION`` (``red@1320``; ``red@latest`` for a
run's latest), prefixed with its run's name when folders of several runs are given, so the table says
which iteration is which rather than ``player_red#7``.
"""

from __future__ import annotations

from pathlib import Path

from warpduel.errors import WarpduelError
from warpduel.learn.rundir import KEPT_PLAYERS

PLAYER_GLOB = "player_*.pt"


def _seat(path: Path) -> str:
    return path.stem.removeprefix("player_")


def _iteration_folders(kept: Path) -> list[Path]:
    folders = [d for d in kept.iterdir() if d.is_dir() and d.name.isdigit() and any(d.glob(PLAYER_GLOB))]
    return sorted(folders, key=lambda d: int(d.name))


def _players_in_folder(folder: Path) -> list[tuple[Path, str]]:
    """(file, SEAT@ITERATION) for every player a folder holds, oldest iteration first."""
    checkpoints = folder / "checkpoints"
    if (checkpoints / KEPT_PLAYERS).is_dir() and _iteration_folders(checkpoints / KEPT_PLAYERS):
        return _players_in_folder(checkpoints / KEPT_PLAYERS)
    if checkpoints.is_dir() and any(checkpoints.glob(PLAYER_GLOB)):
        return _players_in_folder(checkpoints)
    found = [(f, f"{_seat(f)}@{folder.name if folder.name.isdigit() else 'latest'}")
             for f in sorted(folder.glob(PLAYER_GLOB))]
    for iteration in _iteration_folders(folder):
        found += [(f, f"{_seat(f)}@{iteration.name}") for f in sorted(iteration.glob(PLAYER_GLOB))]
    return found


def _run_name(folder: Path) -> str:
    """The run a folder belongs to: RUN for RUN, RUN/checkpoints, RUN/checkpoints/players[/N]."""
    parts = folder.resolve().parts
    for i in range(len(parts) - 1, 0, -1):
        if parts[i] == "checkpoints":
            return parts[i - 1]
    return parts[-1]


def expand(specs: list[str], baselines: tuple[str, ...] = ()) -> list[tuple[str, str | None]]:
    """(spec, name) per player: files and baselines as given (name None: the file's stem), folders
    expanded into their players. Raises a WarpduelError for a folder without players."""
    folders = [s for s in specs if s not in baselines and Path(s).is_dir()]
    out: list[tuple[str, str | None]] = []
    for spec in specs:
        if spec not in folders:
            out.append((spec, None))
            continue
        folder = Path(spec)
        found = _players_in_folder(folder)
        if not found:
            raise WarpduelError(f"no {PLAYER_GLOB} under {folder}",
                                hint="pass player files, a run directory, or its checkpoints/players folder; a "
                                     "transfer keeps past players with --set keep_players_every=N")
        prefix = f"{_run_name(folder)}/" if len({_run_name(Path(f)) for f in folders}) > 1 else ""
        out += [(str(f), prefix + name) for f, name in found]
    return out

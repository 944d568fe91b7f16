"""Which player files a ``warpduel eval`` argument names: a player file, or a folder of them.

A transfer with ``keep_players_every`` keeps past players as
``RUN/checkpoints/players/ITERATION/player_SEAT.pt`` (docs/training.md#keeping-past-players);
self-play metrics stay flat while bouts change, so the best iteration is found by bouting them.
These folders may be passed whole instead of one file at a time:

* a run directory: every kept iteration, and its latest players unless they are the last kept ones
  (a run stopped by its time limit rarely stops on a kept iteration);
* its ``checkpoints/players`` folder: every kept iteration;
* one iteration's folder (``checkpoints/players/1320``), ``checkpoints/`` (the latest players) or
  ``checkpoints/best`` (the players of the best in-training evaluation, ``SEAT@best``).

Each player found in a folder is named ``SEAT@ITERATION`` (``red@1320``; ``red@latest`` for a
run's latest), prefixed with as much of its run's path as tells the runs apart when folders of
several runs are given, so the table says which iteration is which rather than ``player_red#7``.
A file named twice (a run and one of its iterations, say) plays once.
"""

from __future__ import annotations

import filecmp
from pathlib import Path

from warpduel.errors import WarpduelError
from warpduel.learn.checkpoint import is_compact
from warpduel.learn.rundir import BEST_PLAYERS, KEPT_PLAYERS

PLAYER_GLOB = "player_*.pt"
LATEST = "latest"


def _seat(path: Path) -> str:
    return path.stem.removeprefix("player_")


def _named(folder: Path, label: str) -> list[tuple[Path, str]]:
    return [(f, f"{_seat(f)}@{label}") for f in sorted(folder.glob(PLAYER_GLOB))]


def _kept(folder: Path) -> list[tuple[Path, str]]:
    """The players of every iteration folder under ``folder``, oldest first."""
    if not folder.is_dir():
        return []
    iterations = sorted((d for d in folder.iterdir() if d.is_dir() and d.name.isdigit()), key=lambda d: int(d.name))
    return [p for d in iterations for p in _named(d, d.name)]


def _run_players(run: Path) -> list[tuple[Path, str]]:
    kept = _kept(run / "checkpoints" / KEPT_PLAYERS)
    last_iteration = kept[-1][0].parent if kept else None
    last = {_seat(f): f for f, _ in kept if f.parent == last_iteration}
    latest = [(f, n) for f, n in _named(run / "checkpoints", LATEST)
              if not (_seat(f) in last and filecmp.cmp(f, last[_seat(f)], shallow=False))]
    return kept + latest


def _folder_players(folder: Path) -> list[tuple[Path, str]]:
    """(file, SEAT@ITERATION) for every player ``folder`` (resolved) holds."""
    if (folder / "checkpoints").is_dir():
        return _run_players(folder)
    label = LATEST if folder.name == "checkpoints" else folder.name
    return _named(folder, label) + _kept(folder)


def _run_root(folder: Path) -> Path:
    """The run a folder belongs to: itself, or the run above its checkpoints[/players[/N]]."""
    parts = folder.parts
    if folder.name.isdigit() and parts[-3:-1] == ("checkpoints", KEPT_PLAYERS):
        return folder.parents[2]
    if parts[-2:] in (("checkpoints", KEPT_PLAYERS), ("checkpoints", BEST_PLAYERS)):
        return folder.parents[1]
    if folder.name == "checkpoints" and not (folder / "checkpoints").is_dir():
        return folder.parent
    return folder


def _prefixes(roots: list[Path]) -> dict[Path, str]:
    """The shortest trailing part of each run's path that no other run shares ('' for one run)."""
    unique = sorted(set(roots))
    if len(unique) < 2:
        return {r: "" for r in unique}
    for k in range(1, max(len(r.parts) for r in unique) + 1):
        tails = {r: "/".join(r.parts[-k:]) for r in unique}
        if len(set(tails.values())) == len(unique):
            return {r: t + "/" for r, t in tails.items()}
    return {r: str(r) + "/" for r in unique}


def expand(specs: list[str]) -> list[tuple[str, str | None]]:
    """(spec, name) per player: files as given (name None: the file's stem) and folders expanded
    into their players, each file once. Raises a WarpduelError for a folder without players."""
    folders = {s: Path(s).resolve() for s in specs if Path(s).is_dir()}
    prefix = _prefixes([_run_root(f) for f in folders.values()])
    out: list[tuple[str, str | None]] = []
    seen: set[Path] = set()
    for spec in specs:
        if spec not in folders:
            if Path(spec).resolve() not in seen:
                seen.add(Path(spec).resolve())
                out.append((spec, None))
            continue
        found = _folder_players(folders[spec])
        if not found:
            if is_compact(folders[spec] / "checkpoints" / "latest.pt"):  # a campaign store: learners only
                raise WarpduelError(f"no {PLAYER_GLOB} under {spec}",
                                    hint=f"a campaign store keeps no player files: `warpduel campaign players {spec}` "
                                         "writes them from its latest.pt")
            raise WarpduelError(f"no {PLAYER_GLOB} under {spec}",
                                hint="pass player files, a run directory, or its checkpoints/players folder; a "
                                     "transfer keeps past players with --set keep_players_every=N")
        for f, name in found:
            if f.resolve() not in seen:
                seen.add(f.resolve())
                out.append((str(f), prefix[_run_root(folders[spec])] + name))
    return out

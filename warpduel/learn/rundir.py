"""A training run's directory: resolved config, per-iteration metrics, TensorBoard events.

    RUN_DIR/config.toml        the resolved configuration (every number the run used; format_version first)
    RUN_DIR/metrics.jsonl      one JSON object per iteration
    RUN_DIR/tb/                TensorBoard events (same scalars as metrics.jsonl)
    RUN_DIR/checkpoints/       written by warpduel.learn.checkpoint
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

import tomli_w

from warpduel.errors import WarpduelError
from warpduel.formats import stamped

# checkpoints/KEPT_PLAYERS/ITERATION/player_SEAT.pt: past players a transfer keeps (keep_players_every)
KEPT_PLAYERS = "players"
# checkpoints/BEST_PLAYERS/: the players of a transfer's best evaluation (warpduel.learn.bout_eval)
BEST_PLAYERS = "best"


def config_to_dict(cfg: Any) -> Any:
    """Dataclasses → plain dicts that TOML can hold (tuples become lists, None is dropped)."""
    if dataclasses.is_dataclass(cfg):
        out = {}
        for f in dataclasses.fields(cfg):
            value = getattr(cfg, f.name)
            if value is None:
                continue
            if "sections" in f.metadata:  # named sections, each a table at this level ([boxing])
                out.update({str(k): config_to_dict(v) for k, v in value.items()})
            else:
                out[f.name] = config_to_dict(value)
        return out
    if isinstance(cfg, dict):
        return {str(k): config_to_dict(v) for k, v in cfg.items() if v is not None}
    if isinstance(cfg, (list, tuple)):
        return [config_to_dict(v) for v in cfg]
    if isinstance(cfg, Path):
        return str(cfg)
    return cfg


class RunDir:
    """Create a fresh run directory, or reopen one to resume (metrics are appended)."""

    def __init__(self, path: str | Path, resume: bool = False, tensorboard: bool = True, lock=None):
        """``lock``: the directory's lock, taken already by :func:`_lock_run` (before building worlds)."""
        self.path = Path(path)
        self.checkpoints = self.path / "checkpoints"
        if lock is None:
            self.check(self.path, resume)
        if not resume and self.path.is_dir() and self.is_unstarted(self.path):
            for p in self.path.iterdir():  # an earlier start that saved nothing (the lock file stays: ours now)
                if p.name != ".lock" or lock is None:
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
        self.checkpoints.mkdir(parents=True, exist_ok=True)
        self._lock = lock if lock is not None else _lock_run(self.path)
        self._writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(log_dir=str(self.path / "tb"))

    @staticmethod
    def check(path: Path, resume: bool) -> None:
        """Fail before any work if the directory cannot be used this way; creates nothing.
        A run that never reached its first checkpoint (killed while starting) holds nothing to
        keep: a fresh start reuses it, and --resume says so."""
        path = Path(path)
        if resume:
            if not (path / "config.toml").is_file():
                raise WarpduelError(f"{path}: nothing to resume (no config.toml)",
                                    hint="drop --resume to start a new run")
            if RunDir.is_unstarted(path):
                raise WarpduelError(f"{path}: nothing to resume: the run stopped before its first checkpoint, "
                                    "so nothing was saved",
                                    hint=f"run the same command without --resume: it starts afresh in {path}")
        elif path.exists() and not path.is_dir():
            raise WarpduelError(f"{path}: a file, not a run directory", hint="choose another --run-dir")
        elif RunDir.is_unstarted(path):
            holder = _lock_holder(path)
            if holder is not None:  # a run still starting (before its first checkpoint) is not ours to clear
                raise WarpduelError(f"{path}: run directory is in use by {holder}",
                                    hint="wait for it to finish, or stop it, or choose another --run-dir")
        elif path.exists() and any(path.iterdir()):
            if not (path / ".lock").exists() and not (path / "checkpoints").is_dir():
                raise WarpduelError(f"{path}: holds files no run wrote ({', '.join(sorted(p.name for p in path.iterdir())[:4])})",
                                    hint="a run needs a new or empty --run-dir (--config may point into it)")
            raise WarpduelError(f"{path}: run directory already holds a run",
                                hint="pass --resume to continue it, or choose another --run-dir")

    @staticmethod
    def is_unstarted(path: Path) -> bool:
        """Only what a run writes before its first checkpoint (config, empty logs, TensorBoard),
        and a run did write it (its lock file): a user's own config.toml there is not ours to delete."""
        ours = {".lock", "config.toml", "metrics.jsonl", "warm_start.jsonl", "tb", "checkpoints", "decoder_source.pt"}
        names = {p.name for p in path.iterdir()} if path.is_dir() else None
        if names is None or not {n for n in names if not _is_temporary(n)} <= ours:
            return False
        if ".lock" not in names:
            return False
        ckpts = path / "checkpoints"
        # an evaluation's best players (transfer's eval.keep_best) can come before the first
        # checkpoint, and so can metrics rows (every iteration logs one, checkpoints come every
        # checkpoint_every) and the temporary file of a checkpoint cut short: without a checkpoint
        # the run cannot resume, so none of them makes it a started run
        saved = ckpts.is_dir() and any(p.name != BEST_PLAYERS and not _is_temporary(p.name) for p in ckpts.iterdir())
        return not saved

    def write_config(self, cfg: Any) -> Path:
        from warpduel.atomic import atomic_output

        target = self.path / "config.toml"
        with atomic_output(target) as tmp:
            Path(tmp).write_text(tomli_w.dumps(stamped(config_to_dict(cfg))))
        return target

    def log(self, iteration: int, metrics: dict[str, float]) -> None:
        row = {"iteration": int(iteration), **{k: strict_json(_plain(v)) for k, v in metrics.items()}}
        with open(self.path / "metrics.jsonl", "a") as f:
            f.write(json.dumps(row, allow_nan=False) + "\n")
        if self._writer is not None:
            for k, v in row.items():
                if k != "iteration" and isinstance(v, (int, float)) and math.isfinite(v):
                    self._writer.add_scalar(k, v, iteration)
            self._writer.flush()

    def truncate_metrics(self, last_iteration: int) -> dict:
        """On resume, drop rows written after the checkpoint so the log has no duplicates; returns
        the last row kept ({} if none)."""
        from warpduel.atomic import atomic_output

        path = self.path / "metrics.jsonl"
        if not path.exists():
            return {}
        rows, torn, past = [], 0, 0
        for line in path.read_text(errors="replace").splitlines():
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                keep = row["iteration"] <= last_iteration
            except (json.JSONDecodeError, KeyError, TypeError):
                torn += 1  # a row cut short by a kill or a full disk while it was appended
                continue
            if keep:
                rows.append(line)
            else:
                past += 1
        import warnings

        if torn:
            warnings.warn(f"{path}: dropped {torn} unreadable row(s) (a write cut short); the checkpoint is intact",
                          stacklevel=2)
        if past:  # rows are written before their checkpoint: a stop between them leaves rows past it
            warnings.warn(f"{path}: dropped {past} row(s) after iteration {last_iteration}, the checkpoint's; "
                          "those iterations are trained again", stacklevel=2)
        with atomic_output(path) as tmp:
            Path(tmp).write_text("".join(r + "\n" for r in rows))
        return json.loads(rows[-1]) if rows else {}

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        if not self._lock.closed:
            self._lock.close()  # releases the lock


def _lock_run(path: Path):
    """One process per run directory: a second ``--resume`` of a running run is refused, naming
    the holder. The OS drops the lock when the holder exits, however it exits."""
    import fcntl
    import socket

    f = open(path / ".lock", "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.seek(0)
        holder = f.read().strip() or "another process"
        f.close()
        raise WarpduelError(f"{path}: run directory is in use by {holder}",
                            hint="wait for it to finish, or stop it (Ctrl-C / SIGTERM save a checkpoint)") from None
    f.seek(0)
    f.truncate()
    f.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
    f.flush()
    return f


def _is_temporary(name: str) -> bool:
    """warpduel.atomic's temporary sibling of a file being written (``.NAME.XXXX.tmp``)."""
    return name.startswith(".") and name.endswith(".tmp")


def _lock_holder(path: Path) -> str | None:
    """Who holds the run's lock now (None: nobody); takes nothing."""
    import fcntl

    try:
        f = open(path / ".lock")
    except OSError:
        return None
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return f.read().strip() or "another process"
        fcntl.flock(f, fcntl.LOCK_UN)
    return None


def _plain(v):
    if hasattr(v, "item"):
        return v.item()
    return v


def strict_json(v):
    """``v`` with every NaN / infinity as None: strict JSON writes an undefined value as null (a
    bare NaN, Python's default, is refused by other languages' parsers). Readers take null, and the
    NaN of older files, as "undefined"."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: strict_json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [strict_json(x) for x in v]
    return v


def read_metrics(path: str | Path) -> list[dict]:
    path = Path(path)
    file = path / "metrics.jsonl" if path.is_dir() else path
    if not file.is_file():
        raise WarpduelError(f"{path}: no metrics.jsonl", hint="point at a run directory made by pretrain/transfer")
    rows = []
    text = file.read_text(errors="replace")
    lines = text.splitlines()
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if n == len(lines) and not text.endswith("\n"):
                break  # the last row cut short by a kill or a full disk while it was appended (as --resume drops it)
            raise WarpduelError(f"{file}:{n}: not a JSON line") from None
    if not rows:
        raise WarpduelError(f"{file}: no iterations logged yet")
    return rows

"""Room on disk for the next checkpoint, checked before the iterations it would save are trained:
a disk that cannot take the checkpoint stops the run while the last one on disk is its newest
work, instead of after ``checkpoint_every`` iterations that were bound to be lost.

What a checkpoint writes is learnt from the save itself (every file under ``checkpoints/`` that
it creates or rewrites: ``latest.pt``, a pretraining ``iter_N.pt`` and ``decoder.pt``, a
transfer's player files...), so no stage has to declare its files; before the first save of a
process it is estimated from the state the checkpoint will hold."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from warpduel.atomic import free_bytes, megabytes

# Beside the checkpoint files: a metrics row, TensorBoard events, the evaluator's best/ record.
SLACK_BYTES = 16 << 20
# An atomic write holds the new file beside the old until the rename, and a save may grow (a pool
# snapshot joins, a kept player folder): a margin on what the last save wrote.
MARGIN = 1.25


def state_bytes(obj: Any) -> int:
    """The bytes of the tensors and arrays in a (nested) state dict: what ``torch.save`` writes, to
    within its small per-entry overhead."""
    if isinstance(obj, torch.Tensor):
        return obj.numel() * obj.element_size()
    if isinstance(obj, np.ndarray):
        return obj.nbytes
    if isinstance(obj, dict):
        return sum(state_bytes(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(state_bytes(v) for v in obj)
    return 0


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    """path -> (size, mtime_ns) of every file under ``folder`` (none if it does not exist yet)."""
    found = {}
    for root, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(root, name)
            try:
                st = os.stat(path)
            except FileNotFoundError:  # a temporary file renamed away while walking
                continue
            found[path] = (st.st_size, st.st_mtime_ns)
    return found


class CheckpointRoom:
    """``check()`` before a checkpoint's iterations returns why that checkpoint would not fit (or
    None); ``measured(save)`` wraps each save a checkpoint makes, so that a check knows what the
    last checkpoint wrote."""

    def __init__(self, folder: Path, first_estimate: Callable[[], int]):
        self.folder = Path(folder)
        self._first_estimate = first_estimate
        self.save_bytes: int | None = None  # what the last checkpoint wrote, once one ran in this process
        self._written = 0  # by the saves of the checkpoint under way (latest.pt, then the stage's files)

    def need_bytes(self) -> int:
        written = self.save_bytes if self.save_bytes is not None else self._first_estimate()
        return int(written * MARGIN) + SLACK_BYTES

    def check(self) -> str | None:
        if self._written:
            self.save_bytes, self._written = self._written, 0
        free = free_bytes(self.folder)  # a fresh run's checkpoints/ comes at its first save
        need = self.need_bytes()
        if free >= need:
            return None
        return f"{self.folder}: {megabytes(free)} free on its disk, and a checkpoint needs about {megabytes(need)}"

    def measured(self, save: Callable[[], None]) -> Callable[[], None]:
        def save_and_measure() -> None:
            before = _files(self.folder)
            save()
            after = _files(self.folder)
            self._written += sum(size for path, (size, mtime) in after.items() if before.get(path) != (size, mtime))
        return save_and_measure


def first_checkpoint_estimate(parts: dict[str, Any]) -> int:
    """Before any save: the state a checkpoint will hold — with the optimiser moments that do not
    exist before the first update (two per parameter: Adam's) — twice: a stage may write a second
    full file beside ``latest.pt``, as pretraining's ``iter_N.pt``; player and decoder files are smaller."""
    held = state_bytes({name: part.state_dict() for name, part in parts.items()})
    to_come = 0
    for part in parts.values():
        optimizer = getattr(part, "optimizer", None)
        if isinstance(optimizer, torch.optim.Optimizer):
            to_come += sum(2 * p.numel() * p.element_size() for group in optimizer.param_groups
                           for p in group["params"] if not optimizer.state.get(p))
    return 2 * (held + to_come)

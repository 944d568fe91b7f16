"""The iteration loop pretrain and transfer share: time each iteration, add metrics, checkpoint,
log, report progress, and keep a checkpoint when the user presses Ctrl-C."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import torch

from warpduel.errors import WarpduelError


def latest_checkpoint(ckpt_dir: Path, rank: int, world_size: int) -> Path:
    """Each rank keeps its own latest state under DD-PPO (its worlds and exploration differ)."""
    return ckpt_dir / ("latest.pt" if world_size == 1 else f"latest.rank{rank}.pt")


def start_or_resume(trainer, run, latest: Path, resume: bool, cfg) -> None:
    """Resume: load ``latest`` and drop metrics logged after it; fresh: write the config."""
    if resume:
        if not latest.is_file():
            raise WarpduelError(f"{latest}: no checkpoint to resume from")
        trainer.load(latest)
        if run is not None:
            run.truncate_metrics(trainer.iteration)
    elif run is not None:
        run.write_config(cfg)


def run_iterations(trainer, *, total: int, samples_per_iter: int, checkpoint_every: int, device: torch.device,
                   save_latest: Callable[[], None], save_extra: Callable[[], None],
                   extra_metrics: Callable[[dict], None], log: Callable[[int, dict], None] | None,
                   on_iteration: Callable[[int, dict], None] | None) -> dict:
    """Train until ``trainer.iteration == total``; returns the last iteration's metrics.

    ``save_latest`` runs on every rank (each keeps its own exploration state); ``save_extra``,
    ``log`` and ``on_iteration`` are given only on rank 0 (pass no-ops / None elsewhere)."""
    metrics: dict = {}
    try:
        while trainer.iteration < total:
            t0 = time.perf_counter()
            metrics = trainer.train_iteration()
            if device.type == "cuda":
                torch.cuda.synchronize(device)  # honest samples/s: wait for the queued GPU work
            metrics["samples"] = float(trainer.iteration * samples_per_iter)
            metrics["samples_per_s"] = samples_per_iter / (time.perf_counter() - t0)
            extra_metrics(metrics)
            if trainer.iteration % checkpoint_every == 0 or trainer.iteration == total:
                save_latest()
                save_extra()
            if log is not None:
                log(trainer.iteration, metrics)
            if on_iteration is not None:
                on_iteration(trainer.iteration, metrics)
    except KeyboardInterrupt:
        # Ctrl-C: keep what was learnt. The iteration in progress is dropped; --resume redoes it.
        save_latest()
        raise
    return metrics

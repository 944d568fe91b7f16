"""The iteration loop pretrain and transfer share: time each iteration, add metrics, checkpoint,
log, report progress, and keep a checkpoint when the user presses Ctrl-C."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import torch

from warpduel.errors import WarpduelError


def latest_checkpoint(ckpt_dir: Path, rank: int, world_size: int) -> Path:
    """Each rank keeps its own latest state under DD-PPO (its worlds and exploration differ)."""
    return ckpt_dir / ("latest.pt" if world_size == 1 else f"latest.rank{rank}.pt")


def start_or_resume(trainer, run, latest: Path, resume: bool, cfg) -> tuple[float, float]:
    """Resume: load ``latest`` and drop metrics logged after it; fresh: write the config.
    Returns the training time (seconds) and samples already spent, from the log, so
    ``train_time_s`` and ``samples`` keep counting across resumed runs (whose rollout length may
    have changed on resume)."""
    if resume:
        loaded = _load_newest_readable(trainer, latest)
        if trainer.iteration > cfg.iterations:
            raise WarpduelError(f"--iterations {cfg.iterations} is fewer than the {trainer.iteration} this run has done",
                                hint=f"--iterations is the run's total: e.g. --iterations {trainer.iteration + 100}")
        if run is not None:
            last = run.truncate_metrics(trainer.iteration)
            # a checkpoint without its row (a run before rows were written first, killed between
            # them): say so, as the log then has a gap; a campaign store's log may be thinned on purpose
            from warpduel.learn.checkpoint import is_compact

            if last and int(last.get("iteration", 0)) < trainer.iteration and not is_compact(loaded):
                import warnings

                first = int(last["iteration"]) + 1
                span = f"{first}" if first == trainer.iteration else f"{first}–{trainer.iteration}"
                warnings.warn(f"{run.path / 'metrics.jsonl'}: no row for iteration {span} of the checkpoint "
                              "(stopped between the checkpoint and its row); the log has a gap there", stacklevel=2)
            # a campaign store keeps every 10th row: count the iterations after the last one kept
            counted = _defined(last.get("samples"))
            logged = int(last.get("iteration", 0)) if counted else 0
            samples = (last["samples"] if counted else 0.0) + (trainer.iteration - logged) * trainer.samples_per_iter
            spent = last.get("train_time_s")
            return float(spent if _defined(spent) else 0.0), float(samples)
    elif run is not None:
        run.write_config(cfg)
    return 0.0, 0.0


def _load_newest_readable(trainer, latest: Path) -> Path:
    """Load ``latest``; if it cannot be read (torn by a crash or a full disk), the newest readable
    ``iter_N.pt`` beside it, saying so: the run goes on from there instead of being refused.
    (DD-PPO's ``latest.rank{r}.pt`` has no per-rank fallback: iter_N.pt holds rank 0's state.)"""
    import warnings

    from warpduel.learn.checkpoint import UnreadableCheckpoint

    fallbacks = sorted(latest.parent.glob("iter_*.pt"), reverse=True) if latest.name == "latest.pt" else []
    if not latest.is_file() and not fallbacks:
        raise WarpduelError(f"{latest}: no checkpoint to resume from",
                            hint="start the run again without --resume")
    problem = "is missing"
    if latest.is_file():
        try:
            trainer.load(latest)
            return latest
        except UnreadableCheckpoint as e:
            if not fallbacks:
                raise
            problem = f"is not readable ({e.message.split(': ', 1)[-1]})"
    for older in fallbacks:
        try:
            trainer.load(older)
        except UnreadableCheckpoint:
            continue
        warnings.warn(f"{latest} {problem}; resuming from {older.name}, the newest readable checkpoint "
                      f"(iteration {trainer.iteration})", stacklevel=3)
        return older
    raise WarpduelError(f"{latest} {problem}, and none of the {len(fallbacks)} iter_N.pt checkpoints beside it "
                        "can be read either; there is nothing to resume from",
                        hint="start the run again without --resume in another --run-dir")


def _defined(v) -> bool:
    """A logged number: null (strict JSON's undefined) and an older log's NaN are not."""
    return isinstance(v, (int, float)) and math.isfinite(v)


def run_iterations(trainer, *, total: int, samples_per_iter: int, checkpoint_every: int, device: torch.device,
                   save_latest: Callable[[], None], save_extra: Callable[[], None],
                   extra_metrics: Callable[[dict], None], log: Callable[[int, dict], None] | None,
                   on_iteration: Callable[[int, dict], None] | None, time_limit_s: float | None = None,
                   time_offset_s: float = 0.0, samples_offset: float = 0.0,
                   evaluate: Callable[[int, dict], None] | None = None, room=None) -> dict:
    """Train until ``trainer.iteration == total`` or, with ``time_limit_s``, until the first
    iteration that ends past that many seconds (then checkpoint, so ``--resume`` chains runs that
    each fit a fixed time slot); returns the last iteration's metrics.

    ``save_latest`` runs on every rank (each keeps its own exploration state); ``save_extra``,
    ``log``, ``on_iteration`` and ``evaluate`` are given only on rank 0 (pass no-ops / None
    elsewhere). ``evaluate(iteration, metrics)`` may add to the row before it is logged; it runs
    after the waiting samples are learnt from, so it sees the players the checkpoint then saves.
    The row is logged before the checkpoint it describes. ``room`` (a CheckpointRoom) is asked
    before each checkpoint's iterations are trained whether the disk can take that checkpoint."""
    from warpduel.learn.signals import deferred_stop

    metrics: dict = {}
    start = time.perf_counter()
    whole = True  # False while an iteration is half done (its state must not be saved)
    window_starts = True  # the next iteration is the first one after a checkpoint (or of this process)
    with deferred_stop() as stop:
        try:
            while trainer.iteration < total:
                if window_starts and room is not None:
                    _refuse_a_checkpoint_that_would_not_fit(trainer, room, device)
                window_starts = False
                t0 = time.perf_counter()
                whole = False
                metrics = trainer.train_iteration()
                whole = True
                if device.type == "cuda":
                    torch.cuda.synchronize(device)  # honest samples/s: wait for the queued GPU work
                samples_offset += samples_per_iter
                metrics["samples"] = float(samples_offset)
                metrics["samples_per_s"] = samples_per_iter / (time.perf_counter() - t0)
                # wall clock of training (not world building / compiling), summed over resumed runs
                metrics["train_time_s"] = time_offset_s + time.perf_counter() - start
                extra_metrics(metrics)
                late = time_limit_s is not None and time.perf_counter() - start > time_limit_s
                halt = _any_rank(trainer.comm, late or stop.requested, device) \
                    if time_limit_s is not None or trainer.comm.world_size > 1 or stop.requested else False
                checkpoint = trainer.iteration % checkpoint_every == 0 or trainer.iteration == total or halt
                if checkpoint:
                    whole = False  # a save trains first (ppo.overlap_update learns from the waiting samples)
                    trainer.flush()  # so that the evaluation sees the players the checkpoint saves
                    whole = True
                if evaluate is not None:
                    evaluate(trainer.iteration, metrics)
                # the row before its checkpoint: a kill between them leaves a row past the
                # checkpoint, which --resume drops (and recomputes), never a checkpoint without its row
                if log is not None:
                    log(trainer.iteration, metrics)
                if checkpoint:
                    whole = False
                    save_latest()
                    save_extra()
                    whole = True
                    window_starts = True
                if on_iteration is not None:
                    on_iteration(trainer.iteration, metrics)
                if halt:
                    break
        except KeyboardInterrupt:
            # A second Ctrl-C mid-iteration: the checkpoint on disk (the last whole one) stays.
            if whole:
                save_latest()
            raise
        if stop.requested:
            raise KeyboardInterrupt  # saved above; the CLI says where and how to resume
    return metrics


def _refuse_a_checkpoint_that_would_not_fit(trainer, room, device: torch.device) -> None:
    """Stop before training iterations whose checkpoint the disk cannot take (every rank at once)."""
    short = room.check()
    if trainer.comm.world_size > 1 and _any_rank(trainer.comm, short is not None, device):
        short = short or "another rank's disk cannot take its checkpoint"
    if short is None:
        return
    done = trainer.iteration
    saved = (f"stopped before iteration {done + 1}; iteration {done} is saved, so nothing was lost" if done
             else "stopped before the first iteration, so nothing was lost")
    raise WarpduelError(f"{short}; {saved}",
                        hint="free some space (or move the run) and continue with --resume" if done
                        else "free some space or choose a --run-dir on another disk")


def _any_rank(comm, mine: bool, device: torch.device) -> bool:
    """Whether ``mine`` holds on any rank (under DD-PPO clocks and disks differ slightly: every rank
    stops once any rank is out of time or room)."""
    flag = torch.tensor([float(mine)], device=device)
    comm.all_reduce_sum_(flag)
    return bool(flag.item() > 0)

"""The training runner both stages use (rsl_rl's OnPolicyRunner is the model).

A stage (pretraining, transfer) builds its env and trainer; the runner does everything around
them the same way for both: take the saved settings of a resumed run, check the run directory
before any work, join the DD-PPO process group, seed this rank, open the run directory once the
worlds are built (so a failed start leaves nothing behind), resume or write the config, run the
iterations with checkpoints, and close the run directory whatever happens::

    cfg = resumed_config(cfg, run_dir, resume, config_from_toml)
    with Runner(cfg, run_dir, device=device, resume=resume) as runner:
        env = ...(seed=runner.seed, device=runner.device)
        runner.open_run_dir()
        trainer = ...
        metrics = runner.train(trainer, save_extra=..., extra_metrics=...)

Under torchrun each rank simulates its own worlds (seeded seed + rank) and keeps its own
``latest.rank{r}.pt``; rank 0 writes the run directory and logs.
"""

from __future__ import annotations

import dataclasses
import functools
import shutil
from pathlib import Path
from typing import Any, Callable

import torch

from warpduel.errors import WarpduelError
from warpduel.learn.checkpoint_room import CheckpointRoom, first_checkpoint_estimate
from warpduel.learn.loop import latest_checkpoint, run_iterations, start_or_resume
from warpduel.learn.rundir import RunDir, _lock_run, config_to_dict


# What a resumed run may change: how it learns from here on, not what it simulates or the shape
# of what it saved (worlds, sport, policy, physics, seed stay as saved). The transfer schedule only
# says which iterations train the decoder: a campaign may, e.g., freeze a drifting decoder from here.
# The in-training evaluation only plays bouts beside the training (transfer's [eval]).
# (and each registered sport's rules section, [boxing] / [fencing]: see resumable_changes)
RESUMABLE_CHANGES = ("ppo", "checkpoint_every", "keep_players_every", "schedule", "eval")
# Fields of the other sections that do not change what is simulated: how many cores step it.
RESUMABLE_FIELDS = {"sim": ("cpu_threads",)}


def resumable_changes() -> tuple[str, ...]:
    """The settings a resumed run may change: :data:`RESUMABLE_CHANGES` and every sport's rules."""
    from warpduel import sports

    return RESUMABLE_CHANGES + sports.names()


def _changes_only_free_fields(saved: Any, changed: Any, section: str) -> bool:
    free = RESUMABLE_FIELDS.get(section)
    if not free:
        return False
    before, after = getattr(saved, section), getattr(changed, section)
    return dataclasses.replace(after, **{f: getattr(before, f) for f in free}) == before


def resumed_config(cfg: Any, run_dir: str | Path, resume: bool, read: Callable[[Path], Any],
                   changes: dict | None = None, apply: Callable[[Any, dict, str], Any] | None = None,
                   also: tuple[str, ...] = ()) -> Any:
    """A resumed run keeps its saved settings; the iteration budget may grow, and ``changes`` (a
    nested mapping, e.g. {"ppo": {"lr": 1e-5}} from --set / --config) may change the sections in
    :data:`RESUMABLE_CHANGES` and ``also``; anything else is refused with the reason."""
    if not resume:
        return cfg
    path = Path(run_dir) / "config.toml"
    if not path.is_file():
        raise WarpduelError(f"{run_dir}: nothing to resume (no config.toml)", hint="drop --resume to start a new run")
    saved = dataclasses.replace(read(path), iterations=cfg.iterations)
    changes = dict(changes or {})
    for flag, (setting, value) in changes.pop("_fixed", {}).items():
        if setting in also:  # a flag for a setting this resume may change is a change like --set's
            changes.setdefault(setting, value)
            continue
        was = functools.reduce(getattr, setting.split("."), saved)
        if was != value:
            raise WarpduelError(f"--resume continues {run_dir} with its saved settings: {flag} was {was!r}, "
                                f"not {value!r}", hint="drop it, or start a new run in another --run-dir")
    changes.pop("iterations", None)  # the budget may grow: cfg.iterations already holds the winner
    # a --config / --set that repeats a saved value changes nothing (e.g. resuming with the run's own TOML)
    trials = {k: apply(saved, {k: v}, "--resume changes") for k, v in changes.items()}  # each change alone
    changes = {k: v for k, v in changes.items() if trials[k] != saved}
    if not changes:
        return saved
    fixed = sorted(k for k in set(changes) - set(resumable_changes()) - set(also)
                   if not _changes_only_free_fields(saved, trials[k], k))
    if fixed:
        raise WarpduelError(f"--resume keeps {', '.join(fixed)} as {run_dir} saved them",
                            hint=f"a resumed run may change {', '.join(resumable_changes() + also)}, "
                                 + ", ".join(f"{k}.{f}" for k, fs in RESUMABLE_FIELDS.items() for f in fs)
                                 + "; start a new run for the rest")
    return apply(saved, changes, "--resume changes")


def saved_setting(run_dir: Path, keys: tuple[str, ...]) -> Any:
    """A value from the run's config.toml as the run saved it (None where it has none)."""
    import tomllib

    try:
        return functools.reduce(lambda d, k: d.get(k) if isinstance(d, dict) else None, keys,
                                tomllib.loads((run_dir / "config.toml").read_text()))
    except (OSError, tomllib.TOMLDecodeError):
        return None


class Runner:
    def __init__(self, cfg: Any, run_dir: str | Path, *, device: str = "cpu", resume: bool = False,
                 resume_changes: dict | None = None):
        from warpduel.learn.distributed import Communicator, init_distributed, rank_seed, seed_everything

        self.cfg, self.resume = cfg, resume
        # a new learning rate given on resume restarts there (the saved optimiser state holds the old one)
        self._new_lr = resume and "lr" in ((resume_changes or {}).get("ppo") or {}) and \
            saved_setting(Path(run_dir), ("ppo", "lr")) != cfg.ppo.lr
        self.run_path = Path(run_dir)
        self.ctx = init_distributed(device=device)
        self.comm = Communicator()
        if torch.device(self.ctx.device).type == "cpu":  # the update on the cores the physics uses
            from warpduel.learn import cpu_threads

            cpu_threads.configure(cfg.sim.cpu_threads or max(1, cpu_threads.available_cores() // self.ctx.world_size))
        RunDir.check(self.run_path, resume)
        # the lock before the worlds are built (they take seconds to minutes): a second --resume of
        # a run in use is refused at once. A new directory is made only once the worlds are built.
        self._made_lock = not (self.run_path / ".lock").exists()
        self._lock = _lock_run(self.run_path) if self.is_main and self.run_path.is_dir() else None
        self.seed = rank_seed(cfg.seed, self.ctx.rank)
        seed_everything(self.seed)
        self.run: RunDir | None = None

    @property
    def device(self) -> str:
        return str(self.ctx.device)

    @property
    def is_main(self) -> bool:
        return self.ctx.rank == 0

    @property
    def checkpoints(self) -> Path:
        return self.run_path / "checkpoints"

    def open_run_dir(self, write_extra: Callable[[Path], None] = lambda path: None) -> None:
        """``write_extra(run_path)`` runs on rank 0 once the directory is open, before the other
        ranks go on (files of the stage's own, e.g. the decoder a transfer starts from)."""
        if self.is_main:
            self.run = RunDir(self.run_path, resume=self.resume, tensorboard=True, lock=self._lock)
            if self.resume:
                self.run.write_config(self.cfg)  # settings changed on resume hold for the next one too
            write_extra(self.run_path)
        self.comm.barrier()

    def discard_run_dir(self) -> None:
        """Remove a fresh run that saved nothing (stopped before its first checkpoint), so it blocks
        neither a new start nor ``--resume`` in this directory."""
        if self.run is not None and not self.resume:
            self.run.close()
            self.run = None
            shutil.rmtree(self.run_path, ignore_errors=True)

    def train(self, trainer, *, save_extra: Callable[[], None] = lambda: None,
              extra_metrics: Callable[[dict], None] = lambda m: None,
              on_iteration: Callable[[int, dict], None] | None = None,
              time_limit_s: float | None = None, evaluate: Callable[[int, dict], None] | None = None) -> dict:
        """Resume ``trainer`` (or write the config), then iterate to ``cfg.iterations``; returns the
        last iteration's metrics. ``save_extra`` runs on rank 0 with every checkpoint, and
        ``evaluate(iteration, metrics)`` on rank 0 after every iteration (see run_iterations)."""
        latest = latest_checkpoint(self.checkpoints, self.ctx.rank, self.ctx.world_size)
        time_offset_s, samples_done = start_or_resume(trainer, self.run, latest, self.resume, self.cfg)
        if self._new_lr:
            trainer.set_lr(self.cfg.ppo.lr)
        config = config_to_dict(self.cfg)
        room = CheckpointRoom(self.checkpoints, lambda: first_checkpoint_estimate(trainer.parts()))
        return run_iterations(
            trainer, total=self.cfg.iterations, samples_per_iter=trainer.samples_per_iter,
            checkpoint_every=self.cfg.checkpoint_every, device=torch.device(trainer.env.device),
            save_latest=room.measured(lambda: trainer.save(latest, config=config)),
            save_extra=room.measured(save_extra) if self.is_main else (lambda: None), extra_metrics=extra_metrics,
            log=self.run.log if self.run is not None else None,
            on_iteration=on_iteration if self.is_main else None,
            evaluate=evaluate if self.is_main else None,
            time_limit_s=time_limit_s, time_offset_s=time_offset_s, samples_offset=samples_done, room=room)

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc) -> None:
        if self.run is not None:
            self.run.close()
        elif self._lock is not None and not self._lock.closed:
            # stopped before the directory was opened: leave it as it was
            if self._made_lock:
                (self.run_path / ".lock").unlink(missing_ok=True)
            self._lock.close()
        from warpduel.learn.distributed import shutdown

        shutdown(wait_for_peers=exc[0] is None)  # torchrun ranks leave together (a no-op in one process)

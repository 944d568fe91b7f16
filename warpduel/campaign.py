"""Compact run stores for a training campaign that continues across machines and sessions.

``pack`` turns a run directory into a small one that ``--resume`` continues: ``config.toml``, the
metrics, and a *compact* ``checkpoints/latest.pt`` holding only the learners — policies (weights and
observation normalisers), PPO's learning rate and minibatch generator, and Adam's moments only when
asked (they are twice the weights); weights as float16 unless asked (half the file, actions move
by ~1e-3 rad — a warm restart does not notice). The worlds, the collectors and the opponent pool start fresh
on resume: a compact resume is a warm restart of the learning, not a bit-exact continuation
(``latest.pt`` of a live run stays exact).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from warpduel.errors import WarpduelError
from warpduel.formats import stamped
from warpduel.learn.checkpoint import atomic_torch_save, read_checkpoint
from warpduel.learn.rundir import BEST_PLAYERS, KEPT_PLAYERS

RUN_FILES = ("config.toml", "metrics.jsonl", "warm_start.jsonl", "track.json", "decoder_source.pt")


def compact_payload(payload: dict, keep_optimizer: bool = False, half: bool = True) -> dict:
    """The learner-only part of a checkpoint payload (see the module docstring); ``half`` stores
    the network weights as float16 (normalisers and log-std stay float32), as shipped players are."""
    from warpduel.ship import _half

    state = {}
    for name, part in payload["state"].items():
        if name.startswith("policy"):
            state[name] = _half(part) if half else part
        elif name.startswith("ppo"):
            state[name] = {k: v for k, v in part.items() if keep_optimizer or k != "optimizer"}
    if not state:
        raise WarpduelError("the checkpoint holds no policy to keep")
    return stamped({**payload, "state": state, "compact": True})


def pack(run_dir: str | Path, dest: str | Path, *, keep_optimizer: bool = False, half: bool = True,
         force: bool = False) -> dict[str, int]:
    """Write the compact store of ``run_dir`` into ``dest``; returns {file: bytes}. ``dest`` is new
    or a store: a full run there (its own iteration checkpoints) is refused unless ``force``, since
    packing replaces its checkpoints; a run training in it (its lock held) is always refused."""
    from warpduel.learn.rundir import _lock_run

    src, out = Path(run_dir), Path(dest)
    latest = src / "checkpoints" / "latest.pt"
    if not (src / "config.toml").is_file() or not latest.is_file():
        raise WarpduelError(f"{src}: not a run directory with a checkpoint (config.toml, checkpoints/latest.pt)")
    if out.exists() and not out.is_dir():
        raise WarpduelError(f"{out}: a file, not a folder for the store")
    if out.resolve() == src.resolve():
        raise WarpduelError("pack into another directory than the run itself")
    # player files (`campaign players`) are derived from the store's latest.pt: not a run's own; replaced below
    own = sorted(p.name for p in (out / "checkpoints").glob("*.pt") if p.name != "latest.pt"
                 and not p.name.startswith("player_")) if (out / "checkpoints").is_dir() else []
    foreign = sorted(p.name for p in out.iterdir() if p.name not in STORE_ENTRIES) if out.is_dir() else []
    if foreign:
        raise WarpduelError(f"{out}: holds files that are not a store's ({', '.join(foreign[:3])}"
                            f"{', …' if len(foreign) > 3 else ''}); packing would mix the run in with them",
                            hint="pack into a new folder or an existing store")
    if own and not force:
        raise WarpduelError(f"{out}: holds a full run (checkpoints/{own[0]}, {len(own)} checkpoint files), not a "
                            f"store; packing would delete them", hint="pack into a new folder (is the order RUN_DIR "
                                                                      "DEST right?), or pass --force to replace it")
    payload = compact_payload(read_checkpoint(latest), keep_optimizer, half)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    lock = _lock_run(out)  # refuses a run training in DEST, and keeps one from starting mid-pack
    try:
        return _write_store(src, out, payload, half)
    finally:
        lock.close()


# what a store or a run directory holds; anything else in DEST is someone else's and is not packed over
STAGING = ".packing"
STORE_ENTRIES = set(RUN_FILES) | {"checkpoints", "tb", ".lock", STAGING}


def _write_store(src: Path, out: Path, payload: dict, half: bool) -> dict[str, int]:
    """Write every new file beside the old store first (``out/.packing``), then move them into
    place and only then remove what the old store had and the new one has not: a full disk or a
    kill while writing leaves the old store whole (a store is the campaign's only copy)."""
    from warpduel.atomic import atomic_output

    staging = out / STAGING
    shutil.rmtree(staging, ignore_errors=True)  # a pack killed before its moves
    written = {}
    try:
        (staging / "checkpoints").mkdir(parents=True)
        for name in RUN_FILES:
            if not (src / name).is_file():
                continue
            if name.endswith(".pt") and half:  # the starting decoder: only its description matters on resume
                from warpduel.ship import compact_checkpoint

                compact_checkpoint(src / name, staging / name)
            else:
                with atomic_output(staging / name) as tmp:
                    shutil.copyfile(src / name, tmp)
            written[name] = (staging / name).stat().st_size
        atomic_torch_save(payload, staging / "checkpoints" / "latest.pt")
        written["checkpoints/latest.pt"] = (staging / "checkpoints" / "latest.pt").stat().st_size
        written.update(_write_best(src, staging, half))
    except (OSError, WarpduelError) as e:
        shutil.rmtree(staging, ignore_errors=True)
        why = e.message if isinstance(e, WarpduelError) else (e.strerror or str(e))
        raise WarpduelError(f"{out}: cannot write the store ({why}); the store there is unchanged",
                            hint="free some disk space and pack again") from None
    # a store packed over keeps no best players of another run
    shutil.rmtree(out / "checkpoints" / BEST_PLAYERS, ignore_errors=True)
    if (staging / "checkpoints" / BEST_PLAYERS).is_dir():
        (out / "checkpoints" / BEST_PLAYERS).mkdir()
    for name in written:  # renames within one folder: atomic, and they need no space
        (staging / name).replace(out / name)
    for name in RUN_FILES:
        if name not in written:
            (out / name).unlink(missing_ok=True)  # a file of what was there before, not of this run
    for stale in (out / "checkpoints").glob("*.pt"):
        if stale.name != "latest.pt":
            stale.unlink()
    # past players a run resumed in DEST kept (transfer's keep_players_every): not part of a store
    shutil.rmtree(out / "checkpoints" / KEPT_PLAYERS, ignore_errors=True)
    shutil.rmtree(staging, ignore_errors=True)
    return written


def _write_best(src: Path, out: Path, half: bool) -> dict[str, int]:
    """The players of the run's best evaluation (transfer's eval.keep_best) and best.json: the
    store keeps them (two float16 players, ~2-3 MB each, as shipped ones are) because they are
    what a run is judged by, and best.json's score is what a resumed store must beat."""
    from warpduel.atomic import atomic_output

    kept, dest = src / "checkpoints" / BEST_PLAYERS, out / "checkpoints" / BEST_PLAYERS
    shutil.rmtree(dest, ignore_errors=True)  # a store packed over keeps no best of another run
    if not (kept / "best.json").is_file():
        return {}
    dest.mkdir(parents=True)
    written = {}
    for f in sorted(kept.glob("player_*.pt")) + [kept / "best.json"]:
        if f.suffix == ".pt" and half:
            from warpduel.ship import compact_checkpoint

            compact_checkpoint(f, dest / f.name)
        else:
            with atomic_output(dest / f.name) as tmp:
                shutil.copyfile(f, tmp)
        written[f"checkpoints/{BEST_PLAYERS}/{f.name}"] = (dest / f.name).stat().st_size
    return written


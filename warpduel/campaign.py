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
            ppo = {k: v for k, v in part.items() if keep_optimizer or k != "optimizer"}
            if "lr" not in ppo and "optimizer" in part:  # files from before PPO saved its lr
                ppo["lr"] = float(part["optimizer"]["param_groups"][0]["lr"])
            state[name] = ppo
    if not state:
        raise WarpduelError("the checkpoint holds no policy to keep")
    return {**payload, "state": state, "compact": True}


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


def keep_decoder(run_dir: str | Path, pretrain: str | Path, force: bool = False) -> Path:
    """Give a transfer run (or store) written before runs kept their starting decoder the decoder
    file ``--resume`` needs, from ``pretrain`` (a run, store, checkpoint or decoder.pt of the same
    sport, architecture and physics): the resumed weights come from the run's checkpoint, so only
    the decoder's shapes, noise, α / observation normalisation and physics matter. Refused when they
    do not fit the checkpoint."""
    import torch

    from warpduel.config import read_toml
    from warpduel.players import check_decoder, check_legacy_settings, read_decoder, resolve_decoder
    from warpduel.transfer import STARTING_DECODER, config_from_toml, physics_of_decoder

    run = Path(run_dir)
    if not (run / "config.toml").is_file():
        raise WarpduelError(f"{run}: not a transfer run directory (no config.toml)")
    # the two arguments swapped: a pretrain run's config would fail below as an unknown key
    if {"imitation", "motion"} & set(read_toml(run / "config.toml")):
        raise WarpduelError(f"{run}: a pretrain run, not a transfer run (the first argument is the transfer run "
                            f"to give a decoder, the second the pretrain run it comes from)",
                            hint=f"warpduel campaign keep-decoder TRANSFER_RUN {run}")
    if (run / STARTING_DECODER).is_file() and not force:
        raise WarpduelError(f"{run} already keeps the decoder it started from ({STARTING_DECODER})",
                            hint="--force replaces it (its provenance is then lost)")
    cfg = config_from_toml(run / "config.toml")
    latest = read_checkpoint(run / "checkpoints" / "latest.pt")
    path = resolve_decoder(pretrain)
    decoder = read_decoder(path)
    check_decoder(cfg.sport, Path(pretrain), decoder)
    check_legacy_settings(Path(pretrain), decoder, run)
    physics_of_decoder(cfg, Path(pretrain), decoder, resume=True)  # the run's saved physics must be the decoder's
    for name, part in latest["state"].items():
        if not name.startswith("policy"):
            continue
        for key, value in decoder["state_dict"].items():
            theirs = part.get(f"decoder.{key}")
            if theirs is None or tuple(theirs.shape) != tuple(value.shape):
                raise WarpduelError(f"{path}: its decoder does not fit {run}'s players ({key}: "
                                    f"{tuple(value.shape)} vs {None if theirs is None else tuple(theirs.shape)})")
        std = float(torch.exp(part["log_std"].float()).mean()) if "log_std" in part else None
        start = float(decoder.get("meta", {}).get("action_std", 0.1))
        # the σ of the last iteration trained (annealed, if the run anneals)
        want = cfg.schedule.explore_std(max(int(latest.get("iteration", 0)) - 1, 0), start)
        if std is not None and abs(std - want) > 1e-3 * want:
            annealed = f" (annealed to {want:.4g} by the run's last iteration)" if want != start else ""
            raise WarpduelError(f"{path}: a decoder trained with noise std {start}{annealed}, {run}'s players "
                                f"explore with {std:.4g}")
    from warpduel.ship import compact_checkpoint

    return compact_checkpoint(path, run / STARTING_DECODER, meta={"kept_from": str(pretrain)})

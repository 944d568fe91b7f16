"""Rewrite files of older warpduel layouts in place to the current format (warpduel.formats).

    python -m warpduel.convert PATH...            # files, run directories, stores, folders of them
    python -m warpduel.convert --check PATH...    # only say what would change (exit 1 if anything)
    python -m warpduel.convert RUN --decoder PRETRAIN_RUN   # a transfer run without decoder_source.pt

Every conversion warpduel has needed lives here and nowhere else: the package reads only the
current format and refuses an older file in one line that names this command. A converted file
is written beside the old one, flushed and renamed over it (a failure leaves the old file whole);
a file that needs no change is not rewritten (files without a version are format 1 where their
content is), so a second run changes nothing.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from warpduel.errors import WarpduelError
from warpduel.formats import (CONVERTER, FORMAT_VERSION, PPO_SAVED_BY_EVERY_RUN, REWARD_SAVED_BEFORE_THE_NORM,
                              VALUE_BUFFERS, stamped, version_of)

# the physics files were trained under before they recorded it (docs/model.md#physics)
LEGACY_DYNAMICS = {"physics_hz": 480, "control_hz": 30, "iterations": 100, "ls_iterations": 50,
                   "use_mujoco_contacts": True, "action_range": 3.0}
# the settings players were built with before decoders recorded them (they took only the noise
# from a decoder, and the policy defaults of the time, these, for the rest)
LEGACY_DECODER_SETTINGS = {"action_std": 0.1, "alpha": 0.9, "normalize_obs": True, "obs_clip": 10.0}
STARTING_DECODER = "decoder_source.pt"


# ----- settings ---------------------------------------------------------------------------------
def convert_config(data: dict, worlds: int | None = None) -> tuple[dict, list[str]]:
    """A config mapping as the current settings read it (the same run); ``worlds``: the number of
    worlds for a ``samples_per_iter`` where the mapping names none."""
    out, changes = dict(data), []
    ppo = dict(data["ppo"]) if isinstance(data.get("ppo"), dict) else None
    if ppo is not None:
        # a saved run's table (every field every run saved) without value_norm was trained with the raw critic
        if PPO_SAVED_BY_EVERY_RUN <= set(ppo) and not {"value_norm", "value_norm_rate"} & set(ppo):
            ppo["value_norm"] = False
            changes.append("ppo.value_norm = false (its raw critic)")
        if "samples_per_iter" in ppo:
            samples = ppo.pop("samples_per_iter")
            if "steps_per_env" in ppo:
                changes.append("ppo.samples_per_iter dropped (steps_per_env is set)")
            else:
                n = data.get("worlds", worlds)
                if n is None:
                    raise WarpduelError("ppo.samples_per_iter needs the number of worlds to convert",
                                        hint="pass --worlds N (the worlds it ran), or set ppo.steps_per_env instead")
                if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
                    raise WarpduelError(f"ppo.samples_per_iter must be a positive whole number, got {samples!r}")
                # what those runs collected per world (every run of that time was single-process)
                ppo["steps_per_env"] = max(1, samples // max(int(n), 1))
                changes.append(f"ppo.samples_per_iter {samples} -> steps_per_env {ppo['steps_per_env']}")
        if "horizon" in ppo:  # never read: the env's imitation.horizon is the episode limit
            del ppo["horizon"]
            changes.append("ppo.horizon dropped")
        out["ppo"] = ppo
    imitation = data.get("imitation")
    reward = imitation.get("reward") if isinstance(imitation, dict) else None
    if isinstance(reward, dict) and REWARD_SAVED_BEFORE_THE_NORM <= set(reward):
        # a saved reward table keeps the reward it was trained with: the plain weighted mean, the
        # end effectors at the links' origins
        missing = {k: v for k, v in (("joint_error_norm", 0.0), ("ee_at_com", False)) if k not in reward}
        if missing:
            out["imitation"] = {**imitation, "reward": {**reward, **missing}}
            changes += [f"imitation.reward.{k} = {str(v).lower()}" for k, v in missing.items()]
    return out, changes


# ----- policies, checkpoints, players and decoders ----------------------------------------------
def convert_policy_state(state: dict) -> tuple[dict, list[str]]:
    """Policies saved before the critic's output was scaled computed the raw critic: the identity."""
    missing = [k for k in VALUE_BUFFERS if k not in state]
    if not missing:
        return state, []
    identity = {"value_loc": torch.tensor(0.0), "value_scale": torch.tensor(1.0)}
    return {**state, **{k: identity[k] for k in missing}}, ["value_loc / value_scale (identity)"]


def _convert_ppo(name: str, part: dict) -> tuple[dict, list[str]]:
    out, changes = dict(part), []
    if "lr" not in out:
        if "optimizer" not in out:
            raise WarpduelError(f"{name}: no learning rate recorded (neither lr nor the optimiser's)")
        out["lr"] = float(out["optimizer"]["param_groups"][0]["lr"])  # where runs before 2026-12-16 kept it
        changes.append(f"{name}.lr from its optimiser")
    for key, value in (("phase", None), ("phase_lr", {})):
        if key not in out:
            out[key] = value
            changes.append(f"{name}.{key} (none)")
    if "optimizer" in out and "moment_warmup_left" not in out:
        out["moment_warmup_left"] = 0  # its moments were estimated: nothing to warm up
        changes.append(f"{name}.moment_warmup_left = 0")
    return out, changes


def _convert_pool(part: dict) -> tuple[dict, list[str]]:
    out, changes = dict(part), []
    if "choice" not in out:
        # one "active" snapshot per side and no draws' generator: the pool's per-world draws
        # cannot be rebuilt exactly, and a guessed generator would not fit every device
        raise WarpduelError("pool: an opponent pool from before per-world draws cannot be converted",
                            hint="pack the run with the warpduel that wrote it (a store's pool starts afresh)")
    if "scores" not in out:
        out["scores"] = [torch.zeros(len(side), 2) for side in out["snapshots"]]
        changes.append("pool.scores (none yet)")
    if "gate" not in out:
        out["gate"] = torch.zeros(2, 2)
        changes.append("pool.gate (none yet)")
    return out, changes


def convert_checkpoint(payload: dict, worlds: int | None = None) -> tuple[dict, list[str]]:
    out, changes = dict(payload), []
    out["config"], changes = convert_config(payload.get("config") or {}, worlds)
    state = dict(payload["state"])
    for name, part in payload["state"].items():
        if not isinstance(part, dict):
            continue
        if name.startswith(("policy", "behaviour")):
            state[name], done = convert_policy_state(part)
            changes += [f"{name}: {c}" for c in done]
        elif name.startswith("ppo"):
            state[name], done = _convert_ppo(name, part)
            changes += done
        elif name == "env" and "game" in part and "prev_close" not in part:
            # (a two-player env from before the potential close term, which its runs did not use)
            state[name] = {**part, "prev_close": torch.zeros(part["obs"].shape[0], dtype=torch.float32)}
            changes.append("env.prev_close (fresh)")
        elif name == "pool":
            state[name], done = _convert_pool(part)
            changes += done
    out["state"] = state
    return out, changes


def _convert_sim(meta: dict) -> tuple[dict, list[str]]:
    recorded = meta.get("sim") if isinstance(meta.get("sim"), dict) else {}
    sim = {**LEGACY_DYNAMICS, **recorded}
    if sim == recorded:
        return meta, []
    return {**meta, "sim": sim}, [f"meta.sim {'completed' if recorded else 'recorded'} (480 Hz, the physics then)"]


def convert_player(payload: dict) -> tuple[dict, list[str]]:
    out = dict(payload)
    out["state_dict"], changes = convert_policy_state(payload["state_dict"])
    out["meta"], done = _convert_sim(dict(payload.get("meta") or {}))
    return out, changes + done


def convert_decoder(payload: dict, sport: str | None = None) -> tuple[dict, list[str]]:
    out, changes = dict(payload), []
    meta = dict(payload.get("meta") or {})
    if "sport" not in meta:
        if sport is None:
            raise WarpduelError("a decoder that records no sport", hint="pass --sport SPORT (the sport it imitates)")
        meta["sport"] = sport
        changes.append(f"meta.sport = {sport}")
    missing = {k: v for k, v in LEGACY_DECODER_SETTINGS.items() if k not in meta}
    if missing:
        meta.update(missing)
        changes.append(f"meta: {', '.join(f'{k} {v}' for k, v in missing.items())} (what its players were built with)")
    out["meta"], done = _convert_sim(meta)
    changes += done
    shipped = payload.get("imitation_policy")
    if isinstance(shipped, dict):
        config, done = convert_config(shipped["config"])
        state, more = convert_policy_state(shipped["state_dict"])
        out["imitation_policy"] = {**shipped, "config": config, "state_dict": state}
        changes += [f"imitation_policy: {c}" for c in done + more]
    return out, changes


# ----- files --------------------------------------------------------------------------------------
def _write_toml(path: Path, data: dict) -> None:
    import tomli_w

    from warpduel.atomic import atomic_output

    with atomic_output(path, sync=True) as tmp:
        Path(tmp).write_text(tomli_w.dumps(stamped(data)))


def convert_file(path: Path, *, check: bool, worlds: int | None = None, sport: str | None = None) -> list[str]:
    """What converting ``path`` changes (done unless ``check``); [] for a file at the current format
    or not a warpduel file."""
    import tomllib

    if path.suffix == ".toml":
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise WarpduelError(f"{path}: not a readable TOML file ({e})") from None
        version_of(path, data)
        new, changes = convert_config(data, worlds)
        if changes and not check:
            _write_toml(path, new)
        return changes
    from warpduel.formats import read_weights_file
    from warpduel.learn.checkpoint import FORMAT as CHECKPOINT_FORMAT, atomic_torch_save
    from warpduel.players import PLAYER_FORMAT

    payload, kind = read_weights_file(path)
    if kind is None:
        return []
    if kind == CHECKPOINT_FORMAT:
        new, changes = convert_checkpoint(payload, worlds)
    elif kind == PLAYER_FORMAT:
        new, changes = convert_player(payload)
    else:
        new, changes = convert_decoder(payload, sport)
    if changes and not check:
        atomic_torch_save(stamped(new), path)
    return changes


def _is_transfer_run(run: Path) -> bool:
    import tomllib

    try:
        data = tomllib.loads((run / "config.toml").read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return "source" in data and "imitation" not in data


def keep_decoder(run: Path, pretrain: Path) -> Path:
    """Give a transfer run (or store) written before runs kept their starting decoder the decoder
    file ``--resume`` needs, from ``pretrain`` (a run, store, checkpoint or decoder.pt of the same
    sport, architecture and physics): the resumed weights come from the run's checkpoint, so only
    the decoder's shapes, noise, α / observation normalisation and physics matter. Refused when they
    do not fit the checkpoint. (The run's own files are converted first.)"""
    from warpduel.learn.checkpoint import read_checkpoint
    from warpduel.players import check_decoder, read_decoder, resolve_decoder
    from warpduel.policy import DECODER_SETTINGS
    from warpduel.ship import compact_checkpoint
    from warpduel.transfer import config_from_toml, physics_of_decoder

    cfg = config_from_toml(run / "config.toml")
    latest = read_checkpoint(run / "checkpoints" / "latest.pt")
    path = resolve_decoder(pretrain)
    decoder = read_decoder(path)
    check_decoder(cfg.sport, pretrain, decoder)
    meta = decoder["meta"]
    # its players were built with the default α and observation normalisation (players took only
    # the noise from decoders then): a decoder trained otherwise would change them on resume
    for key in (k for k in DECODER_SETTINGS if k != "action_std"):
        if meta[key] != LEGACY_DECODER_SETTINGS[key]:
            raise WarpduelError(f"{pretrain}: a decoder trained with policy.{key} = {meta[key]}; {run}'s players "
                                f"were built with {LEGACY_DECODER_SETTINGS[key]}",
                                hint="give it a decoder of the pretraining it started from")
    physics_of_decoder(cfg, pretrain, decoder, resume=True)  # the run's saved physics must be the decoder's
    for name, part in latest["state"].items():
        if not name.startswith("policy"):
            continue
        for key, value in decoder["state_dict"].items():
            theirs = part.get(f"decoder.{key}")
            if theirs is None or tuple(theirs.shape) != tuple(value.shape):
                raise WarpduelError(f"{path}: its decoder does not fit {run}'s players ({key}: "
                                    f"{tuple(value.shape)} vs {None if theirs is None else tuple(theirs.shape)})")
        std = float(torch.exp(part["log_std"].float()).mean())
        start = float(meta["action_std"])
        want = cfg.schedule.explore_std(max(int(latest["iteration"]) - 1, 0), start)  # σ of its last iteration
        if abs(std - want) > 1e-3 * want:
            annealed = f" (annealed to {want:.4g} by the run's last iteration)" if want != start else ""
            raise WarpduelError(f"{path}: a decoder trained with noise std {start}{annealed}, {run}'s players "
                                f"explore with {std:.4g}")
    return compact_checkpoint(path, run / STARTING_DECODER, meta={"kept_from": str(pretrain)})


def _files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    return sorted(p for pattern in ("*.toml", "*.pt") for p in path.rglob(pattern)
                  if p.is_file() and not any(part.startswith(".") for part in p.relative_to(path).parts))


def convert_paths(paths: list[Path], *, check: bool, decoder: Path | None = None, worlds: int | None = None,
                  sport: str | None = None, out=print) -> tuple[int, int, list[str]]:
    """(files that changed or would, files at the current format, errors), reporting each change."""
    changed, current, errors, given = 0, 0, [], False
    for root in paths:
        if not root.exists():
            errors.append(f"{root}: no such file or folder")
            continue
        for path in _files(root):
            try:
                changes = convert_file(path, check=check, worlds=worlds, sport=sport)
            except WarpduelError as e:
                errors.append(str(e) if str(e).startswith(str(path)) else f"{path}: {e}")
                continue
            if changes:
                changed += 1
                out(f"{'would convert' if check else 'converted'} {path}: {'; '.join(changes)}")
            else:
                current += 1
        configs = [root / "config.toml", *root.rglob("*/config.toml")] if root.is_dir() else []
        runs = sorted({p.parent for p in configs if p.is_file() and (p.parent / "checkpoints" / "latest.pt").is_file()})
        for run in (r for r in runs if _is_transfer_run(r) and not (r / STARTING_DECODER).is_file()):
            if decoder is None or check:
                errors.append(f"{run}: no {STARTING_DECODER} (written before runs kept the decoder they started "
                              f"from): {CONVERTER} {run} --decoder PRETRAIN_RUN gives it one")
                continue
            given = True
            try:
                out(f"converted {run}: {STARTING_DECODER} from {decoder} ({keep_decoder(run, decoder)})")
                changed += 1
            except WarpduelError as e:
                errors.append(str(e))
    if decoder is not None and not given and not errors:
        # (the arguments swapped: a pretrain run given as the run, the transfer run as --decoder)
        errors.append(f"--decoder {decoder}: no transfer run without {STARTING_DECODER} in "
                      f"{', '.join(map(str, paths))} to give it to (PATH is the transfer run, --decoder the "
                      "pretrain run it started from)")
    return changed, current, errors


def main(argv: list[str]) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog=CONVERTER, description="Rewrite files of older warpduel layouts in place to "
                                 "the current format (checkpoints, player and decoder files, config TOML, run "
                                 "directories and campaign stores).")
    ap.add_argument("paths", nargs="+", type=Path, help="files, run directories, stores, or folders holding them")
    ap.add_argument("--check", action="store_true", help="only report what would change (exit status 1 if anything)")
    ap.add_argument("--decoder", type=Path, default=None, help="for a transfer run without decoder_source.pt: the "
                    "pretrain run, store, checkpoint or decoder.pt it started from")
    ap.add_argument("--worlds", type=int, default=None, help="the worlds a config without `worlds` ran at "
                    "(to turn ppo.samples_per_iter into steps_per_env)")
    ap.add_argument("--sport", default=None, help="the sport of a decoder file that records none")
    args = ap.parse_args(argv)
    if args.decoder is not None and args.check:
        ap.error("--decoder writes a file; leave out --check")
    changed, current, errors = convert_paths(args.paths, check=args.check, decoder=args.decoder, worlds=args.worlds,
                                             sport=args.sport)
    for e in errors:
        print(f"warpduel error: {e}", file=sys.stderr)
    verb = "to convert" if args.check else "converted"
    print(f"{changed} file(s) {verb}, {current} at format {FORMAT_VERSION}"
          + (f", {len(errors)} error(s)" if errors else ""))
    if errors:
        return 2
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

"""The format version of the files warpduel writes and reads back (docs/training.md#file-formats).

Checkpoints, player and decoder files (shipped float16 ones too) carry ``format_version``, a run's
``config.toml`` its top-level ``format_version``. A reader refuses a newer version in one line,
and loads an older file only where it needs no conversion: ``python -m warpduel.convert`` rewrites
the others (the package itself converts nothing, so no load path carries another era's layout).

Files from before versions (no key) are format 1 where their content is; the layouts of the files
before format 1 are described here, so that a reader can say which file to convert and the
converter what to change.
"""

from __future__ import annotations

from typing import Any

from warpduel.errors import WarpduelError

FORMAT_VERSION = 1
VERSION_KEY = "format_version"
CONVERTER = "python -m warpduel.convert"


def version_of(path: Any, data: dict) -> int:
    """The file's format (1 without the key); a newer one than this code reads is refused."""
    version = data.get(VERSION_KEY, 1)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise WarpduelError(f"{path}: {VERSION_KEY} must be a whole number of at least 1, got {version!r}")
    if version > FORMAT_VERSION:
        raise WarpduelError(f"{path}: written by a newer warpduel (format {version}); this one reads {FORMAT_VERSION}",
                            hint="update warpduel to read it")
    return version


def stamped(payload: dict) -> dict:
    """``payload`` with this code's format version first."""
    return {VERSION_KEY: FORMAT_VERSION, **{k: v for k, v in payload.items() if k != VERSION_KEY}}


def refuse_outdated(path: Any, data: dict, why: str | None, hint_args: str = "") -> None:
    """Raise for a file whose content is of an older layout (``why``: what, from the checks below)."""
    if why is None:
        return
    if VERSION_KEY in data:  # stamped by a writer, yet not of its layout: damaged or hand-made
        raise WarpduelError(f"{path}: not a complete format-{data[VERSION_KEY]} file ({why})")
    raise WarpduelError(f"{path}: written by an older warpduel ({why})",
                        hint=f"convert it: {CONVERTER} {path}{hint_args}")


def config_without_version(path: Any, data: dict) -> dict:
    """A config mapping (a TOML file's, a checkpoint's ``config``) as the settings dataclasses read
    it: the version checked and taken out, an older layout refused."""
    version_of(path, data)
    refuse_outdated(path, data, old_config(data))
    return {k: v for k, v in data.items() if k != VERSION_KEY}


# ----- what the files before format 1 held (read by the checks, rewritten by warpduel.convert) -----

# [ppo] fields every run saved from the first one: a table with all of them is a run's saved table
PPO_SAVED_BY_EVERY_RUN = frozenset({"gamma", "lam", "clip", "lr", "epochs", "minibatch_size", "value_coef",
                                    "entropy_coef", "normalize_advantages"})
# [imitation.reward] fields a run saved before joint_error_norm and ee_at_com
REWARD_SAVED_BEFORE_THE_NORM = frozenset({"k_pose", "k_vel", "k_ee", "k_root", "k_com", "root_w_pos", "root_w_rot",
                                          "root_w_vel", "root_w_angvel", "com_w_pos", "com_w_vel", "end_effectors",
                                          "joint_weights"})
VALUE_BUFFERS = ("value_loc", "value_scale")
PPO_STATE = ("lr", "phase", "phase_lr")
POOL_STATE = ("choice", "generator", "scores", "gate")


def old_config(data: dict) -> str | None:
    ppo = data.get("ppo")
    if isinstance(ppo, dict):
        if "samples_per_iter" in ppo or "horizon" in ppo:
            return "ppo.samples_per_iter / ppo.horizon, before ppo.steps_per_env"
        if PPO_SAVED_BY_EVERY_RUN <= set(ppo) and not {"value_norm", "value_norm_rate"} & set(ppo):
            return "a saved [ppo] table from before ppo.value_norm"
    imitation = data.get("imitation")
    reward = imitation.get("reward") if isinstance(imitation, dict) else None
    if isinstance(reward, dict) and REWARD_SAVED_BEFORE_THE_NORM <= set(reward) \
            and not {"joint_error_norm", "ee_at_com"} <= set(reward):
        return "a saved [imitation.reward] table from before joint_error_norm / ee_at_com"
    return None


def old_policy_state(state: dict) -> str | None:
    if not all(k in state for k in VALUE_BUFFERS):
        return "a policy from before the critic's value_loc / value_scale"
    return None


def old_checkpoint(payload: dict) -> str | None:
    why = old_config(payload.get("config") or {})
    if why:
        return why
    for name, part in (payload.get("state") or {}).items():
        if not isinstance(part, dict):
            continue
        if name.startswith(("policy", "behaviour")) and old_policy_state(part):
            return f"{name}: {old_policy_state(part)}"
        if name.startswith("ppo") and not all(k in part for k in PPO_STATE):
            return f"{name}: PPO state from before its lr and phases were saved"
        if name.startswith("ppo") and "optimizer" in part and "moment_warmup_left" not in part:
            return f"{name}: PPO state from before the moments' warm-up"
        if name == "env" and "game" in part and "prev_close" not in part:
            return "env: a two-player env's state from before the potential close term"
        if name == "pool" and not all(k in part for k in POOL_STATE):
            return "pool: an opponent pool's state from before per-world draws, scores or the gate"
    return None


def old_sim(meta: dict | None) -> str | None:
    from warpduel.config import DYNAMICS_KEYS

    sim = (meta or {}).get("sim")
    if not isinstance(sim, dict) or not all(k in sim for k in DYNAMICS_KEYS):
        return "no complete record of the physics it learnt under (meta.sim)"
    return None


def old_player(payload: dict) -> str | None:
    return old_policy_state(payload.get("state_dict") or {}) or old_sim(payload.get("meta"))


def old_decoder(payload: dict) -> str | None:
    from warpduel.policy import DECODER_SETTINGS

    meta = payload.get("meta") or {}
    if "sport" not in meta:
        return "no sport recorded"
    if not all(k in meta for k in DECODER_SETTINGS):
        return f"no record of the settings its players share ({', '.join(k for k in DECODER_SETTINGS if k not in meta)})"
    why = old_sim(meta)
    if why:
        return why
    shipped = payload.get("imitation_policy")
    if isinstance(shipped, dict):
        return old_config(shipped.get("config") or {}) or old_policy_state(shipped.get("state_dict") or {})
    return None


def read_weights_file(path: Any) -> tuple[dict, str | None]:
    """A checkpoint, player or decoder file's payload and its ``format`` (None: not one of
    warpduel's), checked against this code's version; a one-line error for an unreadable file."""
    import torch

    from warpduel.learn.checkpoint import FORMAT as CHECKPOINT_FORMAT
    from warpduel.players import PLAYER_FORMAT
    from warpduel.policy import DECODER_FORMAT

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise WarpduelError(f"{path}: not a readable checkpoint ({type(e).__name__})") from None
    kind = payload.get("format") if isinstance(payload, dict) else None
    if kind not in (CHECKPOINT_FORMAT, PLAYER_FORMAT, DECODER_FORMAT):
        return payload, None
    version_of(path, payload)
    return payload, kind

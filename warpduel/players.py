"""Files of learnt skills, read and written in one place: motor decoders (pretraining's output,
transfer's input) and players (transfer's output, what ``fight`` / ``eval`` play).

* decoder.pt (``warpduel.motor_decoder/1``): :meth:`Policy.save_decoder`; read by
  :func:`read_decoder`, found from a run directory or checkpoint by :func:`resolve_decoder`.
* player_*.pt (``warpduel-player-1``): :func:`save_player` / :func:`read_player` — the whole
  policy, its sport, observation size and ``meta`` (the physics it learnt under, provenance).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch

from warpduel.config import sport_config
from warpduel.errors import WarpduelError
from warpduel.formats import old_player, refuse_outdated, stamped, version_of
from warpduel.learn.checkpoint import FORMAT as CHECKPOINT_FORMAT, atomic_torch_save
from warpduel.policy import DECODER_FORMAT, DECODER_SETTINGS, Policy, PolicyConfig, read_decoder

PLAYER_FORMAT = "warpduel-player-1"

__all__ = ["PLAYER_FORMAT", "build_player_policy", "check_decoder", "decoder_from_checkpoint", "read_decoder",
           "read_player", "resolve_decoder", "save_player", "decoder_origin"]


def resolve_decoder(source: str | Path) -> Path:
    """``--from`` may name a pretraining run directory, one of its checkpoints, or decoder.pt.
    A checkpoint gives its own decoder (not a sibling decoder.pt of another iteration); a run
    directory its decoder.pt, or its latest checkpoint's where it has none (a compact campaign store)."""
    p = Path(source)
    if p.is_dir():
        decoder, latest = p / "checkpoints" / "decoder.pt", p / "checkpoints" / "latest.pt"
        p = decoder if decoder.is_file() or not latest.is_file() else latest
    if not p.is_file():
        raise WarpduelError(f"{source}: no imitation decoder found", hint="point --from at a pretrain run directory")
    kind = _file_format(p)
    if kind == DECODER_FORMAT:
        return p
    if kind == CHECKPOINT_FORMAT:
        return decoder_from_checkpoint(p)
    raise WarpduelError(f"{p}: not a warpduel decoder file or pretrain checkpoint",
                        hint="point --from at a pretrain run directory or its checkpoints/*.pt")


def _file_format(path: Path) -> str | None:
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:
        return None
    return payload.get("format") if isinstance(payload, dict) else None


def decoder_from_checkpoint(path: Path) -> Path:
    """The motor decoder of a pretrain checkpoint, written to a temporary decoder.pt."""
    import atexit
    import shutil
    import tempfile

    from warpduel.character import inspect_character
    from warpduel.kernels.body_state import body_state_dim
    from warpduel.track import load_imitation_run

    cfg, state, iteration = load_imitation_run(path)
    info = inspect_character(sport_config(cfg.sport).character_path())
    policy_cfg = dataclasses.replace(cfg.policy, body_dim=body_state_dim(len(info.links)), action_dim=info.action_dim)
    policy = Policy(int(state["obs_norm.mean"].shape[0]), policy_cfg)
    policy.load_state_dict(state)
    tmp = Path(tempfile.mkdtemp(prefix="warpduel-decoder-"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)
    return policy.save_decoder(tmp / "decoder.pt", sport=cfg.sport, sim=cfg.sim.dynamics(),
                               meta={"iteration": iteration, "checkpoint": str(path)})


def decoder_origin(decoder_path: Path, decoder: dict) -> Path:
    """The file a user named for this decoder: the checkpoint it was taken from (see
    :func:`decoder_from_checkpoint`, whose decoder.pt is a temporary file), else its own path."""
    return Path(decoder["meta"].get("checkpoint") or decoder_path)


def check_decoder(sport: str, decoder_path: Path, decoder: dict) -> None:
    """The decoder must come from this sport's imitation policy and fit its character."""
    from warpduel.character import inspect_character
    from warpduel.kernels.body_state import body_state_dim

    meta = decoder["meta"]
    decoder_path = decoder_origin(decoder_path, decoder)
    if meta["sport"] != sport:
        raise WarpduelError(f"{decoder_path}: an imitation policy for {meta['sport']}, not {sport}",
                            hint=f"pretrain with --sport {sport} first")
    info = inspect_character(sport_config(sport).character_path())
    body_dim, action_dim = body_state_dim(len(info.links)), info.action_dim
    desc = decoder["decoder"]
    if desc["body_dim"] != body_dim or desc["action_dim"] != action_dim:
        raise WarpduelError(f"{decoder_path}: decoder for body state {desc['body_dim']} / actions "
                            f"{desc['action_dim']}, the {sport} character has {body_dim} / {action_dim}")


def build_player_policy(sport: str, obs_dim: int, body_dim: int, action_dim: int, decoder_path: Path,
                        decoder: dict, device) -> Policy:
    """A fresh task encoder for the sport's observation on top of the pretrained decoder."""
    check_decoder(sport, decoder_path, decoder)
    desc = decoder["decoder"]
    # The players explore with the noise, filter their expert weights with the α and normalise
    # observations as the decoder was trained.
    shared = {k: type(getattr(PolicyConfig, k))(decoder["meta"][k]) for k in DECODER_SETTINGS}
    cfg = PolicyConfig.for_sport(sport, num_experts=desc["num_experts"], expert_hidden=tuple(desc["expert_hidden"]),
                                 body_dim=body_dim, action_dim=action_dim, **shared)
    policy = Policy(obs_dim, cfg).to(device)
    policy.load_decoder(decoder)
    return policy


def save_player(path: Path, sport: str, obs_dim: int, policy: Policy, sim: dict) -> Path:
    """A player file: the whole policy and the physics settings ``sim`` it learnt under."""
    return atomic_torch_save(stamped({"format": PLAYER_FORMAT, "sport": sport, "obs_dim": obs_dim,
                                      "policy_config": policy.cfg.to_dict(), "state_dict": policy.state_dict(),
                                      "meta": {"sim": dict(sim)}}), path)


def read_player(path: Path, sport: str, obs_dim: int, action_dim: int) -> tuple[Policy, dict]:
    """(policy in eval mode, meta) of a player file for ``sport``; one-line errors for anything else."""
    if not path.is_file():
        raise WarpduelError(f"{path}: player checkpoint not found",
                            hint="pass a checkpoints/player_*.pt from `warpduel transfer`, or `random`")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise WarpduelError(f"{path}: not a readable player checkpoint ({type(e).__name__})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != PLAYER_FORMAT:
        raise WarpduelError(f"{path}: not a warpduel player checkpoint (format {PLAYER_FORMAT!r})",
                            hint="pass a checkpoints/player_*.pt from `warpduel transfer`")
    version_of(path, ckpt)
    refuse_outdated(path, ckpt, old_player(ckpt))
    if ckpt.get("sport") != sport:
        raise WarpduelError(f"{path}: a {ckpt.get('sport')} player, not {sport}",
                            hint=f"use a checkpoint trained with `warpduel transfer --sport {sport}`")
    if int(ckpt.get("obs_dim", -1)) != obs_dim:
        raise WarpduelError(f"{path}: observation size {ckpt.get('obs_dim')} does not match {sport}'s {obs_dim}")
    try:
        policy = Policy(int(ckpt["obs_dim"]), PolicyConfig.from_dict(ckpt["policy_config"]))
        policy.load_state_dict(ckpt["state_dict"])
    except WarpduelError:
        raise
    except Exception as e:
        raise WarpduelError(f"{path}: policy does not load ({type(e).__name__}: {str(e).splitlines()[0]})") from None
    if policy.cfg.action_dim != action_dim:
        raise WarpduelError(f"{path}: action size {policy.cfg.action_dim}, expected {action_dim}")
    policy.eval()
    return policy, dict(ckpt["meta"])

"""Compact copies of trained policies for the repository (``assets/policies/``).

Network weights are stored as float16 (loading casts them back to float32; actions move by
~1e-3 rad); the observation-normaliser statistics stay float32 (sample counts overflow float16).
That halves the files every clone and every GPU call carries. Both formats are handled: player
checkpoints from ``warpduel transfer`` and ``decoder.pt`` from ``warpduel pretrain``.

    python3 -m warpduel.ship runs/transfer/checkpoints/player_red.pt assets/policies/boxing_red.pt \
        --note "how it was trained (fight prints it)"
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import torch

from warpduel.errors import WarpduelError
from warpduel.formats import old_checkpoint, old_decoder, old_player, refuse_outdated, stamped
from warpduel.learn.checkpoint import atomic_torch_save

_KEEP_FP32 = ("obs_norm.", "log_std", "value_loc", "value_scale")


def _half(state: dict, keep=_KEEP_FP32) -> dict:
    return {k: v.half() if v.is_floating_point() and not k.startswith(keep) else v for k, v in state.items()}


@contextlib.contextmanager
def played_as_shipped(policies: list):
    """The ``policies`` with their weights rounded as a shipped float16 file rounds them, for the
    block; then their own weights again (in place: optimisers and captured graphs keep their tensors).
    Bouts are chaotic enough that the rounding alone moved a boxing pair's fall share by 13 points
    (docs/training.md#bouts-inside-training-not-in-the-paper): judge what would ship."""
    saved = [{k: v.clone() for k, v in p.state_dict().items()} for p in policies]
    try:
        for p, state in zip(policies, saved):
            p.load_state_dict({k: h.to(state[k].dtype) for k, h in _half(state).items()})
        yield
    finally:
        for p, state in zip(policies, saved):
            p.load_state_dict(state)


def compact_checkpoint(src: str | Path, dst: str | Path, meta: dict | None = None) -> Path:
    """Write the float16 copy of a player or decoder checkpoint ``src`` to ``dst``; ``meta`` is
    merged into the file's provenance (``meta`` key)."""
    from warpduel.formats import read_weights_file
    from warpduel.learn.checkpoint import FORMAT as CHECKPOINT_FORMAT
    from warpduel.players import PLAYER_FORMAT
    from warpduel.policy import DECODER_FORMAT

    src = Path(src)
    if src.is_dir():
        src = src / "checkpoints" / "latest.pt"
    payload, fmt = read_weights_file(src)
    if fmt is None:
        raise WarpduelError(f"{src}: neither a player checkpoint, a decoder.pt nor a pretrain checkpoint")
    # the copy is stamped with this code's format: an older file is converted first, not copied as it is
    refuse_outdated(src, payload, {CHECKPOINT_FORMAT: old_checkpoint, PLAYER_FORMAT: old_player,
                                   DECODER_FORMAT: old_decoder}[fmt](payload))
    imitation = None
    if fmt == CHECKPOINT_FORMAT:  # a pretrain checkpoint: its decoder, plus the whole imitation policy
        from warpduel.players import decoder_from_checkpoint

        if "policy" not in payload["state"] or "imitation" not in payload.get("config", {}):
            raise WarpduelError(f"{src}: not a `warpduel pretrain` checkpoint")
        imitation = {"config": payload["config"], "iteration": int(payload["iteration"]),
                     "state_dict": _half(payload["state"]["policy"])}
        payload = torch.load(decoder_from_checkpoint(src), map_location="cpu", weights_only=True)
    out = dict(payload)
    out["state_dict"] = _half(payload["state_dict"])
    if imitation is not None:
        # `warpduel track` plays it (the decoder alone has no task encoder to follow a reference)
        out["imitation_policy"] = imitation
    out["meta"] = {**payload["meta"], **(meta or {}), "compacted": "float16 weights"}
    return atomic_torch_save(stamped(out), dst)


def main(argv: list[str]) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python3 -m warpduel.ship", description="float16 copy of a player or decoder "
                                 "checkpoint for assets/policies/")
    ap.add_argument("src", help="player_*.pt from `warpduel transfer`, or a `warpduel pretrain` run / checkpoint "
                    "(its decoder plus the whole imitation policy, which `warpduel track` plays), or a decoder.pt")
    ap.add_argument("dst", help="where to write the copy, e.g. assets/policies/fencing_red.pt")
    ap.add_argument("--note", default=None, help="provenance (training time, reward): `warpduel fight` prints it")
    args = ap.parse_args(argv)
    try:
        meta = {"note": args.note} if args.note else None
        print(f"wrote {compact_checkpoint(args.src, args.dst, meta)}")
    except WarpduelError as e:
        print(f"warpduel error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

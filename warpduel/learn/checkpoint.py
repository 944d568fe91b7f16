"""Checkpoints: atomic files that let a run continue bit for bit.

A checkpoint is one ``torch.save`` dict::

    format_version  warpduel.formats.FORMAT_VERSION (what the layout below is)
    format      "warpduel.checkpoint/1"
    iteration   int
    config      plain dict (dataclasses.asdict of the run's configs): what the run was
    state       {name: obj.state_dict()} for every stateful part handed in — for a Trainer:
                policy (task encoder, decoder, critic, normaliser buffers), ppo (optimiser,
                minibatch generator), collector (obs, ω̂, episode sums, action-noise generator),
                env (its Warp state and RNG counters) — this dict is the hook for warp/env state
    rng         python `random`, numpy, torch CPU and every CUDA generator

Files hold only tensors and plain Python values, so they load with ``weights_only=True`` (no
arbitrary unpickling). Writing goes to a temporary file in the same directory, fsync, then
``os.replace``: a crash mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from warpduel.errors import WarpduelError
from warpduel.formats import FORMAT_VERSION, VERSION_KEY, old_checkpoint, refuse_outdated, version_of

FORMAT = "warpduel.checkpoint/1"


class Stateful(Protocol):
    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> Any: ...


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> Path:
    from warpduel.atomic import atomic_output

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_output(path, sync=True) as tmp:
            torch.save(obj, tmp)
    except (OSError, RuntimeError) as e:
        # torch's writer reports a full disk as a RuntimeError ("enforce fail at inline_container.cc")
        why = getattr(e, "strerror", None) or str(e).splitlines()[0]
        raise WarpduelError(f"{path}: cannot write ({why})",
                            hint="is the disk full? The file there before (if any) is unchanged") from None
    return path


def capture_rng() -> dict[str, Any]:
    np_state = np.random.get_state(legacy=False)
    state = {
        "python": random.getstate(),
        "numpy": {
            "bit_generator": np_state["bit_generator"],
            "key": torch.from_numpy(np.asarray(np_state["state"]["key"]).astype(np.int64)),
            "pos": int(np_state["state"]["pos"]),
            "has_gauss": int(np_state["has_gauss"]),
            "gauss": float(np_state["gauss"]),
        },
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: dict[str, Any]) -> None:
    random.setstate(_as_tuple(state["python"]))
    n = state["numpy"]
    np.random.set_state(
        {
            "bit_generator": n["bit_generator"],
            "state": {"key": n["key"].numpy().astype(np.uint32), "pos": n["pos"]},
            "has_gauss": n["has_gauss"],
            "gauss": n["gauss"],
        }
    )
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _as_tuple(x: Any) -> Any:
    # random.setstate wants tuples; a round trip may hand back lists.
    return tuple(_as_tuple(v) for v in x) if isinstance(x, (list, tuple)) else x


def save_checkpoint(
    path: str | os.PathLike,
    parts: dict[str, Stateful],
    *,
    iteration: int,
    config: dict[str, Any] | None = None,
) -> Path:
    """Atomically write the state of every part plus the global RNG states."""
    payload = {
        VERSION_KEY: FORMAT_VERSION,
        "format": FORMAT,
        "iteration": int(iteration),
        "config": config or {},
        "state": {name: part.state_dict() for name, part in parts.items()},
        "rng": capture_rng(),
    }
    return atomic_torch_save(payload, path)


class UnreadableCheckpoint(WarpduelError):
    """A checkpoint file that cannot be read at all (torn, truncated, another program's): a resume
    may fall back to an older one beside it."""


def read_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except FileNotFoundError:
        raise WarpduelError(f"{path}: checkpoint not found") from None
    except Exception as e:
        # torch's own text for a non-torch file is pages long and suggests weights_only=False
        # (running arbitrary code from the file): its first sentence says enough (whole: a cut
        # one reads as a message that was lost)
        first = str(e).strip().splitlines()[0].split(". ")[0].rstrip(".") if str(e).strip() else ""
        if "Weights only load failed" in first:
            first = "it holds Python objects besides tensors; loading those could run code, so they are refused"
        raise UnreadableCheckpoint(f"{path}: not a readable checkpoint ({type(e).__name__}{': ' + first if first else ''})",
                                   hint="a truncated copy or another program's file?") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise UnreadableCheckpoint(f"{path}: not a warpduel checkpoint")
    version_of(path, payload)
    refuse_outdated(path, payload, old_checkpoint(payload))
    return payload


def is_compact(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a campaign store's compact checkpoint (learners only; warpduel.campaign);
    False when there is none (a resume then fails on it with its own message)."""
    if not Path(path).is_file():
        return False
    try:  # memory-mapped: only the flag is read, not the weights
        return bool(torch.load(path, map_location="cpu", weights_only=True, mmap=True).get("compact"))
    except Exception:  # not readable: the caller's own read of it says why
        return False


def load_checkpoint(
    path: str | os.PathLike,
    parts: dict[str, Stateful],
    *,
    map_location: str | torch.device = "cpu",
    restore_rng_state: bool = True,
    strict: bool = True,
) -> dict[str, Any]:
    """Load each part's state (and the RNG states); returns the payload (iteration, config, ...).
    ``strict``: every part must be present in the file — except in a compact campaign checkpoint
    (warpduel.campaign), which holds only the learners: the other parts keep their fresh state."""
    payload = read_checkpoint(path, map_location)
    strict = strict and not payload.get("compact", False)
    for name, part in parts.items():
        if name not in payload["state"]:
            if strict:
                raise WarpduelError(f"{path}: checkpoint has no {name!r} state", hint=f"has {sorted(payload['state'])}")
            continue
        part.load_state_dict(payload["state"][name])
    if restore_rng_state:
        restore_rng(payload["rng"])
    return payload

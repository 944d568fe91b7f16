"""Saving and restoring an env's device arrays for exact resume (torch tensors: checkpoints load
with ``weights_only=True``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import warp as wp

from warpduel.errors import WarpduelError


def arrays_state(obj, names) -> dict[str, Any]:
    """Host copies of ``obj``'s Warp arrays ``names`` (attribute names with a leading ``_``)."""
    return {name[1:]: torch.from_numpy(getattr(obj, name).numpy().copy()) for name in names}


def load_arrays(obj, names, state: dict[str, Any], device) -> None:
    for name in names:
        arr = getattr(obj, name)
        src = np.ascontiguousarray(state[name[1:]].cpu().numpy())
        if src.shape != tuple(arr.shape):
            raise WarpduelError(f"saved env state {name[1:]} has shape {src.shape}, expected {tuple(arr.shape)}",
                                hint="resume with the same --worlds")
        arr.assign(wp.array(src, dtype=arr.dtype, device=device))

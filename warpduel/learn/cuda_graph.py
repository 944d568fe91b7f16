"""A training step replayed as one CUDA graph.

A PPO minibatch step of the small policy MLPs is ~200 kernels of a few microseconds each: eager,
the GPU waits on Python launching them (and on the host sync a KL-adaptive learning rate needs), so
the update costs far more than its arithmetic. Captured once and replayed, the whole step
(forward, backward, gradient clipping, learning-rate rule, Adam) is one launch
(docs/training.md#speed). torch.cuda.graphs is the mechanism; this class only decides when to
warm up, capture and recapture.

The step function must read its inputs from tensors whose storage never changes (static buffers
the caller fills before each call), write its outputs in place, and make no host syncs. Warm-up
calls (eager, on a side stream, as torch's graph docs require for autograd and the optimiser's
lazy state) are real steps, not throw-away ones: the caller sees no difference between a warm-up,
the captured step (replayed right after capture, which only records) and a replay.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable, Hashable

import torch


class GraphedStep:
    WARMUP_CALLS = 3

    def __init__(self, step: Callable[[], None], before_capture: Callable[[], None] = lambda: None,
                 what: str = "the PPO minibatch step", setting: str = "ppo.cuda_graph"):
        """``step()`` does one step on the static buffers; ``before_capture()`` runs right before a
        capture (e.g. ``optimizer.zero_grad(set_to_none=True)``, so that backward allocates the
        gradients inside the graph's memory pool and Adam records only the parameters that get one).
        ``what`` and ``setting`` name the step and the switch that turns graphs off, for the warning
        a failed capture gives."""
        self.step, self.before_capture = step, before_capture
        self.what, self.setting = what, setting
        self.graph: torch.cuda.CUDAGraph | None = None
        self.key: Hashable = None
        self.warm = 0
        self.captures = 0  # how many times a graph was recorded (tests, benchmarks)
        self.failed = False  # a capture raised: every later call runs the step eagerly

    def invalidate(self) -> None:
        """Forget the graph (the tensors it reads were replaced: a loaded optimiser state)."""
        self.graph, self.warm, self.key = None, 0, None

    def __call__(self, key: Hashable) -> None:
        """One step. ``key`` names what the graph depends on beyond the static buffers (e.g. which
        parameters are trainable): a new key warms up and captures again."""
        if key != self.key:
            self.invalidate()
            self.key = key
        if self.graph is not None:
            self.graph.replay()
            return
        if self.warm < self.WARMUP_CALLS:
            self.warm += 1
            side = torch.cuda.Stream()
            side.wait_stream(torch.cuda.current_stream())
            with torch.cuda.stream(side):
                self.step()
            torch.cuda.current_stream().wait_stream(side)
            return
        if self.failed:
            self.step()
            return
        self.before_capture()
        try:
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):
                self.step()
        except RuntimeError as err:  # an op that cannot be captured (a torch or driver change): run eager
            self.failed = True
            warnings.warn(f"{self.what} could not be captured as a CUDA graph ({err}); "
                          f"it runs eagerly from here on (--set {self.setting}=false says so up front)")
            self.before_capture()  # drop what the failed capture allocated
            self.step()
            return
        self.graph = graph
        self.captures += 1
        graph.replay()  # the capture recorded this call's step; now run it


def static_like(data: dict[str, torch.Tensor], rows: int) -> dict[str, torch.Tensor]:
    """Buffers of ``rows`` rows shaped like each tensor of ``data`` (the minibatch a graph reads)."""
    return {k: torch.empty((rows, *v.shape[1:]), dtype=v.dtype, device=v.device) for k, v in data.items()}


def gather_into(out: dict[str, torch.Tensor], data: dict[str, Any], idx: torch.Tensor) -> None:
    """``out[k] = data[k][idx]`` without allocating (the rows of one minibatch into its buffers)."""
    for k, v in data.items():
        torch.index_select(v, 0, idx, out=out[k])

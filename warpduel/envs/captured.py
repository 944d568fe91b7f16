"""An env's whole control step replayed as one Warp graph.

The world's physics substeps are one CUDA graph already (``DuelWorld.step``); an env adds ~20 kernels
around them each step (reference motion, rewards, termination, observations, restarts of the worlds
whose episode ended), each launched from Python. Captured together with the physics, a step is one
graph launch (docs/training.md#speed). Warp captures on a GPU (CUDA graphs, with its memory pool) and,
since Warp 1.19, on the CPU as well (its API capture, replayed in C++): the CPU capture is what lets the
tests check the captured step against the eager one; with the default CPU physics (MuJoCo's C
library, stepped from Python) nothing is captured.

The launches must read nothing from Python that changes between steps (device counters, not host
ones) and make no host sync: a step that cannot be captured warns once and runs eagerly from then on.
"""

from __future__ import annotations

import warnings
from typing import Callable, Hashable

import warp as wp


class CapturedSteps:
    def __init__(self, device: wp.context.Device, enabled: bool, what: str):
        self.device, self.what = device, what
        self.enabled = enabled and (device.is_cpu or wp.is_mempool_enabled(device))
        self.graph = None
        self.key: Hashable = None
        self.warm = False
        self.failed = False
        self.captures = 0  # how many times a graph was recorded (tests, benchmarks)

    def invalidate(self) -> None:
        """Forget the graph (a value its launches were given changed: a loaded RNG seed)."""
        self.graph, self.warm = None, False

    def __call__(self, launches: Callable[[], None], key: Hashable = None) -> None:
        """Run ``launches()`` once: eagerly the first time (it compiles kernels and allocates), then
        captured and replayed. A different ``key`` (host values the launches depend on) recaptures."""
        if not self.enabled or self.failed:
            launches()
            return
        if key != self.key:
            self.invalidate()
            self.key = key
        if self.graph is None:
            if not self.warm:
                self.warm = True
                launches()
                return
            try:
                with wp.ScopedCapture(device=self.device) as capture:
                    launches()
            except Exception as err:  # a sync or an op Warp cannot capture: nothing ran, so run it now
                self.failed = True
                warnings.warn(f"{self.what} could not be captured as a graph ({err}); it runs eagerly from "
                              "here on (--set sim.graph=false says so up front)")
                launches()
                return
            self.graph = capture.graph
            self.captures += 1
        wp.capture_launch(self.graph)

"""Where a training iteration's time goes, for ``warpduel bench --train`` (docs/training.md#where-the-time-goes).

The training code marks its phases with :func:`phase`; nothing is measured unless a
:class:`PhaseClock` is running (the benchmark starts one), so training itself pays one global read
per mark. A phase's time excludes the phases marked inside it (the env step holds the physics).
On a GPU the clock synchronises the device at every edge so that a phase is charged the device
work it queued, not the microseconds it took to queue it; a phase inside a CUDA graph capture is
not timed (the replay of the graph is, as a whole, by the mark around it).
"""

from __future__ import annotations

import contextlib
import functools
import time
from collections import defaultdict

import torch

# the phases the training code marks, in the order the benchmark prints them; "other" is the rest
# of the iteration (metrics, schedules, the opponent pool, checkpoint bookkeeping)
PHASES = ("physics", "env", "policy", "bookkeeping", "update")

_running: PhaseClock | None = None


class PhaseClock:
    """Seconds per phase between :meth:`start` and :meth:`stop`."""

    def __init__(self, device: torch.device | str = "cpu"):
        self.device = torch.device(device)
        self.seconds: dict[str, float] = defaultdict(float)
        self.world = None  # the last world a marked physics step ran (the benchmark times its raw step)
        self._stack: list[list] = []  # [name, start, seconds of the phases inside it]

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def start(self) -> None:
        """Time the marked phases from now on (one clock at a time)."""
        global _running
        self.reset()
        _running = self

    def stop(self) -> None:
        global _running
        if _running is self:
            _running = None

    def reset(self) -> None:
        self.seconds.clear()

    def enter(self, name: str) -> None:
        self._sync()
        self._stack.append([name, time.perf_counter(), 0.0])

    def leave(self) -> None:
        self._sync()
        name, start, inner = self._stack.pop()
        elapsed = time.perf_counter() - start
        self.seconds[name] += elapsed - inner
        if self._stack:
            self._stack[-1][2] += elapsed


def _capturing() -> bool:
    return torch.cuda.is_available() and torch.cuda.is_current_stream_capturing()


@contextlib.contextmanager
def phase(name: str, world=None):
    """Charge the enclosed work to ``name`` (one of :data:`PHASES`) if a clock is running;
    ``world``: the world a physics phase steps, kept for the benchmark's raw step at its states."""
    clock = _running
    if clock is None or _capturing():
        yield
        return
    if world is not None:
        clock.world = world
    clock.enter(name)
    try:
        yield
    finally:
        clock.leave()


def timed(name: str):
    """A method decorator: the whole call is phase ``name``."""
    def wrap(fn):
        @functools.wraps(fn)
        def timed_call(*args, **kwargs):
            with phase(name):
                return fn(*args, **kwargs)
        return timed_call
    return wrap

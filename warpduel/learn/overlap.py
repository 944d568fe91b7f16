"""The PPO update of one iteration's samples beside the next iteration's rollout (``ppo.overlap_update``;
docs/training.md#overlapped-update).

A learner whose update overlaps keeps two copies of its policy: the *behaviour* policy the collector
acts with, and the learner's own, which the update changes. Iteration i copies the learner's weights
into the behaviour policy, queues the update of iteration i − 1's samples on a side stream, and
collects iteration i's samples with the behaviour policy on the main stream; on a GPU the two run at
once (a rollout of a few thousand worlds leaves most of the GPU's cores idle). The samples PPO learns
from were drawn by the policy of one update before, so the update uses the decoupled PPO objective
(``PPO._decouple``). The CPU runs the same schedule one after the other, so a CPU run learns what a
GPU run learns. The host queues the rollout beside the update only if queueing the update needs no
host sync: the graphed update of one process (a KL-adaptive lr run eagerly syncs at every step).

A checkpoint is taken with nothing pending: the samples still waiting are learnt from first
(:meth:`Pipeline.flush`), after the behaviour policy has taken the weights the next rollout acts
with; the checkpoint keeps those and the update's metrics, which go out with the next iteration's.
So a run that checkpoints (or stops and resumes) learns exactly what one that does not learns.
"""

from __future__ import annotations

import contextlib
from typing import Any

import torch

from warpduel.learn.rollout import RolloutBuffer


def copy_module_(dst: torch.nn.Module, src: torch.nn.Module) -> None:
    """``dst``'s parameters and buffers ← ``src``'s, in place (graphs keep reading ``dst``'s storage)."""
    with torch.no_grad():
        torch._foreach_copy_([*dst.parameters(), *dst.buffers()], [*src.parameters(), *src.buffers()])


class SideStream:
    """Work queued inside :meth:`queue` runs after what the current stream had queued, and beside
    what it queues next; :meth:`join` makes the current stream wait for it. On the CPU both are
    plain sequential code."""

    def __init__(self, device: torch.device):
        self.stream = torch.cuda.Stream(device=device) if device.type == "cuda" else None

    @contextlib.contextmanager
    def queue(self):
        if self.stream is None:
            yield
            return
        self.stream.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(self.stream):
            yield

    def join(self) -> None:
        if self.stream is not None:
            torch.cuda.current_stream().wait_stream(self.stream)


class Pipeline:
    """One learner's overlapped update: the samples waiting to be learnt from (a copy of the
    collector's buffer and the moments of their observations) and the update in flight."""

    def __init__(self, ppo, buffer: RolloutBuffer, device: torch.device):
        self.ppo = ppo
        self.samples = buffer.empty_like()
        self.side = SideStream(device)
        self.waiting = False  # samples copied in and not yet learnt from
        self.moments = None
        self.tag: Any = None  # what the caller noted with the waiting samples (transfer: their iteration)
        self.behaviour_set = False  # the behaviour policy already holds the next rollout's weights (a flush set them)
        self.carried: dict[str, float] | None = None  # a flushed update's metrics, for the next iteration's row
        self._in_flight: dict[str, Any] | None = None

    def state_dict(self) -> dict[str, Any]:
        assert not self.waiting and self._in_flight is None, "flush before saving"
        return {"behaviour_set": self.behaviour_set, "carried": self.carried}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.behaviour_set, self.carried = bool(state["behaviour_set"]), state["carried"]

    def take_carried(self) -> dict[str, float] | None:
        carried, self.carried = self.carried, None
        return carried

    def hand_over(self, buffer: RolloutBuffer, moments, tag: Any = None) -> None:
        """Keep this iteration's samples for the next iteration's update (a copy: the collector
        refills ``buffer`` meanwhile)."""
        self.samples.copy_(buffer)
        self.moments, self.tag, self.waiting = moments, tag, True

    def start(self, before=lambda: None, after=lambda: None) -> bool:
        """Queue the update of the waiting samples on the side stream (``before`` and ``after`` run
        there around it, e.g. the transfer schedule and the decoder anchor); False if none wait."""
        if not self.waiting:
            return False
        with self.side.queue():
            before()
            self._in_flight = self.ppo.begin_update(self.samples, self.moments)
            after()
        self.waiting, self.moments = False, None
        return True

    def finish(self) -> dict[str, float] | None:
        """Wait for the update in flight; its metrics (None if there was none)."""
        if self._in_flight is None:
            return None
        with self.side.queue():  # its tensors were made on the side stream: used there only
            metrics = self.ppo.finish_update(self._in_flight)
        self.side.join()
        self._in_flight = None
        return metrics

    def discard(self) -> None:
        """Forget the waiting samples (a checkpoint was loaded in their place)."""
        self.finish()
        self.waiting, self.moments, self.tag = False, None, None
        self.behaviour_set, self.carried = False, None

    def flush(self, before=lambda: None, after=lambda: None) -> dict[str, float] | None:
        """Learn from the samples still waiting now (before a checkpoint): nothing stays pending."""
        self.finish()
        return self.finish() if self.start(before, after) else None

"""Transfer schedule (paper §4.4): Enc-only (decoder frozen) for the first K iterations, then alternate
every M iterations between Enc-Dec-e2e and Enc-only. ``enc-only`` and ``e2e`` are the two
constant schedules of the paper's comparison. ``decoder_anchor`` (ours, off by default) pulls a
decoder trained end to end back toward the pretrained one after every e2e iteration: the
co-trained decoders of our CPU campaign drifted into motions that topple (docs/training.md).
``explore_std_final`` (ours, off by default) anneals the players' exploration noise geometrically
from the decoder's σ: bouts play the mean action, and a policy trained only under the full noise can
lose what its mean action does (docs/training.md#exploration-noise-annealing)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from warpduel.errors import WarpduelError

MODES = ("enc-only", "e2e", "alternating")
FROZEN_SEATS = ("", "red", "blue")


def learning_seat(frozen_seat: str) -> str:
    """The seat that learns while ``frozen_seat`` plays without learning ('' when both learn)."""
    return {"red": "blue", "blue": "red"}.get(frozen_seat, "")


@dataclass(frozen=True)
class TransferSchedule:
    mode: str = "alternating"
    enc_only_iters: int = 300
    alternate_every: int = 50
    decoder_anchor: float = 0.0  # per e2e iteration, this fraction of the decoder's drift is undone
    explore_std_final: float = 0.0  # 0 = off (the decoder's σ throughout, the paper); else the σ reached
    explore_anneal_start: int = 0  # the iteration the annealing starts at
    explore_anneal_iters: int = 500  # iterations from the decoder's σ to explore_std_final
    # > 0: the sport's start_distance_range shrinks linearly to 0 over this many iterations from
    # start_widen_from, so training starts widen to the official distance (docs/training.md#start-widening)
    start_widen_iters: int = 0
    start_widen_from: int = 0
    # "red" or "blue" (ours, off by default): that seat plays with its exploration noise but does not
    # learn, so the other learns a best response to a fixed opponent (docs/training.md#a-frozen-seat)
    frozen_seat: str = ""

    def validate(self) -> None:
        if self.mode not in MODES:
            raise WarpduelError(f"unknown schedule {self.mode!r}", hint=f"choose one of {', '.join(MODES)}")
        if self.enc_only_iters < 0:
            raise WarpduelError(f"--enc-only-iters must be ≥ 0, got {self.enc_only_iters}")
        if self.alternate_every < 1:
            raise WarpduelError(f"--alternate-every must be ≥ 1, got {self.alternate_every}")
        if not 0.0 <= self.decoder_anchor < 1.0:
            raise WarpduelError(f"schedule.decoder_anchor must be in [0, 1), got {self.decoder_anchor}",
                                hint="the fraction of the decoder's drift from the pretrained one undone per "
                                     "e2e iteration, e.g. 0.01; 0 = off (the paper)")
        if self.explore_std_final < 0 or not math.isfinite(self.explore_std_final):
            raise WarpduelError(f"schedule.explore_std_final must be ≥ 0, got {self.explore_std_final}",
                                hint="the exploration σ the annealing ends at, e.g. 0.05; 0 = off (the decoder's σ)")
        if self.explore_anneal_start < 0 or self.explore_anneal_iters < 1:
            raise WarpduelError("schedule.explore_anneal_start must be ≥ 0 and schedule.explore_anneal_iters ≥ 1, "
                                f"got {self.explore_anneal_start} and {self.explore_anneal_iters}")
        if self.start_widen_iters < 0 or self.start_widen_from < 0:
            raise WarpduelError("schedule.start_widen_iters and schedule.start_widen_from must be ≥ 0, got "
                                f"{self.start_widen_iters} and {self.start_widen_from}")
        if self.frozen_seat not in FROZEN_SEATS:
            raise WarpduelError(f"schedule.frozen_seat must be one of {', '.join(map(repr, FROZEN_SEATS))}, "
                                f"got {self.frozen_seat!r}", hint="the seat that plays without learning; '' = both learn")
        if self.mode != "alternating" and (self.enc_only_iters, self.alternate_every) != (300, 50):
            raise WarpduelError(f"--enc-only-iters/--alternate-every (schedule.enc_only_iters / alternate_every, "
                                f"{self.enc_only_iters} / {self.alternate_every}) only apply to --schedule alternating, "
                                f"not {self.mode!r}", hint="drop them (from a --config file too) or use --schedule alternating")

    def freezes_decoder(self) -> bool:
        """Whether any iteration trains with the decoder frozen (Enc-only)."""
        return self.mode != "e2e"

    def phase(self, iteration: int) -> str:
        """The phase of (0-based) ``iteration``: "enc-only" or "e2e"."""
        if self.mode != "alternating":
            return self.mode
        if iteration < self.enc_only_iters:
            return "enc-only"
        block = (iteration - self.enc_only_iters) // self.alternate_every
        return "e2e" if block % 2 == 0 else "enc-only"

    def unfreezes_at(self, iteration: int) -> bool:
        """Whether ``iteration`` begins an e2e phase after an Enc-only one."""
        return iteration > 0 and self.phase(iteration) == "e2e" and self.phase(iteration - 1) == "enc-only"

    def start_range(self, iteration: int, configured: float) -> float:
        """The start-distance range of ``iteration``: ``configured`` (the sport's) until the widening
        starts, then linearly to 0 (every start at the official distance) over ``start_widen_iters``."""
        if self.start_widen_iters == 0:
            return configured
        done = min(1.0, max(0.0, (iteration - self.start_widen_from) / self.start_widen_iters))
        return configured * (1.0 - done)

    def explore_std(self, iteration: int, start_std: float) -> float:
        """The exploration σ of ``iteration``: ``start_std`` (the decoder's) until the annealing starts,
        then geometrically to ``explore_std_final`` over ``explore_anneal_iters``, then that."""
        if self.explore_std_final == 0.0:
            return start_std
        done = min(1.0, max(0.0, (iteration - self.explore_anneal_start) / self.explore_anneal_iters))
        return start_std * (self.explore_std_final / start_std) ** done

    def set_noise(self, policy, iteration: int) -> None:
        """``policy``'s σ for ``iteration`` (in place: captured CUDA graphs read the same tensor). A
        function of the iteration alone, so a resumed run continues the annealing exactly."""
        if self.explore_std_final == 0.0:
            return
        if policy.log_std.requires_grad:
            raise WarpduelError("schedule.explore_std_final anneals a constant noise; these players learn theirs",
                                hint="set policy.learn_std = false or schedule.explore_std_final = 0")
        with torch.no_grad():
            policy.log_std.fill_(math.log(self.explore_std(iteration, policy.cfg.action_std)))

    def apply(self, policy, iteration: int, ppo=None) -> str:
        """Freeze or unfreeze ``policy``'s motor decoder for ``iteration``; returns the phase. ``ppo``
        (its learner) takes up the phase's learning rate, and where the decoder is unfrozen restarts
        the decoder's Adam momentum: the first moment left from the last e2e phase, many iterations
        old, would otherwise push the decoder for its first ~10 steps in a direction the encoder has
        since moved away from."""
        phase = self.phase(iteration)
        policy.freeze_decoder(phase == "enc-only")
        self.set_noise(policy, iteration)
        if ppo is not None:
            ppo.enter_phase(phase)  # each phase's own learning rate
            if self.unfreezes_at(iteration):
                ppo.restart_momentum(policy.decoder.parameters())
        return phase

    def pull_decoder(self, policy, anchor: list, phase: str) -> None:
        """After an e2e iteration's update: move ``policy``'s decoder ``decoder_anchor`` of the way
        back to ``anchor`` (the pretrained decoder's parameters, in ``decoder.parameters()`` order),
        i.e. θ ← (1 − ρ)·θ + ρ·θ₀; Enc-only iterations leave the frozen decoder alone."""
        if phase != "e2e" or self.decoder_anchor == 0.0:
            return
        with torch.no_grad():
            torch._foreach_lerp_(list(policy.decoder.parameters()), anchor, self.decoder_anchor)

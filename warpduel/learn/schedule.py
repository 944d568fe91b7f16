"""Transfer schedule (paper §4.4): Enc-only (decoder frozen) for the first K iterations, then alternate
every M iterations between Enc-Dec-e2e and Enc-only. ``enc-only`` and ``e2e`` are the two
constant schedules of the paper's comparison."""

from __future__ import annotations

from dataclasses import dataclass

from warpduel.errors import WarpduelError

MODES = ("enc-only", "e2e", "alternating")


@dataclass(frozen=True)
class TransferSchedule:
    mode: str = "alternating"
    enc_only_iters: int = 300
    alternate_every: int = 50

    def validate(self) -> None:
        if self.mode not in MODES:
            raise WarpduelError(f"unknown schedule {self.mode!r}", hint=f"choose one of {', '.join(MODES)}")
        if self.enc_only_iters < 0:
            raise WarpduelError(f"--enc-only-iters must be ≥ 0, got {self.enc_only_iters}")
        if self.alternate_every < 1:
            raise WarpduelError(f"--alternate-every must be ≥ 1, got {self.alternate_every}")
        if self.mode != "alternating" and (self.enc_only_iters, self.alternate_every) != (300, 50):
            raise WarpduelError(f"--enc-only-iters/--alternate-every only apply to --schedule alternating, "
                                f"not {self.mode!r}", hint="drop them or use --schedule alternating")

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

    def apply(self, policy, iteration: int, ppo=None) -> str:
        """Freeze or unfreeze ``policy``'s motor decoder for ``iteration``; returns the phase. ``ppo``
        (its learner) takes up the phase's learning rate, and where the decoder is unfrozen restarts
        the decoder's Adam momentum: the first moment left from the last e2e phase, many iterations
        old, would otherwise push the decoder for its first ~10 steps in a direction the encoder has
        since moved away from."""
        phase = self.phase(iteration)
        policy.freeze_decoder(phase == "enc-only")
        if ppo is not None:
            ppo.enter_phase(phase)  # each phase's own learning rate
            if self.unfreezes_at(iteration):
                ppo.restart_momentum(policy.decoder.parameters())
        return phase

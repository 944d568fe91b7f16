"""The phase clock behind ``bench --train``'s phases: exclusive times of nested phases, and no
measuring unless a clock was started."""

import time

import pytest

from warpduel.learn.phase_clock import PhaseClock, phase, timed


def test_a_phase_inside_another_is_charged_to_itself_only():
    clock = PhaseClock("cpu")
    clock.start()
    try:
        with phase("env"):
            time.sleep(0.02)
            with phase("physics"):
                time.sleep(0.05)
        with phase("physics"):
            time.sleep(0.01)
    finally:
        clock.stop()
    assert clock.seconds["physics"] == pytest.approx(0.06, abs=0.02)
    assert clock.seconds["env"] == pytest.approx(0.02, abs=0.015)


def test_nothing_is_measured_without_a_started_clock():
    clock = PhaseClock("cpu")

    @timed("update")
    def update():
        return 7

    assert update() == 7  # a no-op wrapper without a clock
    with phase("env"):
        pass
    clock.start()
    clock.stop()
    with phase("env"):
        time.sleep(0.01)
    assert update() == 7
    assert dict(clock.seconds) == {}


def test_the_last_world_stepped_is_kept_for_the_raw_step_at_its_states():
    clock = PhaseClock("cpu")
    world = object()
    clock.start()
    try:
        with phase("physics", world=world):
            pass
    finally:
        clock.stop()
    assert clock.world is world and clock.seconds["physics"] >= 0

"""Shared fixtures: tiny CPU worlds built once per session (Warp's CPU compile is slow)."""

from __future__ import annotations

import dataclasses

import pytest
import warp as wp

wp.config.quiet = True

from warpduel.config import BOXING, FENCING, WorldConfig  # noqa: E402
from warpduel.world import DuelWorld  # noqa: E402

# Close enough that a straight arm (boxing) or a levelled blade (fencing) reaches the opponent.
PUNCH_DISTANCE = 0.65
THRUST_DISTANCE = 1.2


@pytest.fixture(scope="session")
def boxing_world() -> DuelWorld:
    sport = dataclasses.replace(BOXING, start_distance=PUNCH_DISTANCE)
    return DuelWorld(WorldConfig(sport=sport, worlds=2, players=2, seed=1), device="cpu")


@pytest.fixture(scope="session")
def fencing_world() -> DuelWorld:
    sport = dataclasses.replace(FENCING, start_distance=THRUST_DISTANCE)
    return DuelWorld(WorldConfig(sport=sport, worlds=2, players=2, seed=1), device="cpu")

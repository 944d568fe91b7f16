"""The sports registry: each sport described once, everything else reads it.

A :class:`Sport` names its world (character, arena, ground friction, start distance), its rules
(a :class:`~warpduel.envs.competition_config.CompetitionConfig` subclass whose defaults are the
official rules), its two-player env class, the motor decoder's expert count, a player's
observation size, its built-in clips and how its scoreboard counts. Pretraining, transfer,
bouts, the CLI and the policy all look a sport up here (:func:`get`); a new sport is one
:func:`register` call (see ``tests/test_sports.py`` for a toy third sport added that way).

Numbers and their sources: docs/rules.md (arenas, start distances, bout lengths) and
docs/model.md (experts per sport, observation sizes).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from dataclasses import dataclass
from typing import Any

from warpduel.config import SportConfig
from warpduel.envs.competition_config import CompetitionConfig
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.envs.fencing_config import FencingConfig
from warpduel.errors import WarpduelError


@dataclass(frozen=True)
class Sport:
    name: str
    world: SportConfig
    rules: type[CompetitionConfig]
    env: str  # "module:Class" of its CompetitionEnv, imported when a world is built (the CLI starts without Warp)
    experts: int  # motor-decoder experts
    # a player's observation size: player files are checked against it before any world is built,
    # and the env refuses to build if its observation layout gives another size
    obs_dim: int
    clips: str  # the built-in clip set it imitates and starts bouts from (warpduel.motion.builtin)
    length_key: str  # the rules' field holding the bout length in seconds
    scored_by: str  # "damage" (summed strike force) or "touches": the scoreboard's score column

    def __post_init__(self) -> None:
        if self.scored_by not in ("damage", "touches"):
            raise ValueError(f"{self.name}: scored_by must be 'damage' or 'touches', got {self.scored_by!r}")
        if self.length_key not in {f.name for f in dataclasses.fields(self.rules)}:
            raise ValueError(f"{self.name}: {self.rules.__name__} has no field {self.length_key!r}")

    def env_class(self) -> type:
        module, _, cls = self.env.partition(":")
        return getattr(importlib.import_module(module), cls)

    def official_rules(self, **changes: Any) -> CompetitionConfig:
        return self.rules(**changes)

    def official_length_s(self) -> float:
        return float(getattr(self.rules(), self.length_key))

    def rules_with_length(self, rules: CompetitionConfig, seconds: float) -> CompetitionConfig:
        return dataclasses.replace(rules, **{self.length_key: float(seconds)})

    @property
    def action_dim(self) -> int:
        return _action_dim(str(self.world.character_path()))


@functools.lru_cache(maxsize=None)
def _action_dim(character: str) -> int:
    from warpduel.character import inspect_character

    return inspect_character(character).action_dim


_REGISTRY: dict[str, Sport] = {}


def register(sport: Sport) -> Sport:
    """Add (or replace) a sport; returns it."""
    _REGISTRY[sport.name] = sport
    return sport


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def get(name: str) -> Sport:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise WarpduelError(f"unknown sport {name!r}", hint=f"choose {' or '.join(names())}") from None


def help_text() -> str:
    """The ``--sport`` help line of every command."""
    return f"The sport: {' or '.join(names())}."


BOXING = register(Sport(
    "boxing", SportConfig("boxing", "boxer.usda", "ring.usda", ground_friction=0.8, start_distance=2.0),
    rules=BoxingConfig, env="warpduel.envs.boxing:BoxingEnv", experts=8, obs_dim=582, clips="boxing",
    length_key="match_s", scored_by="damage"))
FENCING = register(Sport(
    "fencing", SportConfig("fencing", "fencer.usda", "piste.usda", ground_friction=0.6, start_distance=4.0),
    rules=FencingConfig, env="warpduel.envs.fencing:FencingEnv", experts=4, obs_dim=698, clips="fencing",
    length_key="bout_s", scored_by="touches"))

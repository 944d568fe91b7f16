"""Typed configuration: every number of the simulation and the sports, with defaults (sources: docs/).

Configs are frozen dataclasses. :func:`load_toml` / :func:`override` build modified copies from a
TOML file or ``section.key=value`` strings, rejecting unknown keys with a one-line error.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from warpduel.errors import WarpduelError
from warpduel.formats import config_without_version

def asset_path(name: str) -> Path:
    """Path of a file shipped in ``assets/usd``."""
    return Path(str(resources.files("warpduel.assets.usd").joinpath(name)))


CPU_SOLVERS = ("mujoco-warp", "mujoco-c")
DYNAMICS_KEYS = ("physics_hz", "control_hz", "iterations", "ls_iterations", "use_mujoco_contacts", "action_range")


def dynamics_of(meta: dict) -> dict[str, Any]:
    """The recorded physics settings of a player or decoder file's ``meta`` (its reader checked
    that they are all there: warpduel.formats)."""
    return {k: meta["sim"][k] for k in DYNAMICS_KEYS}


def describe_dynamics_difference(a: dict, b: dict) -> str:
    return ", ".join(f"{k} {a[k]} vs {b[k]}" for k in DYNAMICS_KEYS if a.get(k) != b.get(k))


def with_dynamics(sim: "SimConfig", dynamics: dict[str, Any]) -> "SimConfig":
    return dataclasses.replace(sim, **{k: dynamics[k] for k in DYNAMICS_KEYS})


@dataclass(frozen=True)
class SimConfig:
    """Physics stepping (docs/model.md#physics; the paper: 480 Hz physics, 30 Hz control).

    240 Hz is the default: against the paper's 480 Hz it keeps open-loop tracking of the built-in
    clips, a 10 s stand and the scripted strikes' peak forces, with no non-finite world, at twice
    the steps per second, where 120 Hz loses a quarter of the lunge (``bench/physics_settings.py``;
    the numbers: bench/results/NOTES.md#physics-rate). ``--set sim.physics_hz=480`` gives the
    paper's rate.
    """

    physics_hz: int = 240
    control_hz: int = 30
    # MuJoCo-Warp capacities per world: the default njmax overflows with two characters.
    njmax: int = 300
    nconmax: int = 150
    iterations: int = 100
    ls_iterations: int = 50
    use_mujoco_contacts: bool = True
    # Sample contact forces every k physics substeps (and always at the last one), keeping the
    # max over the control step, so that a short impact between two control steps is not missed.
    contact_sample_every: int = 1
    action_range: float = 3.0  # rad, around the rest pose
    # Physics on a CPU device: "mujoco-c" steps every world with MuJoCo's C library in MuJoCo's
    # threaded rollout (warpduel.mujoco_c, ~10x MuJoCo-Warp's CPU kernels, the same algorithm);
    # "mujoco-warp" runs MuJoCo-Warp's kernels on the CPU. GPUs always run MuJoCo-Warp.
    cpu_solver: str = "mujoco-c"
    cpu_threads: int = 0  # threads of MuJoCo's rollout for "mujoco-c"; 0 = one per core (results do not depend on it)
    # An env's whole control step (physics and the env's own kernels) replayed as one graph: a CUDA
    # graph on a GPU, Warp's CPU graph with cpu_solver "mujoco-warp" (docs/training.md#speed).
    # How a step runs, not what it computes.
    graph: bool = True

    def dynamics(self) -> dict[str, Any]:
        """The settings a policy's motor skills depend on; player and decoder files record them."""
        return {k: getattr(self, k) for k in DYNAMICS_KEYS}

    @property
    def substeps(self) -> int:
        return self.physics_hz // self.control_hz

    @property
    def physics_dt(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_hz

    def validate(self) -> None:
        if self.physics_hz <= 0 or self.control_hz <= 0:
            raise WarpduelError("sim.physics_hz and sim.control_hz must be positive")
        if self.physics_hz % self.control_hz:
            raise WarpduelError(
                f"sim.physics_hz ({self.physics_hz}) must be a multiple of sim.control_hz ({self.control_hz})"
            )
        if self.contact_sample_every < 1:
            raise WarpduelError("sim.contact_sample_every must be at least 1")
        if self.action_range <= 0:
            raise WarpduelError("sim.action_range must be positive")
        if self.cpu_threads < 0:
            raise WarpduelError(f"sim.cpu_threads must be 0 (one per core) or more, got {self.cpu_threads}")
        # MuJoCo-Warp's capacities and solver iterations: 0 or less gives no constraints or no
        # solve at all (the CPU solver ignored them silently), so a run would learn nothing real
        for name in ("njmax", "nconmax", "iterations", "ls_iterations"):
            if getattr(self, name) < 1:
                raise WarpduelError(f"sim.{name} must be a whole number of at least 1, got {getattr(self, name)}",
                                    hint=f"the default is {getattr(SimConfig, name)}")
        if self.cpu_solver not in CPU_SOLVERS:
            raise WarpduelError(f"sim.cpu_solver must be one of {', '.join(CPU_SOLVERS)}, got {self.cpu_solver!r}")


@dataclass(frozen=True)
class SportConfig:
    """What differs between the two sports at the world level."""

    name: str
    character: str  # USD path, or the name of a shipped asset ("boxer.usda")
    arena: str
    ground_friction: float
    start_distance: float  # metres between the two players' roots at the start

    def character_path(self) -> Path:
        return _resolve_asset(self.character)

    def arena_path(self) -> Path:
        return _resolve_asset(self.arena)


def _resolve_asset(name: str) -> Path:
    p = Path(name)
    if p.is_absolute() or p.parent != Path(".") or p.exists():
        return p
    return asset_path(name)


def sport_config(name: str) -> SportConfig:
    """The world of a registered sport (warpduel.sports); one-line error for an unknown one."""
    from warpduel.sports import get

    return get(name).world


@dataclass(frozen=True)
class WorldConfig:
    sport: SportConfig = field(default_factory=lambda: sport_config("boxing"))
    sim: SimConfig = field(default_factory=SimConfig)
    worlds: int = 1
    players: int = 2
    seed: int = 0


def _sections_field(cfg: Any) -> dataclasses.Field | None:
    """A field holding named sections (``metadata["sections"]``: name → its default, e.g. every
    sport's rules): in TOML each is a table of its own at this level (``[boxing]``)."""
    return next((f for f in dataclasses.fields(cfg) if "sections" in f.metadata), None)


def replace_from_mapping(cfg: Any, values: dict[str, Any], where: str) -> Any:
    """A copy of dataclass ``cfg`` with ``values`` applied (nested dicts for nested configs)."""
    sections = _sections_field(cfg)
    names = {f.name: f for f in dataclasses.fields(cfg) if f is not sections}
    changes = {}
    for key, value in values.items():
        if key not in names and sections is not None:
            tables = dict(changes.get(sections.name, getattr(cfg, sections.name)))
            try:
                current = tables[key] if key in tables else sections.metadata["sections"](key)
            except WarpduelError:
                current = None
            if current is not None:
                if not isinstance(value, dict):
                    raise WarpduelError(f"{where}: {key} must be a table")
                tables[key] = replace_from_mapping(current, value, f"{where}.{key}")
                changes[sections.name] = tables
                continue
        if key not in names:
            known = list(names) + (list(getattr(cfg, sections.name)) if sections is not None else [])
            raise WarpduelError(f"{where}: unknown key {key!r}", hint=f"known keys: {', '.join(known)}")
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise WarpduelError(f"{where}: {key} must be a table")
            changes[key] = replace_from_mapping(current, value, f"{where}.{key}")
        else:
            if isinstance(current, tuple) and isinstance(value, list):
                # TOML has arrays, the configs hold tuples (hashable, frozen)
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            elif isinstance(current, tuple) and not isinstance(value, tuple):
                raise WarpduelError(f"{where}: {key} must be a list, got {value!r}",
                                    hint=f'e.g. {key} = [{value!r}]'.replace("'", '"'))
            if isinstance(current, str) and not isinstance(value, str):
                raise WarpduelError(f"{where}: {key} must be a string, got {value!r}")
            if current is None and value is not None:
                _check_optional(names[key], value, f"{where}: {key}")
            if isinstance(current, bool) and not isinstance(value, bool):
                raise WarpduelError(f"{where}: {key} must be true or false")
            if isinstance(current, (int, float)) and not isinstance(current, bool):
                if not isinstance(value, (int, float)) or isinstance(value, bool):
                    raise WarpduelError(f"{where}: {key} must be a number, got {value!r}")
                if not math.isfinite(value):
                    raise WarpduelError(f"{where}: {key} must be a finite number, got {value!r}")
                if isinstance(current, int) and value != int(value):
                    raise WarpduelError(f"{where}: {key} must be a whole number, got {value!r}")
                value = type(current)(value)
            changes[key] = value
    return dataclasses.replace(cfg, **changes)


def layered_settings(base: Any, apply: Callable[[Any, dict, str], Any], *, file: dict | None = None,
                     file_name: str = "", flags: dict | None = None, sets: list[str] = ()) -> Any:
    """A command's settings in the one order every command uses: ``base`` (the defaults) < the
    TOML ``file`` (--config) < the ``flags`` the user typed (nested like the TOML) < ``--set``
    items. ``apply(cfg, mapping, where)`` applies one layer (a stage's own, e.g. resolving its
    policy for its sport), and names ``where`` a bad key or value came from."""
    cfg = base
    for layer, where in ((file, file_name or "--config"), (flags, "the command's flags"),
                         (parse_overrides(list(sets)), "--set")):
        if layer:
            cfg = apply(cfg, layer, where)
    return cfg


def _check_optional(f: dataclasses.Field, value: Any, what: str) -> None:
    """A setting whose default is None (off) gets the type its annotation names, e.g. ``float | None``."""
    kind = f.type if isinstance(f.type, str) else str(f.type)
    names = {part.strip() for part in kind.split("|")}
    number = bool(names & {"float", "int"})
    if number and (not isinstance(value, (int, float)) or isinstance(value, bool)):
        raise WarpduelError(f"{what} must be a number, got {value!r}")
    if number and not math.isfinite(value):
        raise WarpduelError(f"{what} must be a finite number, got {value!r}")
    if "str" in names and not isinstance(value, str):
        raise WarpduelError(f"{what} must be a string, got {value!r}")


SEED_MAX = 2**31 - 1
# Worlds one process simulates: 8,192 two-player worlds fill an H200 (docs/performance.md's bench rows); far more
# than this never fits in memory, and a typo (--bouts 100000000) would otherwise run until killed.
MAX_WORLDS = 65_536
MAX_SIMULATED_S = 3600.0  # one bout or tracking run: an hour of simulated time


def check_worlds(n: int, what: str = "--worlds") -> int:
    """Worlds for one process: at least 1, at most MAX_WORLDS, refused in one line otherwise."""
    if not 1 <= int(n) <= MAX_WORLDS:
        raise WarpduelError(f"{what} must be between 1 and {MAX_WORLDS:,} per process, got {n:,}",
                            hint="more worlds than fit one GPU: run several processes (torchrun) instead")
    return int(n)


def check_seconds(seconds: float, what: str) -> float:
    """Simulated seconds: finite, positive, at most MAX_SIMULATED_S."""
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_SIMULATED_S):
        raise WarpduelError(f"{what} must be a number of seconds in (0, {MAX_SIMULATED_S:g}], got {seconds}")
    return float(seconds)


def check_seed(seed: int) -> int:
    """Seeds feed 32-bit generators on the device: refuse what would wrap instead of wrapping."""
    if not 0 <= int(seed) <= SEED_MAX:
        raise WarpduelError(f"--seed must be between 0 and {SEED_MAX}, got {seed}")
    return int(seed)


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML config file's settings, its format version checked and taken out (warpduel.formats)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise WarpduelError(f"{path}: config file not found") from None
    except IsADirectoryError:
        raise WarpduelError(f"{path}: a folder, not a TOML config file") from None
    except OSError as e:
        raise WarpduelError(f"{path}: cannot read the config file ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise WarpduelError(f"{path}: not a text file (TOML is UTF-8)") from None
    except tomllib.TOMLDecodeError as e:
        raise WarpduelError(f"{path}: not valid TOML ({e})") from None
    return config_without_version(path, data)


def load_toml(cfg: Any, path: Path) -> Any:
    """A copy of dataclass ``cfg`` with the settings of the TOML file at ``path``."""
    return replace_from_mapping(cfg, read_toml(path), str(path))


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["sim.njmax=400", "sport.ground_friction=0.7"]`` → nested dict, values parsed as TOML."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise WarpduelError(f"--set expects key=value, got {item!r}", hint="e.g. --set sim.njmax=400")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # bare words are strings
        node = out
        parts = key.strip().split(".")
        for n, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                table = ".".join(parts[:n + 1])
                raise WarpduelError(f"--set {key.strip()}: {table} was also set to a value; it is a table of settings")
        if isinstance(node.get(parts[-1]), dict):
            raise WarpduelError(f"--set {key.strip()}: it is a table of settings, set one of its keys "
                                f"(e.g. --set {key.strip()}.KEY=VALUE)")
        node[parts[-1]] = value
    return out

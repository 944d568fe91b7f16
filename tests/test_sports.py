"""The sports registry: a toy third sport added through ``warpduel.sports.register`` alone plays
bouts, builds its env and policy, and plays through ``warpduel fight`` — no other module knows
about it. (``--help`` texts are built when the CLI is imported: they list the sports registered
by then, so a plugin registers before importing ``warpduel.cli``.)"""

from __future__ import annotations

import dataclasses
import json

import pytest

from warpduel import sports
from warpduel.config import SportConfig, sport_config
from warpduel.envs.boxing import BoxingEnv
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.errors import WarpduelError


@dataclasses.dataclass(frozen=True)
class SparringConfig(BoxingConfig):
    match_s: float = 0.2  # 6 control steps: a drill, not a match
    start_distance: float = 1.5
    start_pair_yaw: float = 0.0


class SparringEnv(BoxingEnv):
    SPORT = "sparring"
    CONFIG = SparringConfig


@pytest.fixture
def sparring():
    entry = sports.register(sports.Sport(
        "sparring", SportConfig("sparring", "boxer.usda", "ring.usda", ground_friction=0.9, start_distance=1.5),
        rules=SparringConfig, env="tests.test_sports:SparringEnv", experts=2, obs_dim=582, clips="boxing",
        length_key="match_s", scored_by="damage"))
    yield entry
    sports.unregister("sparring")
    assert "sparring" not in sports.names()


def test_builtin_sports_are_registered():
    assert sports.names()[:2] == ("boxing", "fencing")
    assert (sports.get("boxing").experts, sports.get("fencing").experts) == (8, 4)
    assert sports.get("fencing").official_length_s() == 20.0 and sports.get("boxing").official_length_s() == 60.0
    with pytest.raises(WarpduelError, match="unknown sport 'curling'"):
        sports.get("curling")
    with pytest.raises(ValueError, match="no field"):
        sports.Sport("bad", sports.BOXING.world, BoxingConfig, "x:Y", 1, 1, "boxing", "bout_s", "damage")


def test_a_registered_sport_plays_everywhere(sparring, cli):
    from warpduel.bout import RANDOM, load_player, run_bouts
    from warpduel.envs.factory import make_competition_env
    from warpduel.policy import PolicyConfig
    from warpduel.transfer import TransferConfig

    assert sport_config("sparring").ground_friction == 0.9
    assert PolicyConfig.for_sport("sparring").num_experts == 2
    assert isinstance(TransferConfig(sport="sparring", source="x").rules(), SparringConfig)
    assert "sparring" in sports.help_text()

    env = make_competition_env("sparring", 2)
    assert isinstance(env, SparringEnv) and env.obs_dim == sparring.obs_dim
    assert abs(env.world.sport.ground_friction - 0.9) < 1e-9
    run = run_bouts("sparring", [load_player(RANDOM, "sparring")] * 2, [(0, 1)] * 2, env=env)
    assert [b.reasons for b in run.bouts] == [["time"], ["time"]]  # the registry's bout length, 0.2 s
    assert all(b.end_s == pytest.approx(0.2) for b in run.bouts)

    code, out, err = _run(cli, ["fight", "--sport", "sparring", "--red", "random", "--blue", "random",
                           "--device", "cpu", "--json"])
    assert code == 0, err
    row = json.loads(out.splitlines()[0])
    assert row["sport"] == "sparring" and row["reasons"] == ["time"]
    code, out, err = _run(cli, ["fight", "--sport", "sparring", "--red", "random", "--blue", "random",
                           "--device", "cpu"])
    assert code == 0 and "damage N" in out  # scored like boxing, as registered


def test_registry_obs_size_is_checked_by_the_env(sparring):
    sports.register(dataclasses.replace(sparring, obs_dim=581))
    with pytest.raises(WarpduelError, match="registry says 581"):
        SparringEnv(1)


def _run(cli, args):
    r = cli(*args)
    return r.returncode, r.stdout, r.stderr

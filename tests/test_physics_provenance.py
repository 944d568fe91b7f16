"""Policies remember the physics they learnt under: bouts simulate it, transfer takes it, and
players from different settings are refused unless asked (--mixed-physics)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.test_fight import DUR, _cli, _tiny_player
from tests.test_transfer import _decoder
from warpduel.bout import load_player, players_physics, run_bouts
from warpduel.config import SimConfig
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.transfer import TransferConfig, transfer

FAST = dataclasses.replace(SimConfig(), physics_hz=120).dynamics()


def _with_physics(path, dynamics):
    payload = torch.load(path, weights_only=True)
    payload["meta"] = {**payload["meta"], "sim": dynamics}
    torch.save(payload, path)
    return str(path)


def test_files_record_their_physics_and_files_without_a_record_are_converted_at_480_hz(tmp_path, capsys):
    """Files from before the physics were recorded learnt under 480 Hz: the package refuses them,
    naming the converter, which records that."""
    from warpduel.convert import LEGACY_DYNAMICS, main as convert

    assert SimConfig().physics_hz == 240 and LEGACY_DYNAMICS["physics_hz"] == 480
    path = tmp_path / "old.pt"
    payload = torch.load(_tiny_player(path, "boxing", 1), weights_only=True)
    torch.save({k: v for k, v in payload.items() if k not in ("meta", "format_version")}, path)  # the old layout
    with pytest.raises(WarpduelError, match="old.pt: written by an older warpduel .no complete record of the physics") as e:
        load_player(str(path), "boxing")
    assert f"python -m warpduel.convert {path}" in str(e.value)
    assert convert([str(path)]) == 0 and "meta.sim recorded (480 Hz" in capsys.readouterr().out
    old = load_player(str(path), "boxing")
    new = load_player(_with_physics(_tiny_player(tmp_path / "new.pt", "boxing", 2), FAST), "boxing")
    assert old.sim == LEGACY_DYNAMICS and new.sim == FAST
    assert players_physics([load_player("random", "boxing"), new]) == FAST
    with pytest.raises(WarpduelError, match="different physics.*physics_hz 480 vs 120"):
        players_physics([old, new])
    assert players_physics([old, new], mixed=True) == LEGACY_DYNAMICS


def test_bouts_simulate_the_players_physics(tmp_path):
    seen = {}
    import warpduel.envs.factory as factory

    real = factory.make_competition_env

    def spy(*args, **kwargs):
        env = real(*args, **kwargs)
        seen["hz"] = env.world.sim.physics_hz
        return env

    player = load_player(_with_physics(_tiny_player(tmp_path / "p.pt", "fencing", 1), FAST), "fencing")
    factory.make_competition_env = spy
    try:
        run_bouts("fencing", [player, player], [(0, 1)], duration=float(DUR))
    finally:
        factory.make_competition_env = real
    assert seen["hz"] == 120


def test_fight_refuses_mixed_physics_unless_asked(tmp_path, capsys):
    red = _tiny_player(tmp_path / "red.pt", "boxing", 1)
    blue = _with_physics(_tiny_player(tmp_path / "blue.pt", "boxing", 2), FAST)
    code, out, err = _cli(["fight", "--red", red, "--blue", blue, "--duration", DUR, "--device", "cpu"], capsys)
    assert code == 2 and "different physics" in err and "--mixed-physics" in err
    code, out, err = _cli(["fight", "--red", red, "--blue", blue, "--duration", DUR, "--device", "cpu",
                           "--mixed-physics", "--json"], capsys)
    assert code == 0, err


def test_transfer_takes_the_decoders_physics_or_refuses_other_settings(tmp_path):
    path, policy = _decoder(tmp_path, "fencing")
    policy.save_decoder(path, sport="fencing", sim=FAST)  # learnt at 120 Hz
    tiny = PPOConfig(steps_per_env=2, minibatch_size=4, epochs=1)
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=2, iterations=1, ppo=tiny)
    transfer(cfg, tmp_path / "run")
    assert "physics_hz = 120" in (tmp_path / "run" / "config.toml").read_text()
    other = dataclasses.replace(cfg, sim=dataclasses.replace(SimConfig(), physics_hz=480))
    with pytest.raises(WarpduelError, match="other physics"):
        transfer(other, tmp_path / "run2")
    assert not (tmp_path / "run2").exists()

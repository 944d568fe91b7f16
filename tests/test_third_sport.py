"""A third sport added from the tests alone (tests/sumo_sport.py): its own rules, judge kernel and
arena play through the env, ``warpduel fight``, the preview and the USD bout, with no line of the
package naming it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tests import sumo_sport
from warpduel import sports
from warpduel.kernels import competition as K

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sumo(tmp_path_factory):
    arena = sumo_sport.build_dohyo(tmp_path_factory.mktemp("sumo") / "dohyo.usda")
    entry = sumo_sport.register(arena)
    yield entry
    sports.unregister("sumo")


def test_the_package_does_not_name_the_sport():
    named = [p for folder in ("warpduel", "kernels", "cli") for p in (ROOT / folder).rglob("*.py")
             if "sumo" in p.read_text().lower()]
    assert named == []


def test_pushed_out_of_the_circle_loses(sumo):
    env = sumo_sport.SumoEnv(num_envs=3, device="cpu", seed=1)
    env.reset()
    q, qd = env.world.default_joint_state()
    q[1, 1, 0:2] = (sumo_sport.DOHYO_RADIUS + 0.2, 0.0)  # world 1: blue outside the circle
    q[2, 0, 0:2] = (0.0, -sumo_sport.DOHYO_RADIUS - 0.2)  # world 2: red outside
    env.world.reset(np.ones(3, bool), q.astype(np.float32), qd.astype(np.float32))
    env._prev_qd.assign(env.world.state_0.joint_qd)
    _obs, reward, term, trunc, info = env.step(torch.zeros(3, 2, env.action_dim))
    assert term.tolist() == [False, True, True] and not trunc.any()
    assert info["reason"].tolist() == [0, K.REASON_OUT, K.REASON_OUT]
    assert info["winner"].numpy().tolist() == [K.WINNER_NONE, K.WINNER_P0, K.WINNER_P1]
    np.testing.assert_allclose(info["reward_terms"][:, :, K.T_MATCH].numpy(), [[0, 0], [1, -1], [-1, 1]])
    assert reward[1, 0] > reward[1, 1] and reward[2, 1] > reward[2, 0]


def test_fight_preview_and_usd_bout_draw_the_dohyo(sumo, cli, tmp_path):
    from pxr import Usd, UsdGeom

    from warpduel.export.arena_drawing import arena_drawing

    drawing = arena_drawing(str(sumo.world.arena_path()))
    assert len(drawing.areas) == 1 and len(drawing.areas[0].points) == 48  # the clay ring, filled
    assert [round(float(np.ptp(line.points[:, 1])), 2) for line in drawing.lines] == [0.8, 0.8]  # start lines

    usd, png = tmp_path / "bout.usda", tmp_path / "bout.png"
    r = cli("fight", "--sport", "sumo", "--red", "random", "--blue", "random", "--duration", "0.5",
            "--device", "cpu", "--json", "--export", str(usd), "--preview", str(png))
    assert r.returncode == 0, r.stderr
    row = json.loads(r.stdout.splitlines()[0])
    assert row["sport"] == "sumo" and row["winner"] in ("red", "blue", "draw")
    assert set(row["reasons"]) <= {"time", "fall", "out_of_arena"}
    assert png.stat().st_size > 10_000
    stage = Usd.Stage.Open(str(usd))
    meshes = [p.GetName() for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert {"ring", "start_line_red", "start_line_blue"} <= set(meshes)


def test_bout_statistics_of_a_sport_this_process_does_not_know():
    """`bench/bout_stats.py` may read a plugin sport's rows without its registry entry: damage
    columns appear where damage landed, not by the sport's name."""
    from warpduel.bout_stats import summarize

    row = {"sport": "curling", "winner": "red", "reasons": ["time"], "end_s": 2.0, "damage": [0.0, 0.0],
           "touches": [[], []], "fell": [False, False], "closest_m": 1.0}
    assert summarize([row])["damage_share"] is None
    hit = dict(row, damage=[40.0, 0.0], touches=[[1.0], []])
    stats = summarize([row, hit])
    assert stats["damage_share"] == 0.5 and stats["damage_per_minute"] == 40.0 / (4.0 / 60.0)


def test_a_registered_sports_rules_are_a_transfer_section_of_their_own(sumo):
    from warpduel.learn.rundir import config_to_dict
    from warpduel.transfer import TransferConfig, apply_overrides

    cfg = apply_overrides(TransferConfig(sport="sumo", source="x"), {"sumo": {"ring_radius": 1.5}}, "--set")
    assert isinstance(cfg.rules(), sumo_sport.SumoConfig) and cfg.rules().ring_radius == 1.5
    assert cfg.sumo is cfg.rules() and cfg.boxing == TransferConfig().boxing  # the others as they were
    saved = config_to_dict(cfg)
    assert saved["sumo"]["ring_radius"] == 1.5 and "sport_rules" not in saved
    assert apply_overrides(TransferConfig(sport="sumo", source="x"), saved, "config.toml") == cfg

"""USD bout export: metadata, one xform per link per player sampled every frame, equal to the sim."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpduel.errors import WarpduelError
from warpduel.export.usd_bout import BoutRecording, frame_time, write_bout_usd


def _record(world, frames=5, seed=0):
    q, qd = world.default_joint_state()
    world.reset(np.ones(world.worlds, bool), q, qd)
    rng = np.random.default_rng(seed)
    poses, forces = [world.link_poses()[0]], [world.strike_force.numpy().reshape(world.worlds, -1)[0]]
    for _ in range(frames - 1):
        world.step(rng.uniform(-0.5, 0.5, world.actions.shape).astype(np.float32))
        poses.append(world.link_poses()[0])
        forces.append(world.strike_force.numpy().reshape(world.worlds, -1)[0])
    sport = world.sport
    return BoutRecording(sport=sport.name, character=sport.character_path(), arena=sport.arena_path(),
                         link_names=world.layout.link_names, body_q=np.stack(poses),
                         strike_force=np.stack(forces), result={"winner": "draw", "reason": "time"},
                         events=[{"time": 0.1, "kind": "touch", "player": "red", "force": 12.5}])


@pytest.mark.parametrize("fixture", ["boxing_world", "fencing_world"])
def test_export_matches_simulation(fixture, request, tmp_path):
    world = request.getfixturevalue(fixture)
    rec = _record(world)
    path = write_bout_usd(rec, tmp_path / "bout.usda")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    # 24 time codes a second (what Blender plays), the 30 Hz frames at their times: frame 4 at 3.2
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 24
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 3.2)
    data = stage.GetRootLayer().customLayerData["warpduel"]
    assert data["sport"] == world.sport.name and data["result"]["reason"] == "time"
    assert stage.GetPrimAtPath("/World/Arena").GetChildren()
    for p, scope in enumerate(("Red", "Blue")):
        links = [c for c in stage.GetPrimAtPath(f"/World/{scope}").GetChildren() if c.IsA(UsdGeom.Xform)]
        assert [c.GetName() for c in links] == list(world.layout.link_names)
        for l, prim in enumerate(links):
            t_attr = prim.GetAttribute("xformOp:translate")
            assert len(t_attr.GetTimeSamples()) == 5
            for f in (0, 4):
                m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(frame_time(f, rec.fps))
                np.testing.assert_allclose(np.array(m.ExtractTranslation()), rec.body_q[f, p, l, :3], atol=1e-5)
                q = m.ExtractRotationQuat()
                sim_q = rec.body_q[f, p, l, 3:7]
                usd_q = np.array([*q.GetImaginary(), q.GetReal()])
                assert abs(abs(np.dot(usd_q, sim_q)) - 1.0) < 1e-5
        assert any(c.IsA(UsdGeom.Gprim) for c in links[0].GetChildren())


def test_export_is_deterministic_and_atomic(boxing_world, tmp_path):
    rec = _record(boxing_world, frames=3, seed=4)
    a = write_bout_usd(rec, tmp_path / "a.usda").read_bytes()
    b = write_bout_usd(rec, tmp_path / "b.usda").read_bytes()
    assert a == b
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_export_refuses_bad_paths(boxing_world, tmp_path):
    rec = _record(boxing_world, frames=2)
    with pytest.raises(WarpduelError, match="does not exist"):
        write_bout_usd(rec, tmp_path / "missing" / "bout.usda")
    with pytest.raises(WarpduelError, match="unknown extension"):
        write_bout_usd(rec, tmp_path / "bout.fbx")

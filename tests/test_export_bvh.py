"""BVH export of a bout: one file per player, Y-up metres, round trip through warpduel's reader."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warpduel.bout import bout_recording, load_player, run_bouts
from warpduel.export.bvh_bout import euler_zxy_degrees, write_bout_bvh
from warpduel.motion.bvh import read_bvh
from warpduel.motion.quat import quat_from_euler, quat_mul, quat_to_matrix


def test_euler_zxy_inverts_the_bvh_composition():
    rng = np.random.default_rng(0)
    angles = np.column_stack([rng.uniform(-170, 170, 50), rng.uniform(-80, 80, 50), rng.uniform(-170, 170, 50)])
    m = quat_to_matrix(quat_from_euler(angles, "ZXY", degrees=True))
    np.testing.assert_allclose(euler_zxy_degrees(m), angles, atol=1e-9)


@pytest.fixture(scope="module")
def bout(tmp_path_factory):
    red = load_player("random", "boxing", "red")
    blue = load_player("random", "boxing", "blue")
    result = run_bouts("boxing", [red, blue], [(0, 1)], duration=1.0, record=True, seed=3)
    return bout_recording(result)


def test_each_player_round_trips_within_a_millimetre(bout, tmp_path):
    red_path, blue_path = write_bout_bvh(bout, tmp_path / "bout.bvh")
    assert (red_path.name, blue_path.name) == ("bout_red.bvh", "bout_blue.bvh")
    for player, path in enumerate((red_path, blue_path)):
        text = path.read_text()
        assert text.startswith("HIERARCHY\nROOT root") and "Frame Time: 0.03333333" in text
        mocap = read_bvh(path, scale=1.0, up_axis="Y")  # metres, Y-up as written
        assert mocap.fps == 30.0 and mocap.joint_names == list(bout.link_names)
        want = bout.body_q[:, player, :, :3]
        assert len(mocap.root_positions) == len(want)
        np.testing.assert_allclose(mocap.global_positions(), want, atol=1e-3)
        # orientation too: each link's world rotation (sign-free quaternion distance)
        got = mocap.global_rotations()
        dots = np.abs(np.sum(got * bout.body_q[:, player, :, 3:7], axis=-1))
        assert dots.min() > 1 - 1e-6
    # the two players stand where they fought (one shared world frame)
    gap = np.linalg.norm(read_bvh(red_path, scale=1.0, up_axis="Y").root_positions[0]
                         - read_bvh(blue_path, scale=1.0, up_axis="Y").root_positions[0])
    assert gap == pytest.approx(np.linalg.norm(bout.body_q[0, 0, 0, :3] - bout.body_q[0, 1, 0, :3]), abs=1e-3)
    assert quat_mul  # (imported for readers of this test: BVH composes R = Rz Rx Ry)


def test_upright_for_a_y_up_reader(bout, tmp_path):
    red_path, _ = write_bout_bvh(bout, tmp_path / "b.bvh")
    lines = red_path.read_text().splitlines()
    first = np.array(lines[lines.index("MOTION") + 3].split()[:3], float)
    assert first[1] == pytest.approx(bout.body_q[0, 0, 0, 2], abs=1e-5)  # height is Y in the file


def test_fight_cli_exports_two_bvh_files(tmp_path, capsys):
    from tests.test_fight import _cli

    deep = tmp_path / ("long_folder_name_" * 6)  # a path wider than the console: printed whole, on one line
    deep.mkdir()
    code, out, err = _cli(["fight", "--red", "random", "--blue", "random", "--duration", "0.2", "--device", "cpu",
                           "--export", str(deep / "bout.bvh")], capsys)
    assert code == 0, err
    assert (deep / "bout_red.bvh").is_file() and (deep / "bout_blue.bvh").is_file()
    lines = out.splitlines()
    assert f"wrote {deep / 'bout_red.bvh'}" in lines and f"wrote {deep / 'bout_blue.bvh'}" in lines
    code, out, err = _cli(["fight", "--export", str(tmp_path / "x.bvh"), "--skeleton", "--device", "cpu"], capsys)
    assert code == 2 and "--skeleton" in err


def test_a_bout_imports_back_as_the_motion_it_was(bout, tmp_path):
    """The export is the character's own skeleton: read back with no joint map, nothing is retargeted
    (no rest alignment, no lift onto the floor, no clipping at the limits the physics passed)."""
    from warpduel.motion.inputs import load_input
    from warpduel.motion.retarget import is_own_skeleton, read_mocap
    from warpduel.motion.rig import forward_kinematics

    for player, path in enumerate(write_bout_bvh(bout, tmp_path / "bout.bvh")):
        loaded = load_input(path)
        assert is_own_skeleton(read_mocap(path), loaded.rig)
        (clip,) = loaded.clips
        pos, rot = forward_kinematics(loaded.rig, clip.joint_q)[:2]
        assert pos.shape[:2] == bout.body_q[:, player, :, :3].shape[:2]
        np.testing.assert_allclose(pos, bout.body_q[:, player, :, :3], atol=1e-4)
        dots = np.abs(np.sum(rot * bout.body_q[:, player, :, 3:7], axis=-1))
        assert dots.min() > 1 - 1e-5
        assert clip.info["retarget"]["ground_shift"] == 0.0


def test_motion_commands_take_a_bout_export(tmp_path, capsys):
    from tests.test_fight import _cli
    from warpduel.motion.clip import load_clips

    code, _, err = _cli(["fight", "--red", "random", "--blue", "random", "--duration", "0.5", "--device", "cpu",
                         "--export", str(tmp_path / "bout.bvh")], capsys)
    assert code == 0, err
    code, out, err = _cli(["motion", "inspect", str(tmp_path / "bout_blue.bvh"), "--json"], capsys)
    assert code == 0, err
    (row,) = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert row["frames"] == 16 and row["joints"] == 20
    code, out, err = _cli(["motion", "import", str(tmp_path / "bout_red.bvh"), "-o", str(tmp_path / "clips.npz")],
                          capsys)
    assert code == 0, err
    (clip,) = load_clips(tmp_path / "clips.npz")
    assert clip.num_frames == 16  # 0.5 s at 30 Hz, both ends

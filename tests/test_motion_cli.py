"""``warpduel motion inspect / preview / import`` and their handling of bad input (in-process: see ``cli`` in
conftest.py)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import warpduel  # noqa: F401
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpduel.motion.clip import load_clips

from tests.conftest import MOCAP, need_mocap

CMU_13_17 = MOCAP / "cmu_boxing" / "bvh" / "13_17.bvh"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def motion_cli(cli):
    """``warpduel motion ARGS`` (exit code, stdout, stderr)."""
    return lambda *args, cwd=None: cli("motion", *args, cwd=cwd)


def _one_error_line(res, *needles):
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# ---------------------------------------------------------------- a small synthetic BVH (cgspeed names)

_SKELETON = [  # name, parent, offset (cm, Y up, facing +Z)
    ("Hips", None, (0, 95, 0)),
    ("LeftUpLeg", "Hips", (9, -5, 0)), ("LeftLeg", "LeftUpLeg", (0, -42, 0)), ("LeftFoot", "LeftLeg", (0, -42, 0)),
    ("LeftToeBase", "LeftFoot", (0, -6, 13)),
    ("RightUpLeg", "Hips", (-9, -5, 0)), ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -42, 0)), ("RightToeBase", "RightFoot", (0, -6, 13)),
    ("LowerBack", "Hips", (0, 8, 0)), ("Spine", "LowerBack", (0, 12, 0)), ("Spine1", "Spine", (0, 12, 0)),
    ("Neck", "Spine1", (0, 18, 0)), ("Head", "Neck", (0, 10, 0)),
    ("LeftShoulder", "Spine1", (3, 15, 0)), ("LeftArm", "LeftShoulder", (15, 0, 0)),
    ("LeftForeArm", "LeftArm", (28, 0, 0)), ("LeftHand", "LeftForeArm", (25, 0, 0)),
    ("RightShoulder", "Spine1", (-3, 15, 0)), ("RightArm", "RightShoulder", (-15, 0, 0)),
    ("RightForeArm", "RightArm", (-28, 0, 0)), ("RightHand", "RightForeArm", (-25, 0, 0)),
]


def synthetic_bvh(frames: int = 45, rename: dict | None = None) -> str:
    """A walking-ish take: legs swing, knees bend, arms down from the T-pose."""
    rename = rename or {}
    kids: dict = {}
    for n, p, _ in _SKELETON:
        kids.setdefault(p, []).append(n)
    offset = {n: o for n, _, o in _SKELETON}
    lines, order = ["HIERARCHY"], []

    def emit(n, depth):
        ind = "  " * depth
        lines.extend([f"{ind}{'ROOT' if depth == 0 else 'JOINT'} {rename.get(n, n)}", ind + "{",
                      f"{ind}  OFFSET {offset[n][0]:.2f} {offset[n][1]:.2f} {offset[n][2]:.2f}",
                      f"{ind}  CHANNELS {'6 Xposition Yposition Zposition ' if depth == 0 else '3 '}"
                      "Zrotation Xrotation Yrotation"])
        order.append(n)
        for k in kids.get(n, []):
            emit(k, depth + 1)
        if n not in kids:
            lines.extend([f"{ind}  End Site", ind + "  {", f"{ind}    OFFSET 0 -3 0", ind + "  }"])
        lines.append(ind + "}")

    emit("Hips", 0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for f in range(frames):
        s = math.sin(3 * f / 30)
        angles = {"LeftUpLeg": (0, -20 * s, 0), "RightUpLeg": (0, 20 * s, 0), "LeftLeg": (0, 25 + 10 * s, 0),
                  "RightLeg": (0, 25 - 10 * s, 0), "LeftArm": (-70, 0, 0), "RightArm": (70, 0, 0)}
        vals = [0.0, 95.0, 10.0 * f / 30]
        for n in order:
            vals += list(angles.get(n, (0, 0, 0)))
        lines.append(" ".join(f"{v:.4f}" for v in vals))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("motion")
    good = synthetic_bvh()
    out = {"good": d / "good.bvh"}
    out["good"].write_text(good)
    bad = {
        "empty.bvh": "",
        "truncated.bvh": good[: len(good) // 2],
        "wrong_channels.bvh": good.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation", 1),
        "short_row.bvh": good.replace("\nMOTION\n", "\nMOTION\n").rsplit("\n", 3)[0] + "\n1 2 3\n",
        "unmapped.bvh": synthetic_bvh(rename={"LeftUpLeg": "L_Thigh", "RightArm": "R_UpperArm"}),
        "take.fbx": "not a motion format we read",
    }
    for name, text in bad.items():
        (d / name).write_text(text)
        out[name] = d / name
    out["garbage.bvh"] = d / "garbage.bvh"
    out["garbage.bvh"].write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    out["junk.npz"] = d / "junk.npz"
    out["junk.npz"].write_bytes(b"not a zip file")
    out["dir"] = d
    return out


# ---------------------------------------------------------------- inspect


def test_inspect_cmu_table_and_json(motion_cli):
    need_mocap(CMU_13_17)
    res = motion_cli("inspect", CMU_13_17, "--json")
    assert res.returncode == 0, res.stderr
    rows = [json.loads(ln) for ln in res.stdout.splitlines() if ln.strip()]
    assert len(rows) == 1
    r = rows[0]
    assert r["file"] == str(CMU_13_17) and r["kind"] == "bvh"
    assert (r["frames"], r["fps"], r["joints"], r["clips"]) == (4840, 120.0, 31, 1)
    assert r["duration_s"] == pytest.approx(40.333, abs=1e-3)
    assert r["retargeted_fps"] == 30.0 and abs(r["retargeted_frames"] - 1210) <= 1
    assert -0.06 < r["foot_height_min_m"] <= 0.0 < r["foot_height_max_m"] < 0.5
    assert 0.5 < r["root_height_min_m"] < r["root_height_max_m"] < 1.1
    assert isinstance(r["joints_at_limit"], dict) and all(v > 0 for v in r["joints_at_limit"].values())
    res = motion_cli("inspect", CMU_13_17)
    assert res.returncode == 0, res.stderr
    assert "13_17" in res.stdout and "4840" in res.stdout and "40.33" in res.stdout


def test_inspect_builtin(files, motion_cli):
    res = motion_cli("inspect", "builtin:boxing", "builtin:fencing", "--json")
    assert res.returncode == 0, res.stderr
    rows = [json.loads(ln) for ln in res.stdout.splitlines()]
    assert [r["file"] for r in rows] == ["builtin:boxing", "builtin:fencing"]
    for r in rows:
        assert r["kind"] == "builtin" and r["clips"] >= 3 and r["duration_s"] >= 60.0 and r["joints"] == 17
        assert abs(r["foot_height_min_m"]) < 0.01 and len(r["clip_details"]) == r["clips"]
        assert all("skills" in c for c in r["clip_details"])
    # a relative name: rich fits the table in 80 columns, wrapping a long temporary path mid-name
    res = motion_cli("inspect", "builtin:boxing", Path(files["good"]).name, cwd=Path(files["good"]).parent)
    assert res.returncode == 0, res.stderr
    assert "builtin:boxing" in res.stdout and "good.bvh" in res.stdout


def test_inspect_reports_each_bad_file_and_goes_on(files, motion_cli):
    res = motion_cli("inspect", files["good"], files["garbage.bvh"], "--json")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert json.loads(res.stdout)["file"] == str(files["good"])
    assert "garbage.bvh" in res.stderr


# ---------------------------------------------------------------- preview


def test_preview_writes_png(tmp_path, files, motion_cli):
    out = tmp_path / "preview.png"
    res = motion_cli("preview", "builtin:fencing", "-o", out, "--frames", "4", "--clip", "fencing_bout_b",
               "--views", "side,top,34")
    assert res.returncode == 0, res.stderr
    assert out.read_bytes()[:8] == PNG and out.stat().st_size > 10_000
    out2 = tmp_path / "mocap.png"
    res = motion_cli("preview", files["good"], "-o", out2, "--frames", "3")
    assert res.returncode == 0, res.stderr
    assert out2.read_bytes()[:8] == PNG
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp files left
    res = motion_cli("preview", "builtin:boxing", "-o", tmp_path / "x.png", "--clip", "nope")
    _one_error_line(res, "nope", "boxing_rounds_a")
    assert not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------- import


def test_import_folder_with_good_and_garbage(tmp_path, files, motion_cli):
    d = tmp_path / "takes"
    d.mkdir()
    (d / "walk.bvh").write_text(synthetic_bvh())
    (d / "noise.bvh").write_bytes(files["garbage.bvh"].read_bytes())
    (d / "readme.txt").write_text("not motion")
    out = tmp_path / "clips.npz"
    res = motion_cli("import", d, "-o", out, "--mirror")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    bad = [ln for ln in res.stderr.splitlines() if "noise.bvh" in ln]
    assert len(bad) == 1 and "not a BVH file" in bad[0]
    assert "walk" in res.stdout
    clips = load_clips(out)
    assert [c.name for c in clips] == ["walk", "walk_mirror"] and clips[1].mirrored
    assert clips[0].num_frames == 45 and clips[0].info["retarget"]["frames"] == 45


def test_import_nothing_good_writes_nothing(tmp_path, files, motion_cli):
    d = tmp_path / "junk"
    d.mkdir()
    for name in ("empty.bvh", "truncated.bvh"):
        (d / name).write_text(files[name].read_text())
    out = tmp_path / "clips.npz"
    res = motion_cli("import", d, "-o", out)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "empty.bvh" in res.stderr and "truncated.bvh" in res.stderr and "no motion imported" in res.stderr
    assert not out.exists() and list(tmp_path.glob(".clips.npz*")) == []


def test_import_with_joint_map(tmp_path, files, motion_cli):
    jm = tmp_path / "map.toml"
    jm.write_text('[joints]\nlhip = "L_Thigh"\nrshoulder = "R_UpperArm"\n')
    out = tmp_path / "clips.npz"
    res = motion_cli("import", files["unmapped.bvh"], "-o", out, "--joint-map", jm)
    assert res.returncode == 0, res.stderr
    assert load_clips(out)[0].name == "unmapped"


# ---------------------------------------------------------------- bad input: one line, exit 2


@pytest.mark.parametrize("name,needle", [
    ("empty.bvh", "file is empty"),
    ("garbage.bvh", "not a BVH file"),
    ("truncated.bvh", "values"),
    ("wrong_channels.bvh", "CHANNELS"),
    ("short_row.bvh", "values"),
    ("unmapped.bvh", "--joint-map"),
    ("take.fbx", "unknown motion file type"),
    ("junk.npz", "not a readable clip file"),
])
@pytest.mark.parametrize("command", ["inspect", "import"])
def test_bad_input_is_one_line_exit_2(tmp_path, files, name, needle, command, motion_cli):
    path = files[name]
    out = tmp_path / "out.npz"
    args = ("inspect", path) if command == "inspect" else ("import", path, "-o", out)
    line = _one_error_line(motion_cli(*args), name, needle)
    if name.endswith(".bvh") and name not in ("empty.bvh", "unmapped.bvh"):
        assert f"{name}:" in line and line.split(f"{name}:")[1].split(":")[0].isdigit()  # file:line
    if name == "unmapped.bvh":
        assert "lhip" in line and "rshoulder" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_other_bad_arguments(tmp_path, files, motion_cli):
    _one_error_line(motion_cli("inspect", tmp_path / "missing.bvh"), "missing.bvh", "not found")
    _one_error_line(motion_cli("inspect", "builtin:curling"), "builtin:curling")
    _one_error_line(motion_cli("preview", "builtin:boxing", "-o", tmp_path / "nowhere" / "p.png"), "does not exist")
    _one_error_line(motion_cli("preview", "builtin:boxing", "-o", tmp_path / "p.xyz"), "p.xyz")
    _one_error_line(motion_cli("import", files["good"], "-o", tmp_path / "c.npz", "--joint-map", tmp_path / "no.toml"),
                    "no.toml")
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    _one_error_line(motion_cli("import", empty, "-o", tmp_path / "c.npz"), "empty_dir", "no .bvh")
    _one_error_line(motion_cli("inspect", files["good"], "--joint-map", empty), "empty_dir", "a folder")
    latin = tmp_path / "latin1.toml"
    latin.write_bytes("[joints]\n# r\xe9glage\n".encode("latin-1"))
    _one_error_line(motion_cli("inspect", files["good"], "--joint-map", latin), "latin1.toml", "not a text file")
    _one_error_line(motion_cli("inspect", "builtin:boxing", "--joint-map", latin), "builtin:boxing",
                    "already in the character's joints")
    assert not (tmp_path / "c.npz").exists()


def test_import_smooth_option(tmp_path, motion_cli):
    out = tmp_path / "s.npz"
    _one_error_line(motion_cli("import", CMU_13_17, "-o", out, "--smooth", "-1"), "--smooth")
    assert not out.exists()
    need_mocap(CMU_13_17)
    res = motion_cli("import", CMU_13_17, "-o", out, "--smooth", "0.03")
    assert res.returncode == 0, res.stderr
    assert out.is_file() and "13_17" in res.stdout


def test_import_refuses_a_one_frame_clip(tmp_path, motion_cli):
    """A one-frame take was imported (exit 0) and refused only later by pretrain."""
    one = tmp_path / "one.bvh"
    one.write_text(synthetic_bvh(frames=1))
    out = tmp_path / "clips.npz"
    _one_error_line(motion_cli("import", one, "-o", out), "one.bvh", "at least 2 frames")
    assert not out.exists()
    d = tmp_path / "takes"  # in a folder: skipped like any other bad file, the good ones imported
    d.mkdir()
    (d / "one.bvh").write_text(synthetic_bvh(frames=1))
    (d / "walk.bvh").write_text(synthetic_bvh())
    res = motion_cli("import", d, "-o", out)
    assert res.returncode == 0 and "skipped" in res.stderr and "at least 2 frames" in res.stderr, res.stderr

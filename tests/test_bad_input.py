"""Broken character files give one-line warpduel errors naming the file; the CLI exits non-zero.

The commands run in this process (``cli`` in conftest.py), except the one test of the installed
console script."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from warpduel.character import inspect_character
from warpduel.config import asset_path
from warpduel.errors import AssetError

REPO = Path(__file__).resolve().parents[1]


def _edited(tmp_path, old: str, new: str, count: int = -1):
    text = asset_path("boxer.usda").read_text()
    assert old in text
    path = tmp_path / "edited.usda"
    path.write_text(text.replace(old, new, count))
    return path


def test_missing_file(tmp_path):
    with pytest.raises(AssetError, match="not found"):
        inspect_character(tmp_path / "nope.usda")


def test_malformed_file(tmp_path):
    path = tmp_path / "garbage.usda"
    path.write_text("#usda 1.0\ndef Xform 'x' {{{{ this is not usd\n")
    with pytest.raises(AssetError, match="not a readable USD") as e:
        inspect_character(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_no_articulation(tmp_path):
    path = _edited(tmp_path, 'prepend apiSchemas = ["PhysicsArticulationRootAPI"]', "")
    with pytest.raises(AssetError, match="no articulation"):
        inspect_character(path)


def test_joint_without_limits(tmp_path):
    # drop the rotY limit of every joint; the first joint checked is named in the error
    path = _edited(tmp_path, '"PhysicsLimitAPI:rotY", ', "")
    with pytest.raises(AssetError, match="has no limits on rotY"):
        inspect_character(path)


def test_no_target_tags(tmp_path):
    path = _edited(tmp_path, 'custom token warpduel:role = "target"', "")
    with pytest.raises(AssetError, match="no target tags"):
        inspect_character(path)


def test_unknown_role(tmp_path):
    path = _edited(tmp_path, 'warpduel:role = "target"', 'warpduel:role = "tagret"', 1)
    with pytest.raises(AssetError, match="unknown warpduel:role 'tagret'"):
        inspect_character(path)


def test_cli_reports_bad_character_in_one_line(tmp_path, cli):
    path = _edited(tmp_path, 'custom token warpduel:role = "target"', "")
    res = cli("bench", "--character", str(path), "--worlds", "1", "--steps", "1", "--device", "cpu")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [line for line in res.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and str(path.name) in lines[0] and "no target tags" in lines[0], res.stderr


def test_cli_rejects_bad_flag_values(cli):
    res = cli("bench", "--worlds", "0,abc", "--device", "cpu")
    assert res.returncode == 2 and "Traceback" not in res.stderr and "--worlds" in res.stderr
    res = cli("bench", "--sport", "curling")
    assert res.returncode == 2 and "unknown sport" in res.stderr


def test_cli_version_and_help(cli):
    res = cli("--version")
    assert res.returncode == 0 and res.stdout.startswith("warpduel ")
    res = cli("bench", "--help")
    assert res.returncode == 0 and "ratio" in res.stdout


def test_help_shows_toml_section_names(cli):
    # the plain help prints "[ppo]" as written (rich read it as markup; an escape then showed as "\\[")
    res = cli("pretrain", "--help")
    assert res.returncode == 0 and "[ppo]" in res.stdout and "[imitation]" in res.stdout and "\\[" not in res.stdout


@pytest.mark.parametrize("args, says", [
    (["fight", "--bouts", "abc"], "--bouts"),
    (["fight", "--no-such-option"], "No such option"),
    (["eval"], "Missing argument"),
])
def test_usage_errors_are_one_message(args, says, cli):
    """typer's vendored click must not end in a traceback."""
    out = cli(*args)
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert says in out.stdout + out.stderr and "Traceback" not in out.stderr


def test_the_installed_console_script_gives_a_usage_error_in_one_message(tmp_path):
    """The one test that starts the real entry point (the console script, not python -m): a usage
    error is one clean message, no traceback, exit code 2; everything else runs in-process."""
    import shutil
    from pathlib import Path

    exe = Path(sys.executable).with_name("warpduel")
    exe = str(exe) if exe.exists() else shutil.which("warpduel")
    assert exe, "the warpduel console script is installed with the package"
    out = subprocess.run([exe, "fight", "--bouts", "abc", "--export", str(tmp_path / "x.usda")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr and "--bouts" in out.stderr and out.stdout == ""
    message = [line for line in out.stderr.splitlines() if line.strip()]
    assert message[0].startswith("Usage: warpduel fight") and "Invalid value" in message[-1], out.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, says", [
    (["fight", "--seed", "-1"], "--seed"),
    (["eval", "x.pt", "--seed", "4294967296"], "--seed"),
    (["fight", "--duration", "1e8"], "at most 3600"),
    (["pretrain", "--device", "cpu", "--set", "sim.physics_hz=nan"], "finite"),
    (["pretrain", "--device", "cpu", "--set", "ppo.epochs=2.5"], "whole number"),
    (["pretrain", "--device", "cpu", "--set", "seed=-3"], "--seed must be between"),
    (["pretrain", "--device", "cpu", "--set", "ppo.value_clip=abc"], "value_clip must be a number"),
    (["pretrain", "--device", "cpu", "--set", "ppo.value_clip=-0.2"], "value_clip must be positive"),
    (["pretrain", "--device", "cpu", "--set", "motion=5"], "motion must be a list"),
    (["pretrain", "--device", "cpu", "--set", "sim=1", "--set", "sim.physics_hz=2"], "is a table of settings"),
    (["pretrain", "--device", "cpu", "--set", "sim.physics_hz=240", "--set", "sim=1"], "is a table of settings"),
    (["bench", "--device", "cpu", "--set", "sport.character=5"], "character must be a string"),
    (["pretrain", "--device", "cpu", "--config", "{tmp}"], "a folder, not a TOML"),
    (["pretrain", "--device", "cpu", "--set", "imitation.horizon=0"], "horizon must be at least 1"),
    (["pretrain", "--device", "cpu", "--set", "imitation.reward.end_effectors=[]"], "at least one link"),
    (["pretrain", "--device", "cpu", "--set", 'imitation.reward.joint_weights=[["lhip"]]'], "joint, weight"),
    (["pretrain", "--device", "cpu", "--worlds", "1", "--set", 'imitation.reward.end_effectors=["lhand"]'],
     "unknown links: lhand"),
    (["transfer", "--device", "cpu", "--from", "assets/policies/boxing_imitation.pt", "--set", "boxing.match_s=-1"],
     "boxing.match_s must be ≥ 0"),
    (["transfer", "--device", "cpu", "--from", "assets/policies/fencing_imitation.pt", "--sport", "fencing",
      "--set", "fencing.force_clip=0.5"], "at least min_touch_force"),
    (["pretrain", "--device", "cpu", "--config", "{tmp}/latin1.toml"], "not a text file"),
    (["pretrain", "--device", "cpu", "--worlds", "1000000000"], "--worlds must be between 1 and 65,536"),
    (["transfer", "--device", "cpu", "--from", "assets/policies/boxing_imitation.pt", "--worlds", "100000"],
     "--worlds must be between 1 and 65,536"),
    (["fight", "--device", "cpu", "--bouts", "100000000"], "--bouts (one world each) must be between"),
    (["pretrain", "--device", "cpu", "--time-limit", "nan"], "--time-limit must be a positive number"),
    (["transfer", "--device", "cpu", "--from", "assets/policies/boxing_imitation.pt", "--time-limit", "inf"],
     "--time-limit must be a positive number"),
    (["track", "assets/policies/fencing_imitation.pt", "--device", "cpu", "--seconds", "nan"],
     "--seconds must be a number of seconds"),
    (["track", "assets/policies/fencing_imitation.pt", "--device", "cpu", "--seconds", "1e12"],
     "--seconds must be a number of seconds"),
    (["track", "assets/policies/fencing_imitation.pt", "--device", "cpu", "--worlds", "100000000"],
     "--worlds must be between"),
    (["pretrain", "--device", "cpu", "--worlds", "1", "--set", "policy.action_std=-1"],
     "policy.action_std must be positive"),
    (["pretrain", "--device", "cpu", "--set", "sim.njmax=0"], "sim.njmax must be a whole number of at least 1"),
    (["pretrain", "--device", "cpu", "--set", "sim.nconmax=-5"], "sim.nconmax must be a whole number of at least 1"),
    (["pretrain", "--device", "cpu", "--set", "sim.ls_iterations=0"], "sim.ls_iterations must be a whole number"),
    (["transfer", "--device", "cpu", "--from", "assets/policies/boxing_imitation.pt", "--set", "sim.iterations=-1"],
     "sim.iterations must be a whole number of at least 1"),
    (["bench", "--device", "cpu", "--set", "sim.njmax=-1"], "sim.njmax must be a whole number"),
])
def test_bad_numbers_types_and_files_of_settings_are_refused_before_the_work(args, says, tmp_path, cli):
    (tmp_path / "latin1.toml").write_bytes("# r\xe9glages\n".encode("latin-1"))
    args = [a.format(tmp=tmp_path) for a in args]
    out = cli(*args, *(["--run-dir", str(tmp_path / "r")] if args[0] in ("pretrain", "transfer") else []), cwd=REPO)
    assert out.returncode == 2, (out.returncode, out.stderr[-500:])
    assert says in out.stdout + out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("args, says", [
    (["motion", "import", "builtin:boxing", "-o", "{tmp}/clips.txt"], "unknown extension"),
    (["plot", "bench/results/cpu-2026-12-15/pre_boxing", "-o", "{tmp}/missing/curves.png"], "does not exist"),
    (["plot", "bench/results/cpu-2026-12-15/pre_boxing", "-o", "{tmp}/curves.txt"], "unknown extension"),
    (["fight", "--duration", "0.1", "--export", "{tmp}/folder.usd"], "is a folder"),
])
def test_outputs_that_could_not_be_written_are_refused_before_the_work(args, says, tmp_path, cli):
    (tmp_path / "folder.usd").mkdir()
    out = cli(*[a.format(tmp=tmp_path) for a in args], cwd=REPO)
    assert out.returncode == 2 and says in out.stderr and "Traceback" not in out.stderr, out.stderr[-400:]
    assert not (tmp_path / "clips.txt").exists()


@pytest.mark.parametrize("old, new, says", [
    ("float physics:mass = 5", "float physics:mass = nan", "has mass nan"),
    ("float physics:mass = 5", "float physics:mass = -2", "has mass -2"),
    ("float physics:mass = 8", "float physics:mass = 8\n        float3 physics:diagonalInertia = (0.1, nan, 0.1)",
     "has diagonal inertia"),
    ("float physics:mass = 8", "float physics:mass = 8\n        float3 physics:diagonalInertia = (0.1, -0.1, 0.1)",
     "has diagonal inertia"),
])
def test_a_character_mass_or_inertia_that_is_nan_or_negative_is_refused(old, new, says, tmp_path, cli):
    """Such a character reached Newton (a warning) and a bout ran with exit 0."""
    path = _edited(tmp_path, old, new, 1)
    with pytest.raises(AssetError, match=says):
        inspect_character(path)
    res = cli("bench", "--character", str(path), "--worlds", "1", "--steps", "1", "--device", "cpu")
    lines = [line for line in res.stderr.strip().splitlines() if line.strip()]
    assert res.returncode == 2 and len(lines) == 1 and says in lines[0], res.stderr


def test_a_character_that_leaves_its_mass_to_density_is_accepted(tmp_path):
    path = _edited(tmp_path, "float physics:mass = 5", "float physics:mass = 0", 1)
    assert inspect_character(path).mass > 0

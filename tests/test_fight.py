"""``warpduel fight`` / ``warpduel eval`` on the CPU: tiny worlds, a few control steps per bout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from warpduel.sports import get as get_sport
from warpduel.bout import load_player, run_bouts, bout_recording
from warpduel.tournament import round_robin_pairs
from warpduel.export.usd_bout import PLAYER_SCOPES, frame_time, write_bout_usd
from warpduel.policy import Policy, PolicyConfig

REPO = Path(__file__).resolve().parents[1]

DUR = "0.2"  # 6 control steps: CPU steps cost ~0.4 s each


def _tiny_player(path, sport: str, seed: int, sim: dict | None = None):
    """A player file as transfer writes one (untrained, tiny), learnt under ``sim`` (default: the defaults)."""
    from warpduel.config import SimConfig
    from warpduel.players import save_player

    torch.manual_seed(seed)
    cfg = PolicyConfig.for_sport(sport, encoder_hidden=(8,), expert_hidden=(8,), value_hidden=(8,))
    policy = Policy(get_sport(sport).obs_dim, cfg)
    save_player(Path(path), sport, get_sport(sport).obs_dim, policy, sim=sim or SimConfig().dynamics())
    return str(path)


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    d = tmp_path_factory.mktemp("players")
    return {s: [_tiny_player(d / f"{s}_{k}.pt", s, k) for k in (1, 2)] for s in ("boxing", "fencing")}


def _cli(args, capsys):
    """``warpduel ARGS`` in this process: (exit code, stdout, stderr)."""
    from tests.conftest import run_cli

    r = run_cli(capsys, *args)
    return r.returncode, r.stdout, r.stderr


def _check_stage(path, body_q=None, players=2):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 24.0  # Blender's rate; the 30 Hz frames at their times
    frames = int(stage.GetRootLayer().customLayerData["warpduel"]["frames"])
    assert frames >= 2 and stage.GetEndTimeCode() == pytest.approx((frames - 1) * 24 / 30)
    if body_q is not None:
        assert body_q.shape[0] == frames
    links = [c for c in stage.GetPrimAtPath(f"/World/{PLAYER_SCOPES[0]}").GetChildren() if c.IsA(UsdGeom.Xform)]
    assert len(links) == 20
    for p in range(players):
        scope = stage.GetPrimAtPath(f"/World/{PLAYER_SCOPES[p]}")
        xforms = [c for c in scope.GetChildren() if c.IsA(UsdGeom.Xform)]
        assert [x.GetName() for x in xforms] == [x.GetName() for x in links]
        for l, prim in enumerate(xforms):
            ops = UsdGeom.Xformable(prim).GetOrderedXformOps()
            t_op, o_op = ops[0], ops[1]
            assert t_op.GetAttr().GetNumTimeSamples() == frames and o_op.GetAttr().GetNumTimeSamples() == frames
            if body_q is not None:
                for f in range(frames):
                    t = np.array(t_op.Get(frame_time(f, 30)))
                    q = o_op.Get(frame_time(f, 30))
                    q = np.array([*q.GetImaginary(), q.GetReal()])
                    np.testing.assert_allclose(t, body_q[f, p, l, :3], atol=1e-6)
                    np.testing.assert_allclose(q, body_q[f, p, l, 3:7], atol=1e-6)
    return frames


def test_boxing_bout_usd_and_determinism(tmp_path, ckpts, capsys):
    red = load_player(ckpts["boxing"][0], "boxing")
    blue = load_player("random", "boxing")
    seconds = []  # the progress callback: simulated time after every control step
    run = run_bouts("boxing", [red, blue], [(0, 1), (0, 1)], duration=0.2, seed=0, record=True,
                    on_step=seconds.append)
    assert np.all(np.diff(seconds) > 0) and seconds[-1] == pytest.approx(max(b.end_s for b in run.bouts))
    assert len(run.bouts) == 2 and all(b.winner in ("red", "blue", "draw", "none") for b in run.bouts)
    lib = write_bout_usd(bout_recording(run), tmp_path / "lib.usda")
    _check_stage(lib, run.recording.body_q)
    # the start plus one frame per step, the finishing step included
    assert run.recording.body_q.shape[0] == run.bouts[0].steps + 1
    root = run.recording.body_q[:, :, 0, :2].astype(np.float64)
    assert run.bouts[0].closest_m == pytest.approx(np.hypot(*(root[:, 1] - root[:, 0]).T).min(), abs=2e-4)

    # the CLI, same seed: byte-identical; another seed: a different bout
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    code, out, err = _cli(["fight", "--sport", "boxing", "--red", ckpts["boxing"][0], "--blue", "random",
                           "--duration", DUR, "--bouts", "2", "--seed", "0", "--device", "cpu", "--export", str(a),
                           "--json"], capsys)
    assert code == 0, err
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) == 2 and rows[0]["reasons"]
    stats = json.loads(subprocess.run([sys.executable, str(REPO / "bench" / "bout_stats.py")], input=out,
                                      capture_output=True, text=True, check=True).stdout)
    assert stats["bouts"] == 2 and stats["mean_closest_m"] == pytest.approx(sum(r["closest_m"] for r in rows) / 2)
    assert 0 <= stats["met_share"] <= 1
    assert stats["damage_share"] == sum(sum(r["damage"]) > 0 for r in rows) / 2
    assert stats["fall_share"] == sum(any(r["fell"]) for r in rows) / 2
    assert a.read_bytes() == lib.read_bytes()
    code, out, err = _cli(["fight", "--sport", "boxing", "--red", ckpts["boxing"][0], "--blue", "random",
                           "--duration", DUR, "--seed", "1", "--device", "cpu", "--export", str(b)], capsys)
    assert code == 0, err
    assert "winner" in out
    assert b.read_bytes() != a.read_bytes()
    # one bout runs on MuJoCo's C library (sim.cpu_solver): deterministic as well
    b2 = tmp_path / "b2.usda"
    code, out, err = _cli(["fight", "--sport", "boxing", "--red", ckpts["boxing"][0], "--blue", "random",
                           "--duration", DUR, "--seed", "1", "--device", "cpu", "--export", str(b2)], capsys)
    assert code == 0, err
    assert b2.read_bytes() == b.read_bytes()


def test_fencing_fight_cli(tmp_path, ckpts, capsys):
    usd, gif = tmp_path / "f.usda", tmp_path / "f.gif"
    code, out, err = _cli(["fight", "--sport", "fencing", "--red", ckpts["fencing"][0], "--blue",
                           ckpts["fencing"][1], "--duration", "1.0", "--device", "cpu", "--export", str(usd),
                           "--preview", str(gif)], capsys)
    assert code == 0, err
    assert "winner" in out and usd.is_file() and gif.stat().st_size > 0
    _check_stage(usd)


@pytest.mark.parametrize("sport, trained_on", [("fencing", "CPU"), ("boxing", "GPU")])
def test_shipped_players_fight_by_default(sport, trained_on, tmp_path, capsys, monkeypatch):
    """What users run first: no --red/--blue picks the policies in assets/policies/."""
    from warpduel.bout import imitation_player, policy_dir

    monkeypatch.delenv("WARPDUEL_POLICY_DIR", raising=False)
    shipped = sorted(p.name for p in policy_dir().glob(f"{sport}_*.pt"))
    assert shipped == [f"{sport}_blue.pt", f"{sport}_imitation.pt", f"{sport}_red.pt"]
    usd = tmp_path / "bout.usda"
    code, out, err = _cli(["fight", "--sport", sport, "--duration", DUR, "--device", "cpu", "--export", str(usd)],
                          capsys)
    assert code == 0, err
    assert f"{sport}_red" in out and f"{sport}_blue" in out and trained_on in out  # names and provenance
    _check_stage(usd)
    assert imitation_player(sport).policy.obs_dim == get_sport(sport).obs_dim


def _tiny_decoder(path, sport: str, sim: dict | None = None):
    from warpduel.config import SimConfig

    torch.manual_seed(7)
    cfg = PolicyConfig.for_sport(sport, expert_hidden=(8,))
    Policy(798, cfg).save_decoder(path, sport=sport, sim=sim or SimConfig().dynamics())
    return path


def test_eval_consistent(tmp_path, ckpts, capsys, monkeypatch):
    shipped = tmp_path / "policies"
    shipped.mkdir()
    _tiny_decoder(shipped / "boxing_imitation.pt", "boxing")
    monkeypatch.setenv("WARPDUEL_POLICY_DIR", str(shipped))
    png = tmp_path / "table.png"
    code, out, err = _cli(["eval", "--sport", "boxing", *ckpts["boxing"], "--bouts", "2", "--duration", "0.1",
                           "--device", "cpu", "-o", str(png), "--json"], capsys)
    assert code == 0, err
    d = json.loads(out.strip().splitlines()[-1])
    assert d["names"][2:] == ["random", "imitation"]  # both baselines join the checkpoints
    w, dr, lo = np.array(d["wins"]), np.array(d["draws"]), np.array(d["losses"])
    np.testing.assert_array_equal(w, lo.T)  # wins of A over B = losses of B to A
    np.testing.assert_array_equal(dr, dr.T)
    games = w + w.T + dr
    assert (games[~np.eye(4, dtype=bool)] == 2).all() and np.all(np.diag(games) == 0)
    assert len(d["elo"]) == 4 and all(l <= e <= h for l, e, h in zip(d["elo_low"], d["elo"], d["elo_high"]))
    assert png.is_file()
    # every bout is accounted for by what decided it
    assert sum(n for kinds in d["decided_by"].values() for n in kinds.values()) == games.sum() // 2
    # at close range (boxers' drills): every bout starts, so stays, nearer than from the official 2 m
    code, out, err = _cli(["eval", "--sport", "boxing", *ckpts["boxing"], "--bouts", "2", "--duration", "0.1",
                           "--device", "cpu", "--json", "--start-distance", "1.0"], capsys)
    assert code == 0, err
    near = json.loads(out.strip().splitlines()[-1])
    assert near["start_distance_m"] == 1.0 and near["mean_closest_m"] < 1.1 < 1.8 < d["mean_closest_m"]
    code, out, err = _cli(["eval", "--sport", "boxing", *ckpts["boxing"], "--start-distance", "0.1", "--device", "cpu"],
                          capsys)
    assert code != 0 and "--start-distance 0.1" in err and "Traceback" not in err


def test_eval_sits_the_imitation_baseline_out_when_its_physics_differ(tmp_path, capsys, monkeypatch):
    """A player trained at 240 Hz meets the random baseline; the 480 Hz imitation baseline would
    refuse to share its worlds, so it sits out with a note instead of failing the eval."""
    from warpduel.config import SimConfig

    shipped = tmp_path / "policies"
    shipped.mkdir()
    _tiny_decoder(shipped / "boxing_imitation.pt", "boxing", sim={**SimConfig().dynamics(), "physics_hz": 480})
    monkeypatch.setenv("WARPDUEL_POLICY_DIR", str(shipped))
    player = tmp_path / "p240.pt"
    _tiny_player(player, "boxing", 3)
    assert SimConfig().physics_hz == 240
    code, out, err = _cli(["eval", "--sport", "boxing", str(player), "--bouts", "2", "--duration", "0.1",
                           "--device", "cpu", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out.strip().splitlines()[-1])["names"] == ["p240", "random"]
    assert "imitation baseline sits out" in err and "physics_hz 480 vs 240" in err


def test_eval_takes_a_runs_kept_players_by_iteration(tmp_path, capsys, monkeypatch):
    """A run directory, its checkpoints/players folder or one kept iteration's folder stands for
    the players in it, named SEAT@ITERATION (prefixed by the run when several runs are given)."""
    import shutil

    from warpduel.errors import WarpduelError
    from warpduel.player_specs import expand

    monkeypatch.setenv("WARPDUEL_POLICY_DIR", str(tmp_path / "none shipped"))
    run = tmp_path / "x" / "tr"
    kept = run / "checkpoints" / "players"
    for k, it in enumerate(("10", "9")):  # numeric order, not text order
        (kept / it).mkdir(parents=True)
        for j, seat in enumerate(("red", "blue")):
            _tiny_player(kept / it / f"player_{seat}.pt", "fencing", 10 * k + j)
    for j, seat in enumerate(("red", "blue")):
        _tiny_player(run / "checkpoints" / f"player_{seat}.pt", "fencing", 30 + j)
    (kept / "notes").mkdir()  # not an iteration, even with a player in it
    _tiny_player(kept / "notes" / "player_red.pt", "fencing", 50)
    other = tmp_path / "y" / "tr"  # a second run of the same name
    (other / "checkpoints" / "players").mkdir(parents=True)  # kept nothing: its latest stand in
    _tiny_player(other / "checkpoints" / "player_red.pt", "fencing", 40)

    names = lambda *folders: [n for _, n in expand([str(f) for f in folders])]  # noqa: E731
    every_kept = ["blue@9", "red@9", "blue@10", "red@10"]  # oldest first, seats sorted by name
    assert names(run) == every_kept + ["blue@latest", "red@latest"]  # the latest differ from iteration 10's
    shutil.copy(kept / "10" / "player_red.pt", run / "checkpoints" / "player_red.pt")
    assert names(run) == every_kept + ["blue@latest"]  # red's latest are iteration 10's: once
    assert names(kept) == names(f"{kept}/") == every_kept
    assert expand([str(kept / "10")]) == [(str(kept / "10" / f"player_{s}.pt"), f"{s}@10") for s in ("blue", "red")]
    assert names(run / "checkpoints") == ["blue@latest", "red@latest"]
    assert names(other) == ["red@latest"]
    monkeypatch.chdir(kept / "9")
    assert names(".") == ["blue@9", "red@9"]
    assert names(other, kept / "10", run) == ["y/tr/red@latest", "x/tr/blue@10", "x/tr/red@10",  # each file once
                                              "x/tr/blue@9", "x/tr/red@9", "x/tr/blue@latest"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(WarpduelError, match="no player_"):
        expand([str(empty)])

    code, out, err = _cli(["eval", "--sport", "fencing", str(kept / "10"), str(other), "--bouts", "2",
                           "--duration", "0.1", "--device", "cpu", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out.strip().splitlines()[-1])
    assert d["names"] == ["x/tr/blue@10", "x/tr/red@10", "y/tr/red@latest", "random"]
    games = np.array(d["wins"]) + np.array(d["losses"]) + np.array(d["draws"])
    assert (games[~np.eye(4, dtype=bool)] == 2).all()
    code, out, err = _cli(["eval", "--sport", "fencing", str(empty)], capsys)
    assert code != 0 and "no player_*.pt under" in err and "keep_players_every" in err and "Traceback" not in err


def test_decided_by_names_the_most_decisive_reason():
    from warpduel.bout import BoutResult
    from warpduel.tournament import decided_by

    def bout(winner, reasons):
        return BoutResult(0, "a", "b", winner, reasons, 1.0, 30, [0, 0], [[], []], [False, False], 1.0)

    got = decided_by([bout("red", ["touch", "fall"]), bout("blue", ["out_of_arena", "rear_limit"]),
                      bout("none", ["fall"]), bout("draw", ["time"]), bout("blue", ["touch"])])
    assert got == {"touch": {"win": 2}, "rear_limit": {"win": 1}, "fall": {"none": 1}, "time": {"draw": 1}}


def test_round_robin_sides():
    pairs, pairing = round_robin_pairs(3, 4)
    assert len(pairs) == 12
    assert pairs[:4] == [(0, 1), (0, 1), (1, 0), (1, 0)]
    assert set(pairing) == {(0, 1), (0, 2), (1, 2)}


def _bad_cases(tmp_path, ckpts):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    base = ["fight", "--sport", "boxing", "--red", "random", "--blue", "random", "--duration", DUR, "--device", "cpu"]
    cases = {
        "missing dir": base + ["--export", str(tmp_path / "nope" / "x.usda")],
        "read-only dir": base + ["--export", str(ro / "x.usda")],
        "bad extension": base + ["--export", str(tmp_path / "x.obj")],
        "bad preview extension": base + ["--preview", str(tmp_path / "x.bmp")],
        "other sport": ["fight", "--sport", "boxing", "--red", ckpts["fencing"][0], "--blue", "random",
                        "--export", str(tmp_path / "x.usda")],
        "zero duration": base[:-4] + ["--duration", "0", "--export", str(tmp_path / "x.usda")],
        "negative duration": base[:-4] + ["--duration", "-1", "--export", str(tmp_path / "x.usda")],
        "unknown red file": ["fight", "--sport", "boxing", "--red", str(tmp_path / "nope.pt"),
                             "--export", str(tmp_path / "x.usda")],
        "no shipped policy": ["fight", "--sport", "fencing", "--export", str(tmp_path / "x.usda")],
        "eval other sport": ["eval", "--sport", "fencing", ckpts["boxing"][0], "-o", str(tmp_path / "t.png")],
        "eval bad plot dir": ["eval", "--sport", "boxing", ckpts["boxing"][0], "-o", str(tmp_path / "no" / "t.png")],
        "zero bouts": base + ["--bouts", "0"],
        "eval plot onto a folder": ["eval", "--sport", "boxing", ckpts["boxing"][0], "-o", str(tmp_path / "adir.png")],
        "a BVH player file onto a folder": base + ["--export", str(tmp_path / "b.bvh")],
        "a viser page onto a folder": base + ["--export", str(tmp_path / "v.viser")],
        "skeleton without export": base + ["--skeleton"],
        "start inside each other": base + ["--start-distance", "0.2", "--export", str(tmp_path / "x.usda")],
        "start outside the ring": base + ["--start-distance", "9", "--export", str(tmp_path / "x.usda")],
    }
    for folder in ("adir.png", "b_red.bvh", "v.html"):
        (tmp_path / folder).mkdir()
    if os.geteuid() == 0:  # root writes into read-only directories: nothing to refuse
        del cases["read-only dir"]
    return ro, cases


def test_bad_input_fails_before_simulation(tmp_path, ckpts, capsys, monkeypatch):
    import warpduel.bout as bout

    monkeypatch.setenv("WARPDUEL_POLICY_DIR", str(tmp_path / "no-policies"))  # "no shipped policy"

    def boom(*a, **k):
        raise AssertionError("simulated despite bad input")

    monkeypatch.setattr(bout, "run_bouts", boom)
    ro, cases = _bad_cases(tmp_path, ckpts)
    try:
        for name, args in cases.items():
            code, out, err = _cli(args, capsys)
            lines = [line for line in err.splitlines() if line.strip() and "CUDA" not in line]
            assert code == 2, (name, code, out, err)
            assert len(lines) == 1 and lines[0].startswith("warpduel error:"), (name, err)
            assert "Traceback" not in err + out, name
        assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == []
        assert list(ro.iterdir()) == []
    finally:
        os.chmod(ro, 0o755)


def test_bad_input_one_line(tmp_path, capsys):
    """The console script's function: one stderr line, exit 2, no traceback, nothing written
    (tests/test_bad_input.py starts the installed script itself once)."""
    out = tmp_path / "x.usda"
    code, _, err = _cli(["fight", "--sport", "boxing", "--red", "random", "--blue", "random", "--duration", "-3",
                         "--export", str(out)], capsys)
    lines = [line for line in err.splitlines() if line.strip() and "CUDA" not in line]
    assert code == 2 and len(lines) == 1 and "duration" in lines[0]
    assert "Traceback" not in err and not out.exists()


def test_exploring_players_sample_their_noise_reproducibly():
    """--explore: actions drawn with the players' exploration noise, from --seed: the same seed
    replays the same bout, and the bout is not the mean-action one."""
    from warpduel.bout import shipped_policy

    players = [load_player(str(shipped_policy("fencing", side)), "fencing") for side in ("red", "blue")]

    def frames(explore: bool, seed: int = 4) -> np.ndarray:
        run = run_bouts("fencing", players, [(0, 1)], duration=0.3, seed=seed, record=True, explore=explore)
        return run.recording.body_q

    a, b = frames(True), frames(True)
    assert np.array_equal(a, b)
    assert not np.allclose(a[-1], frames(False)[-1], atol=1e-4)
    assert not np.allclose(a[-1], frames(True, seed=5)[-1], atol=1e-4)


def test_start_distance_drills_start_closer():
    random = load_player("random", "fencing")
    run = run_bouts("fencing", [random, random], [(0, 1)] * 2, duration=0.1, seed=2, start_distance=1.5)
    assert all(b.closest_m < 1.5 + 0.15 for b in run.bouts)  # start jitter ±0.05 m per root and axis
    official = run_bouts("fencing", [random, random], [(0, 1)] * 2, duration=0.1, seed=2)
    assert all(b.closest_m > 3.5 for b in official.bouts)


class _HeldThrust(torch.nn.Module):
    """Scripted fencer: levels its blade (right shoulder forward, tests/test_fencing_env.py) and
    holds it there every step."""

    def __init__(self, action_dim: int, shoulder: int):
        super().__init__()
        self.action = torch.zeros(action_dim)
        self.action[shoulder] = -1.57

    def initial_state(self, n, device):
        return torch.zeros(n, 1, device=device)

    def act(self, obs, state, deterministic=True):
        from types import SimpleNamespace

        return SimpleNamespace(actions=self.action.expand(len(obs), -1).clone(), omega_hat=state)

    def reset_state(self, state, reset):
        return state


def test_a_blade_held_on_target_is_one_touch():
    """A scripted blade rests on the opponent's chest through the 0.3 s counter-touch window,
    bouncing (contact on and off, step after step): the scoreboard shows the judge's one touch."""
    import dataclasses

    from tests.conftest import THRUST_DISTANCE
    from tests.test_boxing_env import set_joint_state
    from warpduel.bout import Player, competition_config
    from warpduel.envs.factory import make_competition_env

    rules = dataclasses.replace(competition_config("fencing", 2.0, THRUST_DISTANCE), start_jitter_pos=0.0,
                                start_jitter_yaw=0.0)
    env = make_competition_env("fencing", 1, device="cpu", seed=5, config=rules)
    plain_reset, plain_step = env.reset, env.step

    def reset_in_line():  # the blade hand in line with the opponent's chest, as in the env's thrust test
        plain_reset()
        q, qd = env.world.default_joint_state()
        q[:, 1, 1] -= 0.21
        set_joint_state(env, q, qd)
        env._prev_qd.assign(env.world.state_0.joint_qd)
        env._observe()
        return env.obs_t

    contact_steps = []

    def step_noting_contact(actions):
        out = plain_step(actions)
        contact_steps.append(bool(out[4]["touch"][0, 0]))
        return out

    env.reset, env.step = reset_in_line, step_noting_contact
    thruster = Player("held thrust", _HeldThrust(env.action_dim, env.world.layout.action_index("rshoulder", 1)))
    bout = run_bouts("fencing", [thruster, load_player("random", "fencing")], [(0, 1)], duration=2.0, seed=5,
                     env=env, start_distance=THRUST_DISTANCE).bouts[0]
    assert sum(contact_steps) >= 4 and any(a and not b for a, b in zip(contact_steps[1:], contact_steps)), \
        contact_steps  # several contact steps, and contact that came back after leaving
    assert bout.winner == "red" and "touch" in bout.reasons, bout
    assert len(bout.touches[0]) == 1 and bout.touches[1] == []


def test_recording_keeps_the_last_state_of_a_finished_bout():
    """The env restarts finished worlds inside step() during training; a bout's recording must
    still end on the state the bout ended in (a knock-down), not on a fresh start."""
    from warpduel.bout import competition_config
    from warpduel.envs.factory import make_competition_env

    env = make_competition_env("boxing", 1, device="cpu", seed=3, config=competition_config("boxing", 0.2))
    run = run_bouts("boxing", [load_player("random", "boxing")] * 2, [(0, 1)], duration=0.2, seed=3, record=True,
                    env=env)
    np.testing.assert_array_equal(run.recording.body_q[-1], env.world.link_poses()[0])
    assert env.auto_reset  # handed back as training expects it


def test_skeleton_export_skins_meshes_with_the_link_motion(tmp_path):
    """UsdSkel's own evaluation of the exported skeleton reproduces the recorded link poses, and a
    rigidly bound mesh point follows its link."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    from warpduel.export.usd_skel import pose_matrices

    run = run_bouts("boxing", [load_player("random", "boxing")] * 2, [(0, 1)], duration=0.2, seed=2, record=True)
    body_q = run.recording.body_q
    path = write_bout_usd(bout_recording(run), tmp_path / "skel.usda", skeleton=True)
    stage = Usd.Stage.Open(str(path))
    assert stage.GetRootLayer().customLayerData["warpduel"]["frames"] == body_q.shape[0]
    cache = UsdSkel.Cache()
    for p, scope in enumerate(PLAYER_SCOPES):
        root = UsdSkel.Root(stage.GetPrimAtPath(f"/World/{scope}"))
        assert root
        cache.Populate(root, Usd.PrimDefaultPredicate)
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"/World/{scope}/Skeleton"))
        query = cache.GetSkelQuery(skel)
        assert list(query.GetJointOrder())[0] == "root" and len(query.GetJointOrder()) == 20
        for f in (0, body_q.shape[0] // 2, body_q.shape[0] - 1):
            world = query.ComputeJointWorldTransforms(UsdGeom.XformCache(frame_time(f, 30)))
            expect = pose_matrices(body_q[f, p])
            for got, want in zip(world, expect):
                np.testing.assert_allclose(np.array(got), np.array(want), atol=1e-5)
        # a glove mesh (striker) moves rigidly with the rwrist link
        bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
        meshes = [t for b in bindings for t in b.GetSkinningTargets()]
        glove = next(t for t in meshes if t.GetPrim().GetName().startswith("rwrist_"))
        rest = np.array(glove.GetPrim().GetAttribute("points").Get())
        pts = Vt.Vec3fArray(rest.tolist())
        last = body_q.shape[0] - 1
        when = frame_time(last, 30)
        assert glove.ComputeSkinnedPoints(query.ComputeSkinningTransforms(when), pts, when)
        l = run.link_names.index("rwrist")
        move = pose_matrices(body_q[0, p, l:l + 1])[0].GetInverse() * pose_matrices(body_q[last, p, l:l + 1])[0]
        want = np.array([move.Transform(Gf.Vec3d(*map(float, v))) for v in rest])
        np.testing.assert_allclose(np.array(pts), want, atol=1e-4)


def test_filmstrip_shows_start_touches_and_end():
    from warpduel.export.preview import key_frames

    events = [{"kind": "touch", "frame": 40, "player": "red", "force": 120.0},
              {"kind": "touch", "frame": 75, "player": "blue", "force": 300.0}]
    picks = key_frames(100, events, panels=5)
    frames = [f for f, _ in picks]
    assert frames == sorted(frames) and len(frames) == 5
    assert frames[0] == 0 and frames[-1] == 99 and 40 in frames and 75 in frames
    assert dict(picks)[75] == "blue touch 300 N"
    assert len(key_frames(3, [], panels=8)) == 3  # never more panels than frames


def test_mp4_preview(tmp_path):
    import imageio.v3 as iio

    from warpduel.export.preview import write_preview

    run = run_bouts("fencing", [load_player("random", "fencing")] * 2, [(0, 1)], duration=0.2, seed=0, record=True)
    path = write_preview(run.recording.body_q, run.link_names, tmp_path / "bout.mp4", fps=run.recording.fps)
    video = iio.imread(path)
    assert video.shape[0] == run.recording.body_q.shape[0] and video.shape[-1] == 3
    assert [p.name for p in tmp_path.iterdir()] == ["bout.mp4"]  # no temporary left behind


def test_compact_policies_load_and_act_alike(tmp_path, ckpts):
    """float16 copies for the repository: smaller, same format checks, actions within 1e-2."""
    from warpduel.ship import compact_checkpoint

    src = ckpts["boxing"][0]
    dst = compact_checkpoint(src, tmp_path / "boxing_red.pt")
    assert dst.stat().st_size < 0.75 * os.path.getsize(src)
    a, b = load_player(src, "boxing"), load_player(str(dst), "boxing")
    obs = torch.randn(5, get_sport("boxing").obs_dim)
    state = a.policy.initial_state(5)
    with torch.no_grad():
        ya = a.policy.act(obs, state, deterministic=True).actions
        yb = b.policy.act(obs, state, deterministic=True).actions
    assert (ya - yb).abs().max() < 1e-2
    with pytest.raises(Exception):
        load_player(str(dst), "fencing")  # still a boxing player

    from warpduel.ship import main as ship_main

    assert ship_main([src, str(tmp_path / "noted.pt"), "--note", "2 GPU minutes"]) == 0
    assert load_player(str(tmp_path / "noted.pt"), "boxing").note == "2 GPU minutes"
    assert a.note is None

    dec = compact_checkpoint(_tiny_decoder(tmp_path / "decoder.pt", "boxing"), tmp_path / "boxing_imitation.pt")
    from warpduel.bout import imitation_player

    player = imitation_player("boxing", dec)
    assert player.name == "imitation" and player.policy.obs_dim == get_sport("boxing").obs_dim


def test_scoreboard_fits_80_columns_one_line_per_bout():
    from rich.console import Console

    from warpduel.bout import BoutResult
    from warpduel.cli.fight_cmd import scoreboard

    bouts = [BoutResult(0, "red", "blue", "red", ["fall"], 7.25, 218, [1234.5, 87.0],
                        [[0.5, 1.25, 2.5, 3.0, 4.5], [2.0]], [False, True], 0.61),
             BoutResult(1, "red", "blue", "draw", ["time"], 20.0, 600, [0.0, 0.0], [[], []], [False, False], 1.9)]
    console = Console(width=80, record=True)
    console.print(scoreboard("boxing", bouts, 2, 0))
    lines = console.export_text().splitlines()
    body = [line for line in lines if line.startswith("│")]
    assert len(body) == 2 and all(len(line) <= 80 for line in lines)
    assert "1234:87 (5:1)" in body[0] and "0.5 / 2.0" in body[0]


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_previews_show_both_players_in_their_arena(sport, tmp_path):
    """The filmstrip and the GIF are 3D scenes: both team colours, the arena's floor, and for
    fencing the blade, are on screen."""
    from PIL import Image

    from warpduel.export.arena_drawing import arena_drawing
    from warpduel.export.preview import write_preview
    from warpduel.export.render3d import COLOURS

    run = run_bouts(sport, [load_player("random", sport)] * 2, [(0, 1)], duration=0.2, seed=0, record=True)
    drawing = arena_drawing(str(run.arena))
    png = write_preview(run.recording.body_q, run.link_names, tmp_path / "b.png", fps=run.recording.fps,
                        character=run.character, arena=run.arena)
    gif = write_preview(run.recording.body_q, run.link_names, tmp_path / "b.gif", fps=run.recording.fps,
                        character=run.character, arena=run.arena)
    for image in (np.asarray(Image.open(png).convert("RGB")), np.asarray(Image.open(gif).convert("RGB"))):
        flat = image.reshape(-1, 3).astype(int)
        for colour in COLOURS:
            rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
            assert (np.abs(flat - rgb).sum(1) < 60).sum() > 50, colour  # a team colour is on screen
        # the arena's floor, or the piste's strip painted over it, in the colour its USD gives
        surface = drawing.areas[0].colour if drawing.areas else drawing.floor
        floor = np.round(255 * np.array(surface))
        assert (np.abs(flat - floor).sum(1) < 30).sum() > 500
        if sport == "boxing":  # the whole ring is framed: its ropes are on screen
            assert (np.abs(flat - np.array((0xc8, 0xa0, 0x40))).sum(1) < 60).sum() > 200
    assert Image.open(gif).n_frames == run.recording.body_q.shape[0]


def test_a_fall_beside_another_penalty_names_only_the_faller():
    """Red steps off the side of the piste as blue falls (both penalised on one step): the bout
    blames the fall on blue alone — the judge's fall flags, not the penalty term."""
    import dataclasses

    from tests.test_boxing_env import set_joint_state
    from warpduel.bout import competition_config
    from warpduel.envs.factory import make_competition_env

    rules = dataclasses.replace(competition_config("fencing", 2.0, 3.0), start_jitter_pos=0.0, start_jitter_yaw=0.0)
    env = make_competition_env("fencing", 1, device="cpu", seed=5, config=rules)
    plain_reset = env.reset

    def reset_off_side_and_lying():
        plain_reset()
        q, qd = env.world.default_joint_state()
        q[0, 0, 1] = 1.3  # red beside the piste
        q[0, 1, 2] = 0.10  # blue on its back on the ground
        q[0, 1, 3:7] = [0.0, -np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]
        set_joint_state(env, q, qd)
        env._prev_qd.assign(env.world.state_0.joint_qd)
        env._observe()
        return env.obs_t

    env.reset = reset_off_side_and_lying
    random = load_player("random", "fencing")
    bout = run_bouts("fencing", [random, random], [(0, 1)], duration=1.0, seed=5, env=env,
                     start_distance=3.0).bouts[0]
    assert {"fall", "out_of_arena"} <= set(bout.reasons), bout
    assert bout.fell == [False, True]


def test_an_animated_preview_titles_the_running_score_not_the_result_from_the_start():
    from warpduel.export.preview import running_titles

    events = [{"kind": "touch", "frame": 5, "player": "red", "force": 50.0},
              {"kind": "touch", "frame": 9, "player": "blue", "force": 30.0},
              {"kind": "touch", "frame": 12, "player": "red", "force": 80.0}]
    at = running_titles("boxing: a vs b", events, frames=20, result="red wins (damage)")
    assert at(0) == "boxing: a vs b, touches 0 : 0"
    assert at(5) == "boxing: a vs b, touches 1 : 0" and at(11) == "boxing: a vs b, touches 1 : 1"
    assert "red wins" not in at(18) and at(19) == "boxing: a vs b, touches 2 : 1 — red wins (damage)"

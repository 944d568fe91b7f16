"""Pretraining end to end on CPU: CLI smoke run (in-process: ``cli`` in conftest.py), exact resume, bad input."""

from __future__ import annotations

import dataclasses
import json
import numpy as np
import pytest
import torch

from tests.test_imitation_env import _standing_clip
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.motion.clip import save_clips
from warpduel.pretrain import PretrainConfig, pretrain

TINY_PPO = PPOConfig(steps_per_env=12, minibatch_size=24, epochs=2, lr=1e-3)


@pytest.fixture(scope="module")
def clip_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("motion") / "stand.npz"
    save_clips(path, [_standing_clip(seconds=20.0)])
    return path


def _cfg(clip_file, iterations):
    return PretrainConfig(sport="boxing", worlds=4, iterations=iterations, seed=5, motion=(str(clip_file),),
                          checkpoint_every=1, ppo=TINY_PPO)


def _params(run_dir):
    ckpt = torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=True)
    return ckpt


def test_resume_is_exact(clip_file, tmp_path):
    straight = tmp_path / "straight"
    pretrain(_cfg(clip_file, 4), straight)
    split = tmp_path / "split"
    pretrain(_cfg(clip_file, 2), split)
    pretrain(_cfg(clip_file, 4), split, resume=True)
    a, b = _params(straight), _params(split)
    for key, value in a["state"]["policy"].items():
        assert torch.equal(value, b["state"]["policy"][key]), key
    rows_a = [json.loads(x) for x in (straight / "metrics.jsonl").read_text().splitlines()]
    rows_b = [json.loads(x) for x in (split / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows_b] == [1, 2, 3, 4]
    for ra, rb in zip(rows_a, rows_b):
        assert ra["mean_reward"] == rb["mean_reward"] and ra["policy_loss"] == rb["policy_loss"]
    assert (split / "checkpoints" / "decoder.pt").is_file()
    for key in ("e_pose", "e_vel", "expert_0", "samples_per_s", "episode_length"):
        assert key in rows_b[-1]
    assert np.isclose(sum(rows_b[-1][f"expert_{i}"] for i in range(8)), 1.0, atol=1e-4)


def test_resume_needs_a_run_and_fresh_run_refuses_to_overwrite(clip_file, tmp_path):
    with pytest.raises(WarpduelError, match="nothing to resume"):
        pretrain(_cfg(clip_file, 1), tmp_path / "none", resume=True)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "something").write_text("x")
    with pytest.raises(WarpduelError, match="holds files no run wrote"):
        pretrain(_cfg(clip_file, 1), tmp_path / "full")


def tiny_pretrain_args(run, clip_file, iterations: int) -> tuple[str, ...]:
    """``warpduel pretrain`` of 4 worlds on ``clip_file`` with a tiny PPO, on the CPU."""
    return ("pretrain", "--worlds", "4", "--iterations", str(iterations), "--device", "cpu", "--run-dir", str(run),
            "--motion", str(clip_file), "--set", "ppo.steps_per_env=12", "--set", "ppo.minibatch_size=24",
            "--set", "ppo.epochs=1")


def test_cli_smoke_run_two_iterations_four_worlds(clip_file, tmp_path, cli):
    run = tmp_path / "run"
    res = cli(*tiny_pretrain_args(run, clip_file, 2), "--set", "policy.alpha=0.5")
    assert res.returncode == 0, res.stderr
    assert "config.toml" in {p.name for p in run.iterdir()}
    meta = torch.load(run / "checkpoints" / "decoder.pt", weights_only=True)["meta"]
    assert (meta["alpha"], meta["action_std"], meta["obs_clip"]) == (0.5, 0.1, 10.0)  # what transfer builds on
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2
    res = cli("plot", str(run), "-o", str(tmp_path / "curves.png"))
    assert res.returncode == 0 and (tmp_path / "curves.png").stat().st_size > 1000


def test_cli_bad_values_fail_before_simulating(tmp_path, cli):
    res = cli("pretrain", "--set", "ppo.gamma=2", "--run-dir", str(tmp_path / "r"))
    assert res.returncode == 2 and "gamma" in res.stderr and "Traceback" not in res.stderr
    res = cli("pretrain", "--motion", str(tmp_path / "missing.bvh"), "--worlds", "2", "--device", "cpu",
               "--run-dir", str(tmp_path / "r2"))
    assert res.returncode == 2 and "missing.bvh" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r2").exists()


def test_bad_motion_leaves_no_run_directory(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("garbage")
    with pytest.raises(WarpduelError, match="bad.bvh:1"):
        pretrain(PretrainConfig(worlds=2, iterations=1, motion=(str(bad),)), tmp_path / "run")
    assert not (tmp_path / "run").exists()  # a corrected retry needs no --resume or cleanup
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(WarpduelError, match="no .bvh, .amc or .npz"):
        pretrain(PretrainConfig(worlds=2, iterations=1, motion=(str(empty),)), tmp_path / "run")
    _ = dataclasses


def test_a_relative_motion_path_is_saved_absolute_and_builtin_clips_can_be_named(clip_file, tmp_path, monkeypatch):
    """The saved config must find the clips from any directory (track, --resume elsewhere)."""
    import tomllib

    monkeypatch.chdir(clip_file.parent)
    cfg = dataclasses.replace(_cfg(clip_file, 1), motion=(clip_file.name,))
    pretrain(cfg, tmp_path / "run")
    saved = tomllib.loads((tmp_path / "run" / "config.toml").read_text())["motion"]
    assert saved == [str(clip_file.resolve())]
    with pytest.raises(WarpduelError, match="made for the fencing character"):
        pretrain(dataclasses.replace(cfg, motion=("builtin:fencing",)), tmp_path / "other")
    from warpduel.pretrain import load_motion

    both = load_motion(dataclasses.replace(cfg, motion=(clip_file.name, "builtin:boxing")))
    assert len(both) > len(load_motion(cfg))


def test_ctrl_c_saves_a_checkpoint(clip_file, tmp_path):
    def interrupt(iteration, metrics):
        raise KeyboardInterrupt

    cfg = dataclasses.replace(_cfg(clip_file, 5), checkpoint_every=100)
    with pytest.raises(KeyboardInterrupt):
        pretrain(cfg, tmp_path / "run", on_iteration=interrupt)
    saved = torch.load(tmp_path / "run" / "checkpoints" / "latest.pt", weights_only=True)
    assert saved["iteration"] == 1


def test_time_limit_stops_with_a_checkpoint_and_resume_goes_on(clip_file, tmp_path):
    run = tmp_path / "slot"
    result = pretrain(_cfg(clip_file, 50), run, time_limit_s=1e-3)
    assert result.iterations == 1  # the first iteration already ends past the limit
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 1
    assert (run / "checkpoints" / "decoder.pt").is_file()
    assert pretrain(_cfg(clip_file, 3), run, resume=True).iterations == 3
    times = [json.loads(x)["train_time_s"] for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert len(times) == 3 and times == sorted(times) and times[0] > 0  # keeps counting across the resume


def test_cli_rejects_a_non_positive_time_limit(tmp_path, cli):
    out = cli("pretrain", "--time-limit", "0", "--device", "cpu", "--run-dir", str(tmp_path / "r"))
    assert out.returncode == 2 and "--time-limit" in out.stderr + out.stdout and "Traceback" not in out.stderr
    assert not (tmp_path / "r").exists()


def test_experts_start_at_the_mean_pose(clip_file, tmp_path):
    """Fresh runs start every expert's mean action at the clips' mean pose (dense early reward)."""
    from warpduel.motion.clip import load_clips
    from warpduel.pretrain import mean_pose
    from warpduel.policy import Policy, PolicyConfig

    pose = mean_pose(load_clips(clip_file))
    policy = Policy(798, PolicyConfig.for_sport("boxing"))
    policy.decoder.init_output_bias(pose)
    obs = torch.zeros(3, 798)
    out = policy.act(obs, policy.initial_state(3), deterministic=True)
    assert torch.allclose(out.actions, pose.expand(3, -1), atol=0.05)  # hidden layers add ~0.01-gain noise
    run = tmp_path / "r"
    pretrain(_cfg(clip_file, 1), run)
    ckpt = torch.load(run / "checkpoints" / "latest.pt", weights_only=True)
    bias = ckpt["state"]["policy"]["decoder.layers.2.bias"]
    assert torch.allclose(bias, pose.expand_as(bias), atol=0.05)  # one small update later


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_stops_after_a_whole_iteration_and_resume_is_exact(clip_file, tmp_path, sig, cli):
    """SIGTERM (a scheduler) or Ctrl-C mid-run: the iteration in progress finishes, is saved under
    its own number, and resuming gives the weights of an uninterrupted run bit for bit. The
    signal comes from another thread, at whatever point of an iteration the training is, to
    this process (the command runs in it: training handles it until the command returns)."""
    import os
    import signal
    import threading
    import time

    args = ["pretrain", "--worlds", "4", "--device", "cpu", "--motion", str(clip_file), "--seed", "3",
            "--set", "ppo.steps_per_env=12", "--set", "ppo.minibatch_size=24", "--set", "ppo.epochs=1",
            "--set", "checkpoint_every=1000"]
    run = tmp_path / "run"
    metrics = run / "metrics.jsonl"
    finished = threading.Event()

    def send_once_training():
        deadline = time.time() + 300
        while time.time() < deadline and not finished.is_set() and not (
                metrics.is_file() and metrics.read_text().strip()):
            time.sleep(0.05)
        if not finished.is_set():  # the handler is installed until the command returns
            os.kill(os.getpid(), getattr(signal, sig))

    sender = threading.Thread(target=send_once_training, daemon=True)
    sender.start()
    try:
        res = cli(*args, "--iterations", "100000", "--run-dir", str(run))
    finally:
        finished.set()
        sender.join()
    assert res.returncode == 130, res.stderr
    assert "stopping after this iteration" in res.stderr and "continue with --resume" in res.stderr + res.stdout
    done = len(metrics.read_text().splitlines())
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == done
    total = str(done + 2)
    assert cli(*args, "--iterations", total, "--run-dir", str(run), "--resume").returncode == 0
    straight = tmp_path / "straight"
    assert cli(*args, "--iterations", total, "--run-dir", str(straight)).returncode == 0
    a, b = _params(straight), _params(run)
    for key, value in a["state"]["policy"].items():
        assert torch.equal(value, b["state"]["policy"][key]), key


def test_a_start_that_saved_nothing_leaves_no_dead_end(clip_file, tmp_path, cli):
    """Failures before the first checkpoint (a bad setting, --iterations 0) leave a
    directory that a fresh start reuses and --resume explains; a directory with other files is kept."""
    run = tmp_path / "run"
    base = ["pretrain", "--worlds", "4", "--device", "cpu", "--motion", str(clip_file), "--run-dir", str(run),
            "--set", "ppo.minibatch_size=24", "--set", "ppo.epochs=1"]
    bad = cli(*base, "--iterations", "1", "--set", "ppo.steps_per_env=0")
    assert bad.returncode == 2 and "steps_per_env" in bad.stderr
    cli(*base, "--iterations", "0")
    resumed = cli(*base, "--iterations", "1", "--set", "ppo.steps_per_env=12", "--resume")
    assert resumed.returncode == 2 and "before its first checkpoint" in resumed.stderr, resumed.stderr
    fresh = cli(*base, "--iterations", "1", "--set", "ppo.steps_per_env=12")
    assert fresh.returncode == 0, fresh.stderr
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 1
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    refused = cli(*base[:-6], "--run-dir", str(other), "--iterations", "1")
    assert refused.returncode == 2 and "holds files no run wrote" in refused.stderr and (other / "notes.txt").is_file()


def test_flags_given_beat_the_config_file_and_set_beats_both(clip_file, tmp_path, cli):
    """defaults < --config TOML < flags typed < --set (a TOML with iterations = 7 does not beat
    --iterations 0; what the flags leave alone comes from the file)."""
    import tomllib

    toml = tmp_path / "c.toml"
    toml.write_text("iterations = 7\nseed = 11\nworlds = 3\n[ppo]\nepochs = 2\n")
    common = ["pretrain", "--device", "cpu", "--motion", str(clip_file), "--config", str(toml),
              "--set", "ppo.steps_per_env=12", "--set", "warm_start.iterations=0"]
    assert cli(*common, "--iterations", "0", "--worlds", "4", "--run-dir", str(tmp_path / "a"),
                "--set", "seed=12").returncode == 0
    saved = tomllib.loads((tmp_path / "a" / "config.toml").read_text())
    assert (saved["iterations"], saved["worlds"], saved["seed"], saved["ppo"]["epochs"]) == (0, 4, 12, 2)


def test_resume_from_a_corrupt_latest_falls_back_to_the_newest_readable_iter_checkpoint(clip_file, tmp_path):
    """A torn latest.pt (a crash or a full disk) was refused although iter_N.pt lay beside it."""
    run = tmp_path / "run"
    pretrain(_cfg(clip_file, 3), run)
    ckpts = run / "checkpoints"
    data = (ckpts / "latest.pt").read_bytes()
    (ckpts / "latest.pt").write_bytes(data[: len(data) // 2])
    (ckpts / "iter_000003.pt").write_bytes(b"")  # the newest one torn too: the next older is taken
    with pytest.warns(UserWarning, match="resuming from iter_000002.pt, the newest readable checkpoint") as w:
        result = pretrain(_cfg(clip_file, 4), run, resume=True)
    assert result.iterations == 4 and "\n" not in str(w[0].message)
    assert [json.loads(x)["iteration"] for x in (run / "metrics.jsonl").read_text().splitlines()] == [1, 2, 3, 4]
    # nothing readable at all: one whole sentence (torch's text was cut mid-sentence)
    for p in ckpts.glob("*.pt"):
        p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(WarpduelError) as e:
        pretrain(_cfg(clip_file, 5), run, resume=True)
    message = str(e.value)
    assert "there is nothing to resume from" in message and "\n" not in message
    assert "If you are seeing this error" not in message


def test_a_stop_between_a_row_and_its_checkpoint_leaves_no_gap(clip_file, tmp_path, monkeypatch):
    """The checkpoint was saved before its metrics row: a kill between them left rows 1, 2, 4, 5, 6.
    Now the row comes first; a disk that fills at iteration 2's checkpoint leaves row 2 past
    checkpoint 1, and --resume drops it (saying so) and trains iteration 2 again."""
    import errno

    import warpduel.learn.checkpoint as checkpoint

    run = tmp_path / "run"
    real_save = torch.save

    def full_disk_at_iteration_2(obj, f, *a, **k):
        if isinstance(obj, dict) and obj.get("iteration") == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(obj, f, *a, **k)

    monkeypatch.setattr(checkpoint.torch, "save", full_disk_at_iteration_2)
    with pytest.raises(WarpduelError, match="(?i)no space left on device"):
        pretrain(_cfg(clip_file, 3), run)
    monkeypatch.setattr(checkpoint.torch, "save", real_save)
    assert [json.loads(x)["iteration"] for x in (run / "metrics.jsonl").read_text().splitlines()] == [1, 2]
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 1
    with pytest.warns(UserWarning, match="dropped 1 row\\(s\\) after iteration 1, the checkpoint's"):
        pretrain(_cfg(clip_file, 3), run, resume=True)
    assert [json.loads(x)["iteration"] for x in (run / "metrics.jsonl").read_text().splitlines()] == [1, 2, 3]


def test_resume_reports_a_checkpoint_whose_row_is_missing(clip_file, tmp_path):
    """A run written before rows came first, killed between its checkpoint and the row: one line."""
    run = tmp_path / "run"
    pretrain(_cfg(clip_file, 3), run)
    rows = (run / "metrics.jsonl").read_text().splitlines()
    (run / "metrics.jsonl").write_text("".join(r + "\n" for r in rows[:1]))
    with pytest.warns(UserWarning, match="no row for iteration 2–3 of the checkpoint") as w:
        pretrain(_cfg(clip_file, 4), run, resume=True)
    assert not any("\n" in str(x.message) for x in w)


def _full_disk_at_the_first_checkpoint(monkeypatch):
    import errno

    import warpduel.learn.checkpoint as checkpoint

    real_save = torch.save

    def save(obj, f, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoint.torch, "save", save)
    return lambda: monkeypatch.setattr(checkpoint.torch, "save", real_save)


def test_a_run_stopped_before_its_first_checkpoint_is_reusable(clip_file, tmp_path, monkeypatch, cli):
    """Killed (kill -9, a double Ctrl-C, a full disk) after its first rows, before its first
    checkpoint: neither a fresh start nor --resume took the folder."""
    run = tmp_path / "run"
    restore = _full_disk_at_the_first_checkpoint(monkeypatch)
    with pytest.raises(WarpduelError, match="(?i)no space left on device"):
        pretrain(_cfg(clip_file, 2), run)
    restore()
    assert (run / "metrics.jsonl").read_text().strip() and not list((run / "checkpoints").glob("*.pt"))
    args = tiny_pretrain_args(run, clip_file, 1)
    resumed = cli(*args, "--resume")
    assert resumed.returncode == 2 and "nothing to resume" in resumed.stderr, resumed.stderr
    assert "without --resume" in resumed.stderr and len(resumed.stderr.strip().splitlines()) == 1
    fresh = cli(*args)  # the command the refusal suggests
    assert fresh.returncode == 0, fresh.stderr
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 1


def test_a_run_in_use_is_refused_before_its_worlds_are_built(clip_file, tmp_path):
    """A second --resume waited ~12 s building worlds before the lock refused it: here the clips
    it would load first are gone, so only a lock taken before the worlds names the holder."""
    import shutil

    from warpduel.learn.rundir import _lock_run

    clips = tmp_path / "clips.npz"
    shutil.copy(clip_file, clips)
    run = tmp_path / "run"
    pretrain(_cfg(clips, 1), run)
    clips.unlink()
    holder = _lock_run(run)  # a run resumed there is training
    try:
        with pytest.raises(WarpduelError, match="in use by pid"):
            pretrain(_cfg(clips, 2), run, resume=True)
    finally:
        holder.close()
    with pytest.raises(WarpduelError, match="clips.npz"):  # free again: now it gets as far as the clips
        pretrain(_cfg(clips, 2), run, resume=True)


@pytest.mark.parametrize("sport_in", ["flag", "file"])
def test_a_config_files_policy_table_starts_from_the_sports_own_defaults(tmp_path, cli, sport_in):
    """`--sport fencing --config FILE` with a [policy] table built boxing's 8 experts (the file was
    read before the flag's sport); fencing has 4 (docs/model.md), whether the flag or the file says so."""
    import tomllib

    config = tmp_path / "recipe.toml"
    config.write_text(('sport = "fencing"\n' if sport_in == "file" else "") + "[policy]\naction_std = 0.05\n")
    run = tmp_path / "run"
    args = ["pretrain", "--config", str(config), "--worlds", "2", "--iterations", "1", "--device", "cpu",
            "--run-dir", str(run), "--set", "ppo.steps_per_env=4", "--set", "ppo.minibatch_size=8",
            "--set", "ppo.epochs=1", "--set", "warm_start.iterations=0"]
    res = cli(*args, *(["--sport", "fencing"] if sport_in == "flag" else []))
    assert res.returncode == 0, res.stderr
    saved = tomllib.loads((run / "config.toml").read_text())
    assert saved["sport"] == "fencing"
    assert saved["policy"]["num_experts"] == 4 and saved["policy"]["action_std"] == 0.05

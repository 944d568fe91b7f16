"""``--resume`` with new settings: how a run learns may change (ppo.*, checkpoint_every, the
sport's rules), what it simulates may not; nothing given on the command line is silently ignored."""

from __future__ import annotations

import tomllib

import pytest
import torch

from tests.test_imitation_env import _standing_clip
from warpduel.motion.clip import save_clips


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("resume")
    clip = d / "stand.npz"
    save_clips(clip, [_standing_clip(seconds=20.0)])
    return d, ["pretrain", "--worlds", "2", "--device", "cpu", "--motion", str(clip), "--run-dir", str(d / "run"),
               "--set", "ppo.steps_per_env=6", "--set", "ppo.minibatch_size=6", "--set", "ppo.epochs=1"]


def test_resume_changes_how_the_run_learns(run, cli):
    d, base = run
    code, _, err = _run(cli, [*base, "--iterations", "1", "--set", "ppo.lr=1e-3"])
    assert code == 0, err
    code, _, err = _run(cli, ["pretrain", "--run-dir", str(d / "run"), "--device", "cpu", "--resume", "--iterations", "2",
                         "--set", "ppo.lr=2e-4", "--set", "ppo.steps_per_env=3"])
    assert code == 0, err
    saved = tomllib.loads((d / "run" / "config.toml").read_text())
    assert saved["ppo"]["lr"] == 2e-4 and saved["ppo"]["steps_per_env"] == 3  # the next resume keeps them
    assert saved["worlds"] == 2 and saved["ppo"]["epochs"] == 1  # the rest as saved
    latest = torch.load(d / "run" / "checkpoints" / "latest.pt", weights_only=True)
    assert latest["iteration"] == 2
    # the optimiser restarted at the new learning rate (its saved state held 1e-3)
    assert latest["state"]["ppo"]["optimizer"]["param_groups"][0]["lr"] == pytest.approx(2e-4)
    rows = (d / "run" / "metrics.jsonl").read_text().splitlines()
    assert len(rows) == 2 and '"samples": 18.0' in rows[1]  # 12 samples, then 2 worlds x 3 steps


def test_resume_refuses_what_it_cannot_change(run, cli):
    d, base = run
    if not (d / "run" / "config.toml").is_file():
        assert _run(cli, [*base, "--iterations", "1"])[0] == 0
    done = torch.load(d / "run" / "checkpoints" / "latest.pt", weights_only=True)["iteration"]
    # (a budget of the iterations done: the resumes that are not refused train nothing)
    resume = ["pretrain", "--run-dir", str(d / "run"), "--device", "cpu", "--resume", "--iterations", str(done)]
    code, _, err = _run(cli, [*resume, "--worlds", "8"])
    assert code == 2 and "--worlds was 2, not 8" in err
    code, _, err = _run(cli, [*resume, "--set", "policy.action_std=0.2"])
    assert code == 2 and "keeps policy" in err
    assert _run(cli, [*resume, "--worlds", "2"])[0] == 0  # the saved value is no change
    code, _, err = _run(cli, [*resume, "--set", "sim.physics_hz=120", "--set", "sim.cpu_threads=1"])
    assert code == 2 and "keeps sim" in err
    # how many cores step the worlds is not what they simulate: it may change
    assert _run(cli, [*resume, "--set", "sim.cpu_threads=1"])[0] == 0
    assert tomllib.loads((d / "run" / "config.toml").read_text())["sim"]["cpu_threads"] == 1


def test_resume_with_the_runs_own_settings_changes_nothing(run, cli, tmp_path):
    """The run's own settings again — its saved config.toml as --config (iterations, policy and all)
    and --set ppo.lr=<saved> — change nothing: the resume is accepted and the adaptive learning
    rate goes on from where it had moved, not from the saved ppo.lr."""
    d, base = run
    base = [a.replace(str(d / "run"), str(tmp_path / "run")) for a in base]
    adaptive = ["--set", "ppo.adaptive_lr=true", "--set", "ppo.target_kl=1e-9", "--set", "ppo.lr=1e-3",
                "--set", "ppo.lr_min=1e-6", "--set", "ppo.epochs=3"]  # the first minibatch (KL 0) raises it once
    assert _run(cli, [*base, "--iterations", "1", *adaptive])[0] == 0
    own = tmp_path / "own.toml"
    own.write_text((tmp_path / "run" / "config.toml").read_text())
    moved = torch.load(tmp_path / "run" / "checkpoints" / "latest.pt", weights_only=True)["state"]["ppo"]["lr"]
    assert moved < 1e-3  # every minibatch's KL is over 2 x target: the lr fell
    code, _, err = _run(cli, ["pretrain", "--run-dir", str(tmp_path / "run"), "--device", "cpu", "--resume",
                              "--config", str(own), "--iterations", "2", "--set", "ppo.lr=1e-3"])
    assert code == 0, err
    after = torch.load(tmp_path / "run" / "checkpoints" / "latest.pt", weights_only=True)
    assert after["iteration"] == 2 and after["state"]["ppo"]["lr"] <= moved


def _run(cli, args):
    r = cli(*args)
    return r.returncode, r.stdout, r.stderr


def test_a_resumed_transfer_may_change_its_schedule(cli, tmp_path):
    """The schedule says which iterations train the decoder, not what is simulated: a resume may
    change it (here: freeze the decoder from iteration 2 on, where the saved schedule had e2e),
    from the flags or --set, and writes it back; what the worlds simulate stays refused."""
    from tests.test_transfer import TINY, _decoder

    path, _ = _decoder(tmp_path, "boxing")
    run = tmp_path / "run"
    base = ["transfer", "--sport", "boxing", "--worlds", "2", "--device", "cpu", "--run-dir", str(run)]
    code, _, err = _run(cli, [*base, "--from", str(path), "--iterations", "2", "--enc-only-iters", "0",
                              "--alternate-every", "1", "--set", "checkpoint_every=1", *TINY])
    assert code == 0, err

    def decoder():
        saved = torch.load(run / "checkpoints" / "player_red.pt", weights_only=True)["state_dict"]
        return {k: v for k, v in saved.items() if k.startswith("decoder.")}

    before = decoder()
    code, _, err = _run(cli, [*base, "--resume", "--iterations", "3", "--enc-only-iters", "100"])
    assert code == 0, err
    after = decoder()
    assert all(torch.equal(before[k], after[k]) for k in before)  # iteration 2 was Enc-only, not e2e
    assert tomllib.loads((run / "config.toml").read_text())["schedule"]["enc_only_iters"] == 100
    code, _, err = _run(cli, [*base, "--resume", "--iterations", "5", "--set", "schedule.enc_only_iters=0"])
    assert code == 0, err  # iterations 3 and 4: Enc-only and e2e again, as the first schedule had them
    assert any(not torch.equal(after[k], v) for k, v in decoder().items())
    code, _, err = _run(cli, [*base, "--resume", "--iterations", "6", "--schedule", "enc-only"])
    assert code == 0, err  # the saved alternation's numbers do not stand in its way
    saved = tomllib.loads((run / "config.toml").read_text())["schedule"]
    assert (saved["mode"], saved["enc_only_iters"], saved["alternate_every"]) == ("enc-only", 300, 50)
    code, _, err = _run(cli, [*base, "--resume", "--iterations", "7", "--set", "sim.physics_hz=120"])
    assert code == 2 and "keeps sim" in err

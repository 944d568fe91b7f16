"""`warpduel track`: evaluating an imitation policy from a pretrain run."""

from __future__ import annotations

import dataclasses
import json
import pytest

from tests.test_pretrain import _cfg, clip_file  # noqa: F401 - fixture
from warpduel.errors import WarpduelError
from warpduel.policy import PolicyConfig
from warpduel.pretrain import pretrain
from warpduel.track import evaluate_tracking


@pytest.fixture(scope="module")
def run(clip_file, tmp_path_factory):
    # a policy that stays at its initial mean pose: no learning step, no normaliser (whose
    # one-iteration statistics of a motionless clip would blow small input differences up)
    path = tmp_path_factory.mktemp("track") / "run"
    cfg = _cfg(clip_file, 1)
    cfg = dataclasses.replace(cfg, worlds=2, policy=PolicyConfig.for_sport("boxing", normalize_obs=False),
                              ppo=dataclasses.replace(cfg.ppo, lr=1e-12, adaptive_lr=False))
    pretrain(cfg, path)
    return path


def test_a_standing_policy_tracks_a_standing_clip(run):
    r = evaluate_tracking(run, worlds=3, seconds=0.5, seed=1)
    assert r["sport"] == "boxing" and r["iteration"] == 1 and r["deterministic"]
    assert r["seconds"] == pytest.approx(0.5)
    # experts start at the clip's mean pose, which for a standing clip is the clip: it holds it
    assert r["survived_window"] == 1.0 and r["episode_length_s"] == pytest.approx(0.5)
    assert r["terminations_per_minute"] == 0.0 and r["seconds_per_termination"] is None
    assert r["reward_mean"] > 0.95 and r["e_pose"] < 1e-3
    # the training noise (std 0.05 rad on every PD target) costs reward through the joint velocities
    noisy = evaluate_tracking(run, worlds=3, seconds=0.5, seed=1, deterministic=False)
    assert noisy["reward_mean"] < r["reward_mean"] - 0.03 and noisy["e_vel"] > 10 * r["e_vel"]
    assert evaluate_tracking(run, worlds=3, seconds=0.5, seed=1) == r  # repeatable


def test_bad_sources_are_one_line_errors(run, tmp_path):
    with pytest.raises(WarpduelError, match="decoder alone"):
        evaluate_tracking(run / "checkpoints" / "decoder.pt")
    with pytest.raises(WarpduelError, match="no such"):
        evaluate_tracking(tmp_path / "missing")
    with pytest.raises(WarpduelError, match="no checkpoints/latest.pt"):
        evaluate_tracking(tmp_path)
    with pytest.raises(WarpduelError, match="seconds"):
        evaluate_tracking(run, seconds=0)


def test_cli_prints_json(run, cli):
    out = cli("track", str(run), "--worlds", "2", "--seconds", "0.2", "--device", "cpu", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["worlds"] == 2 and 0.0 <= r["reward_mean"] <= 1.0
    assert r["survived_window"] + r["first_ended_terminated"] + r["first_ended_timed_out"] == pytest.approx(1.0)


def test_cli_table(run):
    from typer.testing import CliRunner

    from warpduel.cli.main import app

    out = CliRunner().invoke(app, ["track", str(run), "--worlds", "2", "--seconds", "0.2", "--device", "cpu"])
    assert out.exit_code == 0, out.output
    assert "mean reward per step" in out.output and "world-seconds per termination" in out.output

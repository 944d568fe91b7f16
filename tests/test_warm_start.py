"""Tracking warm start: reference-replaying labels, the fit, and its place in a pretraining run."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from warpduel.cli.main import _interrupted_message
from tests.test_pretrain import _cfg, clip_file  # noqa: F401 - fixture
from warpduel.envs.imitation import ImitationEnv
from warpduel.learn.warm_start import WarmStartConfig, tracking_warm_start
from warpduel.motion.builtin import builtin_clips
from warpduel.policy import Policy, PolicyConfig
from warpduel.pretrain import mean_pose, pretrain


@pytest.fixture(scope="module")
def moving():
    clips = builtin_clips("boxing")
    return clips, ImitationEnv(clips, "boxing", num_envs=4, device="cpu", seed=3)


def test_reference_actions_lead_the_reference_by_whole_control_steps(moving):
    _, env = moving
    env.reset()
    lay = env.world.layout
    sim_angles = env.world.state_0.joint_q.numpy().reshape(4, lay.coords_per_player)[:, 7:]
    now = env.reference_actions(0).clone()
    assert torch.allclose(now, torch.as_tensor(sim_angles), atol=1e-5)  # reference-state init
    ahead = env.reference_actions(2).clone()
    assert (ahead - now).abs().max() > 1e-3  # the built-in clips move
    env.step(now)
    env.step(now)
    live = ~(env.terminated_t | env.truncated_t)
    assert live.any()
    assert torch.allclose(env.reference_actions(0)[live], ahead[live], atol=1e-5)


def _label_error(policy, env):
    obs = env.reset().clone()
    with torch.no_grad():
        mean = policy(obs, policy.initial_state(env.num_envs))[0]
    return float(((mean - env.reference_actions(1)) ** 2).mean())


def test_warm_start_fits_the_policy_to_the_reference_targets(moving):
    clips, env = moving
    torch.manual_seed(0)
    policy = Policy(env.obs_dim, PolicyConfig.for_sport("boxing", action_std=0.05))
    policy.decoder.init_output_bias(mean_pose(clips))
    before = _label_error(policy, env)
    rows = tracking_warm_start(policy, env, WarmStartConfig(iterations=10, steps=4, epochs=10, minibatch_size=8),
                               gamma=0.95, lam=0.95, seed=1)
    after = _label_error(policy, env)
    assert len(rows) == 10 and all(r.keys() == {"bc_loss", "value_loss", "reward_mean"} for r in rows)
    # the fit on the rollouts' states is tight; on fresh start states (160 samples seen) it generalises
    assert rows[-1]["bc_loss"] < 0.2 * before and after < 0.8 * before, (before, rows[-1]["bc_loss"], after)
    assert float(policy.obs_norm.count.min()) == 10 * 4 * 4  # normaliser fed by every rollout state


def test_pretrain_warm_starts_fresh_runs_only(clip_file, tmp_path):
    cfg = dataclasses.replace(_cfg(clip_file, 1), warm_start=WarmStartConfig(iterations=2, steps=3, minibatch_size=6))
    run = tmp_path / "r"
    seen = []
    pretrain(cfg, run, on_warm_start=lambda i, row: seen.append(i))
    rows = [json.loads(x) for x in (run / "warm_start.jsonl").read_text().splitlines()]
    assert seen == [1, 2] and [r["round"] for r in rows] == [1, 2]
    assert "warm_start" in (run / "config.toml").read_text()
    pretrain(dataclasses.replace(cfg, iterations=2), run, resume=True, on_warm_start=lambda i, row: seen.append(i))
    assert seen == [1, 2]  # a resumed run continues PPO; it does not clone again


def test_bad_warm_start_settings_are_rejected():
    from warpduel.errors import WarpduelError

    with pytest.raises(WarpduelError, match="warm_start"):
        WarmStartConfig(steps=0).validate()


def test_shipped_short_recipes_parse_and_validate():
    from pathlib import Path

    from warpduel import transfer
    from warpduel.pretrain import config_from_toml

    configs = Path(__file__).parents[1] / "assets" / "configs"
    cfg = config_from_toml(configs / "pretrain-short.toml").resolved()
    assert cfg.warm_start.iterations > 0 and cfg.policy.action_std == 0.05
    assert cfg.ppo.samples_per_iter(cfg.worlds) == 4096 * 12
    tcfg = transfer.config_from_toml(configs / "transfer-short.toml")
    tcfg.ppo.validate()
    assert tcfg.ppo.samples_per_iter(tcfg.worlds) == 4096 * 24 and tcfg.schedule.mode == "alternating"


def test_ctrl_c_during_the_warm_start_leaves_no_run_behind(clip_file, tmp_path):
    cfg = dataclasses.replace(_cfg(clip_file, 1), warm_start=WarmStartConfig(iterations=2, steps=3, minibatch_size=6))
    run = tmp_path / "r"

    def interrupt(i, row):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        pretrain(cfg, run, on_warm_start=interrupt)
    assert not run.exists()
    assert "without --resume" in _interrupted_message(run)  # what the CLI prints then
    pretrain(cfg, run)  # the same directory starts afresh
    assert (run / "warm_start.jsonl").is_file()
    assert "continue with --resume" in _interrupted_message(run)

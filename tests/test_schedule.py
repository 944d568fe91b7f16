"""Transfer schedule: switch points, and a frozen decoder really is untouched by PPO updates."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.learn.trainer import Trainer
from warpduel.learn.schedule import TransferSchedule
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.policy import Policy, PolicyConfig


def test_alternating_switch_points():
    s = TransferSchedule("alternating", enc_only_iters=3, alternate_every=2)
    assert [s.phase(i) for i in range(10)] == ["enc-only"] * 3 + ["e2e", "e2e", "enc-only", "enc-only",
                                                                   "e2e", "e2e", "enc-only"]
    assert TransferSchedule().phase(299) == "enc-only" and TransferSchedule().phase(300) == "e2e"
    assert TransferSchedule().phase(350) == "enc-only" and TransferSchedule().phase(400) == "e2e"
    assert {TransferSchedule("e2e").phase(i) for i in range(5)} == {"e2e"}


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "sometimes"}, "unknown schedule"),
    ({"enc_only_iters": -1}, "enc-only-iters"),
    ({"alternate_every": 0}, "alternate-every"),
    ({"mode": "e2e", "enc_only_iters": 10}, "only apply to --schedule alternating"),
])
def test_inconsistent_values(kwargs, match):
    with pytest.raises(WarpduelError, match=match):
        TransferSchedule(**kwargs).validate()


def _toy_policy():
    torch.manual_seed(0)
    env = ToyReachEnv(ToyConfig(num_envs=16, seed=0))
    return env, Policy(env.obs_dim, PolicyConfig(num_experts=2, body_dim=env.body_dim, action_dim=env.action_dim,
                                                 encoder_hidden=(16,), expert_hidden=(16,), value_hidden=(16,)))


def _decoder(policy):
    return [p.detach().clone() for p in policy.decoder.parameters()]


def test_decoder_frozen_in_enc_only_and_trained_in_e2e():
    env, policy = _toy_policy()
    trainer = Trainer(env, policy, PPOConfig(steps_per_env=16, minibatch_size=128, epochs=2, lr=1e-2), seed=0)
    schedule = TransferSchedule("alternating", enc_only_iters=2, alternate_every=1)
    encoder_before = [p.detach().clone() for p in policy.encoder.parameters()]
    phases = []
    for it in range(4):
        before = _decoder(policy)
        phases.append(schedule.apply(policy, it))
        trainer.train_iteration()
        same = all(torch.equal(a, b) for a, b in zip(before, _decoder(policy)))
        assert same == (phases[-1] == "enc-only"), (it, phases[-1])
    assert phases == ["enc-only", "enc-only", "e2e", "enc-only"]
    assert not all(torch.equal(a, b) for a, b in zip(encoder_before, policy.encoder.parameters()))


def test_unfreezing_restarts_the_decoders_adam_momentum():
    """Enc-only, e2e, Enc-only, e2e with one Adam step per iteration: at the second e2e phase the
    decoder's first moment is that step's gradient alone — nothing left from the first e2e phase —
    while its second moment still remembers it (no full-size bias-corrected restart)."""
    env, policy = _toy_policy()
    trainer = Trainer(env, policy, PPOConfig(steps_per_env=16, minibatch_size=256, epochs=1, lr=1e-2), seed=0)
    schedule = TransferSchedule("alternating", enc_only_iters=1, alternate_every=1)
    assert [schedule.unfreezes_at(i) for i in range(5)] == [False, True, False, True, False]
    beta1, beta2 = trainer.ppo.optimizer.param_groups[0]["betas"]
    for it in range(4):
        schedule.apply(policy, it, trainer.ppo)
        if it == 3:
            sq_before = [trainer.ppo.optimizer.state[p]["exp_avg_sq"].clone() for p in policy.decoder.parameters()]
            assert all(trainer.ppo.optimizer.state[p]["exp_avg"].abs().sum() == 0 for p in policy.decoder.parameters())
        trainer.train_iteration()
    for p, sq in zip(policy.decoder.parameters(), sq_before):
        st = trainer.ppo.optimizer.state[p]
        torch.testing.assert_close(st["exp_avg"], (1 - beta1) * p.grad)
        torch.testing.assert_close(st["exp_avg_sq"], beta2 * sq + (1 - beta2) * p.grad ** 2)
        assert sq.abs().sum() > 0


def test_each_phase_resumes_at_its_own_learning_rate(tmp_path):
    """The KL rule drives Enc-only and e2e to different rates: each phase picks up where its last
    stretch ended (also across a checkpoint), not at the other phase's rate."""
    env, policy = _toy_policy()
    cfg = PPOConfig(steps_per_env=16, minibatch_size=64, epochs=2, lr=1e-3, adaptive_lr=True, target_kl=0.01,
                    lr_min=1e-6, lr_max=1e-2)
    trainer = Trainer(env, policy, cfg, seed=0)
    schedule = TransferSchedule("alternating", enc_only_iters=1, alternate_every=1)
    ended = {}
    for it in range(4):
        phase = schedule.apply(policy, it, trainer.ppo)
        if it == 1:
            assert trainer.ppo.lr == cfg.lr  # the first e2e phase starts at ppo.lr, not Enc-only's rate
        if it >= 2:
            assert trainer.ppo.lr == ended[phase], (it, phase)
        trainer.train_iteration()
        ended[phase] = trainer.ppo.lr
    assert ended["e2e"] != ended["enc-only"]
    trainer.save(tmp_path / "ckpt.pt")
    other = Trainer(env, Policy(env.obs_dim, policy.cfg), cfg, seed=0)
    other.load(tmp_path / "ckpt.pt")
    assert other.ppo.lr == ended["e2e"]  # the checkpoint was taken after an e2e iteration
    assert schedule.apply(other.policy, 4, other.ppo) == "enc-only"
    assert other.ppo.lr == ended["enc-only"]  # the rate Enc-only ended at, from the checkpoint
    # without the adaptive rate there is one rate: a phase switch leaves it alone
    fixed = Trainer(env, Policy(env.obs_dim, policy.cfg), dataclasses.replace(cfg, adaptive_lr=False), seed=0)
    for it in range(3):
        schedule.apply(fixed.policy, it, fixed.ppo)
        assert fixed.ppo.lr == cfg.lr
        fixed.train_iteration()


def test_decoder_anchor_pulls_an_e2e_decoder_back_toward_the_pretrained_one():
    env, policy = _toy_policy()
    pretrained = _decoder(policy)
    trainer = Trainer(env, policy, PPOConfig(steps_per_env=16, minibatch_size=128, epochs=2, lr=1e-2), seed=0)
    schedule = TransferSchedule("e2e", decoder_anchor=0.25)
    schedule.apply(policy, 0, trainer.ppo)
    trainer.train_iteration()
    trained = _decoder(policy)
    assert not all(torch.equal(a, b) for a, b in zip(trained, pretrained))
    schedule.pull_decoder(policy, pretrained, "e2e")
    for p, t, p0 in zip(policy.decoder.parameters(), trained, pretrained):
        torch.testing.assert_close(p.detach(), 0.75 * t + 0.25 * p0)
    before = _decoder(policy)
    schedule.pull_decoder(policy, pretrained, "enc-only")  # a frozen decoder is left alone
    TransferSchedule("e2e").pull_decoder(policy, pretrained, "e2e")  # off by default
    assert all(torch.equal(a, b) for a, b in zip(before, _decoder(policy)))
    with pytest.raises(WarpduelError, match="decoder_anchor"):
        TransferSchedule(decoder_anchor=1.0).validate()


def test_exploration_noise_anneals_geometrically_from_the_decoders_sigma():
    s = TransferSchedule(explore_std_final=0.025, explore_anneal_start=10, explore_anneal_iters=2)
    assert [s.explore_std(i, 0.1) for i in (0, 10)] == [0.1, 0.1]  # the decoder's σ until the start
    assert s.explore_std(11, 0.1) == pytest.approx(0.05) and s.explore_std(12, 0.1) == pytest.approx(0.025)
    assert s.explore_std(500, 0.1) == pytest.approx(0.025)  # then held
    assert TransferSchedule().explore_std(500, 0.1) == 0.1  # off by default (the paper)
    env, policy = _toy_policy()
    log_std = policy.log_std
    s.apply(policy, 11)
    assert policy.log_std is log_std  # in place: captured CUDA graphs read this tensor
    torch.testing.assert_close(policy.log_std.exp(), torch.full_like(log_std, 0.05))
    policy.log_std.requires_grad_(True)
    with pytest.raises(WarpduelError, match="learn theirs"):
        s.apply(policy, 12)


@pytest.mark.parametrize("kwargs, match", [
    ({"explore_std_final": -0.1}, "explore_std_final"),
    ({"explore_std_final": 0.05, "explore_anneal_iters": 0}, "explore_anneal_iters"),
    ({"explore_anneal_start": -1}, "explore_anneal_start"),
])
def test_inconsistent_annealing(kwargs, match):
    with pytest.raises(WarpduelError, match=match):
        TransferSchedule(**kwargs).validate()


def test_start_widening_shrinks_the_range_linearly_to_the_official_distance():
    s = TransferSchedule(start_widen_iters=100, start_widen_from=50)
    assert [s.start_range(i, 1.5) for i in (0, 50, 100, 150, 400)] == [1.5, 1.5, 0.75, 0.0, 0.0]
    assert TransferSchedule().start_range(1000, 1.5) == 1.5  # off: the sport's range throughout
    with pytest.raises(WarpduelError, match="start_widen_iters"):
        TransferSchedule(start_widen_iters=-1).validate()


def test_a_transfer_widens_its_starts_and_the_env_draws_from_the_narrowed_range(tmp_path):
    """The env's range follows the schedule every iteration (a device value: no recapture), the
    metrics say what it was, and a resumed run continues the widening where it was."""
    from tests.test_pool import PPO_TINY, _decoder
    from warpduel.envs.fencing_config import FencingConfig
    from warpduel.transfer import TransferConfig, transfer

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=2, iterations=2, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e", start_widen_iters=4), ppo=PPO_TINY,
                         sport_rules={"fencing": FencingConfig(start_distance_range=2.0)})
    seen = []
    transfer(cfg, tmp_path / "run", on_iteration=lambda i, m: seen.append(m["start_distance_range"]))
    transfer(dataclasses.replace(cfg, iterations=5), tmp_path / "run", resume=True,
             on_iteration=lambda i, m: seen.append(m["start_distance_range"]))
    assert seen == [2.0, 1.5, 1.0, 0.5, 0.0]

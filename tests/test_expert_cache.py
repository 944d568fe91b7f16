"""While a transfer's decoder is frozen (Enc-only), the update reuses the experts' outputs the
rollout computed instead of recomputing them for every minibatch: the same learning, less work."""

from __future__ import annotations

import copy

import torch

from tests.test_pool import PPO_TINY, _boxing_players
from warpduel.learn.schedule import TransferSchedule
from warpduel.learn.selfplay import SelfPlayTrainer


def _count_decoder_calls(policies) -> list[int]:
    calls = [0]

    def hook(*_):
        calls[0] += 1

    for policy in policies:
        policy.decoder.register_forward_hook(hook)
    return calls


def _train(env, policies, schedule: str, cache: bool, iterations: int = 2):
    trainer = SelfPlayTrainer(env, policies, PPO_TINY, TransferSchedule(schedule), seed=3)
    if not cache:  # the same trainer, its rollouts keeping no experts: the update recomputes them
        for buf in trainer.buffers:
            buf.experts = None
    calls = _count_decoder_calls(policies)
    metrics = [trainer.train_iteration() for _ in range(iterations)]
    return metrics, calls[0]


def test_an_enc_only_update_learns_the_same_from_the_stored_experts(tmp_path):
    env, policies = _boxing_players(tmp_path, 2)
    twins = copy.deepcopy(policies)
    with_cache, calls_cached = _train(env, policies, "enc-only", cache=True)
    env2, _ = _boxing_players(tmp_path / "again", 2)  # a twin env: an env holds its worlds' state
    without, calls_recomputed = _train(env2, twins, "enc-only", cache=False)
    for a, b in zip(policies, twins):
        for (name, x), y in zip(a.state_dict().items(), b.state_dict().values()):
            assert torch.allclose(x, y, atol=1e-5, rtol=1e-5), name
    for m, n in zip(with_cache, without):
        assert abs(m["red/policy_loss"] - n["red/policy_loss"]) < 1e-5
        assert abs(m["red/approx_kl"] - n["red/approx_kl"]) < 1e-6
    # the rollout's calls only (12 steps × 2 seats × 2 iterations), no update recomputing them
    assert calls_cached == 12 * 2 * 2
    assert calls_recomputed > calls_cached


def test_an_end_to_end_update_recomputes_the_experts_it_trains(tmp_path):
    env, policies = _boxing_players(tmp_path, 2)
    _, calls = _train(env, policies, "e2e", cache=True, iterations=1)
    assert calls > 12 * 2  # the decoder learns: its outputs of the rollout are stale

"""schedule.frozen_seat: one seat plays without learning while the other learns (CPU, tiny)."""

from __future__ import annotations

import pytest

from tests.test_pool import PPO_TINY, _boxing_players, _same
from warpduel.errors import WarpduelError
from warpduel.learn.schedule import TransferSchedule
from warpduel.learn.selfplay import SelfPlayTrainer


def _snapshot(policy) -> dict:
    return {k: v.clone() for k, v in policy.state_dict().items()}


@pytest.mark.parametrize("frozen", ["red", "blue"])
def test_the_frozen_seat_keeps_its_weights_and_normaliser_while_the_other_learns(tmp_path, frozen):
    env, policies = _boxing_players(tmp_path, 3)
    trainer = SelfPlayTrainer(env, policies, PPO_TINY, TransferSchedule("e2e", frozen_seat=frozen), seed=5)
    before = [_snapshot(p) for p in policies]
    for _ in range(2):
        metrics = trainer.train_iteration()
    k = ("red", "blue").index(frozen)
    assert _same(policies[k].state_dict(), before[k])  # every weight and the observation statistics
    assert not _same(policies[1 - k].state_dict(), before[1 - k])
    learner = ("red", "blue")[1 - k]
    assert f"{learner}/policy_loss" in metrics and f"{frozen}/policy_loss" not in metrics
    assert f"{frozen}/reward_mean" in metrics  # its bouts are still reported


def test_a_frozen_seat_needs_two_policies_and_a_known_name(tmp_path):
    env, policies = _boxing_players(tmp_path, 2)
    with pytest.raises(WarpduelError, match="two seats"):
        SelfPlayTrainer(env, policies[:1], PPO_TINY, TransferSchedule("e2e", frozen_seat="red"), seed=0)
    with pytest.raises(WarpduelError, match="frozen_seat must be one of"):
        TransferSchedule("e2e", frozen_seat="green").validate()

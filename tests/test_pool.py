"""Opponent pool on CPU: world split, frozen snapshots, exact resume, bad settings."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.test_transfer import _decoder
from warpduel.envs.factory import make_competition_env
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.learn.pool import PoolConfig
from warpduel.learn.schedule import TransferSchedule
from warpduel.learn.selfplay import SelfPlayTrainer
from warpduel.players import build_player_policy, read_decoder
from warpduel.transfer import TransferConfig, transfer

PPO_TINY = PPOConfig(steps_per_env=12, minibatch_size=16, epochs=1, lr=1e-3)
POOL = PoolConfig(size=2, every=1, fraction=0.5)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_worlds_split_and_snapshots_stay_frozen(tmp_path):
    path, _ = _decoder(tmp_path, "boxing")
    env = make_competition_env("boxing", 4, device="cpu", seed=0)
    dec = read_decoder(path)
    policies = [build_player_policy("boxing", env.obs_dim, env.body_dim, env.action_dim, path, dec, "cpu")
                for _ in range(2)]
    trainer = SelfPlayTrainer(env, policies, PPO_TINY, TransferSchedule("e2e"), seed=3, pool=POOL)
    # k = 1: world 0 red vs blue's snapshot, world 1 blue vs red's snapshot, worlds 2-3 both learn
    assert trainer.seats[0].worlds.tolist() == [0, 2, 3] and trainer.seats[1].worlds.tolist() == [1, 2, 3]
    assert trainer.buffers[0].num_envs == 3

    before = {k: v.clone() for k, v in policies[0].state_dict().items()}
    trainer.train_iteration()
    assert len(trainer.pool.snapshots[0]) == 1 and _same(trainer.pool.snapshots[0][0], before)
    assert not _same(policies[0].state_dict(), before)  # e2e: the learner moved, its snapshot did not
    after_1 = {k: v.clone() for k, v in policies[0].state_dict().items()}
    for _ in range(2):
        m = trainer.train_iteration()
    assert m["pool_snapshots"] == 2.0  # three taken (iterations 0, 1, 2), the last two kept
    assert not any(_same(s, before) for s in trainer.pool.snapshots[0])
    assert _same(trainer.pool.snapshots[0][0], after_1)
    # the snapshot playing now holds one of the kept states and is not trained
    live = trainer.pool.players[0].state_dict()
    assert any(_same(live, s) for s in trainer.pool.snapshots[0])
    assert all(not p.requires_grad for p in trainer.pool.players[0].parameters())
    for side in ("red", "blue"):
        assert 0 <= m[f"{side}/vs_pool_win_rate"] + m[f"{side}/vs_pool_loss_rate"] <= 1

    # a newly loaded snapshot starts its expert-weight filter afresh, not from its predecessor's;
    # the snapshot that keeps playing keeps its own
    pool = trainer.pool
    pool.cfg = dataclasses.replace(POOL, every=1000)  # no snapshot due at iteration 2
    uniform = pool.players[0].initial_state(pool.k, "cpu")
    carried = torch.softmax(torch.randn_like(uniform), -1)
    pool.omega[0] = carried.clone()
    pool.begin(2, policies)  # iteration 2 again: its pick is the one playing
    assert torch.equal(pool.omega[0], carried)
    pool.active[0] = -1  # as if another snapshot had been playing
    pool.begin(2, policies)
    assert torch.equal(pool.omega[0], uniform) and not torch.equal(carried, uniform)
    # a new snapshot taken (the list shifts) while the one playing stays drawn: still its own state
    pool.cfg = dataclasses.replace(POOL, size=3, every=1)
    playing = {k: v.clone() for k, v in pool.players[0].state_dict().items()}
    for it in range(3, 40):
        with torch.no_grad():  # every snapshot its own weights, so a snapshot is known by them
            next(policies[0].parameters()).add_(1.0)
        pool.omega[0] = carried.clone()
        before = pool.active[0]
        pool.begin(it, policies)
        if _same(pool.snapshots[0][pool.active[0]], playing):  # the same snapshot plays on
            assert torch.equal(pool.omega[0], carried), it
            break
        playing = {k: v.clone() for k, v in pool.players[0].state_dict().items()}
    else:
        raise AssertionError(f"no iteration kept its snapshot (last active {before})")

    # results are booked for the learner of each pool world: world 0 is red's, world 1 blue's
    pool = trainer.pool
    pool.take_results()
    obs = torch.zeros(4, 2, env.obs_dim)
    pool.record(obs, torch.tensor([True, True, False, True]), torch.tensor([0, 0, -1, 1]))
    pool.record(obs, torch.tensor([True, True, False, False]), torch.tensor([1, 2, -1, -1]))
    r = pool.take_results()
    assert (r["red/vs_pool_episodes"], r["red/vs_pool_wins"], r["red/vs_pool_losses"]) == (2, 1, 1)
    assert (r["blue/vs_pool_episodes"], r["blue/vs_pool_wins"], r["blue/vs_pool_losses"]) == (2, 0, 1)
    assert pool.take_results()["red/vs_pool_episodes"] == 0


def test_resume_with_a_pool_is_exact(tmp_path):
    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=3, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY, pool=POOL)
    transfer(cfg, tmp_path / "straight")
    transfer(dataclasses.replace(cfg, iterations=2), tmp_path / "resumed")
    transfer(cfg, tmp_path / "resumed", resume=True)
    for seat in ("red", "blue"):
        a, b = (torch.load(tmp_path / r / "checkpoints" / f"player_{seat}.pt", weights_only=True)["state_dict"]
                for r in ("straight", "resumed"))
        assert _same(a, b), seat


def test_bad_pool_settings_fail_before_any_work(tmp_path):
    path, _ = _decoder(tmp_path, "boxing")
    base = TransferConfig(sport="boxing", source=str(path), worlds=4, pool=POOL)
    with pytest.raises(WarpduelError, match="one policy per player"):
        dataclasses.replace(base, shared_policy=True).validate()
    with pytest.raises(WarpduelError, match="at least 2 worlds"):
        dataclasses.replace(base, worlds=1).validate()
    with pytest.raises(WarpduelError, match="pool.fraction"):
        dataclasses.replace(base, pool=PoolConfig(size=2, fraction=0.0)).validate()
    with pytest.raises(WarpduelError, match="pool.size"):
        dataclasses.replace(base, pool=PoolConfig(size=-1)).validate()
    TransferConfig(sport="boxing", source=str(path), worlds=1).validate()  # no pool: one world is fine


def test_cli_pool_size_with_shared_policy_is_a_one_line_error(tmp_path, cli):
    path, _ = _decoder(tmp_path, "boxing")
    res = cli("transfer", "--from", str(path), "--pool-size", "2", "--shared-policy", "--run-dir", str(tmp_path / "r"))
    assert res.returncode == 2 and "needs one policy per player" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()


def test_a_compact_store_of_a_pool_run_resumes(tmp_path):
    """A campaign store keeps no snapshots: the resumed run refills the pool from its current
    players instead of drawing from an empty one."""
    from warpduel.campaign import pack

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=2, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY, pool=dataclasses.replace(POOL, every=10))
    transfer(cfg, tmp_path / "run")
    pack(tmp_path / "run", tmp_path / "store")
    result = transfer(dataclasses.replace(cfg, iterations=4), tmp_path / "store", resume=True)
    assert result.iterations == 4
    saved = torch.load(tmp_path / "store" / "checkpoints" / "latest.pt", weights_only=True)
    assert all(len(pool) == 1 for pool in saved["state"]["pool"]["snapshots"])

"""Opponent pool on CPU: world split, frozen snapshots, exact resume, bad settings."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.test_transfer import _decoder
from warpduel.envs.factory import make_competition_env
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.learn.pool import OpponentPool, PoolConfig
from warpduel.learn.schedule import TransferSchedule
from warpduel.learn.selfplay import SelfPlayTrainer
from warpduel.players import build_player_policy, read_decoder
from warpduel.transfer import TransferConfig, transfer

PPO_TINY = PPOConfig(steps_per_env=12, minibatch_size=16, epochs=1, lr=1e-3)
POOL = PoolConfig(size=2, every=1, fraction=0.5)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _boxing_players(tmp_path, worlds: int):
    """A boxing env of ``worlds`` worlds and two fresh players on a tiny decoder."""
    path, _ = _decoder(tmp_path, "boxing")
    env = make_competition_env("boxing", worlds, device="cpu", seed=0)
    dec = read_decoder(path)
    return env, [build_player_policy("boxing", env.obs_dim, env.body_dim, env.action_dim, path, dec, "cpu")
                 for _ in range(2)]


def test_worlds_split_and_snapshots_stay_frozen(tmp_path):
    env, policies = _boxing_players(tmp_path, 4)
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
    # every kept snapshot has its own frozen network, and every pool world plays one of them
    pool = trainer.pool
    a, b = (list(net.parameters()) for net in pool.players[0])  # two networks, not views of one
    assert not {p.data_ptr() for p in a} & {p.data_ptr() for p in b} and not _same(*pool.snapshots[0])
    assert all(not p.requires_grad for net in pool.players[0] for p in net.parameters())
    assert all(0 <= int(c) < 2 for choice in pool.choice for c in choice)
    for side in ("red", "blue"):
        assert 0 <= m[f"{side}/vs_pool_win_rate"] + m[f"{side}/vs_pool_loss_rate"] <= 1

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


def test_a_pool_world_keeps_its_snapshot_until_its_bout_ends(tmp_path):
    env, policies = _boxing_players(tmp_path, 1)
    E, D, A = 8, env.obs_dim, env.action_dim
    pool = OpponentPool(PoolConfig(size=3, every=1, fraction=1.0), policies, torch.zeros(E, 2, D), seed=4)
    assert pool.k == 4  # blue's snapshots play worlds 0-3, red's 4-7
    for it in range(3):
        with torch.no_grad():  # every snapshot its own weights
            for policy in policies:
                next(policy.parameters()).add_(1.0)
        pool.begin(it, policies)
    assert [len(s) for s in pool.snapshots] == [3, 3] and pool.choice[1].tolist() == [0, 0, 0, 0]

    # a world draws when its bout ends, and only then, with a fresh ω̂; the others keep theirs
    uniform = policies[1].initial_state(1, "cpu")[0]
    obs, winner = torch.randn(E, 2, D), torch.full((E,), -1)
    drawn = set()
    for _ in range(30):
        pool.obs = [obs[4:, 0], obs[:4, 1]]
        pool.act(torch.zeros(E, 2, A))
        pool.record(obs, torch.tensor([True] + [False] * 7), winner)
        assert pool.choice[1][1:].tolist() == [0, 0, 0] and pool.choice[0].tolist() == [0, 0, 0, 0]
        assert torch.equal(pool.omega[1][0], uniform) and not torch.equal(pool.omega[1][1], uniform)
        drawn.add(int(pool.choice[1][0]))
    assert drawn == {0, 1, 2}

    # each world acts with its own snapshot
    pool.choice[1] = torch.tensor([0, 1, 2, 0])
    pool.obs[1] = obs[:4, 1]
    actions = torch.zeros(E, 2, A)
    pool.act(actions)
    for w, s in enumerate([0, 1, 2, 0]):
        own = pool.players[1][s].act(obs[w : w + 1, 1], pool.omega[1][w : w + 1], deterministic=True).actions[0]
        torch.testing.assert_close(actions[w, 1], own)
    assert not torch.allclose(actions[0, 1], actions[1, 1])

    # the oldest snapshot leaves: its worlds draw again (fresh ω̂), the others follow their snapshot
    carried = torch.softmax(torch.randn(4, pool.omega[1].shape[1]), -1)
    pool.omega[1] = carried.clone()
    pool.begin(3, policies)
    assert pool.choice[1][1:3].tolist() == [0, 1] and torch.equal(pool.omega[1][1:3], carried[1:3])
    assert all(0 <= int(c) < 3 for c in pool.choice[1][[0, 3]])
    assert torch.equal(pool.omega[1][0], uniform) and torch.equal(pool.omega[1][3], uniform)


def test_resume_with_a_pool_is_exact(tmp_path):
    """Size 3: the snapshots the pool worlds play at the resume stay in the pool, so their draws
    and ω̂ must come back from the checkpoint."""
    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=3, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY, pool=dataclasses.replace(POOL, size=3))
    assert_resume_is_exact(cfg, tmp_path, stop_at=2)


def assert_resume_is_exact(cfg: TransferConfig, tmp_path, stop_at: int) -> None:
    """A transfer run straight to ``cfg.iterations`` and one stopped at ``stop_at`` and resumed end
    with the same players."""
    transfer(cfg, tmp_path / "straight")
    transfer(dataclasses.replace(cfg, iterations=stop_at), tmp_path / "resumed")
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
    with pytest.raises(WarpduelError, match="pool.priority"):
        dataclasses.replace(base, pool=PoolConfig(size=2, priority="elo")).validate()
    with pytest.raises(WarpduelError, match="pool.pfsp_memory"):
        dataclasses.replace(base, pool=PoolConfig(size=2, priority="pfsp", pfsp_memory=1.5)).validate()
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


def test_pfsp_draws_the_snapshots_the_learner_does_not_beat(tmp_path):
    """priority = "pfsp": each ended bout is booked to the snapshot it was against (win 1, draw ½,
    loss 0, decayed every iteration); worlds then draw mostly the snapshots the learner loses to,
    the scores follow the snapshots as old ones leave, and they come back from a checkpoint."""
    env, policies = _boxing_players(tmp_path, 1)
    E, D = 16, env.obs_dim
    cfg = PoolConfig(size=3, every=1, fraction=1.0, priority="pfsp", pfsp_power=2.0, pfsp_memory=0.5)
    pool = OpponentPool(cfg, policies, torch.zeros(E, 2, D), seed=1)
    for it in range(3):
        pool.begin(it, policies)
    assert [s.shape for s in pool.scores] == [(3, 2), (3, 2)] and float(pool.scores[1].abs().sum()) == 0
    # blue's snapshots play worlds 0-7 (red learns there): red beats snapshot 0, draws 1, loses to 2
    pool.choice[1] = torch.tensor([0, 0, 1, 1, 2, 2, 0, 1])
    obs = torch.zeros(E, 2, D)
    pool.act(torch.zeros(E, 2, env.action_dim))
    winner = torch.full((E,), -1)
    winner[:8] = torch.tensor([0, 0, -1, 2, 1, 1, 0, -1])  # 0: red won, 1: blue (the snapshot) won, else a draw
    done = torch.zeros(E, dtype=torch.bool)
    done[:8] = True
    pool.record(obs, done, winner)
    assert pool.scores[1].tolist() == [[3.0, 3.0], [3.0, 1.5], [2.0, 0.0]]
    w = pool.weights(1)
    assert w[2] > w[1] > w[0]
    assert pool.hardest_scores() == pytest.approx({"red/vs_pool_lowest_score": 0.5 / 3, "blue/vs_pool_lowest_score": 0.5})
    torch.testing.assert_close(w, torch.tensor([(1 - 3.5 / 4) ** 2, (1 - 2 / 4) ** 2, (1 - 0.5 / 3) ** 2]))
    pool.choice[1] = torch.tensor([0, 0, 1, 1, 2, 2, 0, 1])  # (the ended bouts drew anew)
    pool.record(obs, done, winner)  # the scores keep counting; the draws follow the weights
    counts = torch.zeros(3)
    for _ in range(200):
        pool._draw(1, torch.ones(pool.k, dtype=torch.bool))
        counts += torch.bincount(pool.choice[1], minlength=3)
    share = counts / counts.sum()
    assert share[2] > 0.6 and share[0] < 0.05, share
    saved = pool.state_dict()
    pool.begin(3, policies)  # decays (× 0.5), then snapshot 0 leaves and a new one (no bouts yet) joins
    assert pool.scores[1].tolist() == [[3.0, 1.5], [2.0, 0.0], [0.0, 0.0]]
    pool.load_state_dict(saved)
    assert pool.scores[1].tolist() == [[6.0, 6.0], [6.0, 3.0], [4.0, 0.0]]


def test_a_compact_store_may_change_its_pool_and_a_full_run_may_not(tmp_path):
    """A store keeps no snapshots, so a resume of it may take other pool settings (pfsp here);
    a full run's checkpoint holds its pool, which must stay as it was."""
    from warpduel.campaign import pack

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=1, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY, pool=POOL)
    transfer(cfg, tmp_path / "run")
    change = {"pool": {"priority": "pfsp", "fraction": 1.0}}
    with pytest.raises(WarpduelError, match="keeps pool"):
        transfer(dataclasses.replace(cfg, iterations=2), tmp_path / "run", resume=True, resume_changes=change)
    pack(tmp_path / "run", tmp_path / "store")
    result = transfer(dataclasses.replace(cfg, iterations=3), tmp_path / "store", resume=True, resume_changes=change)
    assert result.iterations == 3 and result.last_metrics["pool_snapshots"] == 2.0
    assert 0.0 < result.last_metrics["red/vs_pool_lowest_score"] < 1.0  # pfsp's scores reach the metrics
    saved = torch.load(tmp_path / "store" / "checkpoints" / "latest.pt", weights_only=True)
    assert saved["config"]["pool"]["priority"] == "pfsp" and saved["config"]["pool"]["fraction"] == 1.0
    assert saved["state"]["pool"]["choice"][0].numel() == 2  # k = 4 worlds · 1.0 / 2
    assert "priority = \"pfsp\"" in (tmp_path / "store" / "config.toml").read_text()


def test_a_compact_store_may_change_its_worlds_and_a_full_run_may_not(tmp_path):
    """A store keeps no env state: a GPU store of 4096 worlds continues on a CPU at a few, by
    ``--worlds`` (a fixed flag elsewhere) or ``--set worlds=``; a full run's env state has its size."""
    from warpduel.campaign import pack

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=1, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY, pool=POOL)
    transfer(cfg, tmp_path / "run")
    fewer = {"_fixed": {"--worlds": ("worlds", 2)}}
    with pytest.raises(WarpduelError, match="--worlds was 4"):
        transfer(dataclasses.replace(cfg, iterations=2), tmp_path / "run", resume=True, resume_changes=fewer)
    pack(tmp_path / "run", tmp_path / "store")
    result = transfer(dataclasses.replace(cfg, iterations=2), tmp_path / "store", resume=True, resume_changes=fewer)
    assert result.iterations == 2
    assert "worlds = 2" in (tmp_path / "store" / "config.toml").read_text()
    saved = torch.load(tmp_path / "store" / "checkpoints" / "latest.pt", weights_only=True)
    assert saved["state"]["pool"]["choice"][0].numel() == 1  # k = 2 worlds · 0.5 / 2 (POOL's fraction)


def test_a_gated_pool_keeps_its_opponent_until_the_learner_beats_it(tmp_path):
    """join_score: red's next snapshot joins only once blue's learner scores ≥ join_score against
    red's pool; until then red's scheduled snapshots are skipped. The gate survives a checkpoint."""
    env, policies = _boxing_players(tmp_path, 1)
    E, D = 8, env.obs_dim
    cfg = PoolConfig(size=3, every=1, fraction=1.0, join_score=0.7, pfsp_memory=1.0)
    pool = OpponentPool(cfg, policies, torch.zeros(E, 2, D), seed=1)
    pool.begin(0, policies)  # empty pools always take their first snapshot
    assert [len(p) for p in pool.players] == [1, 1]
    pool.begin(1, policies)
    assert [len(p) for p in pool.players] == [1, 1]  # nobody beaten yet (½ from the pseudo-bout)
    obs, done = torch.zeros(E, 2, D), torch.ones(E, dtype=torch.bool)
    winner = torch.full((E,), 2)  # worlds 0-3 (red learns against blue's snapshot): draws
    winner[4:] = 1  # worlds 4-7: blue learns against red's snapshot and wins all four
    pool.act(torch.zeros(E, 2, env.action_dim))
    pool.record(obs, done, winner)
    assert pool.gate_scores().tolist() == pytest.approx([(0.5 + 2.0) / 5.0, 4.5 / 5.0])
    assert pool.beaten(0) and not pool.beaten(1)
    saved = pool.state_dict()
    pool.begin(2, policies)
    assert [len(p) for p in pool.players] == [2, 1]  # red's snapshot joined, blue's pool stays frozen
    assert pool.gate_scores().tolist() == pytest.approx([0.5, 0.5])  # blue's score restarted against the new red
    pool.load_state_dict(saved)
    assert pool.beaten(0) and [len(p) for p in pool.players] == [1, 1]
    assert pool.gate_metrics()["blue/vs_pool_gate_score"] == pytest.approx(0.9)
    with pytest.raises(WarpduelError, match="join_score must be in"):
        PoolConfig(size=2, join_score=1.0).validate()


def test_a_gated_run_reports_its_gate_scores(tmp_path):
    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=4, iterations=1, seed=2, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPO_TINY,
                         pool=dataclasses.replace(POOL, fraction=1.0, join_score=0.6))
    result = transfer(cfg, tmp_path / "run")
    assert 0.0 <= result.last_metrics["red/vs_pool_gate_score"] <= 1.0

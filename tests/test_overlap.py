"""ppo.overlap_update on the CPU: each iteration's update learns from the previous iteration's
samples (drawn by the policy of one update before), checkpoints keep nothing pending so runs resume
exactly, the transfer schedule's phase follows the samples, and the update's first half queues no
host sync (what lets a GPU run it beside the rollout). tests/test_cuda_graph.py runs the side stream."""

from __future__ import annotations

import copy
import dataclasses
import json

import torch
from torch.utils._python_dispatch import TorchDispatchMode

from tests.graph_emulator import _SYNCS
from tests.test_pool import POOL, PPO_TINY, assert_resume_is_exact
from tests.test_ppo import TOY_POLICY, TOY_PPO, toy_trainer
from tests.test_pretrain import clip_file, tiny_pretrain_args  # noqa: F401 (clip_file: a fixture)
from tests.test_transfer import _decoder
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.learn import PPO, RolloutBuffer, cpu_threads
from warpduel.learn.distributed import rank_seed
from warpduel.learn.rollout import Collector
from warpduel.learn.schedule import TransferSchedule
from warpduel.policy import Policy
from warpduel.transfer import TransferConfig

OVERLAP = dataclasses.replace(TOY_PPO, overlap_update=True)


def _params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [t.detach().clone() for t in (*module.parameters(), *module.buffers())]


def _equal(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return len(a) == len(b) and all(torch.equal(x, y) for x, y in zip(a, b))


def test_each_update_learns_from_the_samples_of_the_policy_one_update_before():
    """The overlapped trainer against the schedule written out with the plain parts: iteration i
    acts with the weights after update i − 2 and updates on iteration i − 1's samples."""
    trainer = toy_trainer(seed=1, ppo=OVERLAP)
    for _ in range(3):
        trainer.train_iteration()

    torch.manual_seed(1)
    env = ToyReachEnv(ToyConfig(num_envs=64, seed=1), device="cpu")
    policy = Policy(env.obs_dim, TOY_POLICY)
    behaviour = copy.deepcopy(policy)
    buf = RolloutBuffer(OVERLAP.steps_per_env, env.num_envs, env.obs_dim, env.action_dim, TOY_POLICY.num_experts, "cpu")
    collector = Collector(env, behaviour, seed=rank_seed(1, 0))
    ppo = PPO(policy, OVERLAP, seed=1)
    waiting = None
    for _ in range(3):
        behaviour.load_state_dict(policy.state_dict())
        collector.collect(buf)
        if waiting is not None:
            with cpu_threads.for_update("cpu"):  # as a Trainer updates (the thread count changes float sums)
                ppo.update(*waiting)
        waiting = (copy.deepcopy(buf), collector.take_moments())

    assert _equal(_params(trainer.policy), _params(policy))
    assert _equal(_params(trainer.behaviour), _params(behaviour))
    assert not _equal(_params(trainer.behaviour), _params(trainer.policy))  # one update apart
    serial = toy_trainer(seed=1)
    for _ in range(3):
        serial.train_iteration()
    assert not _equal(_params(serial.policy), _params(policy))  # a different schedule, not a relabelling


def test_the_first_half_of_an_update_queues_no_host_sync():
    class NoSync(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            if func in _SYNCS or func is torch.ops.aten.nonzero.default:  # (nonzero: boolean-mask indexing)
                raise AssertionError(f"host sync {func} while the update is queued")
            return func(*args, **(kwargs or {}))

    trainer = toy_trainer(seed=0, ppo=OVERLAP)
    trainer.train_iteration()  # samples waiting
    with NoSync():
        assert trainer.pipeline.start()
    metrics = trainer.pipeline.finish()  # the syncs: the finite check and the metrics
    assert metrics["minibatch_steps"] > 0


def test_the_toy_task_is_learnt_with_the_update_overlapped():
    """As tests/test_ppo.py's toy run (40 iterations, last-5 mean return > 28; a zero force earns ~13)."""
    trainer = toy_trainer(seed=0, ppo=OVERLAP)
    returns = [trainer.train_iteration()["episode_return"] for _ in range(40)]
    assert sum(returns[-5:]) / 5 > 28, returns


def test_a_run_that_checkpoints_learns_what_one_that_does_not_learns(tmp_path):
    """A checkpoint first learns from the waiting samples (nothing pending in the file), yet the
    run goes on exactly as without it — saved and continued, or resumed from the file."""
    straight = toy_trainer(seed=2, ppo=OVERLAP)
    want = [straight.train_iteration() for _ in range(4)]

    saved = toy_trainer(seed=2, ppo=OVERLAP)
    for _ in range(2):
        saved.train_iteration()
    saved.save(tmp_path / "at2.pt")
    assert not saved.pipeline.waiting and not _equal(_params(saved.behaviour), _params(saved.policy))
    resumed = toy_trainer(seed=2, ppo=OVERLAP)  # (the toy's episodes draw from its configured seed)
    resumed.load(tmp_path / "at2.pt")
    for trainer in (saved, resumed):
        got = [trainer.train_iteration() for _ in range(2)]
        assert _equal(_params(trainer.policy), _params(straight.policy))
        assert _equal(_params(trainer.behaviour), _params(straight.behaviour))
        # the update learnt at the checkpoint reports with iteration 3, where it belongs
        for w, g in zip(want[2:], got):
            keys = ("policy_loss", "approx_kl", "episode_return")
            assert [w[k] for k in keys] == [g[k] for k in keys]


def test_the_decoupled_objective_is_plain_ppo_on_fresh_samples():
    """Samples of the policy being updated: weights 1 and the stored log-probs. Staler samples:
    weights prox/behaviour, truncated at 1."""
    trainer = toy_trainer(seed=3, ppo=OVERLAP)
    trainer.train_iteration()  # iteration 1's samples, drawn by the learner as it is now
    samples = trainer.pipeline.samples
    data = {k: samples.flat(getattr(samples, k)) for k in ("obs", "omega_prev", "actions", "log_probs", "means")}
    fresh = dict(data)
    trainer.ppo._decouple(fresh)
    assert torch.equal(fresh["weights"], torch.ones_like(fresh["weights"]))
    torch.testing.assert_close(fresh["log_probs"], data["log_probs"], rtol=1e-5, atol=1e-5)
    with torch.no_grad():
        for p in trainer.policy.parameters():
            p.add_(0.05 * torch.randn_like(p))
    stale = dict(data)
    trainer.ppo._decouple(stale)
    ratio = torch.exp(stale["log_probs"] - data["log_probs"])
    torch.testing.assert_close(stale["weights"], ratio.clamp(max=1.0))
    assert (stale["weights"] < 0.99).any() and (ratio > 1.01).any()


def _transfer_cfg(tmp_path, **kw) -> TransferConfig:
    path, _ = _decoder(tmp_path, "fencing")
    return TransferConfig(sport="fencing", source=str(path), worlds=4, seed=2,
                          ppo=dataclasses.replace(PPO_TINY, overlap_update=True), **kw)


def test_an_overlapped_transfer_with_a_pool_and_an_anchor_resumes_exactly(tmp_path):
    cfg = _transfer_cfg(tmp_path, iterations=6, checkpoint_every=6, pool=dataclasses.replace(POOL, size=3),
                        schedule=TransferSchedule("alternating", enc_only_iters=1, alternate_every=2,
                                                  decoder_anchor=0.1))
    assert_resume_is_exact(cfg, tmp_path, stop_at=3)
    rows = {run: [json.loads(line) for line in (tmp_path / run / "metrics.jsonl").read_text().splitlines()]
            for run in ("straight", "resumed")}
    # only the first iteration has no update beside it, also where the other run stopped and resumed
    assert [("red/policy_loss" in r) for r in rows["straight"]] == [False] + [True] * 5
    for a, b in zip(*rows.values()):
        assert all(a.get(k) == b.get(k) for k in ("red/policy_loss", "blue/approx_kl", "red/decoder_frozen")), (a, b)


def test_the_update_of_a_samples_iteration_follows_that_iterations_phase(tmp_path):
    """Enc-only for iterations 0-1, e2e from 2: the decoder first changes in iteration 4's update,
    the one of iteration 2's samples (0-based)."""
    from warpduel.envs.factory import make_competition_env
    from warpduel.learn.selfplay import SelfPlayTrainer
    from warpduel.players import build_player_policy, read_decoder

    path, _ = _decoder(tmp_path, "boxing")
    env = make_competition_env("boxing", 2, device="cpu", seed=0)
    dec = read_decoder(path)
    policies = [build_player_policy("boxing", env.obs_dim, env.body_dim, env.action_dim, path, dec, "cpu")
                for _ in range(2)]
    trainer = SelfPlayTrainer(env, policies, dataclasses.replace(PPO_TINY, overlap_update=True),
                              TransferSchedule("alternating", enc_only_iters=2, alternate_every=10), seed=0)
    decoder = _params(policies[0].decoder)
    frozen = []
    for _ in range(4):
        m = trainer.train_iteration()
        frozen.append(m.get("red/decoder_frozen"))
        if len(frozen) < 4:
            assert _equal(_params(policies[0].decoder), decoder), len(frozen)
    assert frozen == [None, 1.0, 1.0, 0.0]
    assert not _equal(_params(policies[0].decoder), decoder)


def test_the_cli_trains_with_the_update_overlapped(clip_file, tmp_path, cli):
    run = tmp_path / "run"
    res = cli(*tiny_pretrain_args(run, clip_file, 3), "--set", "ppo.overlap_update=true")
    assert res.returncode == 0, res.stderr
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [("policy_loss" in r) for r in rows] == [False, True, True]
    assert "overlap_update = true" in (run / "config.toml").read_text()


def test_the_graphed_rollout_acts_with_the_refreshed_behaviour_policy(monkeypatch):
    """The behaviour policy is refreshed in place, so the rollout's captured policy step (CUDA graph
    semantics emulated: tests/graph_emulator.py) acts with each iteration's weights, recorded once."""
    from tests.graph_emulator import emulate_cuda_graphs

    emulate_cuda_graphs(monkeypatch)
    eager, graphed = toy_trainer(seed=4, ppo=OVERLAP), toy_trainer(seed=4, ppo=OVERLAP)
    graphed.collector.graphed = True
    for _ in range(4):
        eager.train_iteration(), graphed.train_iteration()
        assert torch.equal(eager.buffer.actions, graphed.buffer.actions)
    assert _equal(_params(eager.policy), _params(graphed.policy))
    assert graphed.collector._act_graph.captures == 1 and graphed.collector._record_graph.captures == 1

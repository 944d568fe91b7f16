"""DD-PPO: two gloo processes stay identical and equal one process that holds both halves.

Each rank collects its own half of the batch on the Warp toy task (its envs are global ids
8r..8r+7, its action noise its own), so the halves differ. The single-process reference collects
the very same two halves (same env ids and noise seeds, same policy) and runs the same update on
their concatenation with ``emulate_ranks=2``: every minibatch is the union of the two ranks'
minibatches, so the loss gradient equals the ranks' averaged gradients. The normaliser, the
advantage normalisation and the KL-adaptive lr must all be reduced across ranks for this to hold.
"""

from __future__ import annotations

import dataclasses
import os
import time

import pytest
import torch
import torch.multiprocessing as mp

from warpduel.errors import WarpduelError
from warpduel.learn import PPO, Communicator, PPOConfig, RolloutBuffer, Trainer
from warpduel.learn.distributed import init_distributed, shutdown
from warpduel.learn.rollout import Collector
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.policy import Policy, PolicyConfig

WORLD = 2
ENVS, STEPS, UPDATES = 8, 20, 3
POLICY = PolicyConfig(
    num_experts=3, body_dim=4, action_dim=2, encoder_hidden=(16,), expert_hidden=(16,), value_hidden=(16,)
)
PPO_CFG = PPOConfig(
    lr=3e-3, epochs=3, minibatch_size=40, steps_per_env=STEPS, max_grad_norm=0.5, adaptive_lr=True
)


def _policy(seed: int) -> Policy:
    torch.manual_seed(seed)
    return Policy(ToyReachEnv.obs_dim, POLICY)


def _collect_half(policy: Policy, update: int, rank: int):
    env = ToyReachEnv(ToyConfig(num_envs=ENVS, seed=update, horizon=15, env_offset=rank * ENVS))
    collector = Collector(env, policy, seed=1000 * update + rank)
    buf = RolloutBuffer(STEPS, ENVS, env.obs_dim, env.action_dim, POLICY.num_experts, "cpu")
    collector.collect(buf)
    return buf, collector.take_moments()


def _snapshot(policy: Policy, ppo: PPO, metrics: list[dict]) -> dict:
    return {"state": {k: v.clone() for k, v in policy.state_dict().items()}, "lr": ppo.lr, "metrics": metrics}


def _worker(rank: int, init_file: str, out_dir: str) -> None:
    os.environ.setdefault("GLOO_SOCKET_IFNAME", "lo")
    torch.set_num_threads(1)
    init_distributed(
        device="cpu", rank=rank, world_size=WORLD, init_method=f"file://{init_file}", timeout_s=60
    )
    try:
        comm = Communicator()
        assert comm.active and comm.world_size == WORLD and comm.rank == rank
        policy = _policy(seed=100 + rank)  # different on purpose: the broadcast must fix it
        comm.broadcast_module_(policy)
        ppo = PPO(policy, PPO_CFG, comm, seed=7)
        metrics = []
        for k in range(UPDATES):
            buf, moments = _collect_half(policy, k, rank)
            metrics.append(ppo.update(buf, moments))
        reduced = comm.reduce_metrics({"x": float(rank)}, sums={"n": 1.0 + rank})
        try:  # the overlapped update is for one process: every rank refuses it up front
            Trainer(ToyReachEnv(ToyConfig(num_envs=ENVS)), _policy(0), dataclasses.replace(PPO_CFG, overlap_update=True),
                    comm=comm)
            refused = ""
        except WarpduelError as err:
            refused = str(err)
        torch.save({**_snapshot(policy, ppo, metrics), "reduced": reduced, "overlap_refused": refused},
                   os.path.join(out_dir, f"rank{rank}.pt"))
        shutdown()  # waits for the other rank before either tears its connections down
    finally:
        shutdown(wait_for_peers=False)  # after an error only; a no-op once left


def _single() -> dict:
    policy = _policy(seed=100)
    ppo = PPO(policy, PPO_CFG, seed=7, emulate_ranks=WORLD)
    metrics = []
    for k in range(UPDATES):
        halves = [_collect_half(policy, k, r) for r in range(WORLD)]
        buf = RolloutBuffer.cat([b for b, _ in halves])
        moments = halves[0][1].merge(halves[1][1])
        metrics.append(ppo.update(buf, moments))
    return _snapshot(policy, ppo, metrics)


def _run_ranks(tmp_path, timeout_s: float = 120.0) -> list[dict]:
    init_file = str(tmp_path / "pg_init")
    ctx = mp.start_processes(_worker, args=(init_file, str(tmp_path)), nprocs=WORLD, join=False, start_method="spawn")
    deadline = time.monotonic() + timeout_s
    try:
        while not ctx.join(timeout=1.0):
            if time.monotonic() > deadline:
                pytest.fail(f"DD-PPO workers did not finish in {timeout_s} s")
    finally:
        for p in ctx.processes:  # only the processes this test started
            if p.is_alive():
                p.kill()
    return [torch.load(tmp_path / f"rank{r}.pt", weights_only=False) for r in range(WORLD)]


def test_two_ranks_match_one_process_with_both_halves(tmp_path):
    ranks = _run_ranks(tmp_path)
    single = _single()
    r0, r1 = ranks
    # Ranks are bit-identical to each other: same reduced gradients, same ops.
    for k, v in r0["state"].items():
        assert torch.equal(v, r1["state"][k]), k
    assert r0["lr"] == r1["lr"]
    # ...and equal, within float rounding, to one process given both halves.
    initial = _policy(seed=100).state_dict()
    for k, v in single["state"].items():
        torch.testing.assert_close(r0["state"][k], v, rtol=1e-4, atol=1e-6, msg=k)
    assert any(not torch.equal(initial[k], v) for k, v in single["state"].items() if k.startswith("encoder"))
    assert r0["lr"] == pytest.approx(single["lr"])
    # The normaliser saw both halves on every rank.
    assert r0["state"]["obs_norm.count"][0] == UPDATES * WORLD * ENVS * STEPS
    for key in ("policy_loss", "value_loss", "approx_kl", "explained_variance"):
        assert r0["metrics"][-1][key] == pytest.approx(single["metrics"][-1][key], rel=1e-3, abs=1e-6), key
    assert r0["reduced"] == {"x": 0.5, "n": 3.0}
    assert all("ppo.overlap_update runs in one process" in r["overlap_refused"] for r in ranks)

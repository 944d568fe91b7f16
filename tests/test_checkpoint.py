"""Checkpoints: atomic writes, RNG round trip, and bit-exact resume on the toy task."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from warpduel.errors import WarpduelError
from warpduel.learn import PPOConfig, Trainer
from warpduel.learn.checkpoint import capture_rng, load_checkpoint, read_checkpoint, restore_rng, save_checkpoint
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.policy import Policy, PolicyConfig

POLICY = PolicyConfig(
    num_experts=3, body_dim=4, action_dim=2, encoder_hidden=(32,), expert_hidden=(32,), value_hidden=(32,)
)
# Episodes (horizon 30) straddle the iteration boundary (40 steps), so the env and collector
# state mid-episode must be restored too; adaptive lr makes the optimiser lr part of the state.
PPO_CFG = PPOConfig(lr=3e-3, epochs=2, minibatch_size=256, steps_per_env=40, adaptive_lr=True)
ENV = ToyConfig(num_envs=16, horizon=30, seed=11)


def _trainer(seed: int) -> Trainer:
    torch.manual_seed(seed)
    env = ToyReachEnv(ENV)
    return Trainer(env, Policy(env.obs_dim, POLICY), PPO_CFG, seed=seed)


def _fingerprint(tr: Trainer) -> dict[str, torch.Tensor]:
    out = {f"policy.{k}": v.clone() for k, v in tr.policy.state_dict().items()}
    for i, s in tr.ppo.optimizer.state_dict()["state"].items():
        for k, v in s.items():
            out[f"adam.{i}.{k}"] = torch.as_tensor(v).clone()
    out["env.obs"] = tr.env.obs_t.clone()
    return out


def test_resume_is_bit_exact(tmp_path):
    straight = _trainer(seed=0)
    m_straight = [straight.train_iteration() for _ in range(4)]

    first = _trainer(seed=0)
    m_first = [first.train_iteration() for _ in range(2)]
    path = first.save(tmp_path / "ckpt.pt", config={"ppo": PPO_CFG.to_dict(), "policy": POLICY.to_dict()})
    del first

    resumed = _trainer(seed=999)  # a different seed: everything must come from the file
    payload = resumed.load(path)
    assert payload["iteration"] == resumed.iteration == 2
    assert PPOConfig.from_dict(payload["config"]["ppo"]) == PPO_CFG
    m_resumed = m_first + [resumed.train_iteration() for _ in range(2)]

    a, b = _fingerprint(straight), _fingerprint(resumed)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert resumed.ppo.lr == straight.ppo.lr
    for x, y in zip(m_straight, m_resumed):
        assert x.keys() == y.keys()
        for k in x.keys() - {"collect_s", "update_s"}:  # wall-clock timings, not results
            assert x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]), k  # equal, or both NaN


def test_rng_states_round_trip(tmp_path):
    random.seed(1), np.random.seed(2), torch.manual_seed(3)
    np.random.standard_normal()  # leaves a cached gaussian in the legacy state
    state = capture_rng()
    want = (random.random(), np.random.standard_normal(3), torch.rand(3))
    random.seed(9), np.random.seed(9), torch.manual_seed(9)
    save_checkpoint(tmp_path / "c.pt", {}, iteration=0)
    restore_rng(read_checkpoint(tmp_path / "c.pt")["rng"])  # the file's state = after seeding 9
    assert random.random() == random.Random(9).random()
    restore_rng(state)
    got = (random.random(), np.random.standard_normal(3), torch.rand(3))
    assert got[0] == want[0] and np.array_equal(got[1], want[1]) and torch.equal(got[2], want[2])


class _Part:
    def __init__(self, x):
        self.x = x

    def state_dict(self):
        return {"x": torch.tensor(self.x)}

    def load_state_dict(self, s):
        self.x = int(s["x"])


def test_save_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "run" / "ckpt.pt"
    save_checkpoint(path, {"a": _Part(1)}, iteration=1)
    real_save = torch.save

    def broken_save(obj, f, *args, **kwargs):
        real_save(obj, f, *args, **kwargs)
        raise OSError("disk full")  # fails after writing part of the data

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(WarpduelError, match="cannot write .disk full"):
        save_checkpoint(path, {"a": _Part(2)}, iteration=2)
    monkeypatch.undo()
    assert [p.name for p in path.parent.iterdir()] == ["ckpt.pt"]  # no temp file left behind
    part = _Part(0)
    assert load_checkpoint(path, {"a": part})["iteration"] == 1 and part.x == 1  # old one intact


def test_bad_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(WarpduelError, match="not found"):
        read_checkpoint(tmp_path / "nope.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(WarpduelError, match="not a readable checkpoint"):
        read_checkpoint(tmp_path / "junk.pt")
    import pickle

    (tmp_path / "pickled.pt").write_bytes(pickle.dumps(_Part(1), protocol=2))  # an object, not tensors
    with pytest.raises(WarpduelError, match="objects besides tensors") as err:
        read_checkpoint(tmp_path / "pickled.pt")
    assert "weights_only=False" not in str(err.value) and "\n" not in str(err.value)
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(WarpduelError, match="not a warpduel checkpoint"):
        read_checkpoint(tmp_path / "other.pt")
    save_checkpoint(tmp_path / "c.pt", {"a": _Part(1)}, iteration=1)
    with pytest.raises(WarpduelError, match="no 'b' state"):
        load_checkpoint(tmp_path / "c.pt", {"b": _Part(0)})

"""Policy model: MoE decoder on body state only, autoregressive ω̂, log-probs, decoder transfer."""

from __future__ import annotations

import math

import pytest
import torch

from warpduel.config import SimConfig
from warpduel.errors import WarpduelError
from warpduel.learn.normalizer import Moments, RunningNormalizer
from warpduel.policy import Policy, PolicyConfig

CFG = PolicyConfig(
    num_experts=4, body_dim=10, action_dim=3, encoder_hidden=(16, 16), expert_hidden=(8, 8), value_hidden=(16,)
)
OBS = 14


def make(obs_dim: int = OBS, cfg: PolicyConfig = CFG, seed: int = 0) -> Policy:
    torch.manual_seed(seed)
    return Policy(obs_dim, cfg)


def test_spec_defaults():
    c = PolicyConfig()
    assert (c.num_experts, c.alpha, c.body_dim, c.action_dim, c.action_std) == (8, 0.9, 266, 51, 0.1)
    assert c.encoder_hidden == (128, 128) and not c.learn_std
    assert PolicyConfig.for_sport("fencing").num_experts == 4
    assert PolicyConfig.from_dict(c.to_dict()) == c
    with pytest.raises(WarpduelError):
        PolicyConfig.for_sport("curling")
    p = Policy(623, PolicyConfig())
    out = p.act(torch.randn(5, 623), p.initial_state(5))
    assert out.actions.shape == (5, 51) and out.omega_hat.shape == (5, 8)


def test_experts_are_batched_and_match_a_per_expert_loop():
    p = make()
    body = torch.randn(7, CFG.body_dim)
    batched = p.decoder(body)  # (N, B, A)
    for i in range(CFG.num_experts):
        h = body
        for k, layer in enumerate(p.decoder.layers):
            h = h @ layer.weight[i] + layer.bias[i]
            if k < len(p.decoder.layers) - 1:
                h = torch.relu(h)
        torch.testing.assert_close(batched[i], h)


def test_decoder_sees_only_the_body_state():
    p = make()
    obs = torch.randn(6, OBS)
    other = obs.clone()
    other[:, CFG.body_dim :] += 5.0  # change the task part only
    e1 = p.decoder(p.obs_norm(obs)[:, : CFG.body_dim])
    e2 = p.decoder(p.obs_norm(other)[:, : CFG.body_dim])
    torch.testing.assert_close(e1, e2)
    # ...but the mean action does change, through the task encoder's weights.
    w = p.initial_state(6)
    assert not torch.allclose(p(obs, w)[0], p(other, w)[0])


def test_autoregressive_weights_and_mean():
    p = make()
    obs = torch.randn(5, OBS)
    prev = torch.softmax(torch.randn(5, CFG.num_experts), -1)
    mean, omega_hat = p(obs, prev)
    omega = torch.softmax(p.encoder(p.obs_norm(obs)), -1)
    torch.testing.assert_close(omega_hat, 0.1 * omega + 0.9 * prev)
    torch.testing.assert_close(omega_hat.sum(-1), torch.ones(5))
    experts = p.decoder(p.obs_norm(obs)[:, : CFG.body_dim])
    torch.testing.assert_close(mean, (omega_hat.T[:, :, None] * experts).sum(0))


def test_state_starts_uniform_and_resets_per_world():
    p = make()
    s = p.initial_state(4)
    torch.testing.assert_close(s, torch.full((4, 4), 0.25))
    s = p.act(torch.randn(4, OBS), s).omega_hat
    reset = torch.tensor([True, False, True, False])
    r = p.reset_state(s, reset)
    torch.testing.assert_close(r[reset], torch.full((2, 4), 0.25))
    torch.testing.assert_close(r[~reset], s[~reset])


def test_log_prob_matches_torch_normal_and_evaluate_reproduces_act():
    p = make()
    obs, prev = torch.randn(9, OBS), p.initial_state(9)
    g = torch.Generator().manual_seed(3)
    out = p.act(obs, prev, generator=g)
    ref = torch.distributions.Normal(out.mean, torch.full_like(out.mean, 0.1)).log_prob(out.actions).sum(-1)
    torch.testing.assert_close(out.log_prob, ref)
    ev = p.evaluate(obs, prev, out.actions)  # the stored ω̂_{t−1} gives the same ω̂_t, same log-prob
    torch.testing.assert_close(ev.log_prob, out.log_prob)
    torch.testing.assert_close(ev.omega_hat, out.omega_hat)
    torch.testing.assert_close(ev.value, out.value)
    expected_entropy = CFG.action_dim * (0.5 + 0.5 * math.log(2 * math.pi) + math.log(0.1))
    torch.testing.assert_close(ev.entropy, torch.full((9,), expected_entropy))
    assert not p.log_std.requires_grad
    assert torch.equal(p.act(obs, prev, deterministic=True).actions, out.mean)


def test_gradient_flows_to_encoder_decoder_and_critic_not_stored_state():
    p = make()
    obs, prev = torch.randn(9, OBS), p.initial_state(9).requires_grad_(True)
    actions = torch.randn(9, CFG.action_dim)
    ev = p.evaluate(obs, prev, actions)
    (ev.log_prob.sum() + ev.value.sum()).backward()
    for m in (p.encoder, p.decoder, p.critic):
        assert all(q.grad is not None and q.grad.abs().sum() > 0 for q in m.parameters())


def test_rescaled_value_is_unchanged():
    p = make()
    obs = torch.randn(9, OBS)
    before = p.value(obs)
    p.rescale_value(torch.tensor(40.0), torch.tensor(25.0))
    p.rescale_value(torch.tensor(-3.0), torch.tensor(0.5))
    torch.testing.assert_close(p.value(obs), before, rtol=1e-5, atol=1e-5)
    assert (float(p.value_loc), float(p.value_scale)) == (-3.0, 0.5)
    # a state without the scale (a file of the old layout) does not load: warpduel.convert adds it
    old = {k: v for k, v in make().state_dict().items() if k not in ("value_loc", "value_scale")}
    with pytest.raises(RuntimeError, match="value_loc"):
        p.load_state_dict(old)


def test_decoder_round_trip_into_a_bigger_task_encoder(tmp_path):
    src = make(seed=1)
    src.obs_norm.update(Moments.of_batch(torch.randn(500, OBS) * 3 + 1))
    path = src.save_decoder(tmp_path / "decoder.pt", sport="boxing", sim=SimConfig().dynamics())
    dst = make(obs_dim=40, seed=2)  # sport observation: same body state, larger task part
    before_encoder = {k: v.clone() for k, v in dst.encoder.state_dict().items()}
    dst.load_decoder(path)
    for k, v in src.decoder.state_dict().items():
        assert torch.equal(dst.decoder.state_dict()[k], v)
    for k, v in before_encoder.items():
        assert torch.equal(dst.encoder.state_dict()[k], v)
    b = CFG.body_dim
    assert torch.equal(dst.obs_norm.mean[:b], src.obs_norm.mean[:b])
    assert torch.equal(dst.obs_norm.var[:b], src.obs_norm.var[:b])
    # Same body state → same expert outputs in both policies.
    body = torch.randn(5, b)
    obs_src = torch.cat([body, torch.randn(5, OBS - b)], 1)
    obs_dst = torch.cat([body, torch.randn(5, 40 - b)], 1)
    torch.testing.assert_close(src.decoder(src.obs_norm(obs_src)[:, :b]), dst.decoder(dst.obs_norm(obs_dst)[:, :b]))
    # Body statistics are frozen, the new task entries learn from scratch.
    dst.obs_norm.update(Moments.of_batch(torch.randn(100, 40) + 7))
    assert torch.equal(dst.obs_norm.mean[:b], src.obs_norm.mean[:b])
    assert (dst.obs_norm.mean[b:] > 6).all()


def test_decoder_file_mismatch_is_a_clear_error(tmp_path):
    path = make().save_decoder(tmp_path / "d.pt", sport="boxing", sim=SimConfig().dynamics())
    other = Policy(OBS, PolicyConfig(num_experts=3, body_dim=10, action_dim=3, expert_hidden=(8, 8)))
    with pytest.raises(WarpduelError, match="num_experts"):
        other.load_decoder(path)
    with pytest.raises(WarpduelError, match="not found"):
        other.load_decoder(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a file")
    with pytest.raises(WarpduelError, match="not a warpduel decoder"):
        other.load_decoder(tmp_path / "junk.pt")


def test_freeze_decoder():
    p = make()
    p.freeze_decoder()
    assert p.decoder_frozen
    ev = p.evaluate(torch.randn(4, OBS), p.initial_state(4), torch.randn(4, CFG.action_dim))
    ev.log_prob.sum().backward()
    assert all(q.grad is None for q in p.decoder.parameters())
    assert all(q.grad is not None for q in p.encoder.parameters())
    p.freeze_decoder(False)
    assert not p.decoder_frozen


def test_normalizer_merge_equals_whole_batch():
    x = torch.randn(1000, 5, dtype=torch.float64) * torch.tensor([1.0, 10.0, 0.1, 3.0, 1e3]) + 50.0
    parts = [Moments.of_batch(c) for c in torch.split(x, [1, 299, 400, 300])]
    merged = parts[0]
    for m in parts[1:]:
        merged = merged.merge(m)
    torch.testing.assert_close(merged.mean, x.mean(0))
    torch.testing.assert_close(merged.var, x.var(0, unbiased=False))
    n = RunningNormalizer(5)
    # The identity before any data (variance 1 + eps), clipped at ±10.
    torch.testing.assert_close(n(x.float()), x.float().clamp(-10, 10))
    for m in parts:
        n.update(m)
    y = n(x.float())
    torch.testing.assert_close(y.mean(0), torch.zeros(5), atol=1e-4, rtol=0)
    torch.testing.assert_close(y.std(0, unbiased=False), torch.ones(5), atol=1e-3, rtol=0)

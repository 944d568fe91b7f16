"""PPO pieces (GAE, buffer, update) and the Warp toy task learnt end to end on the CPU."""

from __future__ import annotations

import dataclasses
import time

import pytest
import torch

from warpduel.errors import WarpduelError

from warpduel.learn import PPO, PPOConfig, RolloutBuffer, Trainer, compute_gae
from warpduel.learn.rollout import Collector
from tests.toy_env import ToyConfig, ToyReachEnv
from warpduel.policy import Policy, PolicyConfig

TOY_POLICY = PolicyConfig(
    num_experts=4, body_dim=4, action_dim=2, encoder_hidden=(64, 64), expert_hidden=(64, 64), value_hidden=(64, 64)
)
# The paper's PPO numbers are for 266-D humanoids and 4000 iterations; the toy needs a faster lr.
TOY_PPO = PPOConfig(lr=3e-3, epochs=5, minibatch_size=1024, steps_per_env=50)


def toy_trainer(seed: int = 0, num_envs: int = 64, ppo: PPOConfig = TOY_PPO, policy_cfg: PolicyConfig = TOY_POLICY):
    torch.manual_seed(seed)
    env = ToyReachEnv(ToyConfig(num_envs=num_envs, seed=seed), device="cpu")
    return Trainer(env, Policy(env.obs_dim, policy_cfg), ppo, seed=seed)


def test_spec_defaults():
    c = PPOConfig()
    assert (c.gamma, c.lam, c.clip, c.lr, c.epochs) == (0.95, 0.95, 0.2, 2e-5, 20)
    assert (c.minibatch_size, c.steps_per_env) == (1000, 24)
    assert c.samples_per_iter(num_envs=4096) == 98_304  # the cfg's ~100k samples per iteration
    assert c.samples_per_iter(num_envs=1000, world_size=4) == 96_000  # every rank collects its own worlds
    assert PPOConfig.from_dict(c.to_dict()) == c


def test_unknown_ppo_keys_are_refused():
    with pytest.raises(WarpduelError, match="unknown keys"):
        PPOConfig.from_dict({"bogus": 1})


def _gae_reference(r, v, term, trunc, fv, last, gamma, lam):
    """Per-env, per-step scalar loop: the definition, written the slow obvious way."""
    T, E = r.shape
    adv = torch.zeros(T, E)
    for e in range(E):
        a = 0.0
        for t in reversed(range(T)):
            if term[t, e]:
                nv, a_next = 0.0, 0.0
            elif trunc[t, e]:
                nv, a_next = fv[t, e].item(), 0.0
            else:
                nv = (last[e] if t == T - 1 else v[t + 1, e]).item()
                a_next = a
            a = r[t, e].item() + gamma * nv - v[t, e].item() + gamma * lam * a_next
            adv[t, e] = a
    return adv


def test_gae_bootstraps_truncation_not_termination():
    g = torch.Generator().manual_seed(0)
    T, E = 12, 5
    r, v, fv = (torch.rand(T, E, generator=g) for _ in range(3))
    last = torch.rand(E, generator=g)
    term = torch.rand(T, E, generator=g) < 0.15
    trunc = (torch.rand(T, E, generator=g) < 0.15) & ~term
    term[3, 0] = trunc[3, 0] = True  # both: termination wins
    adv, ret = compute_gae(r, v, term, trunc, fv, last, 0.95, 0.9)
    torch.testing.assert_close(adv, _gae_reference(r, v, term, trunc, fv, last, 0.95, 0.9))
    torch.testing.assert_close(ret, adv + v)
    # Hand-checked one-step cases.
    one = torch.ones(1, 1)
    f, t_ = torch.zeros(1, 1, dtype=torch.bool), torch.ones(1, 1, dtype=torch.bool)
    a_term, _ = compute_gae(one, 0.5 * one, t_, f, 9 * one, 7 * torch.ones(1), 0.9, 0.9)
    a_trunc, _ = compute_gae(one, 0.5 * one, f, t_, 9 * one, 7 * torch.ones(1), 0.9, 0.9)
    a_cont, _ = compute_gae(one, 0.5 * one, f, f, 9 * one, 7 * torch.ones(1), 0.9, 0.9)
    assert a_term.item() == pytest.approx(0.5)  # 1 − 0.5
    assert a_trunc.item() == pytest.approx(1 + 0.9 * 9 - 0.5)  # V(final obs)
    assert a_cont.item() == pytest.approx(1 + 0.9 * 7 - 0.5)  # V(next obs)


def test_toy_env_is_zero_copy_and_auto_resets():
    env = ToyReachEnv(ToyConfig(num_envs=8, horizon=5, seed=3))
    obs = env.reset()
    assert obs.data_ptr() == env._obs.ptr  # torch view of the Warp array, no copy
    first = obs.clone()
    for k in range(5):
        obs, rew, term, trunc, info = env.step(torch.zeros(8, 2))
        assert rew.dtype == torch.float32 and term.dtype == torch.bool
        assert ((rew > 0) & (rew <= 1)).all()
    assert trunc.all() and not term.any()  # time limit at step 5
    assert not torch.equal(obs, info["final_obs"])  # obs is the next episode's start
    torch.testing.assert_close(info["final_obs"][:, 4:], first[:, 4:])  # zero force: nothing moved
    # Leaving the arena terminates.
    env2 = ToyReachEnv(ToyConfig(num_envs=2, horizon=1000, bound=1.2, seed=3))
    env2.reset()
    term_seen = False
    for _ in range(60):
        _, rew, term, trunc, _ = env2.step(torch.tensor([[1.0, 1.0], [-1.0, -1.0]]))
        term_seen |= bool(term.any())
        assert not trunc.any()
    assert term_seen


def test_toy_env_worlds_do_not_depend_on_batching():
    """Env k of a 2-rank layout (offset) equals env k of one process holding all envs."""
    whole = ToyReachEnv(ToyConfig(num_envs=6, seed=4, horizon=3))
    half = ToyReachEnv(ToyConfig(num_envs=3, seed=4, horizon=3, env_offset=3))
    a = torch.randn(10, 6, 2, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(whole.reset()[3:], half.reset())
    for t in range(10):
        o1 = whole.step(a[t])[0].clone()
        o2 = half.step(a[t, 3:])[0].clone()
        torch.testing.assert_close(o1[3:], o2)


def test_buffer_stores_the_omega_that_was_used():
    tr = toy_trainer(num_envs=8, ppo=dataclasses.replace(TOY_PPO, steps_per_env=60))
    buf, pol = tr.buffer, tr.policy
    tr.collector.collect(buf)
    T, E = buf.steps, buf.num_envs
    # Episodes last 50 steps (horizon) here, so step 50 starts a new episode with ω̂ = 1/N.
    done = buf.terminated | buf.truncated
    assert done.any()
    starts = torch.zeros(T, E, dtype=torch.bool)
    starts[0] = True
    starts[1:] = done[:-1]
    torch.testing.assert_close(buf.omega_prev[starts], torch.full_like(buf.omega_prev[starts], 0.25))
    # Re-evaluating the stored samples reproduces their log-probs and values exactly: ratio 1.
    ev = pol.evaluate(buf.flat(buf.obs), buf.flat(buf.omega_prev), buf.flat(buf.actions))
    torch.testing.assert_close(ev.log_prob, buf.flat(buf.log_probs))
    torch.testing.assert_close(ev.value, buf.flat(buf.values))
    # ω̂_{t−1} stored at step t+1 is the ω̂_t computed at step t (within an episode).
    cont = ~done[:-1]
    omega_t = ev.omega_hat.reshape(E, T, -1).transpose(0, 1)
    torch.testing.assert_close(buf.omega_prev[1:][cont], omega_t[:-1][cont])


def test_update_options_and_frozen_decoder():
    cfg = dataclasses.replace(TOY_PPO, epochs=2, value_clip=0.5, entropy_coef=0.01, steps_per_env=20)
    tr = toy_trainer(num_envs=16, ppo=cfg)
    tr.policy.freeze_decoder()
    dec = {k: v.clone() for k, v in tr.policy.decoder.state_dict().items()}
    enc = {k: v.clone() for k, v in tr.policy.encoder.state_dict().items()}
    m = tr.train_iteration()
    assert m["minibatch_steps"] == 2.0 and m["approx_kl"] >= 0
    assert all(torch.equal(v, tr.policy.decoder.state_dict()[k]) for k, v in dec.items())
    assert not all(torch.equal(v, tr.policy.encoder.state_dict()[k]) for k, v in enc.items())
    tr.policy.freeze_decoder(False)
    tr.train_iteration()
    assert not all(torch.equal(v, tr.policy.decoder.state_dict()[k]) for k, v in dec.items())
    assert tr.policy.obs_norm.count.min() == 2 * 16 * 20  # two iterations of inputs merged


def test_the_cpu_steps_fused_adam_and_saves_it_portably():
    """The CPU update steps torch's fused Adam; a checkpoint says nothing of it (a GPU learner loads
    it into its own Adam), and a state saved unfused is stepped fused once loaded."""
    tr = toy_trainer(num_envs=16, ppo=dataclasses.replace(TOY_PPO, epochs=1, steps_per_env=8))
    assert tr.ppo.optimizer.param_groups[0]["fused"] is True
    tr.train_iteration()
    state = tr.ppo.state_dict()
    assert all(g["fused"] is None and g["capturable"] is False for g in state["optimizer"]["param_groups"])
    other = toy_trainer(num_envs=16, ppo=dataclasses.replace(TOY_PPO, epochs=1, steps_per_env=8))
    other.ppo.load_state_dict(state)
    assert other.ppo.optimizer.param_groups[0]["fused"] is True
    other.train_iteration()  # the loaded moments and step counts work with the fused kernel


def test_reported_kl_is_the_exact_gaussian_kl():
    """approx_kl is KL(old‖new) of the action Gaussians, so tail samples cannot blow it up."""
    from warpduel.learn.ppo import gaussian_kl

    g = torch.Generator().manual_seed(3)
    mp, mq = torch.randn(5, 4, generator=g), torch.randn(5, 4, generator=g)
    sp, sq = 0.3 * torch.randn(4, generator=g), 0.3 * torch.randn(4, generator=g)
    ref = torch.distributions.kl_divergence(torch.distributions.Normal(mp, sp.exp()),
                                            torch.distributions.Normal(mq, sq.exp())).sum(-1)
    torch.testing.assert_close(gaussian_kl(mp, sp, mq, sq), ref)
    assert torch.equal(gaussian_kl(mp, sp, mp, sp), torch.zeros(5))

    # Two epochs of one minibatch each: epoch 1 sees the collecting policy (KL 0), epoch 2 the
    # policy after one Adam step. One stored action sits 60 σ out in the tail of its Gaussian.
    cfg = dataclasses.replace(TOY_PPO, epochs=2, minibatch_size=16 * 20, steps_per_env=20)
    tr = toy_trainer(num_envs=16, ppo=cfg)
    buf, pol = tr.buffer, tr.policy
    tr.collector.collect(buf)
    ev = pol.evaluate(buf.flat(buf.obs), buf.flat(buf.omega_prev), buf.flat(buf.actions))
    torch.testing.assert_close(ev.mean, buf.flat(buf.means))  # the μ each action was drawn around
    buf.actions[0, 0] = buf.means[0, 0] + 60 * pol.log_std.exp().detach()
    buf.log_probs[0, 0] = pol.evaluate(buf.flat(buf.obs)[:1], buf.flat(buf.omega_prev)[:1],
                                       buf.flat(buf.actions)[:1]).log_prob[0].detach()
    seen, evaluate = [], pol.evaluate
    pol.evaluate = lambda *a: seen.append((a[2], evaluate(*a))) or seen[-1][1]
    m = tr.ppo.update(buf)
    assert len(seen) == 2
    ls, key = pol.log_std.detach(), buf.flat(buf.actions)[:, 0]
    order = torch.argsort(key)
    exact, r = [], None
    for actions, out in seen:  # minibatches are shuffled: find each row's buffer index
        idx = order[torch.searchsorted(key[order], actions[:, 0].contiguous())]
        exact.append(float(gaussian_kl(buf.flat(buf.means)[idx], ls, out.mean.detach(), ls).mean()))
        r = out.log_prob.detach() - buf.flat(buf.log_probs)[idx]
    assert exact[0] == 0.0 and exact[1] > 0
    assert m["approx_kl"] == pytest.approx(sum(exact) / 2, rel=1e-5)
    k3 = float((torch.expm1(r) - r).mean())
    assert k3 > 3 * exact[1]  # the sampled estimate, inflated by the one tail sample


@pytest.mark.parametrize("target_kl, goes", [(1e-7, "down"), (1.0, "up")])
def test_kl_adaptive_lr(target_kl, goes):
    cfg = dataclasses.replace(TOY_PPO, epochs=3, adaptive_lr=True, target_kl=target_kl, steps_per_env=20)
    tr = toy_trainer(num_envs=16, ppo=cfg)
    m = tr.train_iteration()
    # Epoch 1's KL is 0 (ratio 1): ×1.5; then it is far above/below target on the next two.
    assert (m["lr"] < cfg.lr) if goes == "down" else (m["lr"] == pytest.approx(min(cfg.lr * 1.5**3, cfg.lr_max)))


def test_toy_task_is_learnt():
    """A fixed-seed PPO run on the Warp point mass: returns go well above doing nothing.

    Reference (measured): zero-force policy ≈ 13.4 per 50-step episode, uniform-random
    forces ≈ 11.3, untrained policy ≈ 12–14; after 40 iterations 34–38 (seeds 0–2).
    """
    tr = toy_trainer(seed=0)
    t0 = time.perf_counter()
    returns = [tr.train_iteration()["episode_return"] for _ in range(40)]
    elapsed = time.perf_counter() - t0
    first, last = returns[0], sum(returns[-5:]) / 5
    print(f"toy PPO: first iteration return {first:.1f}, last 5 mean {last:.1f}, {elapsed:.1f} s")
    assert first < 18
    assert last > 28, returns
    # Not asserted on time (shared machines); ≈ 8 s on one core.


def test_emulated_ranks_minibatches_are_unions_of_rank_minibatches():
    pol = Policy(6, TOY_POLICY)
    cfg = dataclasses.replace(TOY_PPO, minibatch_size=8)
    single = PPO(pol, cfg, seed=5)._minibatches(40, "cpu")
    emulated = PPO(pol, dataclasses.replace(cfg, minibatch_size=16), seed=5, emulate_ranks=2)._minibatches(80, "cpu")
    assert single.shape == (5, 8) and emulated.shape == (5, 16)
    for a, b in zip(single, emulated):
        assert torch.equal(b, torch.cat([a, a + 40]))
    assert torch.equal(torch.sort(single.reshape(-1)).values, torch.arange(40))


def test_buffer_cat_is_env_major_blocks():
    b1 = RolloutBuffer(3, 2, 6, 2, 4, "cpu")
    b2 = RolloutBuffer(3, 2, 6, 2, 4, "cpu")
    b1.rewards.copy_(torch.arange(6.0).reshape(3, 2))
    b2.rewards.copy_(100 + torch.arange(6.0).reshape(3, 2))
    both = RolloutBuffer.cat([b1, b2])
    assert torch.equal(both.flat(both.rewards), torch.cat([b1.flat(b1.rewards), b2.flat(b2.rewards)]))


def test_collector_requires_final_obs():
    class NoFinal:
        num_envs, obs_dim, action_dim, body_dim, device = 2, 6, 2, 4, torch.device("cpu")

        def reset(self):
            return torch.zeros(2, 6)

        def step(self, a):
            flags = torch.zeros(2, dtype=torch.bool)
            return torch.zeros(2, 6), torch.zeros(2), flags, flags, {}

    from warpduel.errors import WarpduelError

    c = Collector(NoFinal(), Policy(6, TOY_POLICY), seed=0)
    with pytest.raises(WarpduelError, match="final_obs"):
        c.collect(RolloutBuffer(2, 2, 6, 2, 4, "cpu"))


def test_large_returns_do_not_starve_the_policy_gradient():
    """Actor and critic gradients are clipped separately: scaling rewards (and stored values) by
    10⁴ — competitive rewards in newtons — changes the critic's loss by 10⁸ but, with advantages
    normalised, must leave the actor's update unchanged. One norm over both would shrink the
    actor's gradient below Adam's eps."""
    tr = toy_trainer(num_envs=16, ppo=dataclasses.replace(TOY_PPO, epochs=2, steps_per_env=20))
    tr.collector.collect(tr.buffer)
    actors = []
    for k in (1.0, 1e4):
        pol = Policy(tr.env.obs_dim, TOY_POLICY)
        pol.load_state_dict(tr.policy.state_dict())
        buf = RolloutBuffer.cat([tr.buffer])
        for name in ("rewards", "values", "final_values", "last_values"):
            setattr(buf, name, getattr(buf, name) * k)
        PPO(pol, tr.cfg, seed=1).update(buf)
        actors.append({n: p.detach().clone() for n, p in pol.named_parameters() if not n.startswith("critic.")})
    before = {n: p for n, p in tr.policy.named_parameters() if not n.startswith("critic.")}
    assert any(not torch.equal(actors[0][n], before[n]) for n in before)  # the actor did move
    for n in before:
        torch.testing.assert_close(actors[1][n], actors[0][n], rtol=1e-3, atol=1e-5)


@pytest.mark.parametrize("value_norm", [True, False])
def test_value_norm_makes_the_critic_blind_to_the_reward_scale(value_norm):
    """Rewards ×10⁴ (and a critic that already predicted ×10⁴): with ppo.value_norm the update
    is the same in the critic's own units, so every value stays ×10⁴; without it the critic's
    step is Adam-sized in newtons and cannot follow."""
    cfg = dataclasses.replace(TOY_PPO, epochs=2, steps_per_env=20, value_norm=value_norm)
    tr = toy_trainer(num_envs=16, ppo=cfg)
    tr.collector.collect(tr.buffer)
    obs = tr.buffer.flat(tr.buffer.obs)
    values = []
    for k in (1.0, 1e4):
        pol = Policy(tr.env.obs_dim, TOY_POLICY)
        pol.load_state_dict(tr.policy.state_dict())
        with torch.no_grad():
            pol.critic[-1].weight.mul_(k)
            pol.critic[-1].bias.mul_(k)
        buf = RolloutBuffer.cat([tr.buffer])
        for name in ("rewards", "values", "final_values", "last_values"):
            setattr(buf, name, getattr(buf, name) * k)
        m = PPO(pol, cfg, seed=1).update(buf)
        with torch.no_grad():
            values.append(pol.value(obs) / k)
        assert ("value_scale" in m) == value_norm
    moved = not torch.allclose(values[0], tr.policy.value(obs).detach(), rtol=1e-3, atol=1e-3)
    same = torch.allclose(values[1], values[0], rtol=1e-3, atol=1e-4)
    assert moved and same == value_norm


def test_value_statistics_follow_the_returns_at_the_set_rate():
    cfg = dataclasses.replace(TOY_PPO, epochs=1, steps_per_env=20, value_norm_rate=0.25)
    tr = toy_trainer(num_envs=16, ppo=cfg)
    tr.collector.collect(tr.buffer)
    pol, stats = tr.policy, []
    ppo = PPO(pol, cfg, seed=1)
    for k in (1.0, 3.0):
        buf = RolloutBuffer.cat([tr.buffer])
        buf.rewards = buf.rewards * k + 5.0 * (k - 1)
        _, ret = compute_gae(buf.rewards, buf.values, buf.terminated, buf.truncated, buf.final_values,
                             buf.last_values, cfg.gamma, cfg.lam)
        ppo.update(buf)
        stats.append((ret.mean(), ret.var(unbiased=False), pol.value_loc.clone(), pol.value_scale.clone()))
    (m1, v1, loc1, s1), (m2, v2, loc2, s2) = stats
    torch.testing.assert_close((loc1, s1**2), (m1, v1))  # the first update takes the batch's
    loc = 0.75 * m1 + 0.25 * m2
    torch.testing.assert_close((loc2, s2**2), (loc, 0.75 * (v1 + m1**2) + 0.25 * (v2 + m2**2) - loc**2))


def test_value_norm_rate_must_be_in_the_unit_interval():
    with pytest.raises(WarpduelError, match="value_norm_rate"):
        PPOConfig(value_norm_rate=0.0).validate()


def test_a_diverged_update_stops_before_anything_is_saved(tmp_path):
    """ppo.lr=inf is refused up front; weights that turn non-finite mid-run stop training with
    one error, and the checkpoint on disk stays the last good one."""
    from tests.test_pretrain import TINY_PPO, _standing_clip
    from warpduel.errors import WarpduelError
    from warpduel.motion.clip import save_clips
    from warpduel.pretrain import PretrainConfig, pretrain

    with pytest.raises(WarpduelError, match="ppo.lr must be a finite number"):
        dataclasses.replace(TINY_PPO, lr=float("inf")).validate()
    clip = tmp_path / "stand.npz"
    save_clips(clip, [_standing_clip(seconds=20.0)])
    cfg = PretrainConfig(sport="boxing", worlds=2, iterations=4, motion=(str(clip),), checkpoint_every=1,
                         ppo=dataclasses.replace(TINY_PPO, steps_per_env=4, minibatch_size=8, epochs=1))

    def poison(iteration, metrics):
        if iteration == 2:  # the next update starts from non-finite weights
            policy = poison.trainer_policy
            with torch.no_grad():
                next(policy.parameters()).fill_(float("nan"))

    import warpduel.learn.trainer as trainer_module

    real_init = trainer_module.Trainer.__init__

    def spy_init(self, env, policy, *args, **kwargs):
        poison.trainer_policy = policy
        real_init(self, env, policy, *args, **kwargs)

    trainer_module.Trainer.__init__ = spy_init
    try:
        with pytest.raises(WarpduelError, match="diverged"):
            pretrain(cfg, tmp_path / "run", on_iteration=poison)
    finally:
        trainer_module.Trainer.__init__ = real_init
    saved = torch.load(tmp_path / "run" / "checkpoints" / "latest.pt", weights_only=True)
    assert saved["iteration"] == 2
    assert all(torch.isfinite(v).all() for v in saved["state"]["policy"].values() if v.is_floating_point())


def test_the_update_runs_on_the_processes_cores_and_the_rollout_on_one_thread():
    """After cpu_threads.configure(n), a CPU trainer collects on one torch thread and updates on n;
    the thread count is restored after the update (and left alone before configure / off the CPU)."""
    from warpduel.learn import cpu_threads

    seen = []
    trainer = toy_trainer(seed=0)
    update, act = trainer.ppo.update, trainer.collector.act
    trainer.ppo.update = lambda *a, **k: (seen.append(("update", torch.get_num_threads())), update(*a, **k))[1]
    trainer.collector.act = lambda *a, **k: (seen.append(("act", torch.get_num_threads())), act(*a, **k))[1]
    before = torch.get_num_threads()
    try:
        cpu_threads.configure(3)
        trainer.train_iteration()
        assert ("update", 3) in seen and all(n == 1 for kind, n in seen if kind == "act")
        assert torch.get_num_threads() == 1
        cpu_threads.configure(0)
        assert cpu_threads._update_threads == cpu_threads.available_cores()
        with cpu_threads.for_update("cuda:0"):
            assert torch.get_num_threads() == 1  # a GPU's update leaves torch's host threads alone
    finally:
        cpu_threads.configure(1)
        torch.set_num_threads(before)


def test_a_resume_without_adams_moments_reestimates_them_before_learning():
    """ppo.moment_warmup_steps: loading a PPO state without the optimiser (a compact store) runs the
    next updates at learning rate 0, so only Adam's moments move, until that many minibatch steps
    have run; then the saved rate (the adaptive rule left alone meanwhile). A full state is as before,
    and a checkpoint taken mid-warm-up resumes it."""
    cfg = dataclasses.replace(TOY_PPO, epochs=2, minibatch_size=256, steps_per_env=8, adaptive_lr=True,
                              moment_warmup_steps=5)  # 16 worlds × 8 steps = 128 samples: 2 steps per update
    tr = toy_trainer(num_envs=16, ppo=cfg)
    tr.train_iteration()
    state = tr.ppo.state_dict()
    saved_lr = state["lr"]
    compact = {k: v for k, v in state.items() if k != "optimizer"}

    fresh = toy_trainer(num_envs=16, ppo=cfg)
    fresh.policy.load_state_dict(tr.policy.state_dict())
    fresh.ppo.load_state_dict(compact)
    # (the critic's output layer also follows the value normalisation's statistics: PopArt)
    actor = lambda pol: [p for n, p in pol.named_parameters() if not n.startswith("critic.")]  # noqa: E731
    weights = [p.detach().clone() for p in actor(fresh.policy)]
    m = fresh.train_iteration()
    assert m["lr"] == 0.0 and m["moment_warmup_left"] == 3
    assert all(torch.equal(a, b) for a, b in zip(weights, actor(fresh.policy)))  # nothing learnt
    assert all(s["exp_avg_sq"].abs().sum() > 0 for s in fresh.ppo.optimizer.state.values())  # moments did

    mid = fresh.ppo.state_dict()  # a checkpoint mid-warm-up: the rate it will learn at, the steps left
    assert mid["lr"] == saved_lr and mid["moment_warmup_left"] == 3
    m = fresh.train_iteration()
    assert m["moment_warmup_left"] == 1 and m["lr"] == 0.0
    m = fresh.train_iteration()  # the warm-up's last step: the saved rate from then on
    assert m["moment_warmup_left"] == 0 and fresh.ppo.lr == saved_lr
    m = fresh.train_iteration()
    assert "moment_warmup_left" not in m and m["lr"] != 0.0
    assert not all(torch.equal(a, b) for a, b in zip(weights, actor(fresh.policy)))

    again = toy_trainer(num_envs=16, ppo=cfg)
    again.ppo.load_state_dict(mid)
    assert again.ppo.lr == 0.0 and again.ppo.target_lr == saved_lr
    exact = toy_trainer(num_envs=16, ppo=cfg)
    exact.ppo.load_state_dict(state)  # with Adam's moments: no warm-up
    assert exact.ppo.lr == saved_lr and "moment_warmup_left" not in exact.train_iteration()
    off = toy_trainer(num_envs=16, ppo=dataclasses.replace(cfg, moment_warmup_steps=0))
    off.ppo.load_state_dict(compact)
    assert off.ppo.lr == saved_lr

"""PPO update (clipped surrogate, optional clipped value loss, entropy bonus, minibatch epochs,
gradient clipping, optional KL-adaptive lr); the iteration loop that ties collector, update and
normaliser together is :class:`warpduel.learn.trainer.Trainer`. Runs unchanged as DD-PPO: pass a
:class:`Communicator` of the process group.

One iteration::

    collect T steps with the current policy and normaliser statistics S_k
    GAE → advantages, normalised with all-ranks statistics
    `epochs` × shuffled minibatches: loss → backward → all-reduce grads (+KL) → clip → Adam step
    normaliser S_{k+1} = S_k ⊕ all-reduced moments of the observations just collected

The normaliser changes only after the update, so the buffer's log-probs and values were computed
with the same statistics the update uses (the ratio is exactly 1 before the first step; with
``ppo.overlap_update`` the samples are one update older: see ``PPO._decouple``).
"""

from __future__ import annotations

import math
from typing import Any

import torch

from warpduel.errors import WarpduelError

from warpduel.learn.config import PPOConfig
from warpduel.learn.cuda_graph import GraphedStep, gather_into, static_like
from warpduel.learn.distributed import Communicator
from warpduel.learn.normalizer import Moments
from warpduel.learn.phase_clock import timed
from warpduel.learn.rollout import RolloutBuffer, compute_gae


def gaussian_kl(mean_p: torch.Tensor, log_std_p: torch.Tensor, mean_q: torch.Tensor,
                log_std_q: torch.Tensor) -> torch.Tensor:
    """KL(p‖q) of diagonal Gaussians, summed over the last axis (one value per sample)."""
    var_p, var_q = torch.exp(2 * log_std_p), torch.exp(2 * log_std_q)
    return (log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2 * var_q) - 0.5).sum(-1)


class PPO:
    """The learner. ``emulate_ranks = W`` makes one process reproduce W DD-PPO ranks exactly when
    given their buffers concatenated along the env axis (each minibatch is the union of the W ranks'
    minibatches); it exists to verify DD-PPO and to run a multi-GPU config on one device."""

    def __init__(
        self,
        policy: torch.nn.Module,
        cfg: PPOConfig = PPOConfig(),
        comm: Communicator | None = None,
        seed: int = 0,
        emulate_ranks: int = 1,
    ):
        cfg.validate()
        self.policy = policy
        self.cfg = cfg
        self.comm = comm or Communicator()
        self.emulate_ranks = emulate_ranks
        # Every parameter, frozen or not: Adam skips those whose grad is None (a frozen decoder,
        # a constant std), and unfreezing later needs no new optimiser.
        device = next(policy.parameters()).device
        # One process on a GPU: each minibatch step is replayed as a CUDA graph (GraphedStep), with
        # Adam's state, step count and learning rate on the device (the KL rule then needs no host
        # sync). Under DD-PPO the gradient all-reduce stays eager.
        self.graphed = cfg.cuda_graph and device.type == "cuda" and self.comm.world_size == 1
        if device.type == "cuda":
            # TF32 tensor cores for float32 matmuls (process-wide: the rollout's inference too).
            torch.backends.cuda.matmul.allow_tf32 = cfg.tf32
            torch.backends.cudnn.allow_tf32 = cfg.tf32
        self._lr_t = torch.tensor(float(cfg.lr), device=device) if self.graphed else None
        # On the CPU, torch's fused Adam: one vectorised kernel per parameter instead of ~10 passes
        # of elementwise ops (3-4x faster per step for these 1-2M-parameter policies).
        self.fused = device.type == "cpu"
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=self._lr_t if self.graphed else cfg.lr,
                                          eps=cfg.adam_eps, capturable=self.graphed, fused=self.fused or None)
        self._graph = GraphedStep(self._static_step, lambda: self.optimizer.zero_grad(set_to_none=True))
        self._phase: str | None = None  # the transfer phase being trained, and the lr each one ended at
        self._phase_lr: dict[str, float] = {}
        # Minibatch steps of moment warm-up left (ppo.moment_warmup_steps after a resume without
        # Adam's moments) and the rate to learn at once they are done; the live rate is 0 meanwhile.
        self._warmup_left, self._warm_lr = 0, 0.0
        self._static: dict[str, Any] = {}
        # Minibatch order: the *same* seed on every rank (not seed+rank). Ranks hold different
        # data, so identical index patterns cost nothing, and it lets `emulate_ranks` reproduce
        # every rank's minibatches from one generator.
        self.generator = torch.Generator()
        self.generator.manual_seed(seed)

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])  # a device tensor when graphed: one sync

    def _set_lr(self, lr: float) -> None:
        if self.graphed:
            self._lr_t.fill_(float(lr))
            lr = self._lr_t  # the tensor the captured Adam step reads
        for g in self.optimizer.param_groups:
            g["lr"] = lr

    def _aim_lr(self, lr: float) -> None:
        """The rate to learn at: now, or once the moment warm-up is over."""
        if self._warmup_left > 0:
            self._warm_lr = float(lr)
        else:
            self._set_lr(lr)

    @property
    def target_lr(self) -> float:
        """The learning rate (during a moment warm-up: the one it ends at)."""
        return self._warm_lr if self._warmup_left > 0 else self.lr

    def set_lr(self, lr: float) -> None:
        """Restart the learning rate at ``lr`` (a resumed run given a new ppo.lr)."""
        self._aim_lr(float(lr))
        self._phase_lr.clear()

    def enter_phase(self, phase: str) -> None:
        """A transfer phase (Enc-only / e2e) resumes at the learning rate its previous stretch ended
        with: the KL rule drives the two to rates orders of magnitude apart (a frozen decoder allows
        large encoder steps), and carrying one into the other spends the first iteration of every
        e2e phase far outside the trust region. A phase not trained before starts at ``ppo.lr``; the
        phase a checkpoint was taken in keeps its rate. Without the adaptive rate: nothing to do."""
        if phase == self._phase or not self.cfg.adaptive_lr:
            return
        if self._phase is not None:
            self._phase_lr[self._phase] = self.target_lr
            cfg = self.cfg  # (a resumed run may have changed the clamps)
            self._aim_lr(min(cfg.lr_max, max(cfg.lr_min, self._phase_lr.get(phase, cfg.lr))))
        self._phase = phase

    def _minibatches(self, n_local: int, device) -> torch.Tensor:
        """Index sets of one epoch, (num_minibatches, size). Per (real or emulated) rank: a
        permutation of its own n samples cut into minibatch_size / W pieces; the remainder of the
        permutation is dropped. Drawn on the CPU (device-independent, checkpointable generator)
        and moved in one copy per epoch."""
        W = self.emulate_ranks
        per_shard = n_local // W
        mb = max(1, self.cfg.minibatch_size // (self.comm.world_size * W))
        mb = min(mb, per_shard)
        count = per_shard // mb
        perm = torch.randperm(per_shard, generator=self.generator)[: count * mb].reshape(count, mb)
        if W > 1:
            perm = torch.cat([perm + s * per_shard for s in range(W)], dim=1)
        return perm.to(device)

    def restart_momentum(self, params) -> None:
        """Zero Adam's first moment of ``params`` in place (a captured graph keeps its buffers),
        keeping the second moment and the step count: the next steps ramp up from nothing instead
        of following a stale direction, and with the old gradient scale (no bias-corrected first
        step at full size)."""
        for p in params:
            state = self.optimizer.state.get(p)
            if state and "exp_avg" in state:
                state["exp_avg"].zero_()

    def _trainable(self) -> list[torch.Tensor]:
        return [p for p in self.policy.parameters() if p.requires_grad]

    def _clip_groups(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """(actor, critic) trainable parameters, clipped separately: the critic is its own network,
        and with competitive rewards in newtons its gradients are orders of magnitude larger, so a
        single norm over both would scale the policy's gradient to almost nothing."""
        actor, critic = [], []
        for name, p in self.policy.named_parameters():
            if p.requires_grad:
                (critic if name.startswith("critic.") else actor).append(p)
        return actor, critic

    def update(self, buf: RolloutBuffer, obs_moments: Moments | None = None) -> dict[str, float]:
        """PPO epochs on ``buf``, then merge ``obs_moments`` (this rank's) into the normaliser."""
        return self.finish_update(self.begin_update(buf, obs_moments))

    @timed("update")
    def begin_update(self, buf: RolloutBuffer, obs_moments: Moments | None = None) -> dict[str, Any]:
        """Queue the update's device work (GAE, every minibatch step) without a host sync, so that
        on a GPU the host can go on to queue a rollout beside it (``ppo.overlap_update``);
        :meth:`finish_update` waits for it, checks it and returns its metrics."""
        cfg, comm, policy = self.cfg, self.comm, self.policy
        adv, ret = compute_gae(
            buf.rewards, buf.values, buf.terminated, buf.truncated, buf.final_values, buf.last_values,
            cfg.gamma, cfg.lam,
        )
        if cfg.normalize_advantages:
            mean, var = comm.batch_mean_var(adv)
            adv = (adv - mean) / torch.sqrt(var + 1e-8)
        if cfg.value_norm:
            self._track_returns(ret)
        data = {
            "obs": buf.flat(buf.obs),
            "omega_prev": buf.flat(buf.omega_prev),
            "actions": buf.flat(buf.actions),
            "means": buf.flat(buf.means),
            "log_probs": buf.flat(buf.log_probs),
            "values": buf.flat(buf.values),
            "adv": buf.flat(adv),
            "ret": buf.flat(ret),
        }
        if cfg.overlap_update:
            self._decouple(data)
        elif buf.experts is not None and not any(p.requires_grad for p in policy.decoder.parameters()):
            # a frozen decoder's experts are what the rollout computed on the same (normalised) body
            # states: reused, the update's forward pass skips the experts (most of its work)
            data["experts"] = buf.flat(buf.experts)
        n_local = data["adv"].shape[0]
        device = data["adv"].device
        comm.assert_same(n_local, "samples per rank", device)
        params = self._trainable()
        groups = self._clip_groups()
        n_steps = 0
        old_log_std = policy.log_std.detach().clone()  # the σ the buffer's actions were drawn with
        policy.train()
        # every epoch's index sets drawn first and moved in one copy; from pinned memory on a GPU,
        # so the host does not wait for the work queued before it
        epochs = torch.stack([self._minibatches(n_local, "cpu") for _ in range(cfg.epochs)])
        epochs = epochs.pin_memory().to(device, non_blocking=True) if device.type == "cuda" else epochs.to(device)
        # device accumulators (no sync per step); a graph replays into its own
        if self.graphed:
            sums = self._prepare_graph(data, epochs.shape[-1], old_log_std)
            key = (self._static["shapes"], tuple(p.requires_grad for p in policy.parameters()), self._warmup_left > 0)
        else:
            sums = torch.zeros(6, device=device, dtype=torch.float64)
        for minibatches in epochs:
            for idx in minibatches:
                if self.graphed:
                    gather_into(self._static["mb"], data, idx)
                    self._graph(key)
                else:
                    mb = {k: v[idx] for k, v in data.items()}
                    self._step(mb, old_log_std, sums, params, groups)
                n_steps += 1
        policy.eval()
        return {"sums": sums, "params": params, "n_steps": n_steps, "ret": data["ret"], "values": data["values"],
                "obs_moments": obs_moments}

    def _decouple(self, data: dict[str, torch.Tensor]) -> None:
        """Samples drawn by an older policy than the one this update starts from (overlapped
        update): the decoupled PPO objective (Hilton et al. 2021, "Batch size-invariance for policy
        optimization") clips the ratio to the update's starting (proximal) policy, and weighs each
        sample by prox/behaviour, truncated at ``WEIGHT_MAX`` (as V-trace truncates its ρ at 1). Without
        it the surrogate's clip is centred on the behaviour policy, which the update's start is
        already away from: the toy task learnt at about half the rate (docs/training.md#overlapped-update)."""
        with torch.no_grad():
            prox = self.policy.evaluate(data["obs"], data["omega_prev"], data["actions"])
            data["weights"] = torch.exp(torch.clamp(prox.log_prob - data["log_probs"], max=math.log(self.WEIGHT_MAX)))
            data["log_probs"], data["means"] = prox.log_prob, prox.mean

    WEIGHT_MAX = 1.0

    @timed("update")
    def finish_update(self, pending: dict[str, Any]) -> dict[str, float]:
        """The rest of :meth:`begin_update`'s update: the finite check, the normaliser's new
        statistics and the metrics (host syncs)."""
        cfg, comm, policy = self.cfg, self.comm, self.policy
        sums, n_steps, obs_moments = pending["sums"], pending["n_steps"], pending["obs_moments"]
        self._check_finite(sums, pending["params"])
        warming = self._warmup_left > 0
        if warming:
            self._warmup_left = max(0, self._warmup_left - n_steps)
            if self._warmup_left == 0:
                self._set_lr(self._warm_lr)
        if obs_moments is not None and getattr(policy, "obs_norm", None) is not None:
            policy.obs_norm.update(comm.all_reduce_moments(obs_moments))
        m = (sums / max(n_steps, 1)).tolist()
        ret_flat = pending["ret"]
        with torch.no_grad():
            var_ret = comm.batch_mean_var(ret_flat)[1]
            var_res = comm.batch_mean_var(ret_flat - pending["values"])[1]
            explained = float(1.0 - var_res / var_ret) if float(var_ret) > 0 else float("nan")
        local = dict(zip(("policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "grad_norm"), m))
        metrics = comm.reduce_metrics(local)
        metrics.update(lr=self.lr, explained_variance=explained, minibatch_steps=float(n_steps))
        if warming:  # steps of it still to run after this update (its lr was 0)
            metrics["moment_warmup_left"] = float(self._warmup_left)
        if cfg.value_norm:
            metrics.update(value_loc=float(policy.value_loc), value_scale=float(policy.value_scale))
        return metrics

    def _track_returns(self, ret: torch.Tensor) -> None:
        """Move the critic's output statistics towards this batch's returns (all ranks): the
        first update takes the batch's, later ones an exponential average at ppo.value_norm_rate."""
        policy, rate = self.policy, self.cfg.value_norm_rate
        mean, var = self.comm.batch_mean_var(ret)
        fresh = (policy.value_loc == 0) & (policy.value_scale == 1)  # never scaled: no history to keep
        r = torch.where(fresh, torch.ones_like(mean), torch.full_like(mean, rate))
        old_sq = policy.value_scale**2 + policy.value_loc**2
        loc = (1 - r) * policy.value_loc + r * mean
        sq = (1 - r) * old_sq + r * (var + mean**2)
        scale = torch.sqrt(torch.clamp(sq - loc**2, min=1e-4))
        policy.rescale_value(loc.to(policy.value_loc), scale.to(policy.value_scale))

    def _step(self, mb: dict[str, torch.Tensor], old_log_std: torch.Tensor, sums: torch.Tensor,
              params: list[torch.Tensor], groups: tuple[list[torch.Tensor], list[torch.Tensor]]) -> None:
        """One minibatch: loss → backward → all-reduce grads (+KL) → clip → lr rule → Adam; the
        six statistics are added to ``sums``. No host sync when graphed (the lr rule runs on the device)."""
        cfg, policy = self.cfg, self.policy
        experts = mb["experts"].transpose(0, 1) if "experts" in mb else None  # (B, N, A) → (N, B, A)
        out = policy.evaluate(mb["obs"], mb["omega_prev"], mb["actions"], experts)
        log_ratio = out.log_prob - mb["log_probs"]
        ratio = torch.exp(log_ratio)
        surr = torch.minimum(ratio * mb["adv"], torch.clamp(ratio, 1 - cfg.clip, 1 + cfg.clip) * mb["adv"])
        if "weights" in mb:  # decoupled: the ratio is to the proximal policy (see _decouple)
            surr = surr * mb["weights"]
        policy_loss = -surr.mean()
        # in the critic's own units: returns / value_scale (1 without ppo.value_norm)
        scale = policy.value_scale
        if cfg.value_clip is not None:
            v_clip = mb["values"] + torch.clamp(out.value - mb["values"], -cfg.value_clip * scale, cfg.value_clip * scale)
            value_loss = torch.maximum((out.value - mb["ret"]) ** 2, (v_clip - mb["ret"]) ** 2).mean() / scale**2
        else:
            value_loss = ((out.value - mb["ret"]) ** 2).mean() / scale**2
        entropy = out.entropy.mean()
        loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy

        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        with torch.no_grad():
            # Exact KL(old‖new) of the two Gaussians, not a sampled estimate: the k3
            # estimate e^r − 1 − r is heavy-tailed (GPU boxing runs reported 4e5 from a few
            # tail samples), and its spikes threw the adaptive lr to its floor.
            kl = gaussian_kl(mb["means"], old_log_std, out.mean, policy.log_std).mean()
            clip_frac = ((ratio - 1).abs() > cfg.clip).float().mean()
        kl = self.comm.all_reduce_gradients(params, extra=kl.reshape(1))[0]
        if cfg.max_grad_norm is not None:
            actor, critic = groups
            grad_norm = torch.nn.utils.clip_grad_norm_(actor, cfg.max_grad_norm)  # reported
            if critic:
                torch.nn.utils.clip_grad_norm_(critic, cfg.max_grad_norm)
        else:
            grad_norm = torch.zeros((), device=sums.device)
        if cfg.adaptive_lr and self._warmup_left == 0:  # (a moment warm-up keeps its rate of 0)
            if self.graphed:
                self._adapt_lr_on_device(kl)
            else:
                self._adapt_lr(float(kl))  # host sync, but only when the option is on
        self.optimizer.step()
        with torch.no_grad():
            sums += torch.stack([policy_loss, value_loss, entropy, kl, clip_frac, grad_norm]).detach().double()

    def _prepare_graph(self, data: dict[str, torch.Tensor], rows: int, old_log_std: torch.Tensor) -> torch.Tensor:
        """The static buffers the captured ``_step`` reads (a minibatch of ``rows`` rows, copied in
        before each replay; this update's σ) and writes (the statistics' sums, zeroed here, returned)."""
        st = self._static
        shapes = tuple((k, tuple(v.shape[1:]), v.dtype) for k, v in data.items()) + (("rows", rows),)
        if st.get("shapes") != shapes:
            st.clear()
            st.update(shapes=shapes, mb=static_like(data, rows),
                      sums=torch.zeros(6, device=old_log_std.device, dtype=torch.float64),
                      old_log_std=torch.empty_like(old_log_std))
            self._graph.invalidate()
        st["old_log_std"].copy_(old_log_std)
        st["sums"].zero_()
        return st["sums"]

    def _static_step(self) -> None:
        st = self._static
        self._step(st["mb"], st["old_log_std"], st["sums"], self._trainable(), self._clip_groups())

    def _adapt_lr_on_device(self, kl: torch.Tensor) -> None:
        """``_adapt_lr``'s rule on the device tensor the captured Adam step reads."""
        cfg, lr = self.cfg, self._lr_t
        down = torch.clamp(lr / cfg.lr_factor, min=cfg.lr_min)
        up = torch.clamp(lr * cfg.lr_factor, max=cfg.lr_max)
        new = torch.where(kl > 2.0 * cfg.target_kl, down, torch.where(kl < 0.5 * cfg.target_kl, up, lr))
        lr.copy_(new)

    @staticmethod
    def _check_finite(sums: torch.Tensor, params: list[torch.Tensor]) -> None:
        """Stop before a diverged update reaches a checkpoint: the last one on disk stays good.
        One host sync per iteration."""
        finite = torch.isfinite(sums).all() & torch.stack([torch.isfinite(p).all() for p in params]).all()
        if not bool(finite):
            raise WarpduelError("training diverged: a loss, gradient or weight became non-finite in this "
                                "iteration's PPO update; nothing of it was saved",
                                hint="the last checkpoint is kept (--resume continues from it); lower ppo.lr")

    def _adapt_lr(self, kl: float) -> None:
        cfg = self.cfg
        lr = self.lr
        if kl > 2.0 * cfg.target_kl:
            lr = max(cfg.lr_min, lr / cfg.lr_factor)
        elif kl < 0.5 * cfg.target_kl:
            lr = min(cfg.lr_max, lr * cfg.lr_factor)
        self._set_lr(lr)

    def state_dict(self) -> dict[str, Any]:
        # Saved in one form whichever way the steps ran (graphed: device step counts and lr), so
        # that a checkpoint resumes on a GPU or a CPU alike.
        opt = self.optimizer.state_dict()
        opt = {"state": {i: {k: (v.detach().cpu() if k == "step" else v) for k, v in st.items()}
                         for i, st in opt["state"].items()},
               "param_groups": [{**g, "lr": float(g["lr"]), "capturable": False, "fused": None}
                                for g in opt["param_groups"]]}
        return {"optimizer": opt, "generator": self.generator.get_state(), "lr": self.target_lr, "phase": self._phase,
                "phase_lr": dict(self._phase_lr), "moment_warmup_left": self._warmup_left}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
            for g in self.optimizer.param_groups:  # how this learner steps, not how the saving one did
                g["capturable"] = self.graphed
                g["fused"] = self.fused or None
            for st in self.optimizer.state.values():
                if "step" in st:  # capturable Adam keeps it on the parameters' device, eager on the CPU
                    device = st["exp_avg"].device if self.graphed else "cpu"
                    st["step"] = st["step"].detach().to(device=device, dtype=torch.float32)
        # (a compact campaign checkpoint, warpduel.campaign, has no "optimizer": fresh Adam moments)
        lr = float(state["lr"])
        self._warmup_left = int(state["moment_warmup_left"]) if "optimizer" in state \
            else self.cfg.moment_warmup_steps  # fresh moments: re-estimate them before learning
        self._warm_lr = lr
        self._set_lr(0.0 if self._warmup_left > 0 else lr)
        self._graph.invalidate()  # the captured step read the optimiser state just replaced
        self.generator.set_state(state["generator"].cpu())
        self._phase, self._phase_lr = state["phase"], dict(state["phase_lr"])

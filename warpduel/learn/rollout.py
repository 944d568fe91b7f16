"""Env protocol, on-device rollout buffer, GAE, and the collector that fills the buffer.

Env protocol (batched over E envs, torch tensors on ``env.device``, auto-reset)::

    env.num_envs, env.obs_dim, env.action_dim, env.body_dim: int, env.device: torch.device
    env.reset() -> obs                                   (E, obs_dim) float32
    env.step(actions (E, action_dim)) -> obs, reward, terminated, truncated, info
        obs         (E, obs_dim)  first observation of the next step; for envs whose episode just
                                  ended this is already the reset observation of the new episode
        reward      (E,) float32  reward of the step just taken
        terminated  (E,) bool     episode ended by the task (fall, low reward, a rule): no bootstrap
        truncated   (E,) bool     episode cut by a time limit or the clip's end: bootstrap from V(final_obs)
        info["final_obs"] (E, obs_dim)  the observation the step ended in, before auto-reset
                                  (equal to obs where neither flag is set). Required.
    optional, for exact resume: env.state_dict() -> dict, env.load_state_dict(dict)

Returned tensors may be views of the env's own device buffers (``wp.to_torch``) that the next
``step`` overwrites; the collector copies what it keeps.

Buffers are (T, E, ...); flattened for minibatches env-major (index e·T + t), so the samples of a
block of envs are contiguous — concatenating the buffers of W ranks along E gives exactly the
W ranks' index ranges (see ``PPO(emulate_ranks=W)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import torch

from warpduel.errors import WarpduelError
from warpduel.learn.cuda_graph import GraphedStep
from warpduel.learn.normalizer import Moments
from warpduel.learn.phase_clock import phase


class VecEnv(Protocol):
    num_envs: int
    obs_dim: int
    action_dim: int
    body_dim: int
    device: torch.device

    def reset(self) -> torch.Tensor: ...

    def step(
        self, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]: ...


_FIELDS = ("obs", "omega_prev", "actions", "means", "log_probs", "values", "rewards", "terminated", "truncated", "final_values")


class RolloutBuffer:
    """T steps × E envs of transitions, on the device.

    ``omega_prev`` is the ω̂_{t−1} the policy was given at step t (already reset to 1/N at an
    episode start); PPO recomputes ω̂_t from it so stored actions are scored under the same ω̂.
    ``final_values`` holds V(final_obs) for every step; GAE reads it only where ``truncated``.
    ``experts`` (with ``keep_experts``): every expert's output at each step, (T, E, N, A), which the
    update reuses while the decoder is frozen (a transfer's Enc-only phases) instead of recomputing
    the experts for every minibatch of every epoch.
    """

    def __init__(self, steps: int, num_envs: int, obs_dim: int, action_dim: int, num_experts: int, device,
                 keep_experts: bool = False):
        T, E = steps, num_envs
        f = dict(device=device, dtype=torch.float32)
        self.obs = torch.zeros(T, E, obs_dim, **f)
        self.omega_prev = torch.zeros(T, E, num_experts, **f)
        self.actions = torch.zeros(T, E, action_dim, **f)
        self.means = torch.zeros(T, E, action_dim, **f)  # μ the action was drawn around: exact KL in PPO
        self.log_probs = torch.zeros(T, E, **f)
        self.values = torch.zeros(T, E, **f)
        self.rewards = torch.zeros(T, E, **f)
        self.terminated = torch.zeros(T, E, dtype=torch.bool, device=device)
        self.truncated = torch.zeros(T, E, dtype=torch.bool, device=device)
        self.final_values = torch.zeros(T, E, **f)
        self.last_values = torch.zeros(E, **f)  # V(obs after the last step), bootstrap of the tail
        self.experts = torch.zeros(T, E, num_experts, action_dim, **f) if keep_experts else None

    def _fields(self) -> tuple[str, ...]:
        return (*_FIELDS, "last_values") + (("experts",) if self.experts is not None else ())

    @property
    def steps(self) -> int:
        return self.rewards.shape[0]

    @property
    def num_envs(self) -> int:
        return self.rewards.shape[1]

    @classmethod
    def cat(cls, buffers: list[RolloutBuffer]) -> RolloutBuffer:
        """Buffers side by side along the env axis (one process holding several ranks' data)."""
        out = cls.__new__(cls)
        out.experts = None
        for name in buffers[0]._fields():
            setattr(out, name, torch.cat([getattr(b, name) for b in buffers], dim=1 if name != "last_values" else 0))
        return out

    def empty_like(self) -> RolloutBuffer:
        out = RolloutBuffer.__new__(RolloutBuffer)
        out.experts = None
        for name in self._fields():
            setattr(out, name, torch.empty_like(getattr(self, name)))
        return out

    def copy_(self, other: RolloutBuffer) -> None:
        """Every field ← ``other``'s, in place."""
        for name in self._fields():
            getattr(self, name).copy_(getattr(other, name))

    def flat(self, x: torch.Tensor) -> torch.Tensor:
        """(T, E, ...) → (E·T, ...) env-major."""
        return x.transpose(0, 1).reshape(-1, *x.shape[2:])


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    final_values: torch.Tensor,
    last_values: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns (T, E). Vectorised over envs; the loop runs over time only.

    At a terminated step the next value is 0; at a truncated step it is V(final_obs) (the episode
    would have gone on); in both cases the λ-recursion does not run into the next episode.
    """
    T = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(last_values)
    for t in reversed(range(T)):
        next_v = last_values if t == T - 1 else values[t + 1]
        next_v = torch.where(truncated[t], final_values[t], next_v)
        next_v = torch.where(terminated[t], torch.zeros_like(next_v), next_v)
        cont = (~(terminated[t] | truncated[t])).to(rewards.dtype)
        delta = rewards[t] + gamma * next_v - values[t]
        running = delta + gamma * lam * cont * running
        adv[t] = running
    return adv, adv + values


@dataclass
class RolloutStats:
    """Device scalars (no host sync while collecting); ``as_sums`` for cross-rank reduction."""

    reward_sum: torch.Tensor
    steps: int
    episodes: torch.Tensor
    episode_return_sum: torch.Tensor
    episode_length_sum: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor

    def as_sums(self) -> dict[str, float]:
        return {
            "reward_sum": float(self.reward_sum),
            "samples": float(self.steps),
            "episodes": float(self.episodes),
            "episode_return_sum": float(self.episode_return_sum),
            "episode_length_sum": float(self.episode_length_sum),
            "terminated": float(self.terminated),
            "truncated": float(self.truncated),
        }


def summarize(sums: dict[str, float]) -> dict[str, float]:
    """Means from (possibly all-reduced) sums; episode means are NaN when no episode ended."""
    eps = sums["episodes"]
    nan = float("nan")
    return {
        "reward_mean": sums["reward_sum"] / max(sums["samples"], 1.0),
        "episodes": eps,
        "episode_return": sums["episode_return_sum"] / eps if eps else nan,
        "episode_length": sums["episode_length_sum"] / eps if eps else nan,
        "terminated_frac": sums["terminated"] / eps if eps else nan,
    }


class Collector:
    """Steps the env with the policy and fills a buffer. Keeps, between iterations, the current
    observation, ω̂ per env, the running episode returns, and its own action-noise generator.

    Everything a control step touches lives in tensors allocated once and written in place (the
    step's index into the buffer too), so that on a GPU each half of a step — the policy's action
    (``act``) and the bookkeeping of the transition (``record``) — is replayed as one CUDA graph
    (``graph=True``; docs/training.md#speed) instead of ~100 small kernel launches from Python.
    Eager and graphed collection compute the same thing, in the same order."""

    def __init__(self, env: VecEnv, policy, seed: int, graph: bool = False):
        self.env = env
        self.policy = policy
        self.device = torch.device(env.device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self.obs = env.reset().clone()
        E = env.num_envs
        self.omega = policy.initial_state(E, self.device)
        self.ep_return = torch.zeros(E, device=self.device)
        self.ep_length = torch.zeros(E, device=self.device)
        self.moments = Moments.zeros(env.obs_dim, self.device)
        f = dict(device=self.device, dtype=torch.float32)
        self._noise = torch.zeros(E, env.action_dim, **f)
        self._actions = torch.zeros(E, env.action_dim, **f)
        self._omega_hat = torch.zeros_like(self.omega)
        self._t = torch.zeros(1, dtype=torch.long, device=self.device)  # the step's row of the buffer
        self._sums = [torch.zeros((), **f) for _ in range(6)]
        self._record_inputs: tuple = ()
        self.graphed = graph and self.device.type == "cuda"
        self._act_graph = GraphedStep(self._act_step, what="the rollout's policy step")
        self._record_graph = GraphedStep(self._record_step, what="the rollout's bookkeeping step")

    def collect(self, buf: RolloutBuffer) -> RolloutStats:
        """Fill ``buf`` with T steps. Observation moments of the inputs seen are accumulated in
        ``self.moments`` (merge them into the normaliser after the PPO update, see ``PPO.update``)."""
        self.begin(buf)
        for t in range(buf.steps):
            actions = self.act(t)
            next_obs, reward, terminated, truncated, info = self.env.step(actions)
            if "final_obs" not in info:
                raise WarpduelError("env.step must return info['final_obs'] (observation before auto-reset)")
            self.record(t, next_obs, reward, terminated, truncated, info["final_obs"])
        return self.finish()

    # The three steps of ``collect`` are public so that a two-player trainer can interleave two
    # collectors (one per seat) around a single env step.
    def begin(self, buf: RolloutBuffer) -> None:
        self._buf = buf
        # parameters and buffers are replaced, if ever, between iterations (a checkpoint loaded):
        # where they live is read once per iteration, not at every half step
        self._key = self._graph_key() if self.graphed else None
        self._t.zero_()
        for s in self._sums:
            s.zero_()

    def act(self, t: int) -> torch.Tensor:
        """The actions of step ``t`` (a tensor this collector overwrites at its next step)."""
        # drawn outside the graph, from the collector's own generator: the same draws either way
        with phase("policy"):
            torch.randn(self._noise.shape, generator=self.generator, device=self.device, out=self._noise)
            if self.graphed:
                self._act_graph(self._key)
            else:
                self._act_step()
        return self._actions

    def _act_step(self) -> None:
        buf, obs, t = self._buf, self.obs, self._t
        out = self.policy.act(obs, self.omega, noise=self._noise)
        for field, value in ((buf.obs, obs), (buf.omega_prev, self.omega), (buf.actions, out.actions),
                             (buf.means, out.mean), (buf.log_probs, out.log_prob), (buf.values, out.value)):
            field.index_copy_(0, t, value[None])
        if buf.experts is not None:
            buf.experts.index_copy_(0, t, out.experts.transpose(0, 1)[None])
        self._actions.copy_(out.actions)
        self._omega_hat.copy_(out.omega_hat)
        merged = self.moments.merge(Moments.of_batch(obs))
        for mine, new in zip((self.moments.count, self.moments.mean, self.moments.m2),
                             (merged.count, merged.mean, merged.m2)):
            mine.copy_(new)

    def record(self, t: int, next_obs, reward, terminated, truncated, final_obs) -> None:
        with phase("bookkeeping"):
            self._record(next_obs, reward, terminated, truncated, final_obs)

    def _record(self, *inputs) -> None:
        if not self.graphed:
            self._record_inputs = inputs
            self._record_step()
            return
        # the graph reads inputs of its own: a seat's rows of the env's tensors may be a fresh
        # tensor every step (an opponent pool's worlds), at an address the graph would not know
        if not self._record_inputs:
            self._record_inputs = tuple(torch.empty_like(x, memory_format=torch.contiguous_format) for x in inputs)
        for mine, x in zip(self._record_inputs, inputs):
            mine.copy_(x)
        self._record_graph(self._key)

    def _record_step(self) -> None:
        buf, t = self._buf, self._t
        next_obs, reward, terminated, truncated, final_obs = self._record_inputs
        with torch.no_grad():
            # Computed for every env (no host sync to pick the truncated ones); GAE reads it
            # only where truncated.
            buf.final_values.index_copy_(0, t, self.policy.value(final_obs)[None])
        buf.rewards.index_copy_(0, t, reward[None])
        buf.terminated.index_copy_(0, t, terminated[None])
        buf.truncated.index_copy_(0, t, truncated[None])
        reward_sum, episodes, ret_sum, len_sum, n_term, n_trunc = self._sums
        done = terminated | truncated
        done_f = done.to(torch.float32)
        self.ep_return += reward
        self.ep_length += 1.0
        reward_sum += reward.sum()
        episodes += done_f.sum()
        ret_sum += (self.ep_return * done_f).sum()
        len_sum += (self.ep_length * done_f).sum()
        n_term += terminated.sum()
        n_trunc += (truncated & ~terminated).sum()
        self.ep_return *= 1.0 - done_f
        self.ep_length *= 1.0 - done_f
        self.omega.copy_(self.policy.reset_state(self._omega_hat, done))
        self.obs.copy_(next_obs)
        t += 1

    def _graph_key(self) -> tuple:
        """Where the tensors a graphed half step reads live, beyond the collector's own: a graph is
        recorded anew when one was replaced (another buffer, parameters loaded into new storage)."""
        tensors = (*vars(self._buf).values(), *self.policy.parameters(), *self.policy.buffers())
        return tuple((x.data_ptr(), x.shape, x.stride()) for x in tensors if isinstance(x, torch.Tensor))

    def finish(self) -> RolloutStats:
        buf = self._buf
        with torch.no_grad():
            buf.last_values.copy_(self.policy.value(self.obs))
        steps = buf.steps * buf.num_envs
        sums = [s.clone() for s in self._sums]  # the next iteration's steps add into the live ones
        return RolloutStats(sums[0], steps, *sums[1:])

    def take_moments(self) -> Moments:
        m = Moments(self.moments.count.clone(), self.moments.mean.clone(), self.moments.m2.clone())
        for x in (self.moments.count, self.moments.mean, self.moments.m2):
            x.zero_()
        return m

    def state_dict(self) -> dict[str, Any]:
        return {
            "obs": self.obs.clone(),
            "omega": self.omega.clone(),
            "ep_return": self.ep_return.clone(),
            "ep_length": self.ep_length.clone(),
            "generator": self.generator.get_state(),
            "moments": [self.moments.count.clone(), self.moments.mean.clone(), self.moments.m2.clone()],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Loaded into the live tensors (a captured step keeps reading them)."""
        for name in ("obs", "omega", "ep_return", "ep_length"):
            getattr(self, name).copy_(state[name])
        self.generator.set_state(state["generator"].cpu())
        for mine, saved in zip((self.moments.count, self.moments.mean, self.moments.m2), state["moments"]):
            mine.copy_(saved)

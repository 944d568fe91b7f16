"""Policy model (docs/model.md#policy, paper §4.1): task encoder + mixture-of-experts motor decoder.

    obs ──normaliser──┬─ task encoder (MLP, whole obs) ─ softmax ─ ω_t
                      │        ω̂_t = (1−α)·ω_t + α·ω̂_{t−1}          (per world, reset to 1/N)
                      └─ body state obs[:body_dim] ─ N expert MLPs ─ e_t^1..e_t^N
    μ_t = Σ_i ω̂_t^i e_t^i,   a_t ~ N(μ_t, diag(std²)),   V(obs) by a separate critic MLP.

The recurrent part is only ω̂. The caller keeps it per world as a (E, N) tensor: it passes
ω̂_{t−1} in and gets ω̂_t back, and resets rows with :meth:`Policy.reset_state` when an episode
ends. For PPO the rollout buffer stores the ω̂_{t−1} that was passed in at every step; updates
recompute ω̂_t = (1−α)·ω_t(θ) + α·ω̂_{t−1} from it, so a stored action's log-probability is
evaluated under the same ω̂ as when it was taken (ratio 1 before the first gradient step).
Gradients flow through ω_t only (ω̂_{t−1} is data): a one-step truncation of the recurrence.

The motor decoder is a self-contained module: :meth:`Policy.save_decoder` writes it (with the
body-state normaliser statistics it was trained with) and :meth:`Policy.load_decoder` loads it into
a policy whose task encoder has a different observation size (transfer).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch import nn

from warpduel.errors import WarpduelError
from warpduel.formats import FORMAT_VERSION, VERSION_KEY, old_decoder, refuse_outdated, version_of
from warpduel.learn.checkpoint import atomic_torch_save
from warpduel.learn.normalizer import RunningNormalizer

DECODER_FORMAT = "warpduel.motor_decoder/1"
# The policy settings a player built on a decoder takes from it (kept in the decoder's meta): the
# exploration noise, the expert-weight filter α and the observation normalisation.
DECODER_SETTINGS = ("action_std", "alpha", "normalize_obs", "obs_clip")


def read_decoder(path: str | os.PathLike) -> dict:
    """The payload of a decoder file written by :meth:`Policy.save_decoder` (one-line errors)."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise WarpduelError(f"{path}: decoder file not found") from None
    except Exception as e:  # corrupt or foreign file
        raise WarpduelError(f"{path}: not a warpduel decoder file ({type(e).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != DECODER_FORMAT:
        raise WarpduelError(f"{path}: not a warpduel decoder file", hint="use the decoder.pt a pretrain run wrote")
    version_of(path, payload)
    refuse_outdated(path, payload, old_decoder(payload))
    return payload


@dataclass(frozen=True)
class PolicyConfig:
    """The paper's defaults for boxing (docs/model.md#policy). ``for_sport(name)`` takes the sport's
    expert count from warpduel.sports (fencing: N = 4)."""

    num_experts: int = 8
    alpha: float = 0.9  # autoregressive weight of ω̂_{t−1}
    body_dim: int = 266  # the experts see obs[:, :body_dim] only
    action_dim: int = 51
    encoder_hidden: tuple[int, ...] = (128, 128)  # cfg, relu
    expert_hidden: tuple[int, ...] = (256, 256)  # not given by the paper or cfg
    value_hidden: tuple[int, ...] = (256, 256)  # not given by the paper or cfg
    action_std: float = 0.1  # cfg: constant diagonal Σ
    learn_std: bool = False
    normalize_obs: bool = True
    obs_clip: float = 10.0

    @staticmethod
    def for_sport(sport: str, **changes: Any) -> PolicyConfig:
        from warpduel.sports import get

        return dataclasses.replace(PolicyConfig(num_experts=get(sport).experts), **changes)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> PolicyConfig:
        names = {f.name for f in dataclasses.fields(PolicyConfig)}
        unknown = set(d) - names
        if unknown:
            raise WarpduelError(f"policy config: unknown keys {sorted(unknown)}")
        return PolicyConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    def validate(self) -> None:
        if self.num_experts < 1:
            raise WarpduelError("policy.num_experts must be at least 1")
        if not 0.0 <= self.alpha < 1.0:
            raise WarpduelError("policy.alpha must be in [0, 1)", hint="α = 1 would never follow the encoder")
        if self.action_std <= 0:
            raise WarpduelError("policy.action_std must be positive")


def _init_linear(weight: torch.Tensor, bias: torch.Tensor, gain: float) -> None:
    nn.init.orthogonal_(weight, gain)
    nn.init.zeros_(bias)


def mlp(sizes: list[int], out_gain: float) -> nn.Sequential:
    """Linear/ReLU stack; orthogonal init (√2 hidden) so outputs start small via ``out_gain``."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        last = i == len(sizes) - 2
        _init_linear(lin.weight, lin.bias, out_gain if last else math.sqrt(2.0))
        layers.append(lin)
        if not last:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class BatchedLinear(nn.Module):
    """N independent linear layers applied as one batched matmul: (N, B, in) → (N, B, out)."""

    def __init__(self, n: int, d_in: int, d_out: int, gain: float):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, d_in, d_out))
        self.bias = nn.Parameter(torch.empty(n, d_out))
        for i in range(n):  # init only; forward has no per-expert loop
            w = torch.empty(d_out, d_in)
            nn.init.orthogonal_(w, gain)
            self.weight.data[i] = w.t()
        nn.init.zeros_(self.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:  # shared input for all experts (first layer): skip the N-fold expand
            return torch.einsum("bi,nio->nbo", x, self.weight) + self.bias[:, None, :]
        return torch.baddbmm(self.bias[:, None, :], x, self.weight)


class MotorDecoder(nn.Module):
    """N expert MLPs on the body state; ``forward`` returns every expert's output (N, B, A)."""

    def __init__(self, body_dim: int, action_dim: int, num_experts: int, hidden: tuple[int, ...]):
        super().__init__()
        self.body_dim, self.action_dim, self.num_experts = body_dim, action_dim, num_experts
        self.hidden = tuple(hidden)
        sizes = [body_dim, *hidden, action_dim]
        # Small output gain: every expert starts near the rest pose (action 0).
        self.layers = nn.ModuleList(
            BatchedLinear(num_experts, sizes[i], sizes[i + 1], 0.01 if i == len(sizes) - 2 else math.sqrt(2.0))
            for i in range(len(sizes) - 1)
        )

    def forward(self, body: torch.Tensor) -> torch.Tensor:
        h = body
        for i, layer in enumerate(self.layers):
            h = layer(h)
            if i < len(self.layers) - 1:
                h = torch.relu(h)
        return h

    @torch.no_grad()
    def init_output_bias(self, pose: torch.Tensor) -> None:
        """Start every expert at ``pose`` (A,) instead of the rest pose: with absolute PD targets
        and the multiplicative imitation reward, actions near the rest pose earn ~e⁻⁴⁰ (the
        servos snap to it, e_vel explodes), so PPO sees no signal; near the motions' mean pose
        the built-in clips earn 0.25–0.47 (``bench/open_loop_tracking.py``)."""
        self.layers[-1].bias.copy_(pose.to(self.layers[-1].bias).expand_as(self.layers[-1].bias))

    def describe(self) -> dict[str, Any]:
        return {
            "body_dim": self.body_dim,
            "action_dim": self.action_dim,
            "num_experts": self.num_experts,
            "expert_hidden": list(self.hidden),
        }


class ActOutput(NamedTuple):
    actions: torch.Tensor  # (E, A)
    log_prob: torch.Tensor  # (E,)
    value: torch.Tensor  # (E,)
    omega_hat: torch.Tensor  # (E, N) the new recurrent state ω̂_t
    mean: torch.Tensor  # (E, A)
    experts: torch.Tensor | None = None  # (N, E, A) every expert's output (a frozen decoder's: reused by the update)


class EvalOutput(NamedTuple):
    log_prob: torch.Tensor  # (B,)
    entropy: torch.Tensor  # (B,)
    value: torch.Tensor  # (B,)
    mean: torch.Tensor  # (B, A)
    omega_hat: torch.Tensor  # (B, N)


_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


class Policy(nn.Module):
    """Task encoder, motor decoder, critic and observation normaliser in one module.

    ``obs`` passed to every method is the *raw* observation (E, obs_dim); the normaliser inside
    is applied first, so ``state_dict()`` alone reproduces the policy (bouts, evaluation).
    """

    def __init__(self, obs_dim: int, cfg: PolicyConfig = PolicyConfig()):
        super().__init__()
        cfg.validate()
        if not 0 < cfg.body_dim <= obs_dim:
            raise WarpduelError(f"policy.body_dim ({cfg.body_dim}) must be in 1..obs_dim ({obs_dim})")
        self.cfg = cfg
        self.obs_dim = obs_dim
        self.obs_norm = RunningNormalizer(obs_dim, clip=cfg.obs_clip, enabled=cfg.normalize_obs)
        # Small output gain: ω starts close to uniform.
        self.encoder = mlp([obs_dim, *cfg.encoder_hidden, cfg.num_experts], out_gain=0.01)
        self.decoder = MotorDecoder(cfg.body_dim, cfg.action_dim, cfg.num_experts, cfg.expert_hidden)
        self.critic = mlp([obs_dim, *cfg.value_hidden, 1], out_gain=1.0)
        # V = value_scale · critic(obs) + value_loc: the critic fits returns scaled to about unit
        # size (ppo.value_norm; boxing's returns are in newtons); identity until the first update
        self.register_buffer("value_loc", torch.zeros(()))
        self.register_buffer("value_scale", torch.ones(()))
        log_std = torch.full((cfg.action_dim,), math.log(cfg.action_std))
        self.log_std = nn.Parameter(log_std, requires_grad=cfg.learn_std)

    # ----- recurrent state ω̂ -------------------------------------------------------------------
    def initial_state(self, num_envs: int, device: torch.device | str | None = None) -> torch.Tensor:
        device = device if device is not None else self.log_std.device
        n = self.cfg.num_experts
        return torch.full((num_envs, n), 1.0 / n, device=device)

    def reset_state(self, state: torch.Tensor, reset: torch.Tensor) -> torch.Tensor:
        """ω̂ back to 1/N for rows where ``reset`` (E,) is true (episode ended / starts)."""
        return torch.where(reset[:, None], torch.full_like(state, 1.0 / self.cfg.num_experts), state)

    # ----- forward pieces ------------------------------------------------------------------------
    def expert_weights(self, obs_n: torch.Tensor, omega_prev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(ω_t, ω̂_t) from the normalised observation and ω̂_{t−1}."""
        omega = torch.softmax(self.encoder(obs_n), dim=-1)
        a = self.cfg.alpha
        return omega, (1.0 - a) * omega + a * omega_prev

    def _mean(self, obs_n: torch.Tensor, omega_prev: torch.Tensor,
              experts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """μ_t, ω̂_t and the experts' outputs (N, B, A); ``experts``: those outputs already computed
        (a frozen decoder on the same normalised body state gives the same), not recomputed."""
        _, omega_hat = self.expert_weights(obs_n, omega_prev)
        if experts is None:
            experts = self.decoder(obs_n[:, : self.cfg.body_dim])  # (N, B, A)
        mean = torch.einsum("bn,nba->ba", omega_hat, experts)
        return mean, omega_hat, experts

    def _value_n(self, obs_n: torch.Tensor) -> torch.Tensor:
        return self.critic(obs_n).squeeze(-1) * self.value_scale + self.value_loc

    @torch.no_grad()
    def rescale_value(self, loc: torch.Tensor, scale: torch.Tensor) -> None:
        """New return statistics for the critic's output, keeping every V(obs) as it was (PopArt,
        van Hasselt et al. 2016): the output layer absorbs the change of location and scale."""
        out = self.critic[-1]
        old_loc, old_scale = self.value_loc.clone(), self.value_scale.clone()
        out.weight.mul_(old_scale / scale)
        out.bias.mul_(old_scale).add_(old_loc - loc).div_(scale)
        self.value_loc.copy_(loc)
        self.value_scale.copy_(scale)

    def _log_prob(self, actions: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        z = (actions - mean) * torch.exp(-self.log_std)
        return (-0.5 * z * z - self.log_std - _LOG_SQRT_2PI).sum(-1)

    def forward(self, obs: torch.Tensor, omega_prev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean action μ_t and ω̂_t (deterministic use: bouts, export)."""
        return self._mean(self.obs_norm(obs), omega_prev)[:2]

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self._value_n(self.obs_norm(obs))

    @torch.no_grad()
    def act(
        self,
        obs: torch.Tensor,
        omega_prev: torch.Tensor,
        generator: torch.Generator | None = None,
        deterministic: bool = False,
        noise: torch.Tensor | None = None,
    ) -> ActOutput:
        """``noise``: the standard-normal draws (E, A) to explore with, drawn by the caller (a CUDA
        graph replaying this call cannot draw from ``generator`` itself); else drawn here."""
        obs_n = self.obs_norm(obs)
        mean, omega_hat, experts = self._mean(obs_n, omega_prev)
        if deterministic:
            actions = mean
        else:
            if noise is None:
                noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
            actions = mean + noise * torch.exp(self.log_std)
        return ActOutput(actions, self._log_prob(actions, mean), self._value_n(obs_n), omega_hat, mean, experts)

    def evaluate(self, obs: torch.Tensor, omega_prev: torch.Tensor, actions: torch.Tensor,
                 experts: torch.Tensor | None = None) -> EvalOutput:
        """Log-prob / entropy / value of stored actions, recomputing ω̂_t from the stored ω̂_{t−1};
        ``experts`` (N, B, A): the experts' outputs the rollout stored, while the decoder is frozen."""
        obs_n = self.obs_norm(obs)
        mean, omega_hat, _ = self._mean(obs_n, omega_prev, experts)
        entropy = (0.5 + _LOG_SQRT_2PI + self.log_std).sum().expand(mean.shape[0])
        return EvalOutput(self._log_prob(actions, mean), entropy, self._value_n(obs_n), mean, omega_hat)

    # ----- decoder transfer ----------------------------------------------------------------------
    def freeze_decoder(self, frozen: bool = True) -> None:
        """Enc-only (frozen) vs Enc-Dec-e2e. Frozen parameters get no gradient and are skipped by the
        optimiser and the DD-PPO all-reduce (every rank must use the same setting)."""
        for p in self.decoder.parameters():
            p.requires_grad_(not frozen)
            if frozen:
                p.grad = None

    @property
    def decoder_frozen(self) -> bool:
        return not any(p.requires_grad for p in self.decoder.parameters())

    def decoder_settings(self) -> dict[str, Any]:
        """The ``DECODER_SETTINGS`` a player built on this decoder must share with it (saved in its meta)."""
        return {key: getattr(self.cfg, key) for key in DECODER_SETTINGS}

    def save_decoder(self, path: str | os.PathLike, *, sport: str, sim: dict[str, Any],
                     meta: dict[str, Any] | None = None) -> Path:
        """Write the motor decoder and the body-state normaliser statistics it was trained with.
        Its sport, the physics ``sim`` it learnt under and the settings its players share travel
        along, so transfer can check what it loads; ``meta`` adds provenance (e.g. the iteration)."""
        b = self.cfg.body_dim
        payload = {
            VERSION_KEY: FORMAT_VERSION,
            "format": DECODER_FORMAT,
            "meta": {**(meta or {}), "sport": sport, "sim": dict(sim), **self.decoder_settings()},
            "decoder": self.decoder.describe(),
            "state_dict": {k: v.detach().cpu() for k, v in self.decoder.state_dict().items()},
            "body_norm": {
                "count": self.obs_norm.count[:b].detach().cpu().clone(),
                "mean": self.obs_norm.mean[:b].detach().cpu().clone(),
                "var": self.obs_norm.var[:b].detach().cpu().clone(),
            },
        }
        return atomic_torch_save(payload, path)

    def load_decoder(
        self, path: str | os.PathLike | dict, load_body_norm: bool = True, freeze_body_norm: bool = True
    ) -> None:
        """Load a decoder written by :meth:`save_decoder` (any task-encoder size): its file, or
        the payload :func:`read_decoder` read from it.

        With ``load_body_norm`` the first ``body_dim`` normaliser entries take the saved statistics,
        so the experts see inputs scaled exactly as in pre-training; ``freeze_body_norm`` keeps them
        fixed afterwards (otherwise the frozen decoder would drift as the new sport's statistics
        accumulate).
        """
        payload = path if isinstance(path, dict) else read_decoder(path)
        want, got = self.decoder.describe(), payload["decoder"]
        if want != got:
            diff = ", ".join(f"{k} {got.get(k)} vs {want[k]}" for k in want if got.get(k) != want[k])
            where = "decoder" if isinstance(path, dict) else path
            raise WarpduelError(f"{where}: decoder does not fit this policy ({diff})")
        self.decoder.load_state_dict(payload["state_dict"])
        if load_body_norm:
            b = self.cfg.body_dim
            bn = payload["body_norm"]
            with torch.no_grad():
                self.obs_norm.mean[:b] = bn["mean"].to(self.obs_norm.mean)
                self.obs_norm.var[:b] = bn["var"].to(self.obs_norm.var)
                self.obs_norm.count[:b] = bn["count"].to(self.obs_norm.count)
            if freeze_body_norm:
                self.obs_norm.freeze(slice(0, b))

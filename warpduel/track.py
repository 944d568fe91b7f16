"""How well a pretrained imitation policy tracks its motion: roll it out from reference-state
starts and report the per-step imitation reward (and its error terms) and how long episodes last.

Training metrics mix the policy with its exploration noise (paper §4.1: a constant action std), which
alone costs a large share of the multiplicative reward; this evaluation plays the mean action by
default (``deterministic=False`` adds the training noise back), so it answers "how good is the
policy" rather than "how good is the policy plus noise". Every world starts one episode at a
random (clip, time) of the run's motion; the episode length reported is that first episode's,
censored at the window (an episode still running at the end counts as the full window).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import torch

from warpduel.errors import WarpduelError


def _checkpoint_path(source: Path) -> Path:
    """A pretrain run directory (its ``checkpoints/latest.pt``) or one of its checkpoint files."""
    if source.is_dir():
        path = source / "checkpoints" / "latest.pt"
        if not path.is_file():
            raise WarpduelError(f"{source}: no checkpoints/latest.pt", hint="pass a `warpduel pretrain` run directory")
        return path
    if not source.is_file():
        raise WarpduelError(f"{source}: no such run directory or checkpoint")
    if source.name == "decoder.pt":
        raise WarpduelError(f"{source}: a motor decoder alone cannot track (it has no task encoder)",
                            hint="pass the run directory or a checkpoints/iter_*.pt of `warpduel pretrain`")
    return source


def load_imitation_run(source: str | Path):
    """(PretrainConfig, policy state, iteration) of a pretrain checkpoint, or of a shipped imitation
    file (``python3 -m warpduel.ship`` of a pretrain checkpoint: float16 weights, cast back)."""
    from warpduel.learn.checkpoint import read_checkpoint
    from warpduel.policy import DECODER_FORMAT
    from warpduel.pretrain import PretrainConfig, apply_overrides

    path = _checkpoint_path(Path(source))
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:
        raw = None
    if isinstance(raw, dict) and raw.get("format") == DECODER_FORMAT:
        from warpduel.formats import old_decoder, refuse_outdated, version_of

        version_of(path, raw)
        refuse_outdated(path, raw, old_decoder(raw))
        if "imitation_policy" not in raw:
            raise WarpduelError(f"{path}: a motor decoder without its imitation task encoder cannot track",
                                hint="ship it from the pretrain checkpoint: python3 -m warpduel.ship RUN DST")
        shipped = raw["imitation_policy"]
        cfg = apply_overrides(PretrainConfig(), shipped["config"], str(path)).resolved()
        state = {k: v.float() if v.is_floating_point() else v for k, v in shipped["state_dict"].items()}
        return cfg, state, int(shipped["iteration"])
    payload = read_checkpoint(path)
    state = payload["state"]
    if "policy" not in state or "imitation" not in payload.get("config", {}):
        raise WarpduelError(f"{path}: not a `warpduel pretrain` checkpoint",
                            hint="transfer checkpoints are played with `warpduel fight`")
    cfg = apply_overrides(PretrainConfig(), payload["config"], str(path)).resolved()
    return cfg, state["policy"], int(payload["iteration"])


@torch.no_grad()
def evaluate_tracking(source: str | Path, *, worlds: int = 64, seconds: float = 20.0, device: str = "cpu",
                      deterministic: bool = True, seed: int = 0,
                      on_step: Callable[[int, int], None] | None = None) -> dict:
    """Play the imitation policy of ``source`` for ``seconds`` in ``worlds`` worlds; returns a
    JSON-ready dict (see the module docstring for what the numbers mean)."""
    from warpduel.envs.imitation import ImitationEnv
    from warpduel.pretrain import imitation_policy, load_motion

    from warpduel.config import check_seconds, check_worlds

    check_worlds(worlds)
    check_seconds(seconds, "--seconds")
    cfg, policy_state, iteration = load_imitation_run(source)
    env = ImitationEnv(load_motion(cfg), cfg.sport, num_envs=worlds, device=device, seed=seed,
                       sim=cfg.sim, config=cfg.imitation)
    policy = imitation_policy(cfg, env)
    try:
        policy.load_state_dict(policy_state)
    except RuntimeError as e:
        raise WarpduelError(f"{source}: the policy does not fit this run's worlds ({str(e).splitlines()[0]})") from None
    policy.eval()
    steps = max(1, round(seconds / env.world.sim.control_dt))
    dev = env.device
    gen = torch.Generator(device=dev)
    gen.manual_seed(seed)
    obs = env.reset()
    omega = policy.initial_state(worlds, dev)
    reward_sum = torch.zeros((), dtype=torch.float64, device=dev)
    first_len = torch.full((worlds,), steps, dtype=torch.int64, device=dev)
    first_ended_by = torch.zeros(worlds, dtype=torch.int64, device=dev)  # 0 running, 1 terminated, 2 timed out
    terminations = torch.zeros((), dtype=torch.int64, device=dev)
    env.consume_reward_terms()
    for t in range(steps):
        out = policy.act(obs, omega, generator=gen, deterministic=deterministic)
        obs, reward, terminated, truncated, _ = env.step(out.actions)
        reward_sum += reward.sum(dtype=torch.float64)
        terminations += terminated.sum()
        done = terminated | truncated
        first = done & (first_ended_by == 0)
        first_len = torch.where(first, torch.full_like(first_len, t + 1), first_len)
        first_ended_by = torch.where(first, torch.where(terminated, 1, 2), first_ended_by)
        omega = policy.reset_state(out.omega_hat, done)
        if on_step is not None:
            on_step(t + 1, steps)
    dt = env.world.sim.control_dt
    lengths = first_len.double() * dt
    return {
        "sport": cfg.sport, "iteration": iteration, "worlds": worlds, "seconds": steps * dt,
        "deterministic": deterministic,
        "reward_mean": float(reward_sum) / (steps * worlds),
        **env.consume_reward_terms(),
        "episode_length_s": float(lengths.mean()),  # first episodes, censored at the window
        "episode_length_median_s": float(lengths.median()),
        "survived_window": float((first_ended_by == 0).double().mean()),
        "first_ended_terminated": float((first_ended_by == 1).double().mean()),  # fall or low reward
        "first_ended_timed_out": float((first_ended_by == 2).double().mean()),  # clip end or horizon
        "terminations_per_minute": float(terminations) / worlds / (steps * dt / 60.0),
        # not cut short by the clips' ends (episodes started at a random time of a ~20 s clip last
        # ~10 s on average even when nothing fails): world-seconds played per fall / low-reward end
        "seconds_per_termination": (steps * dt * worlds / int(terminations)) if int(terminations) else None,
    }

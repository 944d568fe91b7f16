"""The PPO update replayed as CUDA graphs computes what the eager update computes.

The parity test needs a GPU (it skips elsewhere); on a GPU machine without pytest it also runs as
``python3 -m tests.test_cuda_graph``. The learning-rate rule the graph runs on the device is
checked against the host rule on the CPU.
"""

from __future__ import annotations

import dataclasses

import torch

try:
    import pytest

    cuda_only = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
except ImportError:  # a bare GPU machine
    pytest = None
    cuda_only = lambda f: f  # noqa: E731

from warpduel.learn import PPO, PPOConfig, Trainer
from warpduel.learn.cuda_graph import GraphedStep
from warpduel.policy import Policy, PolicyConfig

POLICY = PolicyConfig(num_experts=4, body_dim=4, action_dim=2, encoder_hidden=(64, 64), expert_hidden=(64, 64),
                      value_hidden=(64, 64))
# adaptive lr on, so the device-side rule runs inside the graph; 4 epochs × 4 minibatches: the
# graph is captured after 3 warm-up steps and replayed for the rest, then reused next iteration
PPO_CFG = PPOConfig(lr=3e-3, epochs=4, minibatch_size=256, steps_per_env=16, adaptive_lr=True,
                    target_kl=0.01, lr_min=1e-4, lr_max=1e-2, tf32=False)


def test_device_lr_rule_is_the_host_rule():
    cfg = dataclasses.replace(PPO_CFG, lr_min=1e-3, lr_max=4e-3)
    ppo = PPO(Policy(8, POLICY), cfg)
    for lr in (1e-3, 2e-3, 4e-3):
        for kl in (0.0, 0.004, 0.01, 0.02, 0.03, 1.0):
            ppo._set_lr(lr)
            ppo._adapt_lr(kl)
            want = ppo.lr
            ppo._lr_t = torch.tensor(lr)
            ppo._adapt_lr_on_device(torch.tensor(kl))
            assert abs(float(ppo._lr_t) - want) <= 1e-6 * want, (lr, kl)  # float32 on the device
            ppo._lr_t = None


def test_a_step_that_cannot_be_captured_runs_eagerly(monkeypatch):
    """GraphedStep's schedule (warm-ups, capture, replays, recapture on a new key) and its fallback
    when capture raises, on the CPU with torch.cuda's stream and graph calls stood in for."""
    import contextlib
    import warnings

    class Stream:
        def wait_stream(self, other):
            pass

    class Graph:
        def replay(self):
            calls.append("replay")

    fail = {"on": False}

    @contextlib.contextmanager
    def capture(graph):
        calls.append("capture")
        if fail["on"]:
            raise RuntimeError("operation not permitted when stream is capturing")
        yield

    monkeypatch.setattr(torch.cuda, "Stream", Stream)
    monkeypatch.setattr(torch.cuda, "current_stream", lambda: Stream())
    monkeypatch.setattr(torch.cuda, "stream", lambda s: contextlib.nullcontext())
    monkeypatch.setattr(torch.cuda, "CUDAGraph", Graph)
    monkeypatch.setattr(torch.cuda, "graph", capture)
    calls: list[str] = []
    g = GraphedStep(lambda: calls.append("step"), lambda: calls.append("zero_grad"))
    for _ in range(5):
        g("a")
    assert calls == ["step"] * 3 + ["zero_grad", "capture", "step", "replay", "replay"] and g.captures == 1
    calls.clear()
    fail["on"] = True
    with pytest.warns(UserWarning, match="runs eagerly from here on"):
        for _ in range(5):
            g("b")  # a new key: warm up and capture again — which now fails
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g("b")  # warned once, at the failure
    assert calls == ["step"] * 3 + ["zero_grad", "capture", "zero_grad", "step", "step", "step"] and g.failed


def _trainer(graphed: bool, device: str, seed: int = 0, **ppo) -> Trainer:
    from tests.toy_env import ToyConfig, ToyReachEnv

    torch.manual_seed(seed)
    env = ToyReachEnv(ToyConfig(num_envs=64, seed=seed), device=device)
    policy = Policy(env.obs_dim, POLICY).to(device)
    return Trainer(env, policy, dataclasses.replace(PPO_CFG, cuda_graph=graphed, **ppo), seed=seed)


class _RunEachTime(GraphedStep):
    """The graphed trainer's step run eagerly every time: what each replay must reproduce."""

    def __call__(self, key) -> None:
        self.step()


@cuda_only
def test_graphed_update_matches_eager_and_resumes_on_the_cpu(tmp_path=None):
    eager, graphed, reference = _trainer(False, "cuda:0"), _trainer(True, "cuda:0"), _trainer(True, "cuda:0")
    assert graphed.ppo.graphed and not eager.ppo.graphed
    reference.ppo._graph = _RunEachTime(reference.ppo._static_step, lambda: None)
    # capturable Adam rounds its bias correction in float32 (eager Adam: float64), so the graphed
    # learner follows the eager one closely only in the first iteration (RL amplifies the rest) ...
    m_e, m_g = eager.train_iteration(), graphed.train_iteration()
    reference.train_iteration()
    for k in ("policy_loss", "value_loss", "approx_kl", "grad_norm", "lr"):
        assert abs(m_e[k] - m_g[k]) <= 1e-3 * max(1.0, abs(m_e[k])), (k, m_e[k], m_g[k])
    # ... and its replays compute exactly what running the same step eagerly computes
    for _ in range(2):
        m_g, m_r = graphed.train_iteration(), reference.train_iteration()
        for k in ("policy_loss", "value_loss", "approx_kl", "grad_norm", "lr"):
            assert abs(m_r[k] - m_g[k]) <= 1e-5 * max(1.0, abs(m_r[k])), (k, m_r[k], m_g[k])
    assert graphed.ppo._graph.captures == 1  # recorded once, replayed across iterations
    for (name, a), b in zip(reference.policy.state_dict().items(), graphed.policy.state_dict().values()):
        assert torch.allclose(a, b, atol=1e-5, rtol=1e-4), name

    # the saved optimiser state is the eager form: a CPU learner continues from it
    state = graphed.ppo.state_dict()
    assert all(isinstance(g["lr"], float) and not g["capturable"] for g in state["optimizer"]["param_groups"])
    assert all(s["step"].device.type == "cpu" for s in state["optimizer"]["state"].values())
    cpu = _trainer(False, "cpu")
    cpu.policy.load_state_dict({k: v.cpu() for k, v in graphed.policy.state_dict().items()})
    cpu.ppo.load_state_dict(state)
    assert cpu.ppo.lr == graphed.ppo.lr
    cpu.train_iteration()
    # and back onto the GPU, graphed: the loaded state is re-captured
    graphed.ppo.load_state_dict(cpu.ppo.state_dict())
    graphed.train_iteration()
    assert graphed.ppo._graph.captures == 2


@cuda_only
def test_freezing_the_decoder_recaptures():
    tr = _trainer(True, "cuda:0")
    tr.train_iteration()
    before = {k: v.clone() for k, v in tr.policy.decoder.state_dict().items()}
    tr.policy.freeze_decoder(True)
    tr.train_iteration()
    assert tr.ppo._graph.captures == 2
    for k, v in tr.policy.decoder.state_dict().items():
        assert torch.equal(v, before[k]), k  # a frozen decoder is not stepped by the captured Adam


@cuda_only
def test_the_schedule_switches_a_graphed_learner():
    """Enc-only, e2e, Enc-only, e2e through TransferSchedule on a graphed learner: each phase takes
    up its own learning rate in the captured lr tensor, and the decoder's momentum restarts in
    Adam's captured buffers (in place), as on the CPU (tests/test_schedule.py)."""
    from warpduel.learn.schedule import TransferSchedule

    schedule = TransferSchedule("alternating", enc_only_iters=1, alternate_every=1)
    tr = _trainer(True, "cuda:0")
    ended = {}
    for it in range(4):
        phase = schedule.apply(tr.policy, it, tr.ppo)
        want = tr.ppo.cfg.lr if it == 1 else ended.get(phase, tr.ppo.lr)
        assert abs(tr.ppo.lr - want) <= 1e-6 * want, (it, phase, tr.ppo.lr, want)  # (float32 on the device)
        if it == 3:  # the second unfreeze: the decoder's first moment restarted
            assert all(float(tr.ppo.optimizer.state[p]["exp_avg"].abs().sum()) == 0
                       for p in tr.policy.decoder.parameters())
        tr.train_iteration()
        ended[phase] = tr.ppo.lr
    assert tr.ppo._graph.captures >= 2  # the flips recaptured the step
    assert all(float(tr.ppo.optimizer.state[p]["exp_avg"].abs().sum()) > 0 for p in tr.policy.decoder.parameters())


@cuda_only
def test_graphed_rollout_matches_eager():
    """The collector's graphed policy and bookkeeping steps (tests/test_rollout_graph.py emulates
    them on the CPU) collect what eager collection does, on a real GPU."""
    from warpduel.learn.rollout import _FIELDS

    eager, graphed = _trainer(False, "cuda:0"), _trainer(False, "cuda:0")
    graphed.collector.graphed = True  # graphed rollout, eager update: the buffers can be compared
    for _ in range(2):
        eager.train_iteration(), graphed.train_iteration()
        for name in _FIELDS:
            a, b = getattr(eager.buffer, name), getattr(graphed.buffer, name)
            assert torch.equal(a, b) if a.dtype == torch.bool else torch.allclose(a, b, atol=1e-6, rtol=1e-5), name
    assert graphed.collector._act_graph.captures == 1 and graphed.collector._record_graph.captures == 1


@cuda_only
def test_the_overlapped_update_on_its_side_stream_matches_one_stream():
    """ppo.overlap_update, graphed: the update queued on a side stream beside the rollout computes
    what the same schedule computes on one stream (tests/test_overlap.py checks the schedule on the CPU)."""
    side, one = (_trainer(True, "cuda:0", seed=3, overlap_update=True) for _ in range(2))
    assert side.pipeline.side.stream is not None
    one.pipeline.side.stream = None
    for _ in range(4):
        m_s, m_o = side.train_iteration(), one.train_iteration()
    for k in ("policy_loss", "value_loss", "approx_kl", "episode_return"):
        assert abs(m_s[k] - m_o[k]) <= 1e-5 * max(1.0, abs(m_o[k])), (k, m_s[k], m_o[k])
    for (name, a), b in zip(one.policy.state_dict().items(), side.policy.state_dict().values()):
        assert torch.allclose(a, b, atol=1e-6, rtol=1e-5), name
    assert side.ppo._graph.captures == 1 and side.collector._act_graph.captures == 1


@cuda_only
def test_captured_env_step_matches_eager():
    """An env's whole step as one CUDA graph (physics and env kernels; tests/test_env_graph.py on the
    CPU) against the eager step, with episodes ending inside the replays."""
    from tests.env_cases import boxing, imitation, rollout
    from warpduel.config import SimConfig

    for make in (imitation, boxing):
        runs = []
        for graph in (False, True):
            env = make(SimConfig(graph=graph), device="cuda:0")
            runs.append((env, rollout(env, 7)[0]))
        (eager, want), (graphed, got) = runs
        assert graphed._captured.captures == 1, make.__name__
        for i, (a, b) in enumerate(zip(want, got)):
            for x, y in zip(a, b):
                x, y = x.cpu(), y.cpu()
                assert torch.equal(x, y) if x.dtype == torch.bool else torch.allclose(x, y, atol=1e-4, rtol=1e-4), \
                    (make.__name__, i)


if __name__ == "__main__":  # python3 -m tests.test_cuda_graph [--hang-s S] [NAME ...]: all, or the tests named
    import faulthandler
    import sys
    import time

    args = sys.argv[1:]
    hang_s = None  # a test still running after this many seconds prints every thread's stack (where it waits)
    if args[:1] == ["--hang-s"]:
        if len(args) < 2 or not args[1].replace(".", "", 1).isdigit() or float(args[1]) <= 0:
            sys.exit("usage: python3 -m tests.test_cuda_graph [--hang-s SECONDS (> 0)] [NAME ...]")
        hang_s, args = float(args[1]), args[2:]
    tests = [test_device_lr_rule_is_the_host_rule,  # (the fallback test needs pytest's monkeypatch)
             test_graphed_update_matches_eager_and_resumes_on_the_cpu, test_freezing_the_decoder_recaptures,
             test_the_schedule_switches_a_graphed_learner, test_graphed_rollout_matches_eager,
             test_the_overlapped_update_on_its_side_stream_matches_one_stream, test_captured_env_step_matches_eager]
    chosen = [t for t in tests if not args or t.__name__ in args]
    if len(chosen) != len(set(args) or tests):
        sys.exit(f"unknown test name in {args}; the tests: {', '.join(t.__name__ for t in tests)}")
    for test in chosen:
        t0 = time.perf_counter()
        if hang_s:
            faulthandler.dump_traceback_later(hang_s, repeat=True)
        test()
        faulthandler.cancel_dump_traceback_later()
        print(f"{test.__name__}: passed in {time.perf_counter() - t0:.1f} s", flush=True)
    print(f"cuda graph tests passed: {', '.join(t.__name__ for t in chosen)}")

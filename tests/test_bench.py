"""`warpduel bench` runs on the CPU at a tiny size and reports both rates and their ratio.

The commands run in this process (``cli`` in conftest.py); spies on the public step and training
functions check that each number comes from what it claims to time."""

from __future__ import annotations

import inspect
import json
import statistics
import time
from pathlib import Path

import pytest

from warpduel.world import DuelWorld


def _spy_timing(monkeypatch):
    """The order of every DuelWorld.raw_step / DuelWorld.step call and of the device syncs that
    open and close the benchmark's timed blocks (with the time each sync returned)."""
    import warp as wp

    log = []
    for name in ("raw_step", "step"):
        original = getattr(DuelWorld, name)

        def spied(self, *a, _original=original, _name=name, **k):
            log.append((_name, None))
            return _original(self, *a, **k)

        monkeypatch.setattr(DuelWorld, name, spied)
    synchronize = wp.synchronize_device

    def sync(*a, **k):
        synchronize(*a, **k)
        log.append(("sync", time.perf_counter()))

    monkeypatch.setattr(wp, "synchronize_device", sync)
    return log


def test_bench_json_one_player_worlds(cli, monkeypatch):
    from warpduel.bench import bench_one

    log = _spy_timing(monkeypatch)
    out = cli("bench", "--worlds", "1", "--players", "1", "--steps", "2", "--device", "cpu", "--json")
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout.strip().splitlines()[-1])
    assert row["players"] == 1 and row["worlds"] == 1 and row["steps"] == 2
    assert row["raw_steps_per_s"] > 0 and row["env_steps_per_s"] > 0
    assert abs(row["ratio"] - row["env_steps_per_s"] / row["raw_steps_per_s"]) < 1e-9
    # (how the two rates compare is the benchmark's finding, not a test's: timed on a busy
    # machine a 2-step block says little, and the suite must not fail by chance)
    assert row["ratio"] > 0, row
    # warm-up steps of both kinds, then per repeat one timed block of --steps raw steps and one of
    # --steps env steps, each between two device syncs
    params = inspect.signature(bench_one).parameters  # the CLI leaves both at their defaults
    warmup, repeats = params["warmup"].default, params["repeats"].default
    syncs = [i for i, (kind, _) in enumerate(log) if kind == "sync"]
    assert len(syncs) == 2 * 2 * repeats
    assert [kind for kind, _ in log[:syncs[0]]] == ["raw_step", "step"] * warmup
    blocks = {"raw_step": [], "step": []}
    for a, b in zip(syncs[::2], syncs[1::2]):
        inside = [kind for kind, _ in log[a + 1:b]]
        assert len(inside) == row["steps"] and len(set(inside)) == 1, inside  # one kind per block
        blocks[inside[0]].append(log[b][1] - log[a][1])
    assert len(blocks["raw_step"]) == len(blocks["step"]) == repeats
    # each rate is worlds × steps over the fastest block of its own kind
    for kind, key in (("raw_step", "raw_steps_per_s"), ("step", "env_steps_per_s")):
        assert row[key] == pytest.approx(row["worlds"] * row["steps"] / min(blocks[kind]), rel=0.02), kind


def test_bench_rejects_three_players(cli):
    out = cli("bench", "--players", "3", "--device", "cpu")
    assert out.returncode == 2 and "--players" in out.stdout + out.stderr and "Traceback" not in out.stderr


def test_bench_train_prints_samples_raw_rate_and_ratio_per_stage(cli, monkeypatch):
    import warpduel.pretrain
    import warpduel.transfer

    runs = {}  # stage -> (config, metrics of every iteration)

    def spy(stage, train):
        def wrapped(cfg, run_dir, **kw):
            rows = []
            shown = kw.get("on_iteration")
            kw["on_iteration"] = lambda i, m: (rows.append(dict(m)), shown and shown(i, m))
            runs[stage] = (cfg, rows)
            return train(cfg, run_dir, **kw)
        return wrapped

    monkeypatch.setattr(warpduel.pretrain, "pretrain", spy("pretrain", warpduel.pretrain.pretrain))
    monkeypatch.setattr(warpduel.transfer, "transfer", spy("transfer", warpduel.transfer.transfer))
    import warpduel.bench

    raw_physics = []  # the physics each raw step was timed at
    bench_one = warpduel.bench.bench_one
    monkeypatch.setattr(warpduel.bench, "bench_one",
                        lambda *a, sim, **k: (raw_physics.append(sim.physics_hz), bench_one(*a, sim=sim, **k))[1])
    out = cli("bench", "--train", "--sport", "boxing", "--worlds", "2", "--iterations", "1", "--device", "cpu",
              "--json")
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.strip().splitlines()]
    assert [r["stage"] for r in rows] == ["pretrain", "transfer"]
    for r, players in zip(rows, (1, 2)):
        assert r["sport"] == "boxing" and r["worlds"] == 2 and r["players"] == players and r["iterations"] == 1
        assert r["samples_per_s"] > 0 and r["raw_steps_per_s"] > 0
        assert abs(r["world_steps_per_s"] - r["samples_per_s"] / players) < 1e-6
        assert abs(r["ratio"] - r["world_steps_per_s"] / r["raw_steps_per_s"]) < 1e-9
        assert r["ratio"] > 0, r
        # a real training ran: one warm-up iteration, the timed ones, then as many timed by phase
        cfg, metrics = runs[r["stage"]]
        assert cfg.worlds == 2 and cfg.iterations == 2 * r["iterations"] + 1 == len(metrics)
        assert metrics[-1]["samples"] == cfg.iterations * cfg.worlds * players * cfg.ppo.steps_per_env
        # samples/s is the timed iterations' median: the warm-up (compiles) and the phased ones left out
        timed = metrics[1:1 + r["iterations"]]
        assert r["samples_per_s"] == pytest.approx(statistics.median(m["samples_per_s"] for m in timed))
        # the raw step again, on the trained worlds at their rollout's states, and its ratio
        assert r["raw_rollout_steps_per_s"] > 0
        assert abs(r["ratio_rollout"] - r["world_steps_per_s"] / r["raw_rollout_steps_per_s"]) < 1e-9
        # the phases of the phased iteration: every one ran, and they cover the whole iteration (the
        # span they time also holds its metrics row and checkpoint, so on a busy machine it is longer)
        phases = r["phases"]
        assert set(phases) == {"physics", "env", "policy", "bookkeeping", "update", "other"}
        assert all(v >= 0 for v in phases.values()) and all(phases[k] > 0 for k in ("physics", "env", "policy", "update"))
        phased = metrics[-1]
        iteration_s = players * cfg.worlds * cfg.ppo.steps_per_env / phased["samples_per_s"]
        assert sum(phases.values()) >= 0.95 * iteration_s, (phases, iteration_s)
        assert phases["update"] == pytest.approx(phased["update_s"], rel=0.25)
        assert sum(r["phase_shares"].values()) == pytest.approx(1.0)
    # each stage's raw step at the physics it trained under: the shipped boxing decoder's for the
    # transfer (what it recorded), the default for the pretraining
    from warpduel.config import dynamics_of
    from warpduel.players import read_decoder

    shipped = dynamics_of(read_decoder(Path(__file__).parents[1] / "assets" / "policies" / "boxing_imitation.pt")
                          ["meta"])["physics_hz"]
    trained = [runs[r["stage"]][0].sim.physics_hz for r in rows]
    assert raw_physics == trained == [r["physics_hz"] for r in rows] == [240, shipped]


def test_bench_train_rejects_zero_iterations(cli):
    out = cli("bench", "--train", "--iterations", "0", "--device", "cpu")
    assert out.returncode == 2 and "--iterations" in out.stdout + out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("args, says", [
    (["--players", "1"], "--players would be ignored"),
    (["--steps", "7"], "--steps would be ignored"),
    (["--set", "sport.ground_friction=0.7"], "sport.… settings would be ignored"),
    (["--set", "sim.physics_hz=120"], "learnt under other physics"),  # the transfer's decoder: before the pretraining
])
def test_bench_train_refuses_what_it_would_ignore_or_fail_on_later(args, says, cli):
    out = cli("bench", "--train", "--worlds", "2", "--iterations", "1", "--device", "cpu", *args)
    assert out.returncode == 2 and says in out.stdout + out.stderr and "Traceback" not in out.stderr, out.stderr
    assert "pretrain" not in out.stdout  # no stage ran


def test_bench_train_stages_times_the_pretraining_alone_at_physics_a_transfer_would_refuse(cli):
    # a transfer would refuse these solver limits (its decoder learnt under others): pretrain alone runs them
    out = cli("bench", "--train", "--stages", "pretrain", "--worlds", "2", "--iterations", "1", "--device", "cpu",
              "--json", "--set", "sim.iterations=10", "--set", "sim.ls_iterations=5")
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.strip().splitlines()]
    assert [r["stage"] for r in rows] == ["pretrain"] and rows[0]["samples_per_s"] > 0


@pytest.mark.parametrize("args, says", [
    (["--train", "--stages", "pretrain,bouts"], "--stages takes pretrain and/or transfer"),
    (["--stages", "pretrain"], "add --train"),
])
def test_bench_stages_refuses_unknown_stages_and_needs_train(args, says, cli):
    out = cli("bench", "--worlds", "2", "--device", "cpu", *args)
    assert out.returncode == 2 and says in out.stdout + out.stderr and "Traceback" not in out.stderr, out.stderr

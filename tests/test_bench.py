"""`warpduel bench` runs on the CPU at a tiny size and reports both rates and their ratio."""

from __future__ import annotations

import json
import subprocess
import sys


def test_bench_json_one_player_worlds():
    out = subprocess.run([sys.executable, "-m", "warpduel.cli", "bench", "--worlds", "1", "--players", "1",
                          "--steps", "1", "--device", "cpu", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout.strip().splitlines()[-1])
    assert row["players"] == 1 and row["worlds"] == 1
    assert row["raw_steps_per_s"] > 0 and row["env_steps_per_s"] > 0
    assert abs(row["ratio"] - row["env_steps_per_s"] / row["raw_steps_per_s"]) < 1e-9


def test_bench_rejects_three_players():
    out = subprocess.run([sys.executable, "-m", "warpduel.cli", "bench", "--players", "3", "--device", "cpu"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "--players" in out.stdout + out.stderr and "Traceback" not in out.stderr


def test_bench_train_prints_samples_raw_rate_and_ratio_per_stage():
    out = subprocess.run([sys.executable, "-m", "warpduel.cli", "bench", "--train", "--sport", "fencing",
                          "--worlds", "2", "--iterations", "1", "--device", "cpu", "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.strip().splitlines()]
    assert [r["stage"] for r in rows] == ["pretrain", "transfer"]
    for r, players in zip(rows, (1, 2)):
        assert r["sport"] == "fencing" and r["worlds"] == 2 and r["players"] == players
        assert r["samples_per_s"] > 0 and r["raw_steps_per_s"] > 0
        assert abs(r["world_steps_per_s"] - r["samples_per_s"] / players) < 1e-6
        assert abs(r["ratio"] - r["world_steps_per_s"] / r["raw_steps_per_s"]) < 1e-9


def test_bench_train_rejects_zero_iterations():
    out = subprocess.run([sys.executable, "-m", "warpduel.cli", "bench", "--train", "--iterations", "0",
                          "--device", "cpu"], capture_output=True, text=True)
    assert out.returncode == 2 and "--iterations" in out.stdout + out.stderr and "Traceback" not in out.stderr

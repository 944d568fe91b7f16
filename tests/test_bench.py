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

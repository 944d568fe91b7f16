#!/usr/bin/env bash
# One GPU call: checks, then the benchmark sizes, both contact paths. Results to $OUT.
set -uo pipefail
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
python3 bench/gpu_check.py 2>&1 | tee "$OUT/gpu_check.jsonl"
python3 -m warpduel.cli bench --sport boxing --worlds 1024,4096,8192 --json 2>&1 | tee "$OUT/bench_boxing.jsonl"
python3 -m warpduel.cli bench --sport fencing --worlds 4096 --json 2>&1 | tee "$OUT/bench_fencing.jsonl"
python3 -m warpduel.cli bench --sport boxing --worlds 4096 --json --set sim.use_mujoco_contacts=false 2>&1 | tee "$OUT/bench_boxing_newton_contacts.jsonl"

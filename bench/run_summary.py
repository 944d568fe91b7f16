"""Print a training run's progress compactly (for GPU logs): every k-th iteration, the first
iteration reaching the issue's targets, and the last one.

    python3 bench/run_summary.py RUN_DIR [--every 10] [--reward 0.6] [--episode-s 10]
"""

from __future__ import annotations

import argparse
import json
import math

from warpduel.learn.rundir import read_metrics

KEYS = ("iteration", "samples", "train_time_s", "samples_per_s", "mean_reward", "episode_length", "lr", "approx_kl")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--reward", type=float, default=0.6)
    ap.add_argument("--episode-s", type=float, default=10.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--keys", default="")
    args = ap.parse_args()
    # null (strict JSON's undefined) and an older log's NaN: not a number to compare or print
    rows = [{k: v for k, v in r.items() if not (v is None or (isinstance(v, float) and math.isnan(v)))}
            for r in read_metrics(args.run_dir)]
    keys = KEYS + tuple(k for k in args.keys.split(",") if k)
    for r in rows:
        if r["iteration"] % args.every == 0 or r is rows[-1]:
            print(json.dumps({k: round(r[k], 4) for k in keys if k in r and isinstance(r[k], (int, float))}))
    hit = next((r for r in rows if r.get("mean_reward", 0) >= args.reward
                and r.get("episode_length", 0) >= args.episode_s * args.fps), None)
    best = max(rows, key=lambda r: r.get("mean_reward", -math.inf), default=None)
    print(json.dumps({"target_reached": hit is not None,
                      "target_iteration": hit and hit["iteration"], "target_train_time_s": hit and hit["train_time_s"],
                      "best_reward": best and best.get("mean_reward"), "best_iteration": best and best["iteration"]}))


if __name__ == "__main__":
    main()

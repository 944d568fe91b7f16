"""Bout statistics of a run's kept players, red vs blue of each kept iteration, all in one env.

    python3 bench/kept_players_bouts.py RUN_DIR [--sport boxing] [--bouts 32] [--seed 4242] [--duration 20]

Every kept iteration (``RUN/checkpoints/players/ITERATION/``, ``--set keep_players_every=N`` in
training) plays ``--bouts`` bouts of its red against its blue (or its shared policy against itself)
from the official distance, mean action, weights rounded as shipped (``--float32``: not), all
iterations' bouts in parallel worlds of one env; prints
one JSON object per iteration with the statistics of `bench/bout_stats.py`. For choosing a run's
players on a selection seed before the milestone seeds judge them (the in-training evaluation plays
few bouts: docs/training.md#bouts-inside-training-not-in-the-paper).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--sport", default="boxing")
    ap.add_argument("--bouts", type=int, default=32)
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--min-iteration", type=int, default=0)
    ap.add_argument("--float32", action="store_true",
                    help="play the kept weights as they are, not rounded as a shipped float16 file's")
    args = ap.parse_args()

    from warpduel.bout import load_player, run_bouts
    from warpduel.bout_stats import summarize
    from warpduel.learn.rundir import KEPT_PLAYERS
    from warpduel.player_specs import expand

    kept: dict[int, dict[str, str]] = {}  # iteration -> seat -> player file, as `warpduel eval` finds them
    for spec, name in expand([str(Path(args.run) / "checkpoints" / KEPT_PLAYERS)]):
        seat, iteration = name.rsplit("@", 1)
        kept.setdefault(int(iteration), {})[seat] = spec
    iterations = sorted(it for it in kept if it >= args.min_iteration)
    players, pairs, owner = [], [], []
    for it in iterations:
        files = kept[it]
        red, blue = (files["shared"], files["shared"]) if "shared" in files else (files["red"], files["blue"])
        i = len(players)
        players += [load_player(str(red), args.sport, f"red@{it}"), load_player(str(blue), args.sport, f"blue@{it}")]
        pairs += [(i, i + 1)] * args.bouts
        owner += [it] * args.bouts
    from warpduel.ship import played_as_shipped

    # judged as the files that would ship (python -m warpduel.ship rounds the weights to float16)
    rounded = contextlib.nullcontext() if args.float32 else played_as_shipped([p.policy for p in players])
    with rounded:
        run = run_bouts(args.sport, players, pairs, duration=args.duration, seed=args.seed)
    for it in iterations:
        rows = [{"sport": args.sport, **b.as_dict()} for b, o in zip(run.bouts, owner) if o == it]
        print(json.dumps({"iteration": it, "seed": args.seed, **summarize(rows)}), flush=True)


if __name__ == "__main__":
    main()

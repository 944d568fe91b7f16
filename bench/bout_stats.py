"""Summarise `warpduel fight --json` bouts (one JSON object per line on stdin) as the issue's
evaluation statistics: decisive share, why bouts ended, damage landed per minute, touches, falls,
how close the players came.

    warpduel fight --sport boxing --bouts 100 --json | python3 bench/bout_stats.py
"""

from __future__ import annotations

import collections
import json
import sys


def summarize(bouts: list[dict]) -> dict:
    n = len(bouts)
    first = bouts[0] if bouts else {}
    reasons = collections.Counter(r for b in bouts for r in set(b["reasons"]))
    minutes = sum(b["end_s"] for b in bouts) / 60.0
    damage = sum(sum(b["damage"]) for b in bouts)
    touches = sum(len(t) for b in bouts for t in b["touches"])
    return {
        "sport": bouts[0]["sport"] if bouts else None,
        "bouts": n,
        "red": bouts[0]["red"] if bouts else None, "blue": bouts[0]["blue"] if bouts else None,
        "red_wins": sum(b["winner"] == "red" for b in bouts) / max(n, 1),
        "blue_wins": sum(b["winner"] == "blue" for b in bouts) / max(n, 1),
        "decisive_share": sum(b["winner"] in ("red", "blue") for b in bouts) / max(n, 1),
        # share of bouts that ended for each reason; one bout can end for two (a fall on the last step)
        "ended_by": {k: v / n for k, v in sorted(reasons.items())},
        "mean_bout_s": minutes * 60.0 / max(n, 1),
        # both players together; fencing touches carry contact forces too, but no damage
        "damage_per_minute": damage / max(minutes, 1e-9) if first.get("sport") == "boxing" else None,
        # the boxing milestone: share of bouts in which any damage was landed
        "damage_share": sum(sum(b["damage"]) > 0 for b in bouts) / max(n, 1) if first.get("sport") == "boxing" else None,
        "touches_per_bout": touches / max(n, 1),
        "fall_share": sum(any(b["fell"]) for b in bouts) / max(n, 1),
        "falls_per_bout": sum(sum(b["fell"]) for b in bouts) / max(n, 1),
        # did they meet: the closest the two roots came, and the share of bouts they came within 1.5 m
        "mean_closest_m": sum(b["closest_m"] for b in bouts) / max(n, 1) if "closest_m" in first else None,
        "met_share": sum(b["closest_m"] < 1.5 for b in bouts) / max(n, 1) if "closest_m" in first else None,
    }


if __name__ == "__main__":
    rows = [json.loads(line) for line in sys.stdin if line.strip().startswith("{")]
    print(json.dumps(summarize(rows)))

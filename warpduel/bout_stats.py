"""The issue's evaluation statistics of a set of bouts: decisive share, why bouts ended, damage
landed, touches, falls, how close the players came. One function for ``bench/bout_stats.py``
(`warpduel fight --json` rows on stdin) and the evaluation inside training
(:mod:`warpduel.learn.bout_eval`), so both report the same numbers.
"""

from __future__ import annotations

import collections


def _scored_by(sport: str | None, bouts: list[dict]) -> str | None:
    from warpduel import sports

    if sport in sports.names():
        return sports.get(sport).scored_by
    # a sport this process has not registered (a plugin's rows): scored by damage where any landed
    return "damage" if any(sum(b["damage"]) > 0 for b in bouts) else None


def summarize(bouts: list[dict]) -> dict:
    """``bouts``: :meth:`warpduel.bout.BoutResult.as_dict` rows, each with its ``sport``."""
    n = len(bouts)
    share = (lambda count: count / n) if n else (lambda count: 0.0)
    first = bouts[0] if bouts else {}
    damage_sport = _scored_by(first.get("sport"), bouts) == "damage"
    reasons = collections.Counter(r for b in bouts for r in set(b["reasons"]))
    minutes = sum(b["end_s"] for b in bouts) / 60.0
    damage = sum(sum(b["damage"]) for b in bouts)
    touches = sum(len(t) for b in bouts for t in b["touches"])
    return {
        "sport": first.get("sport"),
        "bouts": n,
        "red": first.get("red"), "blue": first.get("blue"),
        "red_wins": share(sum(b["winner"] == "red" for b in bouts)),
        "blue_wins": share(sum(b["winner"] == "blue" for b in bouts)),
        "draw_share": share(sum(b["winner"] == "draw" for b in bouts)),
        "decisive_share": share(sum(b["winner"] in ("red", "blue") for b in bouts)),
        # share of bouts that ended for each reason; one bout can end for two (a fall on the last step)
        "ended_by": {k: v / n for k, v in sorted(reasons.items())},
        "mean_bout_s": minutes * 60.0 / max(n, 1),
        # both players together; fencing touches carry contact forces too, but no damage
        "damage_per_minute": damage / max(minutes, 1e-9) if damage_sport else None,
        # the boxing milestone: share of bouts in which any damage was landed
        "damage_share": share(sum(sum(b["damage"]) > 0 for b in bouts)) if damage_sport else None,
        "touches_per_bout": touches / max(n, 1),
        "fall_share": share(sum(any(b["fell"]) for b in bouts)),
        "falls_per_bout": sum(sum(b["fell"]) for b in bouts) / max(n, 1),
        "out_share": share(reasons.get("out_of_arena", 0)),
        # did they meet: the closest the two roots came, and the share of bouts they came within 1.5 m
        "mean_closest_m": sum(b["closest_m"] for b in bouts) / max(n, 1) if "closest_m" in first else None,
        "met_share": share(sum(b["closest_m"] < 1.5 for b in bouts)) if "closest_m" in first else None,
    }

"""Summarise `warpduel fight --json` bouts (one JSON object per line on stdin) as the issue's
evaluation statistics: decisive share, why bouts ended, damage landed per minute, touches, falls,
how close the players came (warpduel/bout_stats.py, which training's evaluation uses too).

    warpduel fight --sport boxing --bouts 100 --json | python3 bench/bout_stats.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

# run from a checkout with any python3 (the numbers need no simulator): the package beside this folder
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from warpduel.bout_stats import summarize

__all__ = ["summarize"]

if __name__ == "__main__":
    rows = [json.loads(line) for line in sys.stdin if line.strip().startswith("{")]
    print(json.dumps(summarize(rows)))

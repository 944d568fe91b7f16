"""Feet probe (issue 40): MuJoCo geom margin MARGIN (env, metres) on the foot geoms, set on the CPU
solver's MuJoCo model after Newton built it (Newton zeroes authored margins under NATIVECCD), then
bench/bout_floor_clearance.py's arguments (or `warpduel` with FIGHT=1)."""
import os
import runpy
import sys
from pathlib import Path

import warpduel.mujoco_c as MC


def add_foot_margin(margin: float) -> None:
    orig = MC.MujocoCBatch._check_geom_names

    def check(self, m, labels):
        orig(self, m, labels)
        feet = [g for g in range(m.ngeom) if "foot" in m.geom(g).name]
        m.geom_margin[feet] = margin
        print(f"margin {margin} on {len(feet)} foot geoms", file=sys.stderr)

    MC.MujocoCBatch._check_geom_names = check


if __name__ == "__main__":
    add_foot_margin(float(os.environ.get("MARGIN", "0")))
    if os.environ.get("FIGHT"):
        from warpduel.cli.main import run
        sys.argv = ["warpduel"] + sys.argv[1:]
        run()
    else:
        sys.argv = ["bout_floor_clearance.py"] + sys.argv[1:]
        runpy.run_path(str(Path(__file__).resolve().parents[2] / "bout_floor_clearance.py"), run_name="__main__")

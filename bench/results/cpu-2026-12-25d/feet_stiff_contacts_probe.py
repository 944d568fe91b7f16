"""Feet probe (issue 40): the ground plane's and the foot shapes' contacts at time constant TC (env,
seconds; damping ratio 1; FEET=0: the ground only), then bench/bout_floor_clearance.py's arguments.

    TC=0.0085 python3 feet_stiff_contacts_probe.py fencing --bouts 4 --duration 5 --seed 777
"""
import os
import runpy
import sys
from pathlib import Path

import warpduel.world as W


def stiffen_foot_contacts(tc: float, feet: bool = True) -> None:
    """Patch DuelWorld._scene so that its model's ground (and feet) get ke = 1/tc², kd = 2/tc before
    the solver is built (Newton turns ke / kd into MuJoCo's solref: time constant tc, ratio 1)."""
    orig = W.DuelWorld._scene

    def _scene(self, newton, worlds):
        model = orig(self, newton, worlds)
        if tc > 0:
            foot = tuple(self.character.role_shapes["foot"])
            idx = [i for i, label in enumerate(model.shape_label)
                   if label == "ground_plane" or (feet and label.endswith(foot))]
            ke = model.shape_material_ke.numpy()
            kd = model.shape_material_kd.numpy()
            ke[idx] = 1.0 / tc**2
            kd[idx] = 2.0 / tc
            model.shape_material_ke.assign(ke)
            model.shape_material_kd.assign(kd)
        return model

    W.DuelWorld._scene = _scene


if __name__ == "__main__":
    stiffen_foot_contacts(float(os.environ.get("TC", "0")), os.environ.get("FEET", "1") == "1")
    sys.argv = ["bout_floor_clearance.py"] + sys.argv[1:]
    runpy.run_path(str(Path(__file__).resolve().parents[2] / "bout_floor_clearance.py"), run_name="__main__")

"""Feet probe: stiffer foot-ground contacts (TC env var, seconds
FEET=1 also the foot shapes), then bout_floor_clearance."""
import os
import runpy
import sys
import warpduel.world as W

TC = float(os.environ.get("TC", "0"))
FEET = os.environ.get("FEET", "1") == "1"
orig = W.DuelWorld._scene

def _scene(self, newton, worlds):
    model = orig(self, newton, worlds)
    if TC > 0:
        labels = list(model.shape_label)
        feet = tuple(self.character.role_shapes["foot"])
        idx = [i for i, l in enumerate(labels) if l == "ground_plane" or (FEET and l.endswith(feet))]
        ke = model.shape_material_ke.numpy()
        kd = model.shape_material_kd.numpy()
        ke[idx] = 1.0 / TC**2
        kd[idx] = 2.0 / TC
        model.shape_material_ke.assign(ke)
        model.shape_material_kd.assign(kd)
        if not getattr(W, "_said", False):
            print(f"# TC {TC}: {len(idx)} shapes", file=sys.stderr)
            W._said = True
    return model

W.DuelWorld._scene = _scene
sys.argv = ["bout_floor_clearance.py"] + sys.argv[1:]
runpy.run_path("/work/main/bench/bout_floor_clearance.py", run_name="__main__")

"""warpduel CLI with stiffer foot-ground contacts (TC env var)."""
import os
import sys
import warpduel.world as W
TC = float(os.environ.get("TC", "0"))
orig = W.DuelWorld._scene
def _scene(self, newton, worlds):
    model = orig(self, newton, worlds)
    if TC > 0:
        feet = tuple(self.character.role_shapes["foot"])
        idx = [i for i, l in enumerate(model.shape_label) if l == "ground_plane" or l.endswith(feet)]
        ke = model.shape_material_ke.numpy()
        kd = model.shape_material_kd.numpy()
        ke[idx] = 1.0 / TC**2
        kd[idx] = 2.0 / TC
        model.shape_material_ke.assign(ke)
        model.shape_material_kd.assign(kd)
    return model
W.DuelWorld._scene = _scene
from warpduel.cli.main import run
sys.argv = ["warpduel"] + sys.argv[1:]
run()

import os, sys, json, time
import newton
orig = newton.solvers.SolverMuJoCo.__init__
INTEG = os.environ.get("INTEG", "implicitfast")
def patched(self, *a, **k):
    k.setdefault("integrator", INTEG)
    orig(self, *a, **k)
newton.solvers.SolverMuJoCo.__init__ = patched
sys.path.insert(0, "bench")
import physics_settings as ps
from warpduel.config import SimConfig
sim = SimConfig(physics_hz=int(os.environ.get("HZ", 240)))
out = {"integrator": INTEG, "hz": sim.physics_hz}
t = time.time()
out["track_boxing"] = ps.tracking("boxing", sim, "cpu")
out["track_fencing"] = ps.tracking("fencing", sim, "cpu")
print(json.dumps(out), flush=True)
out["stand"] = ps.stand(sim, "cpu")
out["jab"] = ps.strike(ps.BOXING, "l", 0.21, ps.PUNCH, sim, "cpu")
out["lunge"] = ps.strike(ps.FENCING, "r", -0.21, ps.THRUST, sim, "cpu")
out["nonfinite"] = ps.stability(sim, "cpu", 32, 15.0)
out["raw"] = ps.raw_rate(sim, "cpu", 64)
w = ps._world(ps.BOXING, sim, "cpu")
m = w.batch.mj_model if getattr(w, "batch", None) is not None and hasattr(w.batch, "mj_model") else getattr(w, "mj_model", None)
if m is not None:
    print("integrator", m.opt.integrator, "damping>0", int((m.dof_damping > 0).sum()), "nv", m.nv, "gainprm", m.actuator_gainprm[:2, 0], "biasprm", m.actuator_biasprm[:2, :3])
out["s"] = time.time() - t
print(json.dumps(out), flush=True)

"""bench/physics_settings.py's row under another MuJoCo integrator (SimConfig has no such setting:
Newton's SolverMuJoCo is given ``integrator=`` here), plus how many dofs have damping (Euler refactors
the mass matrix only for those).
    INTEG=euler|implicitfast python3 bench/results/cpu-2026-12-24/integrator_try.py"""
import json
import os
import sys

import newton

INTEG = os.environ.get("INTEG", "implicitfast")
_init = newton.solvers.SolverMuJoCo.__init__


def _with_integrator(self, *a, **k):
    k.setdefault("integrator", INTEG)
    _init(self, *a, **k)


newton.solvers.SolverMuJoCo.__init__ = _with_integrator
sys.path.insert(0, "bench")
import physics_settings as ps
from warpduel.config import SimConfig

sim = SimConfig(physics_hz=int(os.environ.get("HZ", 240)))
m = ps._world(ps.BOXING, sim, "cpu").batch.mj_model  # MuJoCo's C library: the CPU default
row = {"integrator": INTEG, "physics_hz": sim.physics_hz, "model_integrator": int(m.opt.integrator),
       "damped_dofs": int((m.dof_damping > 0).sum()), "nv": int(m.nv)}
row.update(ps.measure(sim, "cpu", stability_worlds=32, stability_seconds=15.0))
print(json.dumps(row), flush=True)

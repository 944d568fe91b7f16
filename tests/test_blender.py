"""A bout's USD in Blender (the bpy wheel): it plays in real time at Blender's own 24 fps.

Blender's USD importer maps time code k to frame k and never changes the scene's frame rate, so
this checks what a Blender user sees: the frame range covers the bout's seconds at 24 fps and a
link's pose at frame k is the recorded pose at k / 24 s. bpy bundles its own USD, so it runs in a
subprocess: the interpreter in ``WARPDUEL_BPY_PYTHON``, else this one if it has bpy (PyPI's bpy
wheels need one exact Python version: ``pip install bpy`` into such an environment).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

BLENDER_SCRIPT = textwrap.dedent("""
    import json, sys, bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=sys.argv[1])
    scene = bpy.context.scene
    # red's root link (Blender names objects by prim name: both players have a "root")
    root = next(o for o in scene.objects if any(getattr(c, "object_path", "") == "/World/Red/root" for c in o.constraints))
    out = {"fps": scene.render.fps / scene.render.fps_base, "start": scene.frame_start, "end": scene.frame_end, "at": {}}
    for frame in (0, 12, 24):
        scene.frame_set(frame)
        out["at"][frame] = list(root.matrix_world.translation)
    print("RESULT " + json.dumps(out))
""")


def _bpy_python() -> str | None:
    for python in (os.environ.get("WARPDUEL_BPY_PYTHON"), sys.executable):
        if python and subprocess.run([python, "-c", "import bpy"], capture_output=True, timeout=120).returncode == 0:
            return python
    return None


def test_blender_plays_a_bout_in_real_time(tmp_path, cli):
    python = _bpy_python()
    if python is None:
        pytest.skip("no Python with bpy here (pip install bpy into a Python it supports, then set WARPDUEL_BPY_PYTHON)")
    usd = tmp_path / "bout.usd"
    out = cli("fight", "--sport", "boxing", "--duration", "1.0", "--seed", "3", "--device", "cpu", "--export", str(usd))
    assert out.returncode == 0, out.stderr
    script = tmp_path / "probe.py"
    script.write_text(BLENDER_SCRIPT)
    run = subprocess.run([python, str(script), str(usd)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    got = json.loads(next(line for line in run.stdout.splitlines() if line.startswith("RESULT "))[7:])
    assert got["fps"] == 24  # Blender's own rate: the importer leaves it
    assert (got["start"], got["end"]) == (0, 24)  # the bout's 1 s at 24 frames a second

    from pxr import Usd

    # what the exporter wrote for the recorded 30 Hz frame at Blender frame k's time, k / 24 s: frame 1.25 k
    stage = Usd.Stage.Open(str(usd))
    translate = stage.GetPrimAtPath("/World/Red/root").GetAttribute("xformOp:translate")
    samples = translate.GetTimeSamples()
    assert len(samples) == 31
    for frame, where in got["at"].items():
        recorded = translate.Get(samples[int(frame) * 30 // 24])
        np.testing.assert_allclose(where, list(recorded), atol=1e-4)

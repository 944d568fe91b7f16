"""Two habits of a tool run from its checkout: the README's commands leave nothing for `git status`
to show, and a CPU machine hears nothing about a missing CUDA driver."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def _readme_outputs() -> set[str]:
    """The files the README's commands write: --export / --preview / -o FILE, with the files an
    export writes beside its own (a BVH per player, the page of a viser recording)."""
    text = (ROOT / "README.md").read_text()
    names = set()
    for m in re.finditer(r"(?:--export|--preview|-o)\s+([\w./|-]+)", text):
        for name in m.group(1).rstrip(".`]").split("|"):
            if "." in Path(name).name and "/" not in name:
                names.add(name)
    for name in list(names):
        stem, suffix = name.rsplit(".", 1)
        if suffix == "bvh":
            names |= {f"{stem}_red.bvh", f"{stem}_blue.bvh"}
        if suffix == "viser":
            names.add(f"{stem}.html")
    return names


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_what_the_readme_commands_write_in_the_checkout_is_ignored():
    names = _readme_outputs()
    assert {"bout.usd", "bout.bvh", "bout_red.bvh", "bout.html", "curves.png"} <= names, names
    shown = [n for n in sorted(names)
             if subprocess.run(["git", "check-ignore", "-q", n], cwd=ROOT).returncode != 0]
    assert not shown, f"git status would show {shown}"


def test_a_cpu_machine_hears_nothing_about_a_cuda_driver():
    import warpduel.kernels as kernels

    if not sys.platform.startswith("linux") or kernels._cuda_driver_loadable():
        pytest.skip("a CUDA driver loads here: Warp initialises and reports as usual")
    code = "import os, warpduel.kernels, warp as wp; wp.get_devices(); os.write(2, b'stderr still works')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "CUDA driver" not in out.stderr and "stderr still works" in out.stderr

"""A full disk while writing a bout's files or its results: one line naming what could not be
written, the bouts' outcome still printed, nothing half-written left behind. The disk "fills up"
in a child process as its bouts end (RLIMIT_FSIZE set as the recording is taken: writes past 1 KiB
fail with EFBIG, as they would with ENOSPC), so Warp's kernel cache is written as usual before."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
FULL_AT = 1024


def _warpduel_on_a_full_disk(args: list[str], stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    script = ("import resource, signal, sys\n"
              "import warpduel.bout as bout\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              "recording = bout.bout_recording\n"
              "def disk_full_from_here(*a, **k):\n"
              f"    resource.setrlimit(resource.RLIMIT_FSIZE, ({FULL_AT}, resource.RLIM_INFINITY))\n"
              "    return recording(*a, **k)\n"
              "bout.bout_recording = disk_full_from_here\n"
              f"sys.argv = ['warpduel', *{args!r}]\n"
              "from warpduel.cli.main import run\n"
              "run()\n")
    return subprocess.run([sys.executable, "-c", script], stdout=stdout, stderr=subprocess.PIPE, text=True,
                          cwd=ROOT, timeout=300)


BOUT = ["fight", "--red", "random", "--blue", "random", "--duration", "2", "--device", "cpu"]


@pytest.mark.parametrize("name", ["bout.usda", "bout.bvh"])
def test_an_export_that_does_not_fit_is_one_line_after_the_scoreboard(tmp_path, name):
    out = _warpduel_on_a_full_disk(BOUT + ["--export", str(tmp_path / name)])
    assert out.returncode == 2, out.stderr[-2000:]
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    # the OS's reason: ENOSPC on a full disk, EFBIG under this test's limit (USD says neither: its own words)
    assert len(lines) == 1 and "warpduel error:" in lines[0], lines[:5]
    assert any(why in lines[0] for why in ("no space left on device", "file too large")), lines[0]
    assert "warpduel fight — boxing" in out.stdout  # the outcome of the bout is not lost
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no half file, no half pair, no temporary


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full on this system")
def test_results_to_a_full_disk_are_one_line():
    with open("/dev/full", "w") as full:
        out = _warpduel_on_a_full_disk(BOUT[:6] + ["0.5", "--device", "cpu", "--json"], stdout=full)
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert lines == ["warpduel error: writing the output: no space left on device"], lines[:5]


def test_an_export_its_disk_cannot_take_is_refused_before_the_bout(tmp_path, monkeypatch, cli):
    """The free-space figure is faked (a test may not fill a real disk); the size asked for is the
    exporters' own estimate, checked against real exports below."""
    from collections import namedtuple

    import warpduel.atomic as atomic

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(atomic.shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 50_000, 50_000))
    out = cli("fight", "--red", "random", "--blue", "random", "--duration", "20", "--device", "cpu",
              "--export", tmp_path / "bout.usda")
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "free on its disk, and a 20 s export needs about" in lines[0], lines
    assert "nothing was run" in lines[0] and "warpduel fight" not in out.stdout  # no bout was played
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["bout.usda", "bout.usdc", "bout.bvh", "bout.viser"])
def test_the_export_estimate_covers_a_real_export_without_asking_for_much_more(tmp_path, name, cli):
    from warpduel.export import export_bytes

    if name.endswith(".viser"):
        pytest.importorskip("viser")
    path = tmp_path / name
    out = cli("fight", "--red", "imitation", "--blue", "imitation", "--duration", "2", "--device", "cpu",
              "--export", path)
    assert out.returncode == 0, out.stderr
    written = sum(p.stat().st_size for p in tmp_path.iterdir())
    estimate = export_bytes(path, 2 * 30 + 1)
    assert written <= estimate <= 3 * written, (written, estimate)

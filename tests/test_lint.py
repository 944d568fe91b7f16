"""The repository passes its own ruff configuration (pyproject.toml, [tool.ruff]): what CI runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-1000:]


def test_a_module_over_420_lines_says_why_at_its_top():
    """Files one concern each (issue 41): a long module states the reason it is not split."""
    out = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, capture_output=True, text=True, check=True)
    long = []
    for name in out.stdout.split():
        if name.startswith("tests/"):
            continue
        lines = (ROOT / name).read_text().splitlines()
        if len(lines) > 420 and not any("Why ~" in line for line in lines[:60]):
            long.append(f"{name} ({len(lines)} lines)")
    assert not long, f"split these, or say why at the top ('(Why ~N lines in one module: ...)'): {long}"

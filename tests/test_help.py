"""`--help` reads at 80 columns: click's plain layout, every line within the width, every option
name whole, no default contradicting the text beside it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
COMMANDS = ["", "fight", "eval", "track", "bench", "plot", "pretrain", "transfer", "motion", "motion inspect",
            "motion import", "motion preview", "campaign", "campaign pack", "campaign players"]


def _help(command: str) -> str:
    env = {**os.environ, "COLUMNS": "80", "TERM": "dumb"}
    out = subprocess.run([sys.executable, "-m", "warpduel.cli", *command.split(), "--help"], capture_output=True,
                         text=True, cwd=ROOT, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def helps() -> dict[str, str]:
    return {c: _help(c) for c in COMMANDS}


def test_help_fits_80_columns_with_whole_option_names(helps):
    for command, text in helps.items():
        long = [line for line in text.splitlines() if len(line) > 80]
        assert not long, (command, long)
        assert "…" not in text and "│" not in text, command  # nothing cut, no boxed panels
        for option in re.findall(r"^\s+(--[a-z][a-z0-9-]*)", text, flags=re.M):
            assert not option.endswith("-"), (command, option)
        # a repeatable option says what one value is (FILE, KEY=VALUE), not its Python type
        assert not re.search(r"--[a-z][a-z0-9-]* <list\[", text), command


def test_a_default_in_the_text_is_not_contradicted(helps):
    # "--steps ... (default: 200 on GPU, 5 on CPU). [default: 0]" said two things
    assert "[default: 0]" not in helps["bench"].split("--steps", 1)[1].split("--", 1)[0]


def test_the_players_provenance_is_printed_whole(cli):
    from warpduel.bout import load_player

    note = load_player(str(ROOT / "assets" / "policies" / "fencing_red.pt"), "fencing").note
    assert len(note) > 150  # what the scoreboard cut at 150 characters with "…"
    out = cli("fight", "--sport", "fencing", "--duration", "0.2", "--device", "cpu")
    assert out.returncode == 0, out.stderr
    assert "…" not in out.stdout
    assert f"red fencing_red: {' '.join(note.split())}" in " ".join(out.stdout.split())

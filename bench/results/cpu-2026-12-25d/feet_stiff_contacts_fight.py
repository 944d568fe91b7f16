"""`warpduel` with the stiffer foot contacts of feet_stiff_contacts_probe.py (TC env, seconds).

    TC=0.0085 python3 feet_stiff_contacts_fight.py fight --sport fencing --bouts 50 --duration 20 --seed 777 --json
"""
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from feet_stiff_contacts_probe import stiffen_foot_contacts  # noqa: E402

from warpduel.cli.main import run  # noqa: E402

stiffen_foot_contacts(float(os.environ.get("TC", "0")))
sys.argv = ["warpduel"] + sys.argv[1:]
run()

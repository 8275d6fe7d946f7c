"""What a finished run leaves in its folder: summary.json, and the pictures.

Kept apart from world/plot.py so that a run drawing no pictures never imports matplotlib.
SWARM_PICTURES=0 in the environment skips the pictures: the test suite sets it (tests/conftest.py),
since matplotlib's import and two figures cost 2-4 CPU s in every world process and only the
tests of the pictures look at them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from world.sim import Arena

PICTURES_ENV = "SWARM_PICTURES"  # "0": summary.json only


def write_run(out: Path, arena: Arena, summary: dict[str, Any]) -> None:
    """summary.json, trajectories.png and snapshots.png of one run."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if os.environ.get(PICTURES_ENV, "1") != "0":
        from world.plot import write_pictures  # matplotlib costs ~1 s to import: only when drawing

        write_pictures(out, arena)

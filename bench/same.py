"""The in-process runs a change to the stepping must leave to the bit: one sha256 per run.

    PYTHONPATH=<tree> .venv/bin/python bench/same.py [--quick]

Per run, the summary (without wall time and speed-up), the arena's state and its
path lengths, hashed: the five paper scenarios with both controllers for 30 s,
swarm-100 for 12 s and swarm-1000 for 1 s. Run it on two trees (`PYTHONPATH`) and
compare the lines; tests/test_batched.py checks the batched step against the put per
robot within one tree. `--quick`: 6 s, 4 s and 1 s. `--together`: six robots step as a
group too (STEP_TOGETHER_MIN 2), so the paper scenarios take the batched step.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import msgspec

from world.local import run_local
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def digest(summary: dict, state: bytes, paths: bytes) -> str:
    s = {k: v for k, v in summary.items() if k not in ("wall_time_s", "speedup")}
    return hashlib.sha256(json.dumps(s, sort_keys=True, default=str).encode() + state + paths).hexdigest()[:16]


def main() -> None:
    quick = "--quick" in sys.argv
    if "--together" in sys.argv:
        from agents import const

        const.STEP_TOGETHER_MIN = 2
    runs = [(p, c, 6.0 if quick else 30.0) for p in sorted((ROOT / "scenarios").glob("paper-*.toml"))
            for c in ("paper", "improved")]
    runs += [(ROOT / "bench" / "scenarios" / "swarm-100.toml", None, 4.0 if quick else 12.0),
             (ROOT / "bench" / "scenarios" / "swarm-1000.toml", None, 1.0)]
    for path, ctrl, limit in runs:
        sc = dataclasses.replace(load_scenario(path), time_limit=limit)
        if ctrl is not None:
            sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name=ctrl))
        s, arena = run_local(sc)
        print(path.stem, ctrl or sc.controller.name, limit, s["steps"],
              digest(s, arena.state.tobytes(), arena.path_length.tobytes()), flush=True)


if __name__ == "__main__":
    main()

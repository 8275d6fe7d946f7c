"""Lockstep over Zenoh is reproducible under load: the same seed N times, every
summary identical to the in-memory run (issue 12).

    nice -n 10 .venv/bin/python bench/repro.py --runs 30 [--scenario FILE] [--seed 5]

A CPU burner (one busy process per core) runs beside every run, so the router,
world and agents are scheduled late and messages interleave differently each
time; the run is identical anyway only if nothing depends on delivery order.
Prints one line per run and the count of runs that differ from the in-memory one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarm.launch import swarm_cmd  # noqa: E402
from world.local import run_local  # noqa: E402
from world.scenario import load_scenario  # noqa: E402

SAME = ("reach_time_s", "path_length_cm", "collisions", "steps", "reflex_steps", "all_reached")
BURN = "import time\nwhile True: pass\n"


def key_figures(summary: dict) -> dict:
    g = {k: v for k, v in summary["gbest"].items() if k != "gbest_delay_sum_s"}
    return {k: summary[k] for k in SAME} | {"gbest": g}


def burners(n: int) -> list[subprocess.Popen[bytes]]:
    return [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(n)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper-1-one-target.toml")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--burners", type=int, default=os.cpu_count() or 2)
    a = ap.parse_args()
    ref = key_figures(run_local(load_scenario(a.scenario, a.seed))[0])
    print(f"in-memory: all reached by {max(t for t in ref['reach_time_s'] if t is not None)} s, {ref['steps']} steps")
    differ = 0
    load = burners(a.burners)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(a.runs):
                out = Path(tmp) / f"run{i}"
                t0 = time.monotonic()
                subprocess.run(swarm_cmd("run", str(a.scenario), "--seed", str(a.seed), "--out", str(out)),
                               check=True, capture_output=True, timeout=600)
                got = key_figures(json.loads((out / "summary.json").read_text()))
                same = got == ref
                differ += not same
                print(f"run {i + 1:2d}: {'same' if same else 'DIFFERS'} ({time.monotonic() - t0:.1f} s wall, "
                      f"load {os.getloadavg()[0]:.1f})", flush=True)
    finally:
        for p in load:
            p.kill()
            p.wait()
    print(f"{a.runs - differ}/{a.runs} runs identical to the in-memory run ({a.burners} CPU burners)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())

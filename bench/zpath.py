"""The Zenoh path, before and after: two source trees interleaved in one run.

    nice -n 10 .venv/bin/python bench/zpath.py --tree before=/tmp/main-tree [--tree queued=/tmp/other]
        [--rounds 2] [--cases 6x1:lockstep:20,...]

Each case (robots x agents per process, lockstep or real time) runs once per
round on each tree (this one is "after"), the order rotated every round so all see the same load;
each run is `swarm.run.run` in a child whose PYTHONPATH is the tree (its own
agent, world and router processes come from that tree). Per run: simulated steps
per wall second (lockstep), frame -> command latency p50/p99, missed (tick,
robot) commands and late ticks (real time), and the CPU seconds of every process
of the run per step. The numpy reference (bench/reference.py, steps per wall
second at the same n) is measured in each round, so each speed is also a ratio.
docs/benchmarks.md "Core" records one run. By hand, with `nice`; never in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
CASES = "6x1:lockstep:20,50x1:lockstep:4,100x25:lockstep:10,1000x250:lockstep:2,100x25:realtime:10,1000x250:realtime:4"


def child(n: int, per: int, clock: str, sim: float) -> dict[str, Any]:
    """One run, in this process, from the tree on PYTHONPATH."""
    from scale import scenario  # bench/ is on the path when this file runs

    from swarm.run import RunConfig, run

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        s = run(RunConfig(scenario(n, sim, d, clock), d / "o", per_process=per))
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    lat = s["latency_ms"] or {}
    return {"steps": s["steps"], "steps_per_s": round(s["steps"] / s["wall_time_s"], 1),
            "p50_ms": lat.get("p50"), "p99_ms": lat.get("p99"),
            "missed": round(s["missed_ticks"] / max(1, s["steps"] * n), 4), "late": f"{s['late_ticks']}/{s['steps']}",
            "cpu_ms_per_step": round((ru.ru_utime + ru.ru_stime) * 1e3 / max(1, s["steps"]), 1)}


def one(tree: Path, case: str) -> dict[str, Any]:
    size, clock, sim = case.split(":")
    n, per = size.split("x")
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, __file__, "--child", n, per, clock, sim], capture_output=True, text=True,
                       env=env, cwd=tree, check=False, timeout=900)
    if p.returncode != 0:
        return {"failed": (p.stderr.strip().splitlines() or ["?"])[-1][:160]}
    out: dict[str, Any] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--tree", action="append", default=[], help="NAME=PATH of a tree to compare with (a copy of main)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--cases", default=CASES, help="ROBOTSxPER_PROCESS:lockstep|realtime:SIM_S, comma separated")
    p.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        n, per, clock, sim = a.child
        print(json.dumps(child(int(n), int(per), clock, float(sim))))
        return
    from reference import rate

    trees = {"after": HERE.parent} | {t.split("=", 1)[0]: Path(t.split("=", 1)[1]).resolve() for t in a.tree}
    for r in range(a.rounds):
        for case in a.cases.split(","):
            n = int(case.split("x")[0])
            ref_wall = rate(n)[1]
            names = list(trees)[r % len(trees):] + list(trees)[:r % len(trees)]
            for name in names:
                got = one(trees[name], case)
                if "steps_per_s" in got and case.split(":")[1] == "lockstep":
                    got["ratio_to_ref"] = round(got["steps_per_s"] / ref_wall, 4)
                row = {"round": r, "case": case, "tree": name, "ref_steps_per_wall_s": round(ref_wall, 1), **got,
                       "load": round(os.getloadavg()[0], 1)}
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

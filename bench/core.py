"""Core benchmark: lockstep speed and real-time latency, agents as processes over Zenoh.

    .venv/bin/python bench/core.py [--quick]

Prints a table; docs/benchmarks.md records one run with the machine described.
Run by hand on an otherwise idle machine; never part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from pathlib import Path

from swarm.run import RunConfig, run

HERE = Path(__file__).resolve().parent


def one(scenario: str, clock: str) -> dict:
    with tempfile.TemporaryDirectory() as d:
        return run(RunConfig(HERE / "scenarios" / scenario, Path(d), clock=clock))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="6 robots only")
    a = p.parse_args()
    sizes = [6] if a.quick else [6, 50]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    print(f"{'robots':>6} {'mode':>9} {'sim s':>7} {'wall s':>7} {'x real':>7} "
          f"{'lat p50 ms':>10} {'lat p99 ms':>10} {'missed':>7} {'late':>5}")
    rows = []
    for n in sizes:
        for clock in ("lockstep", "realtime"):
            s = one(f"swarm-{n}.toml", clock)
            lat = s["latency_ms"] or {}
            rows.append({"robots": n, "clock": clock, **{k: s[k] for k in (
                "sim_time_s", "wall_time_s", "speedup", "missed_ticks", "late_ticks", "latency_ms")}})
            print(f"{n:>6} {clock:>9} {s['sim_time_s']:>7.1f} {s['wall_time_s']:>7.1f} {s['speedup']:>7.1f} "
                  f"{lat.get('p50', float('nan')):>10.2f} {lat.get('p99', float('nan')):>10.2f} "
                  f"{s['missed_ticks']:>7} {s['late_ticks']:>5}")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()

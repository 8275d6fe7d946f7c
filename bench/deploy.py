"""Deployment benchmark: router CPU and latency under `swarm up`, and fault timings.

    .venv/bin/python bench/deploy.py [--seconds 15] [--faults]

Router load: `swarm up` of bench/scenarios/swarm-{6,50}.toml in real time, with
authentication and access control on, one agent process per robot; the
router's CPU is read from /proc over a window once every agent is alive; the
latency is the world's (frame published -> that robot's command received, two
hops through the router). --faults runs tests/test_deploy.py's fault tests with
-s and collects the times they print. Run by hand on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))

from deploykit import state, write_site  # noqa: E402

from swarm.launch import swarm_cmd  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def router_load(robots: int, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        site = write_site(Path(d), clock="realtime", scenario=HERE / "scenarios" / f"swarm-{robots}.toml",
                          robots=robots)
        run_dir = site.parent / "run"
        up = subprocess.Popen(swarm_cmd("up", str(site)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
        try:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                st = state(run_dir)
                if st and (run_dir / "logs" / "world.log").exists() and "t=" in (
                        run_dir / "logs" / "world.log").read_text(errors="replace"):
                    break
                time.sleep(0.2)
            st = state(run_dir)
            assert st, "swarm up did not come up"
            pid = int(st["processes"]["router"]["pid"])
            c0, t0 = cpu_seconds(pid), time.monotonic()
            time.sleep(seconds)  # a measuring window, not a wait for a condition
            cpu = (cpu_seconds(pid) - c0) / (time.monotonic() - t0)
            rss = rss_mb(pid)
        finally:
            subprocess.run(swarm_cmd("down", "--run-dir", str(run_dir)), capture_output=True, timeout=60,
                           check=False)
            up.wait(timeout=60)
        summary = json.loads((run_dir / "world" / "summary.json").read_text())
    return {"robots": robots, "router_cpu_pct": round(100 * cpu, 1), "router_rss_mb": round(rss, 1),
            "latency_ms": summary["latency_ms"], "missed_ticks": summary["missed_ticks"],
            "late_ticks": summary["late_ticks"], "steps": summary["steps"]}


FAULT_LINES = re.compile(r"^(agent SIGKILL|router SIGKILL|world SIGKILL|agent SIGSTOP|outages|two hosts).*$",
                         re.MULTILINE)


def faults() -> list[str]:
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                           str(ROOT / "tests" / "test_deploy.py")], capture_output=True, text=True, cwd=ROOT,
                          check=False)
    return [m.group(0) for m in FAULT_LINES.finditer(proc.stdout)] + [proc.stdout.strip().splitlines()[-1]]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--faults", action="store_true")
    a = p.parse_args()
    print("| agents | router CPU | router RSS | latency p50 | p99 | max | missed (tick, robot) | late ticks |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (6, 50):
        r = router_load(n, a.seconds)
        lat = r["latency_ms"] or {}
        print(f"| {n} | {r['router_cpu_pct']} % | {r['router_rss_mb']} MB | {lat.get('p50')} ms | {lat.get('p99')} ms "
              f"| {lat.get('max')} ms | {r['missed_ticks']} of {r['steps'] * n} | {r['late_ticks']} |")
    if a.faults:
        for line in faults():
            print(line)


if __name__ == "__main__":
    main()

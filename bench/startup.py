"""Start-up CPU of each kind of process the suite starts (imports of its entry point).

    nice -n 10 .venv/bin/python bench/startup.py [--runs 7]

What a fresh interpreter spends importing the modules its entry point runs
(`swarm.cli` plus the handler's).

Run it from the tree to measure (a clone of another build: copy this file there and run
it with that tree's .venv): the imports resolve in the current directory. Prints the
median user+sys CPU seconds of `python -c "import ..."` per process kind, and a bare
`python -c pass` as the reference in the same run.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys

KINDS = {
    "python -c pass (reference)": "pass",
    "router (swarm router)": "import swarm.cli, swarm.router",
    "agent (swarm agent)": "import swarm.cli, agents.host",
    "world (swarm world)": "import swarm.cli, world.node",
    "gateway (swarm gateway)": "import swarm.cli, gateway.node",
    "swarm run (the parent)": "import swarm.cli, swarm.run",
    "sweep trial worker (spawned)": "import swarm.experiment",
}


def cpu_of(code: str) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    a = ap.parse_args()
    print(f"| process | CPU s (median of {a.runs}) |\n|---|---|")
    for name, code in KINDS.items():
        cpu_of(code)  # warm the file cache
        print(f"| {name} | {statistics.median(cpu_of(code) for _ in range(a.runs)):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

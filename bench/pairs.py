"""Two trees' in-process speed side by side, with the numpy reference, in one run.

    .venv/bin/python bench/pairs.py --base /work/main [--base-python PY] [--sizes 6,100,1000] [--rounds 5]

Per round and size: the reference (bench/reference.py, steps per CPU-second), then
this file's tree and the base tree each timed by `bench/scale.py --local N` (this
tree's script, so both are timed alike: by the world's `on_step`, steady steps per
CPU-second after the first steps, and the least CPU one step took), each in a child
of its own with `PYTHONPATH` on its tree; the two take turns going first. The table
gives per size the median over rounds of each rate and of the ratios (this tree to
the base, each to the reference measured just before it), and each tree's best
step. docs/benchmarks.md "Scale" records runs. By hand, with `nice`; never a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from reference import rate  # bench/ is on the path when this file runs

HERE = Path(__file__).resolve().parent.parent


def timed(tree: Path, python: str, n: int) -> dict[str, Any]:
    env = os.environ | {"PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    p = subprocess.run([python, str(HERE / "bench" / "scale.py"), "--local", str(n)], capture_output=True,
                       text=True, env=env, cwd="/tmp", check=True)
    out: dict[str, Any] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--base", type=Path, required=True, help="the other tree (e.g. main's checkout)")
    p.add_argument("--base-python", default=sys.executable)
    p.add_argument("--sizes", default="6,100,1000")
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args()
    sizes = [int(x) for x in a.sizes.split(",")]
    rows: dict[int, list[dict[str, float]]] = {n: [] for n in sizes}
    for k in range(a.rounds):
        for n in sizes:
            ref, _ = rate(n)
            order = [("base", a.base, a.base_python), ("this", HERE, sys.executable)]
            got = {name: timed(tree, py, n) for name, tree, py in (order if k % 2 == 0 else order[::-1])}
            r = {"ref": ref, **{f"{t}_{f}": got[t][f] for t in got for f in ("local_steps_per_cpu_s", "best_step_ms")}}
            rows[n].append(r)
            print(json.dumps({"round": k + 1, "robots": n, **r}), flush=True)
    print("| robots | ref steps/CPU-s | base steps/CPU-s | this steps/CPU-s | this / base | base / ref | "
          "this / ref | best step ms base / this |\n|---|---|---|---|---|---|---|---|")
    for n in sizes:
        rs = rows[n]

        def med(f: Any, rs: list[dict[str, float]] = rs) -> float:
            return statistics.median(f(r) for r in rs)

        print(f"| {n} | {med(lambda r: r['ref']):.0f} | {med(lambda r: r['base_local_steps_per_cpu_s']):.1f} | "
              f"{med(lambda r: r['this_local_steps_per_cpu_s']):.1f} | "
              f"{med(lambda r: r['this_local_steps_per_cpu_s'] / r['base_local_steps_per_cpu_s']):.2f}x | "
              f"{med(lambda r: r['base_local_steps_per_cpu_s'] / r['ref']):.4f} | "
              f"{med(lambda r: r['this_local_steps_per_cpu_s'] / r['ref']):.4f} | "
              f"{min(r['base_best_step_ms'] for r in rs):.2f} / {min(r['this_best_step_ms'] for r in rs):.2f} |")


if __name__ == "__main__":
    main()

"""Trials in batches (issue 17 item 5): many seeds of one cell in one process, against
the local pool that `swarm experiment` uses, in the same run.

    nice -n 10 .venv/bin/python bench/batch.py [--sweep experiments/study2-topology.toml]
        [--cell "controller.name=paper|topology=global"] [--seeds 20] [--jobs 2] [--rounds 2]

Reference, "pool": swarm/experiment.py's local pool, one task per trial (prepare the
trial's scenario file, run it in-process, write result.json), `--jobs` workers.
"batch": the same `--jobs` spawned workers, but each gets one task holding its share
of the cell's seeds and runs them one after the other (no per-trial hand-off to the
parent). Both are timed from pool start to the last result, wall and the workers'
CPU; the rounds alternate pool, batch so a change in the machine's load hits both.
Both must give the same results (every column but the wall-clock ones), or this
stops. docs/benchmarks.md "Trials in batches" records one run. Never part of the tests.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarm.experiment import _worker_init, local_pool, run_trial  # noqa: E402
from swarm.sweep import Sweep, Trial, expand, load_sweep  # noqa: E402

WALL = ("wall_time_s", "speedup")  # the only columns that depend on the machine


def run_batch(job: tuple[Sweep, list[Trial], Path]) -> list[dict[str, Any]]:
    """In a worker: every trial of the batch, one after the other."""
    sw, trials, out = job
    rows = []
    for t in trials:
        _, r, err = run_trial((sw, t, out))
        if r is None:
            raise RuntimeError(f"trial {t.ident} failed: {err}")
        rows.append(r)
    return rows


def pooled(sw: Sweep, trials: list[Trial], out: Path, jobs: int) -> list[dict[str, Any]]:
    rows = []
    for t, r, err in local_pool(sw, trials, out, jobs):
        if r is None:
            raise RuntimeError(f"trial {t.ident} failed: {err}")
        rows.append(r)
    return rows


def batched(sw: Sweep, trials: list[Trial], out: Path, jobs: int) -> list[dict[str, Any]]:
    # seeds dealt round-robin, so each batch gets a like share of slow and fast seeds
    shares = [trials[i::jobs] for i in range(jobs)]
    with mp.get_context("spawn").Pool(jobs, initializer=_worker_init) as pool:
        got = pool.map(run_batch, [(sw, s, out) for s in shares if s])
    return [r for rows in got for r in rows]


def timed(fn: Any, sw: Sweep, trials: list[Trial], jobs: int) -> tuple[float, float, dict[str, dict[str, Any]]]:
    """(wall s, workers' CPU s, rows by trial without the wall-clock columns)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory(prefix="swarm-batch-") as d:
        t0 = time.monotonic()
        rows = fn(sw, trials, Path(d), jobs)
        wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # pool workers are reaped: counted
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, {r["trial"]: {k: v for k, v in r.items() if k not in WALL} for r in rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=Path, default=ROOT / "experiments" / "study2-topology.toml")
    ap.add_argument("--cell", default="controller.name=paper|topology=global",
                    help="the cell, whole or its end (default: the paper controller, global sharing)")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    sw = load_sweep(a.sweep)
    cells: dict[str, list[Trial]] = {}
    for t in expand(sw):
        cells.setdefault(t.cell, []).append(t)
    picked = [c for c in cells if c == a.cell or c.endswith("|" + a.cell)]
    if len(picked) != 1:
        print(f"--cell {a.cell!r} names {len(picked)} cells of {a.sweep}; one of: {', '.join(cells)}", file=sys.stderr)
        return 2
    cell = picked[0]
    trials = cells[cell][:a.seeds]
    print(f"{sw.name}, cell {cell}: {len(trials)} seeds, {a.jobs} workers, {a.rounds} rounds (pool, batch)")
    print("| round | pool wall s | batch wall s | batch / pool wall | pool CPU s | batch CPU s | batch / pool CPU |")
    print("|---|---|---|---|---|---|---|")
    ratios = []
    for i in range(1, a.rounds + 1):
        pw, pc, prow = timed(pooled, sw, trials, a.jobs)
        bw, bc, brow = timed(batched, sw, trials, a.jobs)
        if prow != brow:
            print("the batch gave other results than the pool", file=sys.stderr)
            return 1
        ratios.append(bw / pw)
        print(f"| {i} | {pw:.1f} | {bw:.1f} | {bw / pw:.2f} | {pc:.1f} | {bc:.1f} | {bc / pc:.2f} |", flush=True)
    print(f"batch / pool wall, mean over rounds: {sum(ratios) / len(ratios):.2f}; results identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())

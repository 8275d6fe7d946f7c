"""`swarm experiment --plan`: before a sweep, how many trials, how long on this
machine, and how many seeds per cell it takes to detect a given difference.

A few pilot trials run first on the local pool (cells picked so that every level
of every key and every scenario appears, a few seeds each): their mean wall time
gives the estimate, and their spread within a cell (time minus the cell's median)
is the noise a comparison has to beat. Finished trials already in --out count too.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from swarm import stats
from swarm.sweep import Sweep, Trial, expand, trial_time


def comparisons(sw: Sweep) -> int:
    """How many comparisons summary.md will make (swarm/analysis.py's design)."""
    sizes = [len(v) for _, v in sw.vary]
    cells = math.prod(sizes)
    return len(sw.scenarios) * sum((n - 1) * cells // n for n in sizes)


def pilot_trials(sw: Sweep, count: int) -> list[Trial]:
    """`count` trials over a covering set of cells: cell i takes level i mod n of every
    key and scenario i mod n, so each level is timed; seeds from the sweep's own."""
    trials = expand(sw)
    by_cell: dict[str, list[Trial]] = defaultdict(list)
    for t in trials:
        by_cell[t.cell].append(t)
    width = max([len(v) for _, v in sw.vary] + [len(sw.scenarios), 1])
    seeds = max(2, math.ceil(count / width))
    picked: list[Trial] = []
    for i in range(width):
        sc = sw.scenarios[i % len(sw.scenarios)]
        params = tuple((k, v[i % len(v)]) for k, v in sw.vary)
        cell = Trial(sc, 0, params).cell
        picked.extend(by_cell[cell][:seeds])
    return picked[:max(count, 2 * width)]


def plan(sw: Sweep, out: Path | None, pilot: int, detect: float, power: float, alpha: float,
         jobs: int) -> str:
    from swarm.experiment import finished, local_pool

    trials = expand(sw)
    rows: list[dict[str, Any]] = list(finished(out).values()) if out and (out / "trials").is_dir() else []
    ran = 0
    started = time.monotonic()
    if pilot > 0:
        with tempfile.TemporaryDirectory(prefix="swarm-pilot-") as d:
            for _, r, err in local_pool(sw, pilot_trials(sw, pilot), Path(d), jobs):
                if r is None:
                    raise RuntimeError(f"a pilot trial failed: {err}")
                rows.append(r)
                ran += 1
    batch = time.monotonic() - started
    if not rows:
        return "no pilot trials and nothing finished in --out: nothing to plan from"
    per_trial = statistics.fmean(float(r["wall_time_s"]) for r in rows)
    cells: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        cells[r["cell"]].append(trial_time(r))
    resid = [t - stats.median(ts) for ts in cells.values() if len(ts) >= 2 for t in ts
             if math.isfinite(t) and math.isfinite(stats.median(ts))]
    failed = sum(math.isinf(t) for ts in cells.values() for t in ts) / len(rows)
    m = comparisons(sw)
    total = len(trials)
    lines = [f"{sw.name}: {total} trials = {len(sw.scenarios)} scenario(s) x "
             + " x ".join(f"{len(v)} {k}" for k, v in sw.vary) + f" x {len(sw.seeds)} seeds, {sw.mode} mode",
             f"pilot: {ran} trials run in {batch:.0f} s ({jobs} at once), {len(rows) - ran} taken from --out; "
             f"{per_trial:.2f} s wall per trial, {failed:.0%} never all reached",
             f"estimated wall time here: {clock(per_trial * total / jobs)} at {jobs} at once "
             f"(mean pilot trial x trials / jobs; trials that fail run their whole time limit)"]
    if len(resid) >= 4:
        spread = statistics.pstdev(resid)
        n_one = stats.seeds_needed(resid, detect, alpha, power, seed=1, failed=failed)
        n_all = stats.seeds_needed(resid, detect, alpha / max(1, m), power, seed=1, failed=failed)
        lines += [f"within-cell spread of time to all reached: sd {spread:.1f} s over {len(resid)} pilot trials",
                  f"to detect a {detect:g} s shift in median time with power {power:g} (Mann-Whitney, simulated "
                  f"from the pilot's spread and its {failed:.0%} failures): {_n(n_one)} seeds per cell at "
                  f"alpha {alpha:g}; {_n(n_all)} at alpha {alpha:g}/{m} "
                  f"(Holm's first step over the sweep's {m} comparisons)",
                  *_main_effect_lines(sw, resid, detect, alpha, power, failed),
                  f"this sweep has {len(sw.seeds)} seeds per cell"]
    else:
        lines.append("too few pilot trials per cell for the spread: raise --pilot")
    return "\n".join(lines)


def main_effects(sw: Sweep) -> int:
    """How many main effects summary.md will test (each key's levels against its first,
    per scenario, when two keys or more vary): their own Holm family."""
    return len(sw.scenarios) * sum(len(v) - 1 for _, v in sw.vary) if len(sw.vary) > 1 else 0


def _main_effect_lines(sw: Sweep, resid: list[float], detect: float, alpha: float, power: float,
                       failed: float) -> list[str]:
    m = main_effects(sw)
    if not m:
        return []
    cells = math.prod(len(v) for _, v in sw.vary)
    lines = []
    for key, levels in sw.vary:
        pool = cells // len(levels)
        n_one = stats.seeds_needed(resid, detect, alpha, power, seed=1, pool=pool, failed=failed)
        n_all = stats.seeds_needed(resid, detect, alpha / m, power, seed=1, pool=pool, failed=failed)
        lines.append(f"main effect of {key} (each seed's median over the {pool} cells of a level): "
                     f"{_n(n_one)} seeds at alpha {alpha:g}; {_n(n_all)} at alpha {alpha:g}/{m} "
                     f"(Holm's first step over the sweep's {m} main effects)")
    return lines


def clock(s: float) -> str:
    s = max(0, round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _n(n: int | None) -> str:
    return f"{n}" if n is not None else "more than 500"

"""A sweep's results as statistics, pure: cells with intervals, the comparisons
between cells that differ in one varied key, Holm's correction over them, and the
summary.md text. swarm/experiment.py writes the files.

Comparisons: within a scenario, each level of each varied key against that key's
first level (the sweep file's reference), at every combination of the other keys.
They form two families (time, success), each corrected with Holm's method, so
"significant" holds at a 5 % family-wise error rate over everything summary.md shows.
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from swarm import stats
from swarm.sweep import Sweep, Trial, Value, cell_stats, expand, trial_time

ALPHA = 0.05


@dataclass(frozen=True)
class Cell:
    scenario: str
    params: tuple[tuple[str, Value], ...]
    times: dict[int, float]  # seed -> s to all reached, +inf if never
    n: int
    success: float
    success_ci: tuple[float, float]
    median: float
    median_ci: tuple[float, float]
    q1: float
    q3: float
    collisions: float

    @property
    def name(self) -> str:
        return "|".join([self.scenario, *(f"{k}={v}" for k, v in self.params)])


@dataclass(frozen=True)
class Comparison:
    scenario: str
    key: str
    ref: Value
    level: Value
    at: tuple[tuple[str, Value], ...]  # the other keys, held fixed
    diff: stats.Difference
    p_time_holm: float
    p_success_holm: float

    @property
    def time_significant(self) -> bool:
        return self.p_time_holm <= ALPHA

    @property
    def success_significant(self) -> bool:
        return self.p_success_holm <= ALPHA


def _seed(text: str) -> int:
    """A resampling seed per cell or comparison: the same report every time."""
    return zlib.crc32(text.encode())


def cells(sw: Sweep, rows: dict[str, dict[str, Any]]) -> list[Cell]:
    """Every cell with at least one finished trial, in the sweep's order."""
    by_cell: dict[str, list[dict[str, Any]]] = defaultdict(list)
    first: dict[str, Trial] = {}
    for t in expand(sw):
        first.setdefault(t.cell, t)
        if t.ident in rows:
            by_cell[t.cell].append(rows[t.ident])
    out = []
    for name, t in first.items():
        rs = by_cell.get(name)
        if not rs:
            continue
        st = cell_stats(rs)
        times = {int(r["seed"]): trial_time(r) for r in rs}
        k = sum(not math.isinf(x) for x in times.values())
        out.append(Cell(t.scenario.stem, t.params, times, st.n, st.success, stats.wilson(k, st.n), st.median,
                        stats.median_ci(list(times.values()), _seed(name)), st.q1, st.q3, st.collisions))
    return out


def comparisons(sw: Sweep, found: list[Cell]) -> list[Comparison]:
    index = {(c.scenario, c.params): c for c in found}
    raw: list[tuple[str, str, Value, Value, tuple[tuple[str, Value], ...], stats.Difference]] = []
    keys = [k for k, _ in sw.vary]
    levels = dict(sw.vary)
    for sc in dict.fromkeys(c.scenario for c in found):
        for key in keys:
            others = [k for k in keys if k != key]
            ref, *rest = levels[key]
            for combo in itertools.product(*(levels[k] for k in others)):
                at = tuple(zip(others, combo, strict=True))
                def params(v: Value, at: tuple[tuple[str, Value], ...] = at, key: str = key) -> tuple:
                    d = dict(at) | {key: v}
                    return tuple((k, d[k]) for k in keys)
                a = index.get((sc, params(ref)))
                for v in rest:
                    b = index.get((sc, params(v)))
                    if a is None or b is None:
                        continue
                    d = stats.compare(a.times, b.times, _seed(f"{a.name}~{b.name}"))
                    raw.append((sc, key, ref, v, at, d))
    pt = stats.holm([r[5].p_time for r in raw])
    ps = stats.holm([r[5].p_success for r in raw])
    return [Comparison(*r, p_time_holm=a, p_success_holm=b) for r, a, b in zip(raw, pt, ps, strict=True)]


def fmt(x: float, digits: int = 1) -> str:
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "never" if x > 0 else "-never"
    return f"{x:.{digits}f}"


def _interval(lo: float, hi: float, digits: int = 1) -> str:
    return f"[{fmt(lo, digits)}, {fmt(hi, digits)}]"


def _p(p: float) -> str:
    return f"{p:.3g}" if p >= 1e-3 else "<0.001"


CELL_HEAD = ("n", "success", "success_lo", "success_hi", "median_s", "median_lo_s", "median_hi_s",
             "q1_s", "q3_s", "collisions")


def cell_row(c: Cell) -> list[Any]:
    return [c.n, f"{c.success:.3f}", f"{c.success_ci[0]:.3f}", f"{c.success_ci[1]:.3f}", fmt(c.median),
            fmt(c.median_ci[0]), fmt(c.median_ci[1]), fmt(c.q1), fmt(c.q3), f"{c.collisions:.2f}"]


COMPARE_HEAD = ("scenario", "key", "reference", "level", "at", "n_ref", "n", "paired", "d_median_s", "d_lo_s",
                "d_hi_s", "p_time", "p_time_holm", "d_success", "p_success", "p_success_holm")


def _at(at: tuple[tuple[str, Value], ...]) -> str:
    return ", ".join(f"{k}={v}" for k, v in at) or "-"


def compare_row(c: Comparison) -> list[Any]:
    d = c.diff
    return [c.scenario, c.key, c.ref, c.level, _at(c.at), d.n_a, d.n_b, d.paired, fmt(d.median), fmt(d.low),
            fmt(d.high), f"{d.p_time:.4g}", f"{c.p_time_holm:.4g}", f"{d.success:.3f}", f"{d.p_success:.4g}",
            f"{c.p_success_holm:.4g}"]


def summary_md(sw: Sweep, found: list[Cell], comps: list[Comparison], total: int) -> str:
    keys = [k for k, _ in sw.vary]
    n = sum(c.n for c in found)
    lines = [f"# {sw.name}", "",
             f"{n}/{total} trials finished, {len(found)} cells. Time = s until every robot reached a target "
             "(a trial that never got there counts as never). Intervals are 95 %: Wilson for the success "
             "rate, percentile bootstrap for the median; n per cell in the table.", "",
             "| scenario | " + " | ".join(keys) + " | n | success [95 % CI] | median s [95 % CI] | IQR s "
             "| collisions |", "|" + "---|" * (len(keys) + 6)]
    for c in found:
        lines.append(f"| {c.scenario} | " + " | ".join(str(v) for _, v in c.params)
                     + f" | {c.n} | {c.success:.2f} {_interval(*c.success_ci, digits=2)} | {fmt(c.median)} "
                     f"{_interval(*c.median_ci)} | {fmt(c.q1)}-{fmt(c.q3)} | {c.collisions:.2f} |")
    if comps:
        sig = [c for c in comps if c.time_significant or c.success_significant]
        lines += ["", "## Comparisons", "",
                  f"{len(comps)} comparisons: within a scenario, each level of a key against its first level "
                  "with the other keys held. Delta = level minus reference: median time (bootstrap 95 % CI, "
                  "resampling seeds as pairs where both cells ran the same seeds) and success rate. p: "
                  "permutation test of the median difference (paired: swaps within a seed) and Fisher's "
                  f"exact test of success; Holm-corrected over the {len(comps)} of each kind. "
                  f"**{len(sig)}** significant at 5 % after correction (marked *).", "",
                  "| scenario | key | reference -> level | at | n | paired | delta median s [95 % CI] | p (Holm) "
                  "| delta success | p (Holm) |", "|---|---|---|---|---|---|---|---|---|---|"]
        for cp in comps:
            d = cp.diff
            st, ss = ("*" if cp.time_significant else ""), ("*" if cp.success_significant else "")
            lines.append(f"| {cp.scenario} | {cp.key} | {cp.ref} -> {cp.level} | {_at(cp.at)} | {d.n_a}/{d.n_b} | "
                         f"{'yes' if d.paired else 'no'} | {fmt(d.median)} {_interval(d.low, d.high)}{st} | "
                         f"{_p(d.p_time)} ({_p(cp.p_time_holm)}){st} | {d.success:+.2f}{ss} | "
                         f"{_p(d.p_success)} ({_p(cp.p_success_holm)}){ss} |")
    return "\n".join(lines) + "\n"

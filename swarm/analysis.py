"""A sweep's results as statistics, pure: cells with intervals, the comparisons
between cells that differ in one varied key, Holm's correction over them, and the
summary.md text. swarm/experiment.py writes the files. With two keys or more, main
effects too: a level against the reference over all the other keys' cells, by seed.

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

import numpy as np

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


@dataclass(frozen=True)
class MainEffect:
    """A level of one key against its reference, over every combination of the other keys.

    Each seed gives one figure per level: the median of its times over those cells (the
    same start in each), so the seeds stay the independent units and the comparison is
    a paired one of seeds, as `stats.compare` does for two cells."""

    scenario: str
    key: str
    ref: Value
    level: Value
    cells: int  # combinations of the other keys where both levels ran
    diff: stats.Difference
    p_time_holm: float
    success_ref: float  # over every trial of those cells
    success_level: float

    @property
    def time_significant(self) -> bool:
        return self.p_time_holm <= ALPHA


def main_effects(sw: Sweep, found: list[Cell]) -> list[MainEffect]:
    """Each key's levels against its first, pooled over the other keys (two keys or more)."""
    index = {(c.scenario, c.params): c for c in found}
    keys = [k for k, _ in sw.vary]
    levels = dict(sw.vary)
    raw: list[tuple[str, str, Value, Value, int, stats.Difference, float, float]] = []
    for sc in dict.fromkeys(c.scenario for c in found):
        for key in keys if len(keys) > 1 else []:
            others = [k for k in keys if k != key]
            ref, *rest = levels[key]
            for v in rest:
                pairs = []
                for combo in itertools.product(*(levels[k] for k in others)):
                    d = dict(zip(others, combo, strict=True))
                    a = index.get((sc, tuple((k, (d | {key: ref})[k]) for k in keys)))
                    b = index.get((sc, tuple((k, (d | {key: v})[k]) for k in keys)))
                    if a is not None and b is not None:
                        pairs.append((a, b))
                seeds = sorted(set.intersection(*(set(a.times) & set(b.times) for a, b in pairs))) if pairs else []
                if len(pairs) < 2 or len(seeds) < 2:
                    continue
                per = [{s: float(np.median([p[side].times[s] for p in pairs])) for s in seeds} for side in (0, 1)]
                diff = stats.compare(per[0], per[1], _seed(f"{sc}|{key}={ref}~{v}"))
                ok = [float(np.mean([not math.isinf(p[side].times[s]) for p in pairs for s in seeds]))
                      for side in (0, 1)]
                raw.append((sc, key, ref, v, len(pairs), diff, ok[0], ok[1]))
    holm = stats.holm([r[5].p_time for r in raw])
    return [MainEffect(sc, key, ref, v, n, d, h, a, b)
            for (sc, key, ref, v, n, d, a, b), h in zip(raw, holm, strict=True)]


def main_effects_md(effects: list[MainEffect]) -> list[str]:
    if not effects:
        return []
    sig = sum(e.time_significant for e in effects)
    lines = ["", "## Main effects", "",
             f"{len(effects)} main effects: each level of a key against its first level over every combination "
             "of the other keys where both ran. Per seed, the median of its times over those cells at each "
             "level; delta = the median over seeds of level minus reference, bootstrap 95 % CI resampling "
             "seeds; p: paired permutation test (swaps within a seed), Holm-corrected over these "
             f"{len(effects)}. Success: the share of all those trials that reached, for each level. "
             f"**{sig}** significant at 5 % after correction (marked *).", "",
             "| scenario | key | reference -> level | cells x seeds | delta median s [95 % CI] | p (Holm) "
             "| success reference -> level |", "|---|---|---|---|---|---|---|"]
    for e in effects:
        d, st = e.diff, ("*" if e.time_significant else "")
        lines.append(f"| {e.scenario} | {e.key} | {e.ref} -> {e.level} | {e.cells} x {d.n_a} | {fmt(d.median)} "
                     f"{_interval(d.low, d.high)}{st} | {_p(d.p_time)} ({_p(e.p_time_holm)}){st} | "
                     f"{e.success_ref:.2f} -> {e.success_level:.2f} |")
    return lines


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


def summary_md(sw: Sweep, found: list[Cell], comps: list[Comparison], total: int,
               effects: list[MainEffect] | None = None) -> str:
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
    lines += main_effects_md(effects or [])
    return "\n".join(lines) + "\n"

"""Statistics of a sweep, as pure logic: per cell (Wilson interval on the success
rate, bootstrap interval on the median time), per comparison of two cells (the
difference with its bootstrap interval, paired by seed where both cells ran the
same seeds, a permutation p-value), Holm's correction over a family, and the
seeds per cell needed to detect a shift in median time.

Time to all reached is censored: a trial that timed out counts as +inf, worse
than any finish. Medians and rank statistics handle that as an order; for the
arithmetic of bootstrap and permutation resamples +inf is replaced by FAILED,
and any figure beyond HUGE is reported as +-inf again ("not reached").
Every resample is drawn from a generator seeded by the caller.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

FAILED = 1e9  # s: stands for "never reached" inside resampling arithmetic
HUGE = 1e8  # s: a statistic beyond this involved a failure
CONFIDENCE = 0.95
RESAMPLES = 4000  # bootstrap resamples: the 2.5 % tail rests on 100 of them
PERMUTATIONS = 4000  # p resolution 1/4001, enough for Holm over a few hundred tests


def _finite(xs: Sequence[float]) -> np.ndarray:
    a = np.asarray(xs, dtype=float)
    return np.where(np.isinf(a), FAILED, a)


def _back(x: float) -> float:
    return math.copysign(math.inf, x) if abs(x) > HUGE else float(x)


def _median(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.median(x, axis=axis)


def median(times: Sequence[float]) -> float:
    """Median time, +inf when more than half never got there."""
    return _back(float(np.median(_finite(times))))


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a success rate k/n."""
    if n == 0:
        return (math.nan, math.nan)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def median_ci(times: Sequence[float], seed: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Percentile-bootstrap interval of the median (percentile, not BCa: BCa's
    jackknife breaks on the ties that failures make)."""
    x = _finite(times)
    if len(x) < 2 or np.all(x == x[0]):
        m = _back(float(np.median(x))) if len(x) else math.nan
        return (m, m)
    res = stats.bootstrap((x,), _median, confidence_level=confidence, n_resamples=RESAMPLES,
                          method="percentile", rng=np.random.default_rng(seed))
    return (_back(res.confidence_interval.low), _back(res.confidence_interval.high))


@dataclass(frozen=True)
class Difference:
    """b minus a: median time and success rate."""

    n_a: int
    n_b: int
    paired: bool  # by seed: both cells ran the same seeds, differences taken seed by seed
    median: float  # median(b) - median(a), s
    low: float
    high: float
    p_time: float  # permutation test of the median difference, two-sided
    success: float  # rate(b) - rate(a)
    p_success: float  # Fisher's exact test on the 2x2 table


def _diff_median(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.median(b, axis=axis) - np.median(a, axis=axis)


def compare(a: dict[int, float], b: dict[int, float], seed: int, confidence: float = CONFIDENCE) -> Difference:
    """Two cells given as {seed: time to all reached (+inf if never)}. Paired when
    both ran the same seeds: the bootstrap resamples seeds, keeping each pair, and
    the permutation swaps a and b within a seed; otherwise both are independent."""
    paired = set(a) == set(b)
    order = sorted(a) if paired else None
    xa = _finite([a[s] for s in order] if order else list(a.values()))
    xb = _finite([b[s] for s in order] if order else list(b.values()))
    est = float(np.median(xb) - np.median(xa))
    rng = np.random.default_rng(seed)
    if min(np.median(xa), np.median(xb)) > HUGE:  # both medians never reached: nothing to measure
        est = low = high = math.nan
        p_time = 1.0
    elif len(xa) < 2 or len(xb) < 2 or np.all(np.concatenate([xa, xb]) == xa[0]):
        low = high = est
        p_time = 1.0
    else:
        boot = stats.bootstrap((xa, xb), _diff_median, paired=paired, confidence_level=confidence,
                               n_resamples=RESAMPLES, method="percentile", rng=rng)
        low, high = float(boot.confidence_interval.low), float(boot.confidence_interval.high)
        perm = stats.permutation_test((xa, xb), _diff_median, vectorized=True, n_resamples=PERMUTATIONS,
                                      permutation_type="samples" if paired else "independent", rng=rng)
        p_time = float(perm.pvalue)
    ka, kb = int(np.sum(xa < HUGE)), int(np.sum(xb < HUGE))
    table = [[ka, len(xa) - ka], [kb, len(xb) - kb]]
    p_success = float(stats.fisher_exact(table).pvalue)
    return Difference(len(xa), len(xb), paired, _back(est), _back(low), _back(high), min(1.0, p_time),
                      kb / len(xb) - ka / len(xa), min(1.0, p_success))


def holm(ps: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the given order: reject where <= alpha
    controls the family-wise error rate at alpha."""
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out = [1.0] * len(ps)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        out[i] = running
    return out


def seeds_needed(residuals: Sequence[float], shift: float, alpha: float, power: float, seed: int,
                 candidates: Sequence[int] = (5, 10, 15, 20, 30, 40, 50, 75, 100, 150, 200, 300, 500),
                 reps: int = 400, pool: int = 1, failed: float = 0.0) -> int | None:
    """Smallest seeds per cell at which a two-sided Mann-Whitney test at `alpha` finds a
    shift of `shift` s in time with probability >= `power`, simulated by drawing both
    cells from the pilot's within-cell spread (`residuals`, failures as +inf) and
    adding the shift to one. None if even the largest candidate falls short.

    `pool` > 1 plans a main effect: each seed's value is the median of `pool` cells
    (swarm/analysis.py main_effects), drawn independently; the test stays unpaired, so
    the figure is an upper bound where seeds correlate across cells.

    `failed`: the share of trials that never all reach. Each simulated trial in either
    cell fails with that chance and counts as FAILED, as `compare` counts it: failures
    are ties at the top, shift or not, so they dilute the shift the test can see."""
    r = np.asarray(residuals, dtype=float)
    r = r[np.isfinite(r)]
    if len(r) < 2:
        return None
    rng = np.random.default_rng(seed)
    def cell(n: int, by: float) -> np.ndarray:
        x = rng.choice(r, size=(reps, n, pool)) + by
        return np.median(np.where(rng.random(x.shape) < failed, FAILED, x), axis=2)

    for n in candidates:
        a, b = cell(n, 0.0), cell(n, shift)
        p = stats.mannwhitneyu(a, b, axis=1, alternative="two-sided").pvalue
        if np.mean(p <= alpha) >= power:
            return n
    return None

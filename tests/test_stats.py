"""The sweep statistics against known cases: scipy's own results and textbook
formulas on fixed samples, a cell against itself, a planted difference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from swarm import stats


def test_wilson_matches_the_formula_and_scipy():
    for k, n in [(0, 10), (7, 10), (50, 50), (37, 50), (1, 3)]:
        z = sps.norm.ppf(0.975)
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = stats.wilson(k, n)
        assert lo == pytest.approx(max(0.0, centre - half), abs=1e-9)
        assert hi == pytest.approx(min(1.0, centre + half), abs=1e-9)
    assert stats.wilson(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)  # the textbook 0/10


def test_median_interval_is_scipys_percentile_bootstrap_and_lets_failures_through():
    x = np.random.default_rng(3).gamma(4.0, 10.0, size=40)
    ref = sps.bootstrap((x,), np.median, n_resamples=stats.RESAMPLES, method="percentile",
                        rng=np.random.default_rng(7)).confidence_interval
    assert stats.median_ci(list(x), seed=7) == pytest.approx((ref.low, ref.high))
    lo, hi = stats.median_ci(list(x), seed=7)
    assert lo < np.median(x) < hi
    # 40 % never reached: the median is still a time, the upper bound may be "never"
    y = [*x[:24], *[math.inf] * 16]
    assert math.isfinite(stats.median(y)) and stats.median(y) == pytest.approx(np.median([*x[:24], *[1e9] * 16]))
    lo, hi = stats.median_ci(y, seed=1)
    assert math.isfinite(lo) and lo <= stats.median(y) <= hi
    assert stats.median([1.0, math.inf, math.inf]) == math.inf


def test_paired_p_value_is_scipys_permutation_test():
    rng = np.random.default_rng(11)
    a = rng.normal(40, 8, 30)
    b = a + rng.normal(2, 3, 30)
    d = stats.compare(dict(enumerate(a)), dict(enumerate(b)), seed=5)
    assert d.paired and d.median == pytest.approx(np.median(b) - np.median(a))
    r = np.random.default_rng(5)
    sps.bootstrap((a, b), lambda x, y, axis=-1: np.median(y, axis=axis) - np.median(x, axis=axis), paired=True,
                  n_resamples=stats.RESAMPLES, method="percentile", rng=r)  # the same stream, consumed in order
    ref = sps.permutation_test((a, b), lambda x, y, axis=-1: np.median(y, axis=axis) - np.median(x, axis=axis),
                               vectorized=True, n_resamples=stats.PERMUTATIONS, permutation_type="samples", rng=r)
    assert d.p_time == pytest.approx(ref.pvalue)


def test_holm_against_a_worked_example():
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert stats.holm([]) == []


def test_a_cell_compared_with_itself_is_never_significant():
    rng = np.random.default_rng(2)
    for _ in range(5):
        t = {s: float(v) for s, v in enumerate(rng.gamma(3.0, 12.0, 50))}
        t[3] = math.inf
        d = stats.compare(t, t, seed=1)
        assert d.paired and d.median == 0.0 and d.low == d.high == 0.0
        assert d.p_time == 1.0 and d.p_success == 1.0


def test_cells_from_one_distribution_are_not_significant_after_holm():
    rng = np.random.default_rng(4)
    ps = []
    for i in range(20):
        a = {s: float(v) for s, v in enumerate(rng.gamma(3.0, 12.0, 50))}
        b = {s: float(v) for s, v in enumerate(rng.gamma(3.0, 12.0, 50))}
        ps.append(stats.compare(a, b, seed=i).p_time)
    assert min(stats.holm(ps)) > 0.05


def test_a_planted_difference_is_found_paired_and_unpaired():
    rng = np.random.default_rng(9)
    base = rng.gamma(3.0, 12.0, 50)
    a = {s: float(v) for s, v in enumerate(base)}
    b = {s: float(v) + 10.0 + rng.normal(0, 2) for s, v in enumerate(base)}  # the same seeds, 10 s slower
    d = stats.compare(a, b, seed=1)
    assert d.paired and d.p_time < 0.001 and d.low < 10.0 < d.high and d.low > 0
    c = {s + 100: float(v) + 25.0 for s, v in enumerate(rng.gamma(3.0, 12.0, 50))}  # other seeds
    u = stats.compare(a, c, seed=1)
    assert not u.paired and u.p_time < 0.01 and u.low > 0
    # success: 50/50 against 30/50
    f = {s: (math.inf if s < 20 else v) for s, v in a.items()}
    assert stats.compare(a, f, seed=1).p_success < 0.001
    assert stats.compare(a, f, seed=1).success == pytest.approx(-0.4)


def test_seeds_needed_shrinks_with_the_effect():
    resid = list(np.random.default_rng(1).normal(0, 10, 200))
    big = stats.seeds_needed(resid, 10.0, 0.05, 0.8, seed=1)
    small = stats.seeds_needed(resid, 4.0, 0.05, 0.8, seed=1)
    assert big is not None and small is not None and big < small
    # two-sample t: n = 2 (1.96 + 0.84)^2 (sd / shift)^2 = 16 at shift = sd; Mann-Whitney needs ~5 % more
    assert 10 <= big <= 30
    assert stats.seeds_needed(resid, 0.0, 0.05, 0.8, seed=1) is None


def test_a_main_effect_pooled_over_cells_needs_fewer_seeds_than_one_cell():
    # skewed like trial times: the median of 9 cells per seed is much tighter than one cell
    resid = list(np.random.default_rng(2).gamma(2.0, 6.0, 300) - 10.0)
    one = stats.seeds_needed(resid, 5.0, 0.05, 0.8, seed=1)
    pooled = stats.seeds_needed(resid, 5.0, 0.05, 0.8, seed=1, pool=9)
    assert one is not None and pooled is not None and pooled < one
    assert stats.seeds_needed(resid, 0.0, 0.05, 0.8, seed=1, pool=9) is None


def test_failures_in_the_pilot_raise_the_seeds_needed():
    resid = list(np.random.default_rng(3).normal(0, 10, 200))
    clean = stats.seeds_needed(resid, 10.0, 0.05, 0.8, seed=1)
    some = stats.seeds_needed(resid, 10.0, 0.05, 0.8, seed=1, failed=0.3)
    assert clean is not None and some is not None and some > clean
    # failing every trial leaves nothing to tell apart; a main effect's pooled median too
    assert stats.seeds_needed(resid, 10.0, 0.05, 0.8, seed=1, failed=1.0) is None
    pooled = stats.seeds_needed(resid, 10.0, 0.05, 0.8, seed=1, pool=9, failed=0.3)
    assert pooled is not None and pooled < some

"""Which points are near which: a cell list in numpy, for the world and the agents alike."""

from __future__ import annotations

import numpy as np


def near_pairs(xy: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair i < j with centres closer than `reach`, sorted by (i, j), from a
    cell list of side `reach` (only the 3 x 3 neighbouring cells can hold one)."""
    n = len(xy)
    cell = np.floor(xy / reach).astype(np.int64)
    cell -= cell.min(axis=0)
    span = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * span + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sorted_keys = key[order]
    # Each pair once, from whichever of its points comes first by key: the points after it
    # in its own cell and the next one up its column, then the three cells of the next
    # column (consecutive keys, so each one run of the sorted points): three lookups of n
    # points, not eighteen, and half the candidates.
    lo = np.concatenate([np.arange(1, n + 1), np.searchsorted(sorted_keys, sorted_keys + (span - 1), "left")])
    hi = np.concatenate([np.searchsorted(sorted_keys, sorted_keys + 1, "right"),
                         np.searchsorted(sorted_keys, sorted_keys + (span + 1), "right")])
    count = hi - lo
    a = np.repeat(np.tile(order, 2), count)
    b = order[np.repeat(lo, count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)]
    i, j = np.minimum(a, b), np.maximum(a, b)
    d2 = (xy[i, 0] - xy[j, 0]) ** 2 + (xy[i, 1] - xy[j, 1]) ** 2
    keep = d2 < reach * reach
    i, j = i[keep], j[keep]
    srt = np.argsort(i * n + j)  # each pair once: by (i, j)
    return i[srt], j[srt]


BRUTE_MAX = 100  # points up to which testing every pair at once costs less than the cell list


def close_pairs(xy: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """`near_pairs`' answer, the same pairs in the same order; for few points from every
    pair at once (one n x n pass, fewer numpy calls than the cell list's lookups)."""
    if len(xy) > BRUTE_MAX:
        return near_pairs(xy, reach)
    x, y = xy[:, 0], xy[:, 1]
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2  # near_pairs' sum, to the bit
    i, j = np.nonzero(np.triu(d2 < reach * reach, 1))  # row-major: sorted by (i, j)
    return i, j

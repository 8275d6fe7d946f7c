"""Which points are near which: a cell list in numpy, for the world and the agents alike."""

from __future__ import annotations

import numpy as np


def near_pairs(xy: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair i < j with centres closer than `reach`, sorted by (i, j), from a
    cell list of side `reach` (only the 3 x 3 neighbouring cells can hold one)."""
    cell = np.floor(xy / reach).astype(np.int64)
    cell -= cell.min(axis=0)
    span = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * span + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sorted_keys = key[order]
    ii, jj = [], []
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            want = key + ox * span + oy
            lo = np.searchsorted(sorted_keys, want, "left")
            hi = np.searchsorted(sorted_keys, want, "right")
            count = hi - lo
            if not count.any():
                continue
            i = np.repeat(np.arange(len(xy)), count)
            starts = np.repeat(lo, count)
            offs = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
            ii.append(i)
            jj.append(order[starts + offs])
    i, j = np.concatenate(ii), np.concatenate(jj)
    keep = i < j
    i, j = i[keep], j[keep]
    d2 = (xy[i, 0] - xy[j, 0]) ** 2 + (xy[i, 1] - xy[j, 1]) ** 2
    keep = d2 < reach * reach
    i, j = i[keep], j[keep]
    srt = np.lexsort((j, i))
    return i[srt], j[srt]


BRUTE_MAX = 200  # points up to which testing every pair at once costs less than the cell list's calls


def close_pairs(xy: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """`near_pairs`' answer, the same pairs in the same order; for few points from every
    pair at once (one n x n pass, fewer numpy calls than the cell list's nine lookups)."""
    if len(xy) > BRUTE_MAX:
        return near_pairs(xy, reach)
    x, y = xy[:, 0], xy[:, 1]
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2  # near_pairs' sum, to the bit
    i, j = np.nonzero(np.triu(d2 < reach * reach, 1))  # row-major: sorted by (i, j)
    return i, j

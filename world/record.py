"""Figures the world's summary draws from the others' stats: shared by both runners."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np


def edge_totals(figures: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """The agents' gBest edge counters (agents/sharing.EdgeCounts) summed over agents."""
    out: dict[str, float] = {}
    for fig in figures:
        for k, v in fig.items():
            if k.startswith("gbest_") and k != "gbest_at_join":
                out[k] = out.get(k, 0) + (v if k.endswith("_s") else int(v))  # counts travel as floats
    return out


def percentiles(xs: list[float]) -> dict[str, float] | None:
    """p50, p99 and max of seconds, in ms."""
    if not xs:
        return None
    a = np.array(xs) * 1000.0
    return {"p50": round(float(np.percentile(a, 50)), 3), "p99": round(float(np.percentile(a, 99)), 3),
            "max": round(float(a.max()), 3), "n": len(xs)}

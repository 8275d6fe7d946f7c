"""The run's summary and the figures it draws from the others' stats, for both runners."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from agents import keys

if TYPE_CHECKING:
    from world.core import WorldNode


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


def run_summary(w: WorldNode, wall: float) -> dict[str, Any]:
    """summary.json: the arena's record and the run's faults, whichever runner drove it."""
    others = {name: st for name, st in w.agent_stats.items() if name != f"{keys.ROLE_WORLD}/0"}
    dropped = {name: st.dropped for name, st in sorted(others.items())}
    dropped[f"{keys.ROLE_WORLD}/0"] = dict(w.drops.counts)
    expected = list(range(w.want)) if w.opts.wait_agents is None else []
    return w.arena.record(wall, dropped) | {
        "missed_commands": w.missed,
        "late_ticks": w.late_ticks,
        "missed_ticks": w.missed_ticks,
        "latency_ms": percentiles(w.latency),
        "lost_agents": sorted(set(w.lost)),
        "router_outages": w.outages,
        "resumed_at_s": w.resumed_at,
        "agents": {"expected": w.want, "present": sorted(w.ever_alive),
                   "never_appeared": [i for i in expected if i not in w.ever_alive]},
        "end": w.end_reason,
        "target_path_end_s": None if w.path_end_at is None else round(w.path_end_at, 3),
        "gbest": edge_totals([st.figures for st in others.values()]),
    }

"""The cell list in world/sim.py changes nothing: the same bodies, sensors and contacts as every pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.grid import near_pairs
from world import sim
from world.scenario import load_scenario

BENCH = Path(__file__).resolve().parent.parent / "bench" / "scenarios"


def _drive(monkeypatch, grid_above: int) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    monkeypatch.setattr(sim, "GRID_ABOVE", grid_above)
    sc = load_scenario(BENCH / "swarm-100.toml")
    arena = sim.make_arena(sc)
    # Squeeze the swarm together so robots see and bump each other.
    arena.state[:, :2] = 60 + (arena.state[:, :2] - 60) * 0.55
    rng = np.random.default_rng(4)
    bits = []
    for _ in range(150):
        wheels = rng.uniform(-9.4, 9.4, (arena.n, 2))
        arena.step({i: (float(a), float(b)) for i, (a, b) in enumerate(wheels)})
        bits.append(arena.sensors.copy())
    return np.array(arena.trail), np.array(bits), arena.collisions.as_dict()


def test_cell_list_gives_the_same_run_as_every_pair(monkeypatch):
    dense = _drive(monkeypatch, 10**9)
    grid = _drive(monkeypatch, 0)
    assert dense[2]["robot_robot"] > 0 and dense[1].any(), "the run must exercise contacts and sensors"
    assert np.array_equal(dense[0], grid[0])
    assert np.array_equal(dense[1], grid[1])
    assert dense[2] == grid[2]


def test_near_pairs_finds_exactly_the_close_pairs():
    xy = np.random.default_rng(1).uniform(0, 100, (400, 2))
    i, j = near_pairs(xy, 7.0)
    d = np.hypot(xy[:, 0, None] - xy[None, :, 0], xy[:, 1, None] - xy[None, :, 1])
    want = np.argwhere(np.triu(d < 7.0, 1))
    assert np.array_equal(np.stack([i, j], axis=1), want)


def test_a_thousand_robots_run_in_process_within_a_memory_bound(tmp_path):
    """1000 agents in one process share one frame view and pose history: a few steps,
    first-step claim flood included, stay far below the 12 MB per agent a per-agent
    history took (11.6 GB at 1000). Measured in a child so the figure is this run's peak."""
    import json
    import subprocess
    import sys

    code = """
import json, resource, tomllib
from pathlib import Path
from swarm.sweep import dump_toml
from world.local import run_local
from world.scenario import load_scenario
import sys
data = tomllib.load(open(sys.argv[1], "rb"))
data["time_limit"] = 1.0
p = Path(sys.argv[2]) / "s.toml"
p.write_text(dump_toml(data))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
s, _ = run_local(load_scenario(p))
print(json.dumps({"steps": s["steps"], "robots": s["robots"], "before_kb": before,
                  "peak_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""
    out = subprocess.run([sys.executable, "-c", code, str(BENCH / "swarm-1000.toml"), str(tmp_path)],
                         capture_output=True, text=True, timeout=240, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["robots"] == 1000 and r["steps"] == 25
    # The run's own growth: ~30 MB measured; a per-agent n-wide array would add GBs.
    assert r["peak_kb"] - r["before_kb"] < 200 * 1024, r

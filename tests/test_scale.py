"""The cell list in world/sim.py changes nothing: the same bodies, sensors and contacts as every pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np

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
    i, j = sim.near_pairs(xy, 7.0)
    d = np.hypot(xy[:, 0, None] - xy[None, :, 0], xy[:, 1, None] - xy[None, :, 1])
    want = np.argwhere(np.triu(d < 7.0, 1))
    assert np.array_equal(np.stack([i, j], axis=1), want)

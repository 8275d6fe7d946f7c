"""Where a scenario's robots start and how its targets move: pure functions of the scenario.

Kept apart from the arena's stepping (world/sim.py), which reads both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents.const import ROBOT_RADIUS
from world.scenario import Rect, Scenario, TargetSpec


def start_positions(sc: Scenario, rng: np.random.Generator) -> np.ndarray:
    """Random, non-overlapping starts in the home region: rows of x, y, theta."""
    h = sc.home
    lo = (h.x0 + ROBOT_RADIUS, h.y0 + ROBOT_RADIUS)
    hi = (h.x1 - ROBOT_RADIUS, h.y1 - ROBOT_RADIUS)
    out: list[tuple[float, float, float]] = []
    # Placed robots binned in cells of min_spacing: only the 3 x 3 cells round a draw can
    # hold one too close, so placing n robots costs O(n), with the same draws and tests.
    cells: dict[tuple[int, int], list[tuple[float, float]]] = {}
    gap = sc.min_spacing
    for _ in range(200_000 + 20 * sc.robots):
        if len(out) == sc.robots:
            break
        x, y = rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])
        cx, cy = math.floor(x / gap), math.floor(y / gap)
        near = (q for ox in (-1, 0, 1) for oy in (-1, 0, 1) for q in cells.get((cx + ox, cy + oy), ()))
        if all(math.hypot(x - a, y - b) >= gap for a, b in near) and not any(
                _disc_hits_rect(x, y, ROBOT_RADIUS + 1.0, r) for r in sc.obstacles):
            out.append((x, y, rng.uniform(-math.pi, math.pi)))
            cells.setdefault((cx, cy), []).append((x, y))
    if len(out) < sc.robots:
        raise ValueError(f"{sc.source}: robots.home: cannot place {sc.robots} robots "
                         f"{sc.min_spacing} cm apart in the home region")
    return np.array(out)


def _disc_hits_rect(x: float, y: float, r: float, rect: Rect) -> bool:
    cx, cy = min(max(x, rect.x0), rect.x1), min(max(y, rect.y0), rect.y1)
    return math.hypot(x - cx, y - cy) < r


@dataclass
class MovingTarget:
    """A target area that starts moving when a robot comes near and follows its path once."""

    spec: TargetSpec
    x: float = 0.0
    y: float = 0.0
    started: float | None = None  # s
    leg: int = 0
    track: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.x, self.y = self.spec.x, self.spec.y

    @property
    def moves(self) -> bool:
        return bool(self.spec.path) and self.spec.speed > 0

    @property
    def moving(self) -> bool:
        return self.started is not None and self.leg < len(self.spec.path)

    def advance(self, robots_xy: np.ndarray, now: float, dt: float) -> None:
        if not self.moves:
            return
        if self.started is None:
            d = np.hypot(robots_xy[:, 0] - self.x, robots_xy[:, 1] - self.y)
            if d.size and float(d.min()) < self.spec.trigger:
                self.started = now
            return
        budget = self.spec.speed * dt
        while budget > 0 and self.leg < len(self.spec.path):
            gx, gy = self.spec.path[self.leg]
            gap = math.hypot(gx - self.x, gy - self.y)
            if gap <= budget:
                self.x, self.y, budget = gx, gy, budget - gap
                self.leg += 1
            else:
                self.x += (gx - self.x) * budget / gap
                self.y += (gy - self.y) * budget / gap
                budget = 0.0
        self.track.append((self.x, self.y))

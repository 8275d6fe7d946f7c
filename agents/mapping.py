"""An occupancy grid a robot builds from its own sensor hits and track, and an A*
planner on it. Pure: no I/O, no clock; bounded memory (one small integer per
cell of the arena, whatever the run's length).

Cells not yet seen are taken as free (the free-space assumption of D* and
friends): a robot drives the straight way until its sensors find the way shut,
then the plan goes round what it has found, and a trap once mapped is left the
way it was entered and never re-entered.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable

import numpy as np

from agents.laws import Vec

CELL = 3.0  # cm per grid cell
HIT, MISS = 3, 1  # evidence added by a sensor hit, taken away by the robot's own body passing
FULL = 9  # evidence cap: a robot that stood by a wall for minutes forgets it as fast as one that touched it
OCCUPIED = 3  # evidence at which a cell is an obstacle
MAX_EXPANDED = 20000  # A* gives up (no plan) after this many cells


class OccupancyGrid:
    """Evidence per cell: sensor hits raise it, the robot's own track lowers it (a hit
    where the robot has since driven was another robot, not a wall)."""

    def __init__(self, width: float, height: float, cell: float = CELL) -> None:
        self.cell = cell
        self.nx, self.ny = max(1, math.ceil(width / cell)), max(1, math.ceil(height / cell))
        self.evidence = np.zeros((self.nx, self.ny), dtype=np.int8)
        self.version = 0  # bumped whenever the set of occupied cells changes

    def index(self, p: Vec) -> tuple[int, int]:
        return (min(self.nx - 1, max(0, int(p[0] / self.cell))), min(self.ny - 1, max(0, int(p[1] / self.cell))))

    def centre(self, c: tuple[int, int]) -> Vec:
        return ((c[0] + 0.5) * self.cell, (c[1] + 0.5) * self.cell)

    def _add(self, c: tuple[int, int], delta: int) -> None:
        before = self.evidence[c] >= OCCUPIED
        self.evidence[c] = min(FULL, max(0, int(self.evidence[c]) + delta))
        if (self.evidence[c] >= OCCUPIED) != before:
            self.version += 1

    def hit(self, points: Iterable[Vec]) -> None:
        for q in points:
            self._add(self.index(q), HIT)

    def passed(self, p: Vec) -> None:
        """The robot's centre is here: this cell holds no obstacle."""
        self._add(self.index(p), -MISS * FULL)

    def occupied(self) -> np.ndarray:
        return self.evidence >= OCCUPIED


def inflate(occ: np.ndarray, cells: int) -> np.ndarray:
    """Cells within `cells` (Chebyshev, rounded to a disc) of an occupied one."""
    out = occ.copy()
    nx, ny = occ.shape
    for dx in range(-cells, cells + 1):
        for dy in range(-cells, cells + 1):
            if dx * dx + dy * dy > cells * cells or (dx == 0 and dy == 0):
                continue
            src = occ[max(0, -dx):nx - max(0, dx), max(0, -dy):ny - max(0, dy)]
            out[max(0, dx):nx - max(0, -dx), max(0, dy):ny - max(0, -dy)] |= src
    return out


STEPS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
         (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)), (-1, -1, math.sqrt(2)))


def astar(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
    """The shortest 8-connected path of free cells from start to goal (both included),
    or None. The start cell may be blocked (a robot pressed to a wall): it is left."""
    nx, ny = blocked.shape
    if blocked[goal]:
        return None
    gx, gy = goal
    best = {start: 0.0}
    came: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(math.dist(start, goal), 0.0, start)]
    expanded = 0
    while heap:
        _, g, c = heapq.heappop(heap)
        if c == goal:
            path = [c]
            while c in came:
                c = came[c]
                path.append(c)
            return path[::-1]
        if g > best.get(c, math.inf):
            continue
        expanded += 1
        if expanded > MAX_EXPANDED:
            return None
        for dx, dy, w in STEPS:
            n = (c[0] + dx, c[1] + dy)
            if not (0 <= n[0] < nx and 0 <= n[1] < ny) or blocked[n]:
                continue
            if dx and dy and (blocked[c[0] + dx, c[1]] or blocked[c[0], c[1] + dy]):
                continue  # no squeezing diagonally between two blocked cells
            ng = g + w
            if ng < best.get(n, math.inf):
                best[n] = ng
                came[n] = c
                heapq.heappush(heap, (ng + math.hypot(gx - n[0], gy - n[1]), ng, n))
    return None


def line_free(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the straight line between two cells crosses no blocked cell (sampled at
    half-cell steps, the start cell excepted)."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1])) * 2
    for k in range(1, n + 1):
        c = (round(a[0] + (b[0] - a[0]) * k / n), round(a[1] + (b[1] - a[1]) * k / n))
        if c != a and blocked[c]:
            return False
    return True


def nearest_free(blocked: np.ndarray, c: tuple[int, int], reach: int = 6) -> tuple[int, int] | None:
    """The free cell nearest c within `reach` cells, c itself if free."""
    if not blocked[c]:
        return c
    nx, ny = blocked.shape
    best: tuple[float, tuple[int, int]] | None = None
    for dx in range(-reach, reach + 1):
        for dy in range(-reach, reach + 1):
            n = (c[0] + dx, c[1] + dy)
            if 0 <= n[0] < nx and 0 <= n[1] < ny and not blocked[n]:
                d = math.hypot(dx, dy)
                if best is None or d < best[0]:
                    best = (d, n)
    return None if best is None else best[1]


def waypoint(path: list[tuple[int, int]], blocked: np.ndarray) -> tuple[int, int]:
    """The furthest cell along the path still in straight sight of its start: the
    robot cuts the grid's staircase corners without cutting obstacle corners."""
    far = path[-1]
    for c in path[1:]:
        if not line_free(blocked, path[0], c):
            break
        far = c
    return far


class Planner:
    """The way to a goal over what one robot has sensed: straight while nothing known is
    in the way, else along an A* path kept until the map or the goal changes."""

    REPLAN_GOAL_MOVE = 3  # cells the goal may drift before the path is planned again
    OFF_PATH = 3  # cells from the path that make it stale

    def __init__(self, width: float, height: float, clearance: float, wall: float) -> None:
        self.grid = OccupancyGrid(width, height)
        self.grow = max(1, math.ceil(clearance / self.grid.cell))
        self.wall = max(1, math.ceil(wall / self.grid.cell))  # cells along the arena's edge kept clear of
        self._blocked: np.ndarray | None = None
        self._version = -1
        self.path: list[tuple[int, int]] = []
        self._goal: tuple[int, int] | None = None
        self._planned_at = -1
        self.plans = 0  # A* searches run, for tests and benchmarks

    def blocked(self) -> np.ndarray:
        if self._blocked is None or self._version != self.grid.version:
            b = inflate(self.grid.occupied(), self.grow)
            w = self.wall
            b[:w, :] = b[-w:, :] = True
            b[:, :w] = b[:, -w:] = True
            self._blocked, self._version = b, self.grid.version
        return self._blocked

    def heading(self, p: Vec, goal: Vec) -> float | None:
        """Direction to drive from p towards goal; None when no way is known to exist
        (the caller falls back on its sensors)."""
        blocked = self.blocked()
        s = self.grid.index(p)
        if blocked[s]:
            # Sensed points lie up to the sensors' reach beyond the surface, so after a hit
            # the robot often stands in the grown margin: around it only what was actually
            # sensed blocks, or it could not plan its way out.
            blocked = blocked.copy()
            k = self.grow + 1
            x0, x1, y0, y1 = max(0, s[0] - k), s[0] + k + 1, max(0, s[1] - k), s[1] + k + 1
            blocked[x0:x1, y0:y1] = self.grid.occupied()[x0:x1, y0:y1]
            blocked[s] = False
        g = nearest_free(blocked, self.grid.index(goal), reach=12)
        if g is None:
            return None
        if line_free(blocked, s, g):
            self.path = []
            return math.atan2(goal[1] - p[1], goal[0] - p[0])
        stale = (not self.path or self._planned_at != self.grid.version or self._goal is None
                 or max(abs(self._goal[0] - g[0]), abs(self._goal[1] - g[1])) > self.REPLAN_GOAL_MOVE)
        if not stale:
            near = min(range(len(self.path)), key=lambda i: max(abs(self.path[i][0] - s[0]),
                                                                abs(self.path[i][1] - s[1])))
            c = self.path[near]
            if max(abs(c[0] - s[0]), abs(c[1] - s[1])) > self.OFF_PATH:
                stale = True
            else:
                self.path = [s, *self.path[near + 1:]] if c != s else self.path[near:]
        if stale:
            self.plans += 1
            found = astar(blocked, s, g)
            self._planned_at, self._goal = self.grid.version, g
            if found is None:
                self.path = []
                return None
            self.path = found
        if len(self.path) < 2:
            return math.atan2(goal[1] - p[1], goal[0] - p[0])
        q = self.grid.centre(waypoint(self.path, blocked))
        return math.atan2(q[1] - p[1], q[0] - p[0])

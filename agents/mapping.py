"""An occupancy grid a robot builds from its own sensors and track, and a planner
on it. Pure: no I/O, no clock; bounded memory and work (one small integer and
one flag per cell, at most MAX_CELLS cells, whatever the arena or the run).

Cells not yet seen are taken as free (the free-space assumption of D* and
friends): a robot drives the straight way until its sensors find the way shut,
then the plan goes round what it has found, and a trap once mapped is left the
way it was entered and never re-entered.

A sensor is a 5 cm switch: a hit says something lies somewhere along its beam,
so the hit is put at the beam's end, which may be in front of the surface (a
ray at the edge of the beam touched a corner) or inside it. What a beam that
did not fire swept loses evidence, and what the robot's body covered is cleared
(robots are explained by their known poses before a hit is kept). So a narrow
gap first sensed from the side is opened again by the beams that look into it.

The planner is Dijkstra from the goal over the whole grid (scipy, in C),
bounded by the grid's size rather than by a count of expanded cells, weighted by
clearance: cells a robot fits through only tightly cost more than open ones, so
a narrow gap is taken only when it is the way.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agents.laws import Vec

CELL = 1.5  # cm per grid cell, fine enough to see a gap 2 cm wider than a robot
MAX_CELLS = 40000  # a larger arena gets coarser cells, so memory and a plan's cost are bounded
HIT, MISS = 3, 1  # evidence added by a sensor hit, taken by a beam that swept the cell and did not fire
FULL = 9  # evidence cap
OCCUPIED = 3  # evidence at which a cell is an obstacle
TIGHT_COST, NARROW_COST = 60.0, 10.0  # per cm, inside `tight` and `clearance` of a hit; open cells cost 1
NARROW_AHEAD = 6  # cells of the way ahead looked at for a narrow stretch
PURSUIT = 3  # cells ahead along a narrow way that the robot steers for
STEPS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
         (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)), (-1, -1, math.sqrt(2)))


class OccupancyGrid:
    """Evidence per cell: hits raise it, beams that did not fire lower it a little (a beam
    grazing a surface sweeps part of the cell the wall is in), the robot's own body
    clears it (a hit where it has since driven was another robot, not a wall)."""

    def __init__(self, width: float, height: float, cell: float = CELL) -> None:
        self.cell = max(cell, math.sqrt(width * height / MAX_CELLS))
        self.nx, self.ny = max(1, math.ceil(width / self.cell)), max(1, math.ceil(height / self.cell))
        self.evidence = np.zeros((self.nx, self.ny), dtype=np.int8)
        self.version = 0  # bumped whenever the set of occupied cells changes

    def index(self, p: Vec) -> tuple[int, int]:
        return (min(self.nx - 1, max(0, int(p[0] / self.cell))), min(self.ny - 1, max(0, int(p[1] / self.cell))))

    def centre(self, c: tuple[int, int]) -> Vec:
        return ((c[0] + 0.5) * self.cell, (c[1] + 0.5) * self.cell)

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ix = np.clip((points[:, 0] / self.cell).astype(int), 0, self.nx - 1)
        iy = np.clip((points[:, 1] / self.cell).astype(int), 0, self.ny - 1)
        return ix, iy

    def hit(self, points: Iterable[Vec]) -> None:
        for q in points:
            self._add(np.array([q], dtype=float), HIT)

    def clear(self, points: np.ndarray, amount: int = MISS) -> None:
        """These points (n x 2, cm) were seen free: less evidence in their cells (each once)."""
        if len(points):
            self._add(points, -amount)

    def _add(self, points: np.ndarray, delta: int) -> None:
        ix, iy = self._cells(points)
        before = self.evidence[ix, iy] >= OCCUPIED
        after = np.clip(self.evidence[ix, iy].astype(int) + delta, 0, FULL)
        self.evidence[ix, iy] = after  # a cell named twice changes once
        if (before != (after >= OCCUPIED)).any():
            self.version += 1

    def passed(self, p: Vec, radius: float = 0.0) -> None:
        """The robot's body (a disc of `radius` round p) is here: no obstacle under it."""
        r = np.arange(-radius, radius + 1e-9, self.cell / 2) if radius > 0 else np.zeros(1)
        dx, dy = np.meshgrid(r, r)
        inside = dx * dx + dy * dy <= radius * radius + 1e-9
        self.clear(np.column_stack([p[0] + dx[inside], p[1] + dy[inside]]), FULL)

    def occupied(self) -> np.ndarray:
        return self.evidence >= OCCUPIED


def line_free(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the straight line between two cells crosses no blocked cell (sampled at
    half-cell steps, the start cell excepted)."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1])) * 2
    for k in range(1, n + 1):
        c = (round(a[0] + (b[0] - a[0]) * k / n), round(a[1] + (b[1] - a[1]) * k / n))
        if c != a and blocked[c]:
            return False
    return True


class Lattice:
    """The 8-connected grid as a fixed sparse structure: a plan only fills in the weights."""

    def __init__(self, nx: int, ny: int) -> None:
        self.nx, self.ny = nx, ny
        xs, ys = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self.neighbour = np.zeros((nx * ny, len(STEPS)), dtype=np.int64)
        self.valid = np.zeros((nx * ny, len(STEPS)), dtype=bool)
        self.length = np.array([w for _, _, w in STEPS])
        self.steps = STEPS
        for k, (dx, dy, _) in enumerate(STEPS):
            qx, qy = xs + dx, ys + dy
            ok = (qx >= 0) & (qx < nx) & (qy >= 0) & (qy < ny)
            self.neighbour[:, k] = (np.clip(qx, 0, nx - 1) * ny + np.clip(qy, 0, ny - 1)).ravel()
            self.valid[:, k] = ok.ravel()
        self.indptr = np.arange(0, len(STEPS) * nx * ny + 1, len(STEPS))

    def tree(self, cost: np.ndarray, occ: np.ndarray, goal: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Cost to the goal and the next cell towards it (flat index, -9999 if none), for every cell."""
        c, o = cost.ravel(), occ.ravel()
        n = self.neighbour
        ok = self.valid & ~o[:, None] & ~o[n]
        for k, (dx, dy, _) in enumerate(self.steps):
            if dx and dy:  # no squeezing diagonally between two occupied cells
                side_x = np.roll(occ, -dx, axis=0).ravel()
                side_y = np.roll(occ, -dy, axis=1).ravel()
                ok[:, k] &= ~(side_x | side_y)
        w = np.where(ok, self.length[None, :] * (c[:, None] + c[n]) / 2, np.inf)
        # Edges point from each cell to its neighbours; Dijkstra from the goal over the
        # reversed graph gives every cell's way to it (the weights are symmetric).
        g = csr_matrix((w.ravel(), n.ravel(), self.indptr), shape=(c.size, c.size))
        dist, pred = dijkstra(g, directed=True, indices=goal[0] * self.ny + goal[1], return_predecessors=True)
        return dist, pred


class Planner:
    """The way to a goal over what one robot has sensed: straight while nothing known is
    in the way, else along the cheapest way to the goal, kept until the map changes on
    it or the goal moves."""

    REPLAN_GOAL_MOVE = 3  # cells the goal may drift before the way is planned again
    REPLAN_EVERY = 50  # map changes after which the way is planned again anyway (shortcuts opened)

    def __init__(self, width: float, height: float, clearance: float, wall: float, tight: float = 4.0) -> None:
        self.grid = OccupancyGrid(width, height)
        self.wide, self.tight, self.wall = clearance, tight, wall
        self.lattice: Lattice | None = None
        self._clear: np.ndarray | None = None
        self._version = -1
        self._tree: tuple[int, np.ndarray, np.ndarray] | None = None  # (map version, cost, pred)
        self._goal: tuple[int, int] | None = None
        self.path: list[tuple[int, int]] = []
        self.plans = 0  # searches run, for tests and benchmarks
        self.narrow = False  # the way from here runs, for the next few cells, where a robot barely fits

    def clearance(self) -> np.ndarray:
        if self._clear is None or self._version != self.grid.version:
            g = self.grid
            padded = np.pad(~g.occupied(), 1, constant_values=True)
            d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * g.cell
            ex = np.minimum(np.arange(g.nx) + 0.5, g.nx - np.arange(g.nx) - 0.5) * g.cell
            ey = np.minimum(np.arange(g.ny) + 0.5, g.ny - np.arange(g.ny) - 0.5) * g.cell
            # The arena's edge is a wall a robot keeps `wall` from: as if a hit were there.
            edge = np.minimum(ex[:, None], ey[None, :]) - (self.wall - self.wide)
            self._clear, self._version = np.minimum(d, edge), g.version
        return self._clear

    def _plan(self, goal: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        g = self.grid
        if self.lattice is None:
            self.lattice = Lattice(g.nx, g.ny)
        clear = self.clearance()
        cost = np.where(clear >= self.wide, 1.0, np.where(clear >= self.tight, NARROW_COST, TIGHT_COST))
        self.plans += 1
        dist, pred = self.lattice.tree(cost, g.occupied(), goal)
        self._tree, self._goal = (g.version, dist, pred), goal
        return dist, pred

    def heading(self, p: Vec, goal: Vec) -> float | None:
        """Direction to drive from p towards goal; None when no way is known to exist
        (the caller falls back on its sensors)."""
        g = self.grid
        clear = self.clearance()
        s, gc = g.index(p), g.index(goal)
        if clear[gc] < self.tight:  # the goal itself by a hit: the nearest cell that is not
            near = np.argwhere(clear >= self.tight)
            if len(near) == 0:
                return None
            i, j = near[np.argmin(((near - np.array(gc)) ** 2).sum(axis=1))].tolist()
            gc = (int(i), int(j))
        self.narrow = False
        if s == gc or line_free(clear < self.wide, s, gc):
            self.path = []
            return math.atan2(goal[1] - p[1], goal[0] - p[0])
        tree = self._tree
        stale = (tree is None or self._goal is None
                 or max(abs(self._goal[0] - gc[0]), abs(self._goal[1] - gc[1])) > self.REPLAN_GOAL_MOVE
                 or g.version - tree[0] > self.REPLAN_EVERY)
        if not stale and tree is not None and tree[0] != g.version:
            stale = not self._walk_free(s, tree[2])
        dist, pred = self._plan(gc) if stale or tree is None else (tree[1], tree[2])
        if not math.isfinite(dist[s[0] * g.ny + s[1]]):
            self.path = []
            return None
        self.path = self._walk(s, pred)
        self.narrow = any(clear[c] < self.wide for c in self.path[:NARROW_AHEAD])
        if len(self.path) < 2:
            return math.atan2(goal[1] - p[1], goal[0] - p[0])
        # Where the way is narrow, follow it closely (a few cells ahead), square to it.
        q = g.centre(self.path[min(PURSUIT, len(self.path) - 1)] if self.narrow else self._waypoint(self.path, clear))
        return math.atan2(q[1] - p[1], q[0] - p[0])

    def _walk(self, s: tuple[int, int], pred: np.ndarray, limit: int = 400) -> list[tuple[int, int]]:
        """The cells from s along the tree towards the goal (the first `limit` of them)."""
        ny, out, k = self.grid.ny, [s], s[0] * self.grid.ny + s[1]
        for _ in range(limit):
            k = int(pred[k])
            if k < 0:
                break
            out.append((k // ny, k % ny))
        return out

    def _walk_free(self, s: tuple[int, int], pred: np.ndarray) -> bool:
        occ = self.grid.occupied()
        return not any(occ[c] for c in self._walk(s, pred))

    def _waypoint(self, path: list[tuple[int, int]], clear: np.ndarray) -> tuple[int, int]:
        """The furthest cell along the path in straight sight of its start over cells no
        tighter than the start's: the robot cuts the grid's staircase corners, not obstacle
        corners, and meets a narrow way at its mouth, square, rather than cutting into it
        on a slant. Inside a narrow way, a few cells ahead along it."""
        start = min(self.wide, float(clear[path[0]]))
        far = path[1]
        for i, c in enumerate(path[1:], 1):
            if clear[c] < start - 1e-6:
                return far if far != path[0] else path[min(i + 2, len(path) - 1)]
            if not line_free(clear < start - 1e-6, path[0], c):
                break
            far = c
        return far

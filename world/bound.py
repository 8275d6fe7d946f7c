"""The obstacle-aware lower bound on time to all reached.

Each robot's shortest collision-free path from its start to the nearest point
of a target area, over a visibility graph of the obstacles grown by the robot
radius, driven at v_max; the swarm's bound is the slowest robot's. The bound
knows the obstacles; the robots do not. It ignores turning and other robots,
so no controller reaches it.

A rectangle grown by a radius is a rounded rectangle; the polygon used here
has its vertices on the rounded corners (0, 45, 90 degrees of each arc), so
it lies inside the true grown shape and a path that clears the polygon may
cut a corner the robot could not: the figure stays a lower bound (at most
~0.6 cm per corner passed). Pure functions; world/sim.py calls `bound_s`.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

from agents.const import ROBOT_RADIUS, V_MAX
from world.scenario import Rect

Vec = tuple[float, float]
Poly = tuple[Vec, ...]  # convex, counter-clockwise
EPS = 1e-6  # cm: a segment along an edge or through a vertex touches, it does not cross
TARGET_SAMPLES = 72  # points round a target's rim tried as ends when its nearest point is hidden


def grown(rect: Rect, r: float) -> Poly:
    """`rect` grown by `r`: a convex polygon inscribed in the rounded rectangle."""
    corners = ((rect.x1, rect.y0, -90.0), (rect.x1, rect.y1, 0.0), (rect.x0, rect.y1, 90.0), (rect.x0, rect.y0, 180.0))
    pts: list[Vec] = []
    for cx, cy, start in corners:
        for k in (0.0, 45.0, 90.0):
            a = math.radians(start + k)
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return tuple(pts)


def _inside(p: Vec, poly: Poly, eps: float = EPS) -> bool:
    """Strictly inside (by more than eps) a convex counter-clockwise polygon."""
    n = len(poly)
    for i in range(n):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        if (ex * (p[1] - ay) - ey * (p[0] - ax)) / math.hypot(ex, ey) <= eps:
            return False
    return True


def crosses(a: Vec, b: Vec, poly: Poly) -> bool:
    """Whether segment a-b passes through the polygon's interior (Cyrus-Beck clipping
    against the polygon shrunk by EPS): sliding along an edge is allowed."""
    t0, t1 = 0.0, 1.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = len(poly)
    for i in range(n):
        (px, py), (qx, qy) = poly[i], poly[(i + 1) % n]
        ex, ey = qx - px, qy - py
        length = math.hypot(ex, ey)
        # Inward normal (left of a counter-clockwise edge); inside: dist > EPS.
        nx, ny = -ey / length, ex / length
        dist0 = nx * (a[0] - px) + ny * (a[1] - py) - EPS
        rate = nx * dx + ny * dy
        if abs(rate) < 1e-12:
            if dist0 <= 0:
                return False
            continue
        t = -dist0 / rate
        if rate > 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1:
            return False
    return (t1 - t0) * math.hypot(dx, dy) > EPS


def _clear(a: Vec, b: Vec, polys: Sequence[Poly]) -> bool:
    return not any(crosses(a, b, q) for q in polys)


def _in_box(p: Vec, box: tuple[float, float, float, float]) -> bool:
    return box[0] - EPS <= p[0] <= box[2] + EPS and box[1] - EPS <= p[1] <= box[3] + EPS


class Graph:
    """The visibility graph among the grown obstacles' vertices in one arena, built once
    and reused for every robot's start."""

    def __init__(self, width: float, height: float, obstacles: Sequence[Rect], r: float = ROBOT_RADIUS) -> None:
        self.box = (r, r, width - r, height - r)  # where a robot's centre can be
        self.polys = [grown(o, r) for o in obstacles]
        self.nodes: list[Vec] = [v for q in self.polys for v in q
                                 if _in_box(v, self.box) and not any(_inside(v, o) for o in self.polys)]
        n = len(self.nodes)
        self.edges: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                a, b = self.nodes[i], self.nodes[j]
                if _clear(a, b, self.polys):
                    d = math.dist(a, b)
                    self.edges[i].append((j, d))
                    self.edges[j].append((i, d))

    def _ends(self, p: Vec, centre: Vec, radius: float) -> float | None:
        """Length of the straight way from p into the disc, or None if every way is blocked."""
        d = math.dist(p, centre)
        if d <= radius:
            return 0.0
        near = (centre[0] + (p[0] - centre[0]) * radius / d, centre[1] + (p[1] - centre[1]) * radius / d)
        if _clear(p, near, self.polys):
            return d - radius
        best: float | None = None
        for k in range(TARGET_SAMPLES):
            a = 2 * math.pi * k / TARGET_SAMPLES
            q = (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a))
            if _in_box(q, self.box) and _clear(p, q, self.polys):
                e = math.dist(p, q)
                best = e if best is None or e < best else best
        return best

    def to_targets(self, targets: Sequence[tuple[Vec, float]]) -> list[float]:
        """cm from every graph node into the nearest target disc: Dijkstra backwards from
        the discs, computed once per arena and shared by every robot's start."""
        n = len(self.nodes)
        dist = [math.inf] * n
        for i, v in enumerate(self.nodes):
            for c, r in targets:
                e = self._ends(v, c, r)
                if e is not None and e < dist[i]:
                    dist[i] = e
        heap = [(d, i) for i, d in enumerate(dist) if d < math.inf]
        heapq.heapify(heap)
        while heap:
            d, i = heapq.heappop(heap)
            if d > dist[i]:
                continue
            for j, w in self.edges[i]:
                if d + w < dist[j]:
                    dist[j] = d + w
                    heapq.heappush(heap, (d + w, j))
        return dist

    def shortest(self, start: Vec, targets: Sequence[tuple[Vec, float]], to: list[float] | None = None) -> float:
        """cm: the shortest collision-free path from start into the nearest of the target
        discs (centre, radius); inf when none can be reached. `to` is `to_targets(targets)`."""
        to = self.to_targets(targets) if to is None else to
        best = math.inf
        for c, r in targets:
            e = self._ends(start, c, r)
            if e is not None:
                best = min(best, e)
        for v, d in zip(self.nodes, to, strict=True):
            if d < math.inf and math.dist(start, v) + d < best and _clear(start, v, self.polys):
                best = math.dist(start, v) + d
        return best


def straight(start: Vec, targets: Sequence[tuple[Vec, float]]) -> float:
    """cm: the straight-line distance to the nearest target's edge, obstacles ignored."""
    return min(max(0.0, math.dist(start, c) - r) for c, r in targets)


def bound_s(width: float, height: float, obstacles: Sequence[Rect], starts: Sequence[Vec],
            targets: Sequence[tuple[Vec, float]], v_max: float = V_MAX) -> float:
    """s: the slowest robot's obstacle-aware shortest path at v_max (inf if one cannot get there)."""
    g = Graph(width, height, obstacles)
    to = g.to_targets(targets)
    return max(g.shortest(s, targets, to) for s in starts) / v_max

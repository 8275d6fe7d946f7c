"""What the agents of one process know of a frame, built once and shared.

A frame carries every robot's pose, but an agent needs its own pose, the
robots near it and, for the claim check, each robot's recent track. Looking
these up in the frame's tuple of poses costs every agent O(n), so the swarm
O(n^2). `FrameView` holds one frame as arrays with a cell list, built once per
frame; `SharedSight` holds the last view and the pose history, so every agent
hosted in a process (in-process runs, `swarm agent --ids`) reads the same ones.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np

from agents import const
from agents.claims import ClaimRules, PoseHistory
from agents.grid import close_pairs
from agents.messages import Frame, Pose


class FrameView:
    """One frame as arrays, with who is near whom among its fresh poses."""

    def __init__(self, frame: Frame) -> None:
        self.frame = frame
        poses = frame.poses
        n = len(poses)
        self.ids = np.fromiter((p.robot for p in poses), np.int64, n)
        self.xy = np.fromiter((v for p in poses for v in (p.x, p.y)), float, 2 * n).reshape(n, 2)
        self.row = {p.robot: i for i, p in enumerate(poses)}
        # Only fresh poses count: an ageing pose is no robot an agent can see.
        self.fresh = [i for i, p in enumerate(poses) if frame.stamp - p.stamp <= const.POSE_STALE_AFTER]
        self._near: dict[float, list[list[int]]] = {}  # radius -> per row, the fresh rows nearer than it
        self._xy: list[tuple[float, float]] | None = None  # per row (x, y), once asked for

    def pose(self, robot: int) -> Pose | None:
        i = self.row.get(robot)
        return None if i is None else self.frame.poses[i]

    def others(self, robot: int, radius: float) -> tuple[Pose, ...]:
        """Fresh poses of the other robots nearer than `radius` cm to `robot`, in frame
        order (the order the full scan gave, so consumers see the same sequence)."""
        poses = self.frame.poses
        me = self.row.get(robot)
        if not math.isfinite(radius):
            return tuple(poses[i] for i in self.fresh if i != me)
        if me is None:
            return ()
        near = self._near.get(radius)
        if near is None:
            near = self._near[radius] = self._neighbours(radius)
        return tuple(map(poses.__getitem__, near[me]))

    def others_xy(self, robot: int, radius: float) -> list[tuple[float, float]]:
        """`others`' positions, (x, y) each, in the same order, without their Pose objects."""
        me = self.row.get(robot)
        if me is None or not math.isfinite(radius):
            return [(q.x, q.y) for q in self.others(robot, radius)]
        near = self._near.get(radius)
        if near is None:
            near = self._near[radius] = self._neighbours(radius)
        if self._xy is None:
            self._xy = [(p.x, p.y) for p in self.frame.poses]
        return list(map(self._xy.__getitem__, near[me]))

    def _neighbours(self, radius: float) -> list[list[int]]:
        """Per row, the other fresh rows nearer than `radius`, ascending: one cell-list
        query (agents.grid) for the whole frame instead of a scan per agent."""
        n = len(self.frame.poses)
        if n < 2:
            return [[] for _ in range(n)]
        i, j = close_pairs(self.xy, radius)
        me, other = np.concatenate([i, j]), np.concatenate([j, i])
        fresh = np.zeros(n, dtype=bool)
        fresh[self.fresh] = True
        seen = fresh[other]
        me, other = me[seen], other[seen]
        order = np.lexsort((other, me))
        bounds = np.searchsorted(me[order], np.arange(n + 1)).tolist()  # each row's run of the sorted pairs
        rows = other[order].tolist()
        return [rows[a:b] for a, b in pairwise(bounds)]


class SharedSight:
    """The last frame's view and the pose history, for every agent of one process.

    Agents of one process see the same frames, so the first agent to handle a
    frame builds its view and adds it to the history; the others reuse both.
    """

    def __init__(self, robots: int, rules: ClaimRules) -> None:
        self.history = PoseHistory(robots, rules)
        self.view: FrameView | None = None

    def see(self, frame: Frame) -> FrameView:
        if self.view is None or self.view.frame is not frame:
            self.view = FrameView(frame)
            self.history.add_view(self.view)
        return self.view

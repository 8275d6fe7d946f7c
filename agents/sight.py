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

import numpy as np

from agents import const
from agents.claims import ClaimRules, PoseHistory
from agents.messages import Frame, Pose


class FrameView:
    """One frame as arrays, with its fresh poses binned in square cells of `cell` cm."""

    def __init__(self, frame: Frame, cell: float = const.NEIGHBOUR_CELL) -> None:
        self.frame = frame
        poses = frame.poses
        n = len(poses)
        self.ids = np.fromiter((p.robot for p in poses), np.int64, n)
        self.xy = np.array([(p.x, p.y) for p in poses], dtype=float).reshape(n, 2)
        self.row = {p.robot: i for i, p in enumerate(poses)}
        self.cell = cell
        # Only fresh poses are binned: an ageing pose is no robot an agent can see.
        fresh = [i for i, p in enumerate(poses) if frame.stamp - p.stamp <= const.POSE_STALE_AFTER]
        self.fresh = fresh
        self.cells: dict[tuple[int, int], list[int]] = {}
        keys = np.floor(self.xy[fresh] / cell).astype(np.int64).tolist() if fresh else []
        for i, (cx, cy) in zip(fresh, keys, strict=True):
            self.cells.setdefault((cx, cy), []).append(i)

    def pose(self, robot: int) -> Pose | None:
        i = self.row.get(robot)
        return None if i is None else self.frame.poses[i]

    def others(self, robot: int, radius: float) -> tuple[Pose, ...]:
        """Fresh poses of the other robots within `radius` cm of `robot`, in frame order
        (the order the full scan gave, so consumers see the same sequence)."""
        poses = self.frame.poses
        me = self.row.get(robot)
        if not math.isfinite(radius):
            return tuple(poses[i] for i in self.fresh if i != me)
        if me is None:
            return ()
        x, y = poses[me].x, poses[me].y
        reach = math.ceil(radius / self.cell)
        cx, cy = math.floor(x / self.cell), math.floor(y / self.cell)
        rows: list[int] = []
        for ox in range(-reach, reach + 1):
            for oy in range(-reach, reach + 1):
                found = self.cells.get((cx + ox, cy + oy))
                if found:
                    rows.extend(found)
        rows.sort()
        r2 = radius * radius
        out = []
        for i in rows:
            p = poses[i]
            if i != me and (p.x - x) ** 2 + (p.y - y) ** 2 <= r2:
                out.append(p)
        return tuple(out)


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

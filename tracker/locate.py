"""From detections to arena poses, and the honest ageing of robots not seen.

Pure: plain data in, plain data out; the capture loop (`tracker.node`) and the
tests drive it the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents.const import POSE_MARGIN
from agents.messages import Frame, Pose, Target
from tracker import geometry as g
from tracker.arena import ArenaConfig
from tracker.detect import Detection

# A camera pose whose corner markers reproject worse than this is a misdetection.
MAX_CAMERA_RMS = 3.0  # px


@dataclass(frozen=True)
class Located:
    camera: g.CameraPose | None  # None: not enough fixed markers seen yet
    camera_rms: float  # px
    robots: dict[int, tuple[float, float, float]]  # robot -> x, y (cm), heading (rad)
    rejected: int  # robot markers seen but not used (outside the arena, duplicated)
    trouble: str = ""  # with camera None: why the arena could not be placed, and what to do
    targets: dict[int, tuple[float, float]] = field(default_factory=dict)  # target -> x, y (cm) of its marker


class Locator:
    """Solves the camera from the fixed markers each frame (keeping the last good pose
    when too few are seen) and puts each robot marker on its plane."""

    def __init__(self, arena: ArenaConfig, intrinsics: g.Intrinsics | None) -> None:
        self.arena = arena
        self.intrinsics = intrinsics  # None: estimated from the first view of all fixed markers
        self.calibrated = intrinsics is not None
        self.camera: g.CameraPose | None = None
        self._fixed = {c.id: g.marker_corners(c.x, c.y, arena.corner_size, c.heading, arena.corner_height)
                       for c in arena.corners}
        self._robot_of = arena.robot_of()
        self._target_of = {m: j for j, m in enumerate(arena.target_markers)}

    def locate(self, detections: list[Detection], size: tuple[int, int]) -> Located:
        arena = self.arena
        fixed = [d for d in detections if d.id in self._fixed]
        rms = math.nan
        if self.intrinsics is None and len(fixed) == len(self._fixed):
            self.intrinsics = g.estimate_intrinsics(
                size, np.concatenate([d.corners for d in fixed]),
                np.concatenate([self._fixed[d.id] for d in fixed]))
        intr = self.intrinsics
        if intr is not None and len(fixed) >= 2:  # 8 coplanar points, not all on one line
            pix = np.concatenate([d.corners for d in fixed])
            obj = np.concatenate([self._fixed[d.id] for d in fixed])
            try:
                pose, rms = g.solve_camera(intr, pix, obj)
            except ValueError:
                pose, rms = None, math.inf
            if pose is not None and rms <= MAX_CAMERA_RMS:
                self.camera = pose
        robots: dict[int, tuple[float, float, float]] = {}
        rejected = 0
        if self.camera is None or intr is None:
            return Located(None, rms, robots, 0, self._trouble(len(fixed), rms))
        seen: dict[int, int] = {}
        for d in detections:
            robot = self._robot_of.get(d.id)
            if robot is not None:
                seen[robot] = seen.get(robot, 0) + 1
        m = POSE_MARGIN  # cm beyond the walls: agents drop a whole frame with a pose further out
        for d in detections:
            robot = self._robot_of.get(d.id)
            if robot is None:
                continue
            if seen[robot] > 1:  # one robot id twice: a misread; neither copy can be trusted
                rejected += 1
                continue
            xy = g.rays_to_plane(self.camera, g.normalise(intr, d.corners), arena.robot_height)
            x, y, heading = g.marker_pose(xy)
            if not (-m <= x <= arena.width + m and -m <= y <= arena.height + m):
                rejected += 1
                continue
            robots[robot] = (x, y, g.wrap_angle(heading + arena.heading_offset))
        return Located(self.camera, rms, robots, rejected, targets=self._targets(detections, self.camera, intr))

    def _targets(self, detections: list[Detection], camera: g.CameraPose,
                 intr: g.Intrinsics) -> dict[int, tuple[float, float]]:
        """Each target marker seen, on its plane; one outside the arena is a misread."""
        a, m, out = self.arena, POSE_MARGIN, {}
        for d in detections:
            if (j := self._target_of.get(d.id)) is not None:
                x, y, _ = g.marker_pose(g.rays_to_plane(camera, g.normalise(intr, d.corners), a.target_height))
                if -m <= x <= a.width + m and -m <= y <= a.height + m:
                    out[j] = (x, y)
        return out

    def _trouble(self, seen: int, rms: float) -> str:
        n = len(self._fixed)
        if seen == n and rms > MAX_CAMERA_RMS:
            fit = (f"all {n} fixed markers were found but their corners fit the camera model only to {rms:.1f} px "
                   f"(limit {MAX_CAMERA_RMS:.0f} px)")
            if self.calibrated:
                return f"{fit}: check that the calibration is this camera's and the arena file's marker positions"
            return (f"{fit}: the lens is too distorted for an uncalibrated camera; calibrate it (swarm tracker "
                    "calibrate --camera ... --calibration camera.toml) and track with --calibration camera.toml")
        need = n if self.intrinsics is None else 2
        return (f"{seen} of {n} fixed markers seen ({need} needed"
                + (" in one frame to estimate an uncalibrated camera" if self.intrinsics is None else "") + ")")


@dataclass
class PoseBook:
    """Every robot's last sighting. A robot not seen keeps its old stamp, so receivers
    see it age; after `drop_after` it leaves the frames altogether."""

    arena: ArenaConfig
    last: dict[int, Pose] = field(default_factory=dict)
    where: dict[int, tuple[float, float]] = field(default_factory=dict)  # target -> last seen x, y
    seq: int = 0
    epoch: int = 0  # this run of the tracker (messages.Frame.epoch); the node sets its start time

    def frame(self, stamp: float, robots: dict[int, tuple[float, float, float]],
              targets: dict[int, tuple[float, float]] | None = None) -> Frame:
        for robot, (x, y, theta) in robots.items():
            self.last[robot] = Pose(robot, x, y, theta, stamp)
        self.last = {r: p for r, p in self.last.items() if stamp - p.stamp <= self.arena.drop_after}
        # A target is where its marker was last seen (a robot over it hides it), else where the file says.
        self.where.update(targets or {})
        tg = tuple(Target(t.target, *self.where.get(t.target, (t.x, t.y)), t.radius) for t in self.arena.targets)
        frame = Frame(self.seq, stamp, tuple(self.last[r] for r in sorted(self.last)), tg, self.epoch)
        self.seq += 1
        return frame

"""Steering pieces both shipped controllers use: sensed-obstacle memory, the
paper's drift round an obstacle, the nearest free heading, settling inside an
area. Pure functions and small state objects, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_ANGLES, SENSOR_BITS, SENSOR_RANGE
from agents.laws import Vec
from agents.messages import Pose
from agents.protocol import Observation

SETTLE_RADIUS = 2.0  # cm from a target's centre where a robot that reached it stops
HEADING_STEP = math.pi / 16  # rad between the headings tried when the way is blocked
DRIFT_PROGRESS = 1.0  # cm nearer the target than at the obstacle ends a drift
DRIFT_GIVE_UP = 20.0  # s of drifting before trying afresh


def sensed_points(pose: Pose, bits: int, robots: tuple[Pose, ...]) -> list[Vec]:
    """Where each firing sensor points, unless a robot we can see explains it:
    robots move on, walls and obstacles stay."""
    reach = ROBOT_RADIUS + SENSOR_RANGE
    out = []
    for bit, angle in zip(SENSOR_BITS, SENSOR_ANGLES, strict=True):
        if bits & bit:
            a = pose.theta + angle
            q = (pose.x + reach * math.cos(a), pose.y + reach * math.sin(a))
            if all(laws.distance(q, (r.x, r.y)) > ROBOT_DIAMETER for r in robots):
                out.append(q)
    return out


@dataclass
class ObstacleMemory:
    """Points where the robot's sensors fired, kept for a while (they may be robots that move on)."""

    keep: float  # s
    # Half-width of the strip checked ahead. The sensors' reach (8.5 cm) keeps a robot
    # that follows a wall out of its sensors' range; less lets a robot that has sensed
    # walls all round (a corner) still find a way out.
    width: float = ROBOT_RADIUS + SENSOR_RANGE  # cm
    limit: int | None = None  # points kept at most (the newest), so memory and CPU per step are bounded
    points: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, time

    def sense(self, pose: Pose, bits: int, now: float, robots: tuple[Pose, ...]) -> None:
        """Remember where a firing sensor points, unless a robot we can see explains it:
        robots move on, walls and obstacles stay."""
        self.points = [p for p in self.points if now - p[2] <= self.keep]
        self.points.extend((x, y, now) for x, y in sensed_points(pose, bits, robots))
        if self.limit is not None and len(self.points) > self.limit:
            del self.points[:len(self.points) - self.limit]

    def blocked(self, p: Vec, direction: float, lookahead: float) -> bool:
        """Sect. 3.4's "near an obstacle area": a remembered point lies in the corridor
        the robot's body would sweep over the next `lookahead` cm."""
        return laws.corridor_blocked(p, direction, ((x, y) for x, y, _ in self.points),
                                     self.width, lookahead)


@dataclass
class Drift:
    """Sect. 1's "circular drift" round an obstacle, read as a bug algorithm: keep to
    one side of the obstacle, heading as near the target as the way allows, until the
    robot is nearer the target than where the obstacle stopped it. Without the side
    and the exit rule, the pull back to pBest swings a robot to and fro in front of
    the obstacle for ever (a local minimum of the distance)."""

    active: bool = False
    side: int = 0  # +1 round to the left, -1 to the right
    hit_distance: float = math.inf  # cm to the target where the obstacle was met
    since: float = 0.0  # s

    def heading(self, toward: float, distance: float, blocked: Callable[[float], bool], now: float) -> float:
        if self.active and (distance < self.hit_distance - DRIFT_PROGRESS or now - self.since > DRIFT_GIVE_UP):
            self.active = False
        if not self.active:
            self.active, self.side, self.hit_distance, self.since = True, 0, distance, now
        if not blocked(toward):
            return toward
        found = free_heading(toward, blocked, self.side)
        if found is None and self.side != 0:  # that side is closed (a corner): try the other
            self.side = -self.side
            found = free_heading(toward, blocked, self.side)
        if found is None:
            self.side = 0
            return laws.wrap(toward + math.pi)
        if self.side == 0:
            self.side = 1 if laws.wrap(found - toward) > 0 else -1
        return found


def free_heading(heading: float, blocked: Callable[[float], bool], side: int = 0,
                 span: float = math.pi) -> float | None:
    """The unblocked direction nearest the wanted one, in 11.25 deg steps up to `span`
    either way; only to one `side` (+1 left, -1 right) when given. None if all blocked."""
    for k in range(1, int(span / HEADING_STEP + 1e-9) + 1):
        for sign in ((1, -1) if side == 0 else (side,)):
            h = heading + sign * k * HEADING_STEP
            if not blocked(h):
                return laws.wrap(h)
    return None


def settle(obs: Observation, centre: Vec, cfg: ControllerConfig) -> tuple[float, float]:
    """Inside the target area: move on towards the centre, around robots already
    there, so the rim stays free for those still coming; stop at the centre or when
    every way inwards is taken."""
    p = (obs.pose.x, obs.pose.y)
    if laws.distance(p, centre) <= SETTLE_RADIUS:
        return 0.0, 0.0
    robots = [(r.x, r.y) for r in obs.others]

    def blocked(direction: float) -> bool:
        return laws.corridor_blocked(p, direction, robots, ROBOT_DIAMETER + 0.5, ROBOT_DIAMETER + 4.0)

    heading: float | None = laws.bearing(p, centre)
    assert heading is not None
    if blocked(heading):
        heading = free_heading(heading, blocked, span=math.pi / 2)
        if heading is None:
            return 0.0, 0.0
    return laws.steer(obs.pose.theta, heading, cfg.v_max / 2, cfg.steer_gain)



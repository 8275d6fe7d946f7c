"""Controllers: one `step(Observation) -> Decision` each, built from `agents.laws`.

A controller holds only its robot's own memory (PSO velocity, pBest per
target, sensed obstacles) and its own random generator; everything else comes
in the observation. No I/O here: the agent node feeds it and publishes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np

from agents import const, laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_ANGLES, SENSOR_RANGE
from agents.laws import Vec
from agents.messages import GBest, Pose, Target

SENSOR_BITS = const.SENSOR_BITS  # left, front, right, matching SENSOR_ANGLES
SETTLE_RADIUS = 2.0  # cm from a target's centre where a robot that reached it stops
ROBOT_LOOKAHEAD = 20.0  # cm, how far ahead a robot in the way counts
HEADING_STEP = math.pi / 16  # rad between the headings tried when the way is blocked
DRIFT_PROGRESS = 1.0  # cm nearer the target than at the obstacle ends a drift
DRIFT_GIVE_UP = 20.0  # s of drifting before trying afresh


@dataclass(frozen=True)
class Range:
    """What the paper says a robot knows of a target: how far its centre is (cm),
    and how big the area is (cm)."""

    target: int
    distance: float
    radius: float


@dataclass(frozen=True)
class Observation:
    """What one robot knows at one sampling instant. `targets` carries the target
    positions Eq. (4) needs; a controller that keeps to the paper's stricter word
    (distances only) reads `ranges` and never `targets`."""

    robot: int
    stamp: float  # s, the frame's time
    pose: Pose
    others: tuple[Pose, ...]  # other robots whose poses are fresh
    targets: tuple[Target, ...]
    sensors: int  # bits as the robot reported them
    gbest: Mapping[int, GBest]  # best claim known per target
    ranges: tuple[Range, ...] = ()
    heard: tuple[GBest, ...] = ()  # claims taken since the last sampling: others' ranges at known spots


@dataclass(frozen=True)
class Decision:
    left: float  # cm/s
    right: float  # cm/s
    target: int | None = None
    claim: GBest | None = None  # publish: our pBest beats the gBest we know
    reference: Vec | None = None  # P(t+H), for plots and tests


class Controller(Protocol):
    # Whether `Observation.heard` should carry every checked claim; when False the agent
    # checks only claims that beat its gBest, which keeps a flood of claims cheap.
    HEARS_ALL_CLAIMS: ClassVar[bool]
    # cm: other robots further away than this cannot change a decision, so the agent
    # hands over only those (from a neighbour grid); math.inf for every robot.
    SIGHT: ClassVar[float]

    def step(self, obs: Observation) -> Decision: ...


STOP = Decision(0.0, 0.0)


@dataclass
class ObstacleMemory:
    """Points where the robot's sensors fired, kept for a while (they may be robots that move on)."""

    keep: float  # s
    # Half-width of the strip checked ahead. The sensors' reach (8.5 cm) keeps a robot
    # that follows a wall out of its sensors' range; less lets a robot that has sensed
    # walls all round (a corner) still find a way out.
    width: float = ROBOT_RADIUS + SENSOR_RANGE  # cm
    points: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, time

    def sense(self, pose: Pose, bits: int, now: float, robots: tuple[Pose, ...]) -> None:
        """Remember where a firing sensor points, unless a robot we can see explains it:
        robots move on, walls and obstacles stay."""
        self.points = [p for p in self.points if now - p[2] <= self.keep]
        reach = ROBOT_RADIUS + SENSOR_RANGE
        for bit, angle in zip(SENSOR_BITS, SENSOR_ANGLES, strict=True):
            if bits & bit:
                a = pose.theta + angle
                q = (pose.x + reach * math.cos(a), pose.y + reach * math.sin(a))
                if all(laws.distance(q, (r.x, r.y)) > ROBOT_DIAMETER for r in robots):
                    self.points.append((q[0], q[1], now))

    def blocked(self, p: Vec, direction: float, lookahead: float) -> bool:
        """Sect. 3.4's "near an obstacle area": a remembered point lies in the corridor
        the robot's body would sweep over the next `lookahead` cm."""
        return laws.corridor_blocked(p, direction, ((x, y) for x, y, _ in self.points),
                                     self.width, lookahead)


def target_of(targets: tuple[Target, ...], p: Vec) -> tuple[Target, float] | None:
    """The nearest target and the distance to its centre (Fig. 3)."""
    found = laws.nearest(p, ((t.target, (t.x, t.y)) for t in targets))
    if found is None:
        return None
    tid, d = found
    return next(t for t in targets if t.target == tid), d


class PaperController:
    """The paper's controller, as faithful as its text allows (docs/algorithm.md).

    Each sampling: choose the nearest target; update pBest; PSO Eq. (6)-(7)
    gives the reference P(t+H); Eq. (3)-(5) give the error angle between the
    target's bearing and the reference direction, which rotates the velocity the
    next sampling starts from; when the reference leads near a sensed obstacle,
    draw rand(*) again; steer to the reference at full speed.
    """

    HEARS_ALL_CLAIMS: ClassVar[bool] = False
    # The furthest robot any use of `others` can see: the corridor ahead (step), a robot
    # explaining a sensor (ObstacleMemory.sense) and the way inwards (settle).
    SIGHT: ClassVar[float] = 1.0 + max(math.hypot(ROBOT_LOOKAHEAD, ROBOT_DIAMETER + 1.0),
                                       ROBOT_RADIUS + SENSOR_RANGE + ROBOT_DIAMETER,
                                       math.hypot(ROBOT_DIAMETER + 4.0, ROBOT_DIAMETER + 0.5))

    def __init__(self, cfg: ControllerConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.velocity: Vec = (0.0, 0.0)  # cm/s
        self.pbest: dict[int, Vec] = {}
        self.memory = ObstacleMemory(cfg.obstacle_memory)
        self.drift = Drift()

    def step(self, obs: Observation) -> Decision:
        cfg, pose = self.cfg, obs.pose
        p: Vec = (pose.x, pose.y)
        self.memory.sense(pose, obs.sensors, obs.stamp, obs.others)
        found = target_of(obs.targets, p)
        if found is None:
            return STOP
        tgt, d = found
        centre = (tgt.x, tgt.y)
        # A stored position's fitness is re-evaluated against where the target is now,
        # so memories age correctly when the target moves.
        pb = self.pbest.get(tgt.target)
        if pb is None or d < laws.distance(pb, centre):
            pb = self.pbest[tgt.target] = p
        claim = None
        known = obs.gbest.get(tgt.target)
        if known is None or laws.distance(pb, centre) < laws.distance((known.x, known.y), centre):
            claim = GBest(tgt.target, obs.robot, laws.distance(pb, centre), pb[0], pb[1], obs.stamp)
            gb = pb
        else:
            gb = (known.x, known.y)
        if d <= tgt.radius - ROBOT_RADIUS - cfg.park_margin:
            self.velocity = (0.0, 0.0)
            left, right = settle(obs, centre, cfg)
            return Decision(left, right, tgt.target, claim, p)

        theta_t = laws.bearing(p, centre)  # Eq. (4)
        robots = [(r.x, r.y) for r in obs.others]

        def blocked(direction: float) -> bool:
            # Walls and obstacles from memory; robots from their known positions.
            # Robots are seen further ahead than the sensors reach, so the robot steps
            # aside before its reflex fires (a queue of reflexes is a deadlock).
            return self.memory.blocked(p, direction, cfg.lookahead) or laws.corridor_blocked(
                p, direction, robots, ROBOT_DIAMETER + 1.0, ROBOT_LOOKAHEAD)

        v = self._draw(p, pb, gb)
        for _ in range(cfg.resample):
            if not blocked(self._direction(v, pose.theta)):
                break
            v = self._draw(p, pb, gb)
        heading = self._direction(v, pose.theta)  # Eq. (5)
        if self.drift.active or self.memory.blocked(p, heading, cfg.lookahead):
            # A sensed obstacle is in the way: drift round it towards the target.
            heading = self.drift.heading(theta_t, d, blocked, obs.stamp)
        elif blocked(heading):  # only robots in the way: step aside
            heading = free_heading(heading, blocked) or laws.wrap(heading + math.pi)
        v = laws.clamp_norm(v, cfg.v_max)
        self.velocity = laws.rotate(v, laws.error_angle(theta_t, heading))  # Eq. (3)
        left, right = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        return Decision(left, right, tgt.target, claim, laws.pso_position(p, v, cfg.sample_time))

    def _draw(self, p: Vec, pb: Vec, gb: Vec) -> Vec:
        r = self.rng.random(4).tolist()
        return laws.pso_velocity(self.velocity, p, pb, gb, r, self.cfg.w, self.cfg.c1, self.cfg.c2)

    @staticmethod
    def _direction(v: Vec, fallback: float) -> float:
        return math.atan2(v[1], v[0]) if laws.norm(v) > 1e-9 else fallback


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


def make_controller(cfg: ControllerConfig, seed: int, robot: int) -> Controller:
    """A controller with its own generator, seeded by the scenario seed and the robot id."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, robot]))
    if cfg.name == "paper":
        return PaperController(cfg, rng)
    from agents.improved import ImprovedController

    return ImprovedController(cfg, rng)

"""The paper's controller, one `step(Observation) -> Decision` built from `agents.laws`.

A controller holds only its robot's own memory (PSO velocity, pBest per
target, sensed obstacles) and its own random generator; everything else comes
in the observation (agents/protocol.py). No I/O here: the agent node feeds it
and publishes. The protocol types and `make_controller` are re-exported here
for the callers that import them from this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_RANGE
from agents.laws import Vec
from agents.messages import GBest, Target
from agents.protocol import STOP, Controller, Decision, Observation, Range
from agents.registry import make_controller
from agents.steering import Drift, ObstacleMemory, free_heading, settle

__all__ = ["STOP", "Controller", "Decision", "Observation", "PaperController", "Plan", "Range", "make_controller"]

ROBOT_LOOKAHEAD = 20.0  # cm, how far ahead a robot in the way counts


def target_of(targets: tuple[Target, ...], p: Vec) -> tuple[Target, float] | None:
    """The nearest target and the distance to its centre (Fig. 3)."""
    found = laws.nearest(p, ((t.target, (t.x, t.y)) for t in targets))
    if found is None:
        return None
    tid, d = found
    return next(t for t in targets if t.target == tid), d


@dataclass
class Plan:
    """What a sampling has settled before rand(*) is drawn (PaperController.plan)."""

    p: Vec
    pb: Vec  # pBest
    gb: Vec  # gBest, or pBest when that is better
    d: float  # cm to the target's centre
    theta_t: float  # rad, the target's bearing
    target: int
    claim: GBest | None
    robots: list[Vec]  # the other robots in sight
    theta: float  # rad, the robot's heading
    stamp: float  # s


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
        plan = self.plan(obs)
        if isinstance(plan, Decision):
            return plan
        theta = obs.pose.theta
        v = self._draw(plan.p, plan.pb, plan.gb)
        for _ in range(self.cfg.resample):
            if not self.blocked(plan, self._direction(v, theta)):
                break
            v = self._draw(plan.p, plan.pb, plan.gb)
        return self.finish(plan, v, self._direction(v, theta))  # Eq. (5)

    # The step in three parts, so agents/vecpaper.py can do the middle one (the draws)
    # and the end for many controllers at once with the same arithmetic.
    def plan(self, obs: Observation) -> Decision | Plan:
        """Sense, choose the target, update pBest and the claim; a decision already
        when there is nothing to draw for (no target, or inside the target area)."""
        cfg, pose = self.cfg, obs.pose
        p: Vec = (pose.x, pose.y)
        if self.memory.points or obs.sensors:
            self.memory.sense(pose, obs.sensors, obs.stamp, obs.others)
        found = target_of(obs.targets, p)
        if found is None:
            return STOP
        tgt, d = found
        centre = (tgt.x, tgt.y)
        pb, gb, claim = self.best(tgt.target, p, d, centre, obs.gbest.get(tgt.target), obs.robot, obs.stamp)
        if d <= tgt.radius - ROBOT_RADIUS - cfg.park_margin:
            self.velocity = (0.0, 0.0)
            left, right = settle(obs, centre, cfg)
            return Decision(left, right, tgt.target, claim, p)
        # Eq. (4): the target's bearing
        return Plan(p, pb, gb, d, laws.bearing(p, centre), tgt.target, claim, [(r.x, r.y) for r in obs.others],
                    pose.theta, obs.stamp)

    def best(self, target: int, p: Vec, d: float, centre: Vec, known: GBest | None, robot: int,
             stamp: float) -> tuple[Vec, Vec, GBest | None]:
        """pBest updated with `p` (`d` from the target's centre), gBest, and the claim to make
        when pBest beats what is known."""
        # A stored position's fitness is re-evaluated against where the target is now,
        # so memories age correctly when the target moves.
        pb = self.pbest.get(target)
        if pb is None or d < laws.distance(pb, centre):
            pb = self.pbest[target] = p
        if known is None or laws.distance(pb, centre) < laws.distance((known.x, known.y), centre):
            return pb, pb, GBest(target, robot, laws.distance(pb, centre), pb[0], pb[1], stamp)
        return pb, (known.x, known.y), None

    def blocked(self, plan: Plan, direction: float) -> bool:
        # Walls and obstacles from memory; robots from their known positions.
        # Robots are seen further ahead than the sensors reach, so the robot steps
        # aside before its reflex fires (a queue of reflexes is a deadlock).
        return self.memory.blocked(plan.p, direction, self.cfg.lookahead) or laws.corridor_blocked(
            plan.p, direction, plan.robots, ROBOT_DIAMETER + 1.0, ROBOT_LOOKAHEAD)

    def finish(self, plan: Plan, v: Vec, heading: float) -> Decision:
        """From the drawn velocity and its heading to the wheels."""
        cfg = self.cfg

        def blocked(direction: float) -> bool:
            return self.blocked(plan, direction)

        if self.drift.active or self.memory.blocked(plan.p, heading, cfg.lookahead):
            # A sensed obstacle is in the way: drift round it towards the target.
            heading = self.drift.heading(plan.theta_t, plan.d, blocked, plan.stamp)
        elif blocked(heading):  # only robots in the way: step aside
            heading = free_heading(heading, blocked) or laws.wrap(heading + math.pi)
        v = laws.clamp_norm(v, cfg.v_max)
        self.velocity = laws.rotate(v, laws.error_angle(plan.theta_t, heading))  # Eq. (3)
        left, right = laws.steer(plan.theta, heading, cfg.v_max, cfg.steer_gain)
        return Decision(left, right, plan.target, plan.claim, laws.pso_position(plan.p, v, cfg.sample_time))

    def _draw(self, p: Vec, pb: Vec, gb: Vec) -> Vec:
        r = self.rng.random(4).tolist()
        return laws.pso_velocity(self.velocity, p, pb, gb, r, self.cfg.w, self.cfg.c1, self.cfg.c2)

    @staticmethod
    def _direction(v: Vec, fallback: float) -> float:
        return math.atan2(v[1], v[0]) if laws.norm(v) > 1e-9 else fallback



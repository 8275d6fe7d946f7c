"""A controller that beats the paper with the same sensors, speed limit and knowledge.

It reads only what the paper says a robot knows: its own pose, the other
robots' poses, and its distance to each target (`Observation.ranges`), plus the
gBest claims it hears (a claim is another robot's distance at a known spot).
It never reads the target positions in the frame.

- Where is the target? Ranges taken at known, spread-out spots pin it down
  (agents/rangefit.py); alone, the robot moves to make its own baseline.
- Where will it be? A moving target is led by the time the robot needs to get there.
- Getting there: a map of what its own sensors found and an A* way over it
  (agents/mapping.py), stepping aside for robots it sees coming, the paper's
  drift when no way is known, a free spot in the area to leave room.
- Last, a safe-set filter on the wheels (agents/safety.py) that never closes
  on a robot inside the safety distance; deadlocks are broken to the right by
  id, two robots standing side by side for long part whatever the ids, and a
  reflex that keeps overriding us makes us ask for something else.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_FRONT, SENSOR_LEFT, SENSOR_RANGE, SENSOR_RIGHT
from agents.laws import Vec
from agents.mapping import Planner
from agents.messages import GBest, Pose
from agents.protocol import STOP, Decision, Observation
from agents.rangefit import TargetFit
from agents.safety import filter_command
from agents.steering import Drift, ObstacleMemory, free_heading, sensed_points, settle

MAX_LEAD = 6.0  # s, furthest ahead a moving target is led
SAFE_GAP = ROBOT_DIAMETER + SENSOR_RANGE + 0.5  # cm between centres: the other robot stays out of our sensors
HORIZON = 1.5  # s ahead that robot courses are checked
SLOT_NEAR = 40.0  # cm from the area's edge where a robot starts picking its own spot in it
SEARCH_RUN = 3.0  # cm of straight run whose range change gives the target's angle
SETTLE_GAP = ROBOT_DIAMETER + 2.0  # cm between centres kept near and inside a target area, where robots crowd
MEMORY_KEEP = 20.0  # s a sensed point stays in the short look ahead
MEMORY_POINTS = 300  # points at most in it, so a robot stuck by a wall costs no more per step
PLAN_CLEARANCE = ROBOT_RADIUS + 2.0  # cm kept from a sensed point by the planned way
WALL_CLEARANCE = ROBOT_RADIUS + 2.5  # cm kept from the arena's edge by the planned way
UNKNOWN_ARENA = 500.0  # cm, the map's size when the robot is not told the arena's
REFLEX_MEMORY = 0.6  # s after the reflex drove us during which we do not turn back into what it avoided
REFLEX_AWAY = 0.4  # rad off our heading, away from the side that fired
DEADLOCK_AFTER = 1.5  # s held still by the safety filter before stepping aside
DETOUR = 2.0  # s of stepping aside to the right
BESIDE = SAFE_GAP + 6.0  # cm between centres within which a robot can hold us back
# s without moving, beside a robot that has not moved either, before leaving it: a queue
# waits seconds, a deadlock for ever, and leaving a queue early reorders it (round 10)
STALL_AFTER = 6.0
STALL_MOVE = 1.5  # cm a robot's centre must move to count as moving (a pivot does not)


def on_collision_course(p: Vec, heading: float, speed: float, movers: list[tuple[Vec, Vec]]) -> bool:
    """Whether driving along `heading` at `speed` brings us nearer than SAFE_GAP to a
    robot keeping its own velocity within HORIZON: robots on parallel courses do not
    count, so a stream of robots bound for one target does not push itself apart."""
    ux, uy = speed * math.cos(heading), speed * math.sin(heading)
    for (qx, qy), (vx, vy) in movers:
        rx, ry = qx - p[0], qy - p[1]
        if rx * rx + ry * ry > (SAFE_GAP + speed * HORIZON * 2) ** 2:
            continue
        wx, wy = vx - ux, vy - uy
        ww = wx * wx + wy * wy
        t = 0.0 if ww < 1e-9 else min(HORIZON, max(0.0, -(rx * wx + ry * wy) / ww))
        if math.hypot(rx + wx * t, ry + wy * t) < SAFE_GAP and (t > 0 or rx * wx + ry * wy < 0):
            return True
    return False


def free_spot(centre: Vec, radius: float, p: Vec, others: tuple[Pose, ...]) -> Vec:
    """The spot inside the area nearest us that keeps clear of every robot we see:
    robots arriving from one side spread round the area instead of queueing behind
    those already in it. Each robot picks for itself, from positions all can see."""
    best: tuple[float, Vec] | None = None
    for ring in (0.0, 0.25, 0.5, 0.75, 1.0):
        r = ring * radius
        n = 1 if ring == 0 else 6 + int(ring * 18)
        for k in range(n):
            a = 2 * math.pi * k / n
            q = (centre[0] + r * math.cos(a), centre[1] + r * math.sin(a))
            if all(math.hypot(q[0] - o.x, q[1] - o.y) >= SAFE_GAP for o in others):
                cost = math.hypot(q[0] - p[0], q[1] - p[1])
                if best is None or cost < best[0]:
                    best = (cost, q)
    return centre if best is None else best[1]


def reflex_aware(theta: float, heading: float, bits: int) -> float:
    """The wanted heading, unless it turns towards the side whose sensor made the reflex
    act: then a little away from that side. Front alone: a quarter turn to the right."""
    err = laws.wrap(heading - theta)
    left, front, right = bits & SENSOR_LEFT, bits & SENSOR_FRONT, bits & SENSOR_RIGHT
    if right and not left and err < REFLEX_AWAY:
        return laws.wrap(theta + REFLEX_AWAY)
    if left and not right and err > -REFLEX_AWAY:
        return laws.wrap(theta - REFLEX_AWAY)
    if front and not (left or right) and abs(err) < math.pi / 4:
        return laws.wrap(theta - math.pi / 2)
    return heading


class ImprovedController:
    HEARS_ALL_CLAIMS: ClassVar[bool] = True  # every checked claim is a range sample for the target fit
    SIGHT: ClassVar[float] = math.inf  # free_spot reads every robot in the target area, however far

    def __init__(self, cfg: ControllerConfig, rng: np.random.Generator) -> None:
        del rng  # nothing here is random; the protocol gives every controller one
        self.cfg = cfg
        self.fits: dict[int, TargetFit] = {}
        # Recent hits for the short look ahead, bounded; the map keeps the rest. The strip
        # is narrower than the paper's, or a robot would wall itself in.
        self.memory = ObstacleMemory(MEMORY_KEEP, ROBOT_RADIUS + SENSOR_RANGE - 1.5, limit=MEMORY_POINTS)
        self.planner: Planner | None = None
        self.drift = Drift()
        self.seen: dict[int, tuple[float, Vec]] = {}  # robot -> (stamp, position) last sampling
        self.last_reflex = (-math.inf, 0)  # (s, sensor bits) when the reflex last drove instead of us
        self.held = 0.0  # s the safety filter has held us back
        self.detour_until = -1.0  # s: stepping aside to the right until then
        self.leaving: Vec | None = None  # the stalled robot we are leaving during the detour
        self.still: dict[int, tuple[float, Vec]] = {}  # robot (us too) -> (s since, where) it stands

    def _search(self, fit: TargetFit, p: Vec, theta: float) -> float:
        """Where to go while the ranges cannot place the target yet. Along a straight
        run, how fast the range shrinks gives the angle between our course and the
        target's bearing, up to its side: turn by it, to the side that is free. Either
        way the turn spreads our samples and the fit takes over."""
        t0, x0, y0, d0 = fit.samples[-1]
        for t1, x1, y1, d1 in reversed(fit.samples[:-1]):
            run = math.hypot(x0 - x1, y0 - y1)
            if run >= SEARCH_RUN:
                course = math.atan2(y0 - y1, x0 - x1)
                off = math.acos(max(-1.0, min(1.0, (d1 - d0) / run)))
                for h in (course + off, course - off):
                    if not self.memory.blocked(p, h, self.cfg.lookahead):
                        return laws.wrap(h)
                return laws.wrap(course + math.pi)
            if t0 - t1 > 2.0:
                break
        return theta

    def _movers(self, obs: Observation) -> list[tuple[Vec, Vec]]:
        """(position, velocity) of every robot in sight, velocity from its last two poses."""
        out = []
        for r in obs.others:
            q = (r.x, r.y)
            before = self.seen.get(r.robot)
            v = (0.0, 0.0)
            if before is not None and 0 < r.stamp - before[0] <= 0.5:
                dt = r.stamp - before[0]
                v = ((q[0] - before[1][0]) / dt, (q[1] - before[1][1]) / dt)
            if before is None or r.stamp > before[0]:
                self.seen[r.robot] = (r.stamp, q)
            self._stand(r.robot, q, r.stamp)
            out.append((q, v))
        return out

    def _stand(self, robot: int, q: Vec, now: float) -> float:
        """Seconds `robot` has stood within STALL_MOVE of one spot, turning or not."""
        since, where = self.still.get(robot, (now, q))
        if laws.distance(where, q) > STALL_MOVE:
            since, where = now, q
        self.still[robot] = (since, where)
        return now - since

    def _map(self, obs: Observation) -> Planner:
        if self.planner is None:
            w, h = obs.arena or (UNKNOWN_ARENA, UNKNOWN_ARENA)
            self.planner = Planner(w, h, PLAN_CLEARANCE, WALL_CLEARANCE)
        self.planner.grid.hit(sensed_points(obs.pose, obs.sensors, obs.others))
        self.planner.grid.passed((obs.pose.x, obs.pose.y))
        return self.planner

    def step(self, obs: Observation) -> Decision:
        cfg, pose = self.cfg, obs.pose
        p: Vec = (pose.x, pose.y)
        now = obs.stamp
        planner = self._map(obs)
        self.memory.sense(pose, obs.sensors, now, obs.others)
        if not obs.ranges:
            return STOP
        for r in obs.ranges:
            self.fits.setdefault(r.target, TargetFit()).add(now, p[0], p[1], r.distance)
        for c in obs.heard:
            if c.robot != obs.robot and c.target in self.fits:
                self.fits[c.target].add(c.stamp, c.x, c.y, c.fitness)
        mine = min(obs.ranges, key=lambda r: (r.distance, r.target))  # Fig. 3: the nearest
        fit = self.fits[mine.target]
        fit.prune(now)
        claim = None
        known = obs.gbest.get(mine.target)
        if known is None or mine.distance < known.fitness:
            # Our range here is news to the swarm: it helps everyone place the target.
            claim = GBest(mine.target, obs.robot, mine.distance, p[0], p[1], now)
        movers = self._movers(obs)
        est = fit.solve(now)
        aim: Vec | None = None
        if est is None:
            heading = self._search(fit, p, pose.theta)
            wanted = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        else:
            centre: Vec = (float(est[0]), float(est[1]))
            inner = mine.radius - ROBOT_RADIUS - cfg.park_margin
            if mine.distance <= inner:
                aim = centre
                heading = laws.bearing(p, centre)
                wanted = settle(obs, centre, cfg)
            else:
                lead = min(MAX_LEAD, max(0.0, mine.distance - mine.radius) / cfg.v_max)
                aim = (centre[0] + lead * float(est[2]), centre[1] + lead * float(est[3]))
                if mine.distance < mine.radius + SLOT_NEAR:
                    aim = free_spot(aim, inner, p, obs.others)
                heading = self._route(p, aim, planner, movers, now)
                wanted = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        if obs.reflex:
            self.last_reflex = (now, obs.sensors)
        if now - self.last_reflex[0] <= REFLEX_MEMORY:
            # The reflex just drove us off something: do not ask to turn straight back
            # into it (a robot by a wall would alternate with its reflex for ever).
            heading = reflex_aware(pose.theta, heading, self.last_reflex[1])
            wanted = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        gaps = [SAFE_GAP if mine.distance > mine.radius + SAFE_GAP else SETTLE_GAP for _ in movers]
        wheels = filter_command((pose.x, pose.y, pose.theta), wanted, heading,
                                [(q, v, g) for (q, v), g in zip(movers, gaps, strict=True)], cfg.v_max,
                                cfg.steer_gain, obs.arena)
        self._watch_deadlock(wanted, wheels, obs, now, queued=mine.distance < mine.radius + SLOT_NEAR)
        return Decision(wheels[0], wheels[1], mine.target, claim, aim)

    def _route(self, p: Vec, aim: Vec, planner: Planner, movers: list[tuple[Vec, Vec]], now: float) -> float:
        """Heading towards the aim: the planned way over the map; on it, round what the
        sensors have just found (the paper's drift) and aside for robots coming."""
        cfg = self.cfg
        planned = planner.heading(p, aim)
        heading = laws.bearing(p, aim) if planned is None else planned
        if now < self.detour_until:
            # Out of a deadlock: away from a stalled robot, else the right-hand rule; both
            # turn right so two that do this together part.
            heading = laws.wrap(heading - math.pi / 2) if self.leaving is None else \
                laws.wrap(laws.bearing(self.leaving, p) - math.pi / 4)

        def blocked(direction: float) -> bool:
            return self.memory.blocked(p, direction, cfg.lookahead) or on_collision_course(
                p, direction, cfg.v_max, movers)

        if planned is None and (self.drift.active or self.memory.blocked(p, heading, cfg.lookahead)):
            return self.drift.heading(heading, laws.distance(p, aim), blocked, now)
        self.drift.active = False
        if blocked(heading):
            # Give way on the right first, as every robot does, so two that meet part alike.
            return free_heading(heading, blocked, -1, math.pi / 2) or free_heading(heading, blocked) \
                or laws.wrap(heading + math.pi)
        return heading

    def _watch_deadlock(self, wanted: tuple[float, float], wheels: tuple[float, float],
                        obs: Observation, now: float, queued: bool) -> None:
        """Held back by the filter for long, with a robot of lower id in the way (it has
        the right of way): step aside to the right for a while. Standing for long beside
        a robot that stands too, whatever the ids (it may be held by the reflex in a
        corner, or by us): leave it, unless near our target area, where robots stand
        parked or wait for a spot."""
        p = (obs.pose.x, obs.pose.y)
        stood = self._stand(obs.robot, p, now)
        asked, got = (wanted[0] + wanted[1]) / 2, (wheels[0] + wheels[1]) / 2
        self.held = self.held + self.cfg.sample_time if asked > 0.3 * self.cfg.v_max and got < 0.2 * asked else 0.0
        if self.held > DEADLOCK_AFTER and any(
                r.robot < obs.robot and math.dist((r.x, r.y), p) < BESIDE for r in obs.others):
            self.detour_until, self.held, self.leaving = now + DETOUR, 0.0, None
            return
        if queued or stood <= STALL_AFTER or now < self.detour_until:
            return
        stalled = [r for r in obs.others if math.dist((r.x, r.y), p) < BESIDE
                   and now - self.still.get(r.robot, (now, p))[0] > STALL_AFTER]
        if stalled:
            q = min(stalled, key=lambda r: math.dist((r.x, r.y), p))
            self.detour_until, self.held, self.leaving = now + DETOUR, 0.0, (q.x, q.y)
            self.still[obs.robot] = (now, p)

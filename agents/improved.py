"""A controller that beats the paper with the same sensors, speed limit and knowledge.

It reads only what the paper says a robot knows: its own pose, the other
robots' poses, and its distance to each target (`Observation.ranges`), plus the
gBest claims it hears (a claim is another robot's distance at a known spot).
It never reads the target positions in the frame.

- Where is the target? Ranges taken at known, spread-out spots pin it down:
  a weighted least-squares fit of centre and velocity (Gauss-Newton) over the
  robot's own recent ranges and the claims it heard.
- Where will it be? A moving target is led by the time the robot needs to get there.
- Getting there: straight at full speed, stepping aside for robots it sees
  coming (before its sensors fire), round sensed obstacles on one side (the
  paper's drift, as a bug algorithm), and on into the area to leave room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_RANGE
from agents.controllers import (
    STOP,
    Decision,
    Drift,
    Observation,
    ObstacleMemory,
    free_heading,
    settle,
)
from agents.laws import Vec
from agents.messages import GBest

WINDOW = 8.0  # s of ranges kept per target
DECAY = 3.0  # s, older ranges weigh exp(-age/DECAY): a moving target's past is less sure
MIN_SPREAD = 2.0  # cm RMS across the weakest direction before a fit is trusted
MAX_RESIDUAL = 1.5  # cm RMS of a trusted fit
VELOCITY_PRIOR = 1e-4  # weight pulling an unobservable velocity to rest
MAX_LEAD = 6.0  # s, furthest ahead a moving target is led
SAFE_GAP = ROBOT_DIAMETER + SENSOR_RANGE + 0.5  # cm between centres: the other robot stays out of our sensors
HORIZON = 1.5  # s ahead that robot courses are checked
SEARCH_TURN = 0.6  # rad/s, the arc driven while the target cannot be placed yet


@dataclass
class TargetFit:
    """Ranges to one target and the latest estimate of where it is and goes."""

    samples: list[tuple[float, float, float, float]] = field(default_factory=list)  # t, x, y, distance
    state: np.ndarray | None = None  # cx, cy, vx, vy at `at`
    at: float = 0.0

    def add(self, t: float, x: float, y: float, d: float) -> None:
        self.samples.append((t, x, y, d))

    def prune(self, now: float) -> None:
        self.samples = [s for s in self.samples if now - s[0] <= WINDOW]

    def solve(self, now: float) -> np.ndarray | None:
        """(cx, cy, vx, vy) at `now`, or None while the ranges cannot place the target."""
        s = np.array(self.samples)
        if len(s) < 3:
            return None
        tau, pts, d = s[:, 0] - now, s[:, 1:3], s[:, 3]
        w = np.exp(np.minimum(tau, 0.0) / DECAY)
        centred = (pts - np.average(pts, axis=0, weights=w)) * np.sqrt(w)[:, None]
        if np.linalg.svd(centred, compute_uv=False)[-1] / math.sqrt(w.sum()) < MIN_SPREAD:
            return None  # all ranges along one line: the target could be on either side
        x = self._start(now, pts, d, w)
        for _ in range(6):
            c = x[:2] + tau[:, None] * x[2:]
            diff = pts - c
            rng = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-6)
            u = diff / rng[:, None]
            r = rng - d
            jac = np.hstack([-u, -u * tau[:, None]])
            a = jac.T @ (jac * w[:, None]) + np.diag([1e-6, 1e-6, VELOCITY_PRIOR, VELOCITY_PRIOR]) * w.sum()
            g = jac.T @ (w * r) + np.array([0.0, 0.0, VELOCITY_PRIOR * x[2], VELOCITY_PRIOR * x[3]]) * w.sum()
            step = np.linalg.solve(a, -g)
            x = x + step
            if float(np.abs(step[:2]).max()) < 1e-3:
                break
        c = x[:2] + tau[:, None] * x[2:]
        resid = np.hypot(*(pts - c).T) - d
        if math.sqrt(float(np.average(resid**2, weights=w))) > MAX_RESIDUAL:
            return None
        self.state, self.at = x, now
        return x

    def _start(self, now: float, pts: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The previous fit moved on to now, or a static linear fit of the ranges."""
        if self.state is not None:
            x = self.state.copy()
            x[:2] += (now - self.at) * x[2:]
            return x
        # |p - c|^2 = d^2, differenced against the weighted mean, is linear in c.
        q = (pts**2).sum(axis=1) - d**2
        mean_p, mean_q = np.average(pts, axis=0, weights=w), np.average(q, weights=w)
        a = 2 * (pts - mean_p)
        c = np.linalg.lstsq(a * np.sqrt(w)[:, None], (q - mean_q) * np.sqrt(w), rcond=None)[0]
        return np.array([c[0], c[1], 0.0, 0.0])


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


class ImprovedController:
    def __init__(self, cfg: ControllerConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng  # unused: nothing here is random, but the contract gives one
        self.fits: dict[int, TargetFit] = {}
        self.memory = ObstacleMemory(math.inf)  # obstacles do not move; robots are told apart
        self.drift = Drift()
        self.seen: dict[int, tuple[float, Vec]] = {}  # robot -> (stamp, position) last sampling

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
            out.append((q, v))
        return out

    def step(self, obs: Observation) -> Decision:
        cfg, pose = self.cfg, obs.pose
        p: Vec = (pose.x, pose.y)
        now = obs.stamp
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
        est = fit.solve(now)
        if est is None:
            # Cannot place it yet: arc, so our own ranges spread out and fix it.
            omega = SEARCH_TURN
            left, right = laws.clamp_wheels(*laws.wheel_speeds(cfg.v_max, omega), cfg.v_max)
            return Decision(left, right, mine.target, claim, None)
        centre: Vec = (float(est[0]), float(est[1]))
        if mine.distance <= mine.radius - ROBOT_RADIUS - cfg.park_margin:
            left, right = settle(obs, centre, cfg)
            return Decision(left, right, mine.target, claim, centre)
        lead = min(MAX_LEAD, max(0.0, mine.distance - mine.radius) / cfg.v_max)
        aim: Vec = (centre[0] + lead * float(est[2]), centre[1] + lead * float(est[3]))
        heading = laws.bearing(p, aim)
        movers = self._movers(obs)

        def blocked(direction: float) -> bool:
            return self.memory.blocked(p, direction, cfg.lookahead) or on_collision_course(
                p, direction, cfg.v_max, movers)

        if self.drift.active or self.memory.blocked(p, heading, cfg.lookahead):
            heading = self.drift.heading(heading, laws.distance(p, aim), blocked, now)
        elif blocked(heading):
            # Give way on the right first, as every robot does, so two that meet part alike.
            heading = free_heading(heading, blocked, -1, math.pi / 2) or free_heading(heading, blocked) \
                or laws.wrap(heading + math.pi)
        left, right = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        return Decision(left, right, mine.target, claim, aim)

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
from typing import ClassVar

import numpy as np

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_RANGE
from agents.laws import Vec
from agents.messages import GBest, Pose
from agents.protocol import STOP, Decision, Observation
from agents.steering import Drift, ObstacleMemory, free_heading, settle

WINDOW = 8.0  # s of ranges kept per target
DECAY = 3.0  # s, older ranges weigh exp(-age/DECAY): a moving target's past is less sure
MIN_SPREAD = 2.0  # cm RMS across the weakest direction before a fit is trusted
MAX_RESIDUAL = 1.5  # cm RMS of a trusted fit
STILL_RESIDUAL = 0.3  # cm RMS: ranges that fit a still target this well are one
MAX_LEAD = 6.0  # s, furthest ahead a moving target is led
SAFE_GAP = ROBOT_DIAMETER + SENSOR_RANGE + 0.5  # cm between centres: the other robot stays out of our sensors
HORIZON = 1.5  # s ahead that robot courses are checked
SLOT_NEAR = 40.0  # cm from the area's edge where a robot starts picking its own spot in it
SEARCH_RUN = 3.0  # cm of straight run whose range change gives the target's angle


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
        if self.state is None and np.linalg.svd(centred, compute_uv=False)[-1] / math.sqrt(w.sum()) < MIN_SPREAD:
            # All ranges along one line: the target could be on either side. Once it has
            # been placed, ranges along a line only refine the fit from the side it is on.
            return None
        start = self._start(now, pts, d, w)
        # A target that stands still is fitted as such: a free velocity would soak up
        # noise and, led by seconds, swing the aim about. Only when the ranges do not
        # fit a still target is its velocity estimated.
        x, rms = _gauss_newton(np.array([start[0], start[1], 0.0, 0.0]), tau, pts, d, w, moving=False)
        if rms > STILL_RESIDUAL:
            x, rms = _gauss_newton(start, tau, pts, d, w, moving=True)
        if rms > MAX_RESIDUAL:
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


def _gauss_newton(x: np.ndarray, tau: np.ndarray, pts: np.ndarray, d: np.ndarray, w: np.ndarray,
                  moving: bool) -> tuple[np.ndarray, float]:
    """Weighted least squares of |p_i - (c + v tau_i)| - d_i over (c, v), or over c
    alone with v held at zero; returns the fit and its weighted RMS residual (cm)."""
    x = x.copy()
    if not moving:
        x[2:] = 0.0
    n = 4 if moving else 2
    for _ in range(8):
        diff = pts - (x[:2] + tau[:, None] * x[2:])
        rng = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-6)
        u = diff / rng[:, None]
        jac = np.hstack([-u, -u * tau[:, None]])[:, :n]
        a = jac.T @ (jac * w[:, None]) + np.eye(n) * 1e-6 * w.sum()
        step = np.linalg.solve(a, -(jac.T @ (w * (rng - d))))
        x[:n] += step
        if float(np.abs(step).max()) < 1e-4:
            break
    resid = np.hypot(*(pts - (x[:2] + tau[:, None] * x[2:])).T) - d
    return x, math.sqrt(float(np.average(resid**2, weights=w)))


class ImprovedController:
    HEARS_ALL_CLAIMS: ClassVar[bool] = True  # every checked claim is a range sample for the target fit
    SIGHT: ClassVar[float] = math.inf  # free_spot reads every robot in the target area, however far

    def __init__(self, cfg: ControllerConfig, rng: np.random.Generator) -> None:
        del rng  # nothing here is random; the protocol gives every controller one
        self.cfg = cfg
        self.fits: dict[int, TargetFit] = {}
        # Obstacles do not move (robots are told apart), so points are kept for good and
        # the strip is narrower than the paper's, or a robot would wall itself in.
        self.memory = ObstacleMemory(math.inf, ROBOT_RADIUS + SENSOR_RANGE - 1.5)
        self.drift = Drift()
        self.seen: dict[int, tuple[float, Vec]] = {}  # robot -> (stamp, position) last sampling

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
            heading = self._search(fit, p, pose.theta)
            left, right = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
            return Decision(left, right, mine.target, claim, None)
        centre: Vec = (float(est[0]), float(est[1]))
        if mine.distance <= mine.radius - ROBOT_RADIUS - cfg.park_margin:
            left, right = settle(obs, centre, cfg)
            return Decision(left, right, mine.target, claim, centre)
        lead = min(MAX_LEAD, max(0.0, mine.distance - mine.radius) / cfg.v_max)
        aim: Vec = (centre[0] + lead * float(est[2]), centre[1] + lead * float(est[3]))
        if mine.distance < mine.radius + SLOT_NEAR:
            aim = free_spot(aim, mine.radius - ROBOT_RADIUS - cfg.park_margin, p, obs.others)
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

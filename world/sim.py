"""The simulated arena: bodies, sensors, the reflex, contacts and metrics.

Pure computation over numpy arrays, no I/O: the world node feeds commands in
and publishes what comes out. One `step` integrates every body over H with
Eq. (1); a robot whose sensors fire runs Table 1 instead of its command, as
the firmware does. Starts and moving targets: world/layout.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from agents import const
from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, SENSOR_ANGLES, SENSOR_HALF_BEAM, SENSOR_RANGE, V_MAX
from agents.grid import close_pairs
from agents.messages import Pose, Target
from world import bound, drive
from world.layout import MovingTarget, start_positions
from world.scenario import Scenario

RAY_OFFSETS = tuple(np.linspace(-SENSOR_HALF_BEAM, SENSOR_HALF_BEAM, 5))
# Above this many robots, robot-robot sensing and contacts look only at pairs a cell
# list finds close (O(n)); below, every pair (O(n^2) numpy is faster for few robots).
# Both compute each pair's figures with the same operations, so results are identical.
RAY_ANGLES = np.array([[a + o for o in RAY_OFFSETS] for a in SENSOR_ANGLES])  # rad, 3 sensors x 5 rays
GRID_ABOVE = 64
SENSOR_WEIGHTS = const.SENSOR_BITS  # left, front, right, as in SENSOR_ANGLES


@dataclass
class Collisions:
    robot_robot: int = 0
    robot_wall: int = 0
    robot_obstacle: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"robot_robot": self.robot_robot, "robot_wall": self.robot_wall,
                "robot_obstacle": self.robot_obstacle}


class Bodies(Protocol):
    """Bodies that drive themselves (hil/link.py: firmware behind a radio): poses and sensor
    bits in, the poses dt later and who ran the reflex (0/1 each) out."""

    def drive(self, state: np.ndarray, sensors: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]: ...


class Arena:
    """Every robot body, the targets and the obstacles, stepped H at a time."""

    def __init__(self, sc: Scenario, rng: np.random.Generator) -> None:
        self.sc = sc
        self.n = sc.robots
        self.state = start_positions(sc, rng)  # x, y, theta per robot
        self.t = 0.0
        self.k = 0
        self.targets = [MovingTarget(s) for s in sc.targets]
        self.reach_time: list[float | None] = [None] * self.n
        self.path_length = np.zeros(self.n)
        self.collisions = Collisions()
        self.reflex_steps = np.zeros(self.n, dtype=int)
        self.sensors = np.zeros(self.n, dtype=int)
        self.trail: list[np.ndarray] = [self.state[:, :2].copy()]
        self.bodies: Bodies | None = None  # None: the simulated body of `step`, commands applied here
        # Contacts already counted, so one long touch is one collision.
        self._touch_rr: set[tuple[int, int]] = set()
        self._touch_wall: set[int] = set()
        self._touch_obs: set[tuple[int, int]] = set()
        obs = sc.obstacles
        self._obs = np.array([[r.x0, r.y0, r.x1, r.y1] for r in obs]) if obs else np.zeros((0, 4))
        # Tracking figures for the moving target: per robot sum and max distance, steps inside.
        self.track_sum = np.zeros(self.n)
        self.track_max = np.zeros(self.n)
        self.track_inside = np.zeros(self.n, dtype=int)
        self.track_steps = 0
        self.sense()

    # --- what the pose source and the radios report --------------------------------
    def poses(self) -> tuple[Pose, ...]:
        return tuple(Pose(i, x, y, th, self.t) for i, (x, y, th) in enumerate(self.state.tolist()))

    def target_messages(self) -> tuple[Target, ...]:
        return tuple(Target(i, m.x, m.y, m.spec.radius) for i, m in enumerate(self.targets))

    def sense(self) -> np.ndarray:
        """Each robot's left/front/right bits from geometry: a sensor fires when any of
        its rays, from the body's rim out to SENSOR_RANGE, meets a wall, an obstacle
        or another robot."""
        n = self.n
        x, y, th = self.state[:, 0], self.state[:, 1], self.state[:, 2]
        a = th[:, None, None] + RAY_ANGLES[None]  # n x 3 x 5
        dx, dy = np.cos(a), np.sin(a)
        ox, oy = x[:, None, None] + ROBOT_RADIUS * dx, y[:, None, None] + ROBOT_RADIUS * dy
        ex, ey = ox + SENSOR_RANGE * dx, oy + SENSOR_RANGE * dy
        w, h = self.sc.limits.width, self.sc.limits.height
        hit = (ex < 0) | (ex > w) | (ey < 0) | (ey > h)
        for x0, y0, x1, y1 in self._obs:
            hit |= _segment_hits_rect(ox, oy, dx, dy, SENSOR_RANGE, x0, y0, x1, y1)
        if n > GRID_ABOVE:
            # Only bodies whose centre can be within a ray's reach: 2 radii + range.
            i, j = close_pairs(self.state[:, :2], 2 * ROBOT_RADIUS + SENSOR_RANGE + 1e-6)
            me, other = np.concatenate([i, j]), np.concatenate([j, i])
            px = x[other][:, None, None] - ox[me]
            py = y[other][:, None, None] - oy[me]
            along = np.clip(px * dx[me] + py * dy[me], 0.0, SENSOR_RANGE)
            cx, cy = px - along * dx[me], py - along * dy[me]
            np.logical_or.at(hit, me, (cx * cx + cy * cy) < ROBOT_RADIUS**2)
        elif n > 1:
            # Other bodies: closest point of each ray segment to each other robot's centre.
            px = x[None, None, None, :] - ox[..., None]
            py = y[None, None, None, :] - oy[..., None]
            along = np.clip(px * dx[..., None] + py * dy[..., None], 0.0, SENSOR_RANGE)
            cx, cy = px - along * dx[..., None], py - along * dy[..., None]
            near = (cx * cx + cy * cy) < ROBOT_RADIUS**2
            near[np.arange(n), :, :, np.arange(n)] = False
            hit |= near.any(axis=3)
        fired = hit.any(axis=2)  # n x 3
        self.sensors = (fired * np.array(SENSOR_WEIGHTS)).sum(axis=1).astype(int)
        return self.sensors

    # --- one sampling interval ------------------------------------------------------
    def step(self, commands: dict[int, tuple[float, float]]) -> None:
        """Advance H. `commands` maps robot to wheel speeds; a robot without one stops."""
        dt = self.sc.step
        prev = self.state[:, :2].copy()
        if self.bodies is not None:  # they take their commands themselves (over the radio)
            self.state, reflexed = self.bodies.drive(self.state.copy(), self.sensors, dt)
            self.reflex_steps += reflexed
        else:
            left, right, ran = drive.wheels(self.n, commands, self.sensors)
            self.reflex_steps += ran
            self.state[:] = drive.drive(self.state, left, right, dt)
        self._collide()
        self.path_length += np.hypot(*(self.state[:, :2] - prev).T)
        self.t = round(self.t + dt, 9)
        self.k += 1
        for m in self.targets:
            m.advance(self.state[:, :2], self.t, dt)
        self._score()
        self.trail.append(self.state[:, :2].copy())
        self.sense()

    def _collide(self) -> None:
        s, r, w, h = self.state, ROBOT_RADIUS, self.sc.limits.width, self.sc.limits.height
        # Walls for every robot at once (clamping picks one of the operands: exact).
        nx, ny = np.minimum(np.maximum(s[:, 0], r), w - r), np.minimum(np.maximum(s[:, 1], r), h - r)
        walled = set(np.flatnonzero((nx != s[:, 0]) | (ny != s[:, 1])).tolist())
        self.collisions.robot_wall += len(walled - self._touch_wall)
        self._touch_wall = walled
        s[:, 0], s[:, 1] = nx, ny
        # Obstacles only for robots within a radius of one's box: no other can touch any
        # (and only a touch pushes a robot), so the loop below sees every contact.
        near = np.zeros(self.n, dtype=bool)
        for x0, y0, x1, y1 in self._obs:
            near |= (s[:, 0] > x0 - r) & (s[:, 0] < x1 + r) & (s[:, 1] > y0 - r) & (s[:, 1] < y1 + r)
        self._touch_obs = {(i, j) for i, j in self._touch_obs if near[i]}
        for i in np.flatnonzero(near).tolist():
            for j, (x0, y0, x1, y1) in enumerate(self._obs):
                cx, cy = min(max(s[i, 0], x0), x1), min(max(s[i, 1], y0), y1)
                gap = math.hypot(s[i, 0] - cx, s[i, 1] - cy)
                touching = gap < r
                if touching:
                    if (i, j) not in self._touch_obs:
                        self.collisions.robot_obstacle += 1
                    ux, uy = ((s[i, 0] - cx) / gap, (s[i, 1] - cy) / gap) if gap > 1e-9 else (0.0, 1.0)
                    s[i, 0], s[i, 1] = cx + ux * r, cy + uy * r
                    self._touch_obs.add((i, j))
                else:
                    self._touch_obs.discard((i, j))
        if self.n < 2:
            return
        if self.n > GRID_ABOVE:
            ci, cj = close_pairs(s[:, :2], ROBOT_DIAMETER + 1e-6)  # the test below is the exact one
            dist = np.hypot(s[ci, 0] - s[cj, 0], s[ci, 1] - s[cj, 1])
            d = {(int(i), int(j)): float(v) for i, j, v in zip(ci, cj, dist, strict=True)}
        else:
            full = np.hypot(s[:, 0, None] - s[None, :, 0], s[:, 1, None] - s[None, :, 1])
            d = {(int(i), int(j)): float(full[i, j]) for i, j in np.argwhere(np.triu(full < ROBOT_DIAMETER, 1))}
        # Insertion in (i, j) order either way, so the pushes below run in the same order.
        now = {p for p, v in d.items() if v < ROBOT_DIAMETER}
        self.collisions.robot_robot += len(now - self._touch_rr)
        self._touch_rr = now
        for i, j in now:  # push the pair apart along the line of centres
            dij = max(d[i, j], 1e-9)
            push = (ROBOT_DIAMETER - dij) / 2
            ux, uy = (s[j, 0] - s[i, 0]) / dij, (s[j, 1] - s[i, 1]) / dij
            s[i, 0] -= ux * push
            s[i, 1] -= uy * push
            s[j, 0] += ux * push
            s[j, 1] += uy * push
        # A push must not shove a robot through a wall (it was counted on contact already).
        np.clip(s[:, 0], r, w - r, out=s[:, 0])
        np.clip(s[:, 1], r, h - r, out=s[:, 1])

    def _score(self) -> None:
        # The exact test (`inside`) only for robots a cm-wide margin does not rule out.
        maybe = np.zeros(self.n, dtype=bool)
        for m in self.targets:
            maybe |= np.hypot(self.state[:, 0] - m.x, self.state[:, 1] - m.y) <= m.spec.radius + 1.0
        for i in np.flatnonzero(maybe).tolist():
            if self.reach_time[i] is None and self.inside(i):
                self.reach_time[i] = self.t
        for m in self.targets:
            if m.moves and m.started is not None:
                d = np.hypot(self.state[:, 0] - m.x, self.state[:, 1] - m.y)
                self.track_sum += d
                self.track_max = np.maximum(self.track_max, d)
                self.track_inside += d <= m.spec.radius
                self.track_steps += 1

    def inside(self, i: int) -> bool:
        x, y = self.state[i, 0], self.state[i, 1]
        return any(math.hypot(x - m.x, y - m.y) <= m.spec.radius for m in self.targets)

    def lower_bound(self) -> float:
        """s: the obstacle-aware bound (world/bound.py), inf if a robot cannot get there."""
        return bound.bound_s(self.sc.limits.width, self.sc.limits.height, self.sc.obstacles,
                             [(float(x), float(y)) for x, y in self.trail[0]], self._target_discs())

    def straight_bound(self) -> float:
        """s: the straight-line bound, obstacles ignored: max over robots of the distance
        from the start to the nearest target's edge at full speed."""
        discs = self._target_discs()
        return max(bound.straight((float(x), float(y)), discs) for x, y in self.trail[0]) / V_MAX

    def _target_discs(self) -> list[tuple[tuple[float, float], float]]:
        return [((m.spec.x, m.spec.y), m.spec.radius) for m in self.targets]

    def record(self, wall: float, dropped: dict[str, dict[str, int]]) -> dict[str, Any]:
        """The run's summary: what summary.json holds, whoever ran the arena."""
        sc = self.sc
        reach = [None if t is None else round(t, 3) for t in self.reach_time]
        all_reached = all(t is not None for t in reach)
        start = self.trail[0]
        out: dict[str, Any] = {
            "scenario": sc.name,
            "seed": sc.seed,
            "controller": sc.controller.name,
            "clock": sc.clock,
            "robots": sc.robots,
            "all_reached": all_reached,
            "time_to_all_reached_s": max(t for t in reach if t is not None) if all_reached else None,
            "reach_time_s": reach,
            "lower_bound_s": None if math.isinf(lb := self.lower_bound()) else round(lb, 3),
            "straight_bound_s": round(self.straight_bound(), 3),
            "collisions": self.collisions.as_dict(),
            "path_length_cm": [round(float(x), 2) for x in self.path_length],
            "straight_line_cm": [round(min(max(0.0, math.hypot(x - m.spec.x, y - m.spec.y) - m.spec.radius)
                                           for m in self.targets), 2) for x, y in start],
            "reflex_steps": [int(x) for x in self.reflex_steps],
            "sim_time_s": round(self.t, 3),
            "wall_time_s": round(wall, 3),
            "speedup": round(self.t / wall, 2) if wall > 0 else None,
            "steps": self.k,
            "dropped_messages": dropped,
            "dropped_total": sum(sum(d.values()) for d in dropped.values()),
        }
        moving = [m for m in self.targets if m.moves]
        if moving and self.track_steps:
            out["tracking"] = {
                "started_s": moving[0].started,
                "mean_distance_cm": [round(float(x), 2) for x in self.track_sum / self.track_steps],
                "max_distance_cm": [round(float(x), 2) for x in self.track_max],
                "inside_fraction": [round(float(x), 3) for x in self.track_inside / self.track_steps],
            }
        return out


def make_arena(sc: Scenario) -> Arena:
    """The arena of a scenario, its starts drawn from a generator of its own seed,
    so every mode (processes over Zenoh, in-process) starts alike."""
    return Arena(sc, np.random.default_rng(np.random.SeedSequence([sc.seed, 0xA2E4A])))


def _segment_hits_rect(ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray, length: float,
                       x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """Slab test of segments origin + s*dir, 0 <= s <= length, against one rectangle."""
    # An exactly axis-parallel ray would divide by zero; a 1e-12 slope changes nothing.
    dx = np.where(np.abs(dx) < 1e-12, 1e-12, dx)
    dy = np.where(np.abs(dy) < 1e-12, 1e-12, dy)
    tx0, tx1 = (x0 - ox) / dx, (x1 - ox) / dx
    ty0, ty1 = (y0 - oy) / dy, (y1 - oy) / dy
    tmin = np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1))
    tmax = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
    return (tmax >= np.maximum(tmin, 0.0)) & (tmin <= length)

"""A per-agent safe-set filter on wheel commands, from observed poses and velocities.

Each robot keeps, by itself, the set of commands that do not bring it nearer
than `gap` to any robot it sees within a short horizon (the discrete-time
barrier condition h(k+1) >= (1 - gamma) h(k) on h = distance - gap, checked
by driving Eq. (1) exactly), and never one that closes on a robot already
inside `gap`. From the wanted command it tries the nearest alternatives (turns,
slower, a pivot, stop) and returns the first that is safe; stopping or
pivoting on the spot never closes on anyone, so there always is one. Others
are assumed to keep their velocity; each robot doing the same is the
reciprocal share of barrier certificates (Robotarium) without a central solver.

Deadlock in crowds is broken deliberately: a robot held still gets the right
of way by id (the lower id goes on), the other steps aside to its right.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from agents import laws
from agents.const import (
    ROBOT_DIAMETER,
    ROBOT_RADIUS,
    SAMPLE_TIME,
    SENSOR_ANGLES,
    SENSOR_BITS,
    SENSOR_HALF_BEAM,
    SENSOR_RANGE,
)
from agents.laws import Vec

GAMMA = 0.3  # barrier decay per horizon: how fast h may shrink towards zero
HORIZON_STEPS = (1, 5, 12)  # samplings ahead at which the barrier is checked
TURNS = (0.0, -0.4, 0.4, -0.8, 0.8, -1.3, 1.3, -2.0, 2.0)  # rad off the wanted heading, right first
SPEEDS = (1.0, 0.6, 0.3)
REFLEX_STEPS = 8  # samplings of reflex followed ahead: how long Table 1 may keep the wheels
CONTACT = ROBOT_DIAMETER + 1.0  # cm between centres a reflex move must not close inside
WALL_CONTACT = 0.5  # cm between the body and a wall a reflex move must not close inside
_OFFSETS = tuple(SENSOR_HALF_BEAM * (k / 2 - 1) for k in range(5))  # the five rays of a beam, rad


def _moved(q: Vec, v: Vec, t: float) -> Vec:
    return (q[0] + v[0] * t, q[1] + v[1] * t)


Mover = tuple[Vec, Vec, float]  # position (cm), velocity (cm/s), gap to keep to it (cm between centres)
Arena = tuple[float, float] | None  # width, height (cm) when the robot is told them


def robot_bits(pose: tuple[float, float, float], robots: Sequence[Vec], arena: Arena = None) -> int:
    """The sensor bits the robots at `robots` alone (and the arena's walls, if given) would
    set (five rays per sensor, from the rim out to the sensors' reach, as the robot's
    sensors are modelled)."""
    x, y, th = pose
    bits = 0
    near = [q for q in robots if math.dist((x, y), q) < 2 * ROBOT_RADIUS + SENSOR_RANGE]
    for bit, angle in zip(SENSOR_BITS, SENSOR_ANGLES, strict=True):
        for off in _OFFSETS:
            dx, dy = math.cos(th + angle + off), math.sin(th + angle + off)
            ox, oy = x + ROBOT_RADIUS * dx, y + ROBOT_RADIUS * dy
            if arena is not None:
                ex, ey = ox + SENSOR_RANGE * dx, oy + SENSOR_RANGE * dy
                if ex < 0 or ex > arena[0] or ey < 0 or ey > arena[1]:
                    bits |= bit
                    break
            for qx, qy in near:
                along = min(SENSOR_RANGE, max(0.0, (qx - ox) * dx + (qy - oy) * dy))
                if math.hypot(qx - ox - along * dx, qy - oy - along * dy) < ROBOT_RADIUS:
                    bits |= bit
                    break
            if bits & bit:
                break
    return bits


def wall_gap(p: Vec, arena: Arena) -> float:
    """cm from the centre at `p` to the nearest wall, less the body's radius (inf: no arena)."""
    if arena is None:
        return math.inf
    return min(p[0], p[1], arena[0] - p[0], arena[1] - p[1]) - ROBOT_RADIUS


def reflex_safe(pose: tuple[float, float, float], wheels: tuple[float, float], movers: Sequence[Mover],
                dt: float = SAMPLE_TIME, arena: Arena = None) -> bool:
    """Whether, after one sampling of `wheels`, the reflex the other robots (and walls)
    would set off (Table 1 overrides our command while a sensor fires: its slow backward
    has no rear sensor) keeps clear of contact with every robot, and with the arena's
    walls when it is given, while it lasts."""
    x, y, th = laws.drive(*pose, wheels[0], wheels[1], dt)
    for k in range(1, REFLEX_STEPS + 1):
        now = [_moved(q, v, k * dt) for q, v, _ in movers]
        action = laws.reflex(robot_bits((x, y, th), now, arena))
        if action is None:
            return True
        x1, y1, th = laws.drive(x, y, th, action[0], action[1], dt)
        later = [_moved(q, v, (k + 1) * dt) for q, v, _ in movers]
        for q0, q1 in zip(now, later, strict=True):
            d1 = math.dist((x1, y1), q1)
            if d1 < CONTACT and d1 < math.dist((x, y), q0) - 1e-9:
                return False
        w1 = wall_gap((x1, y1), arena)
        if w1 < WALL_CONTACT and w1 < wall_gap((x, y), arena) - 1e-9:
            return False
        x, y = x1, y1
    return True


def safe(pose: tuple[float, float, float], wheels: tuple[float, float], movers: Sequence[Mover],
         dt: float = SAMPLE_TIME, arena: Arena = None) -> bool:
    """Whether holding `wheels` keeps the barrier with every mover, does not close on a
    wall inside WALL_CONTACT (the slow reverse among the candidates has no rear sensor
    either), and the reflex it may set off keeps clear of them and of the walls."""
    if arena is not None:
        w1 = wall_gap(laws.drive(*pose, wheels[0], wheels[1], dt)[:2], arena)
        if w1 < WALL_CONTACT and w1 < wall_gap(pose[:2], arena) - 1e-9:
            return False
    return _barrier(pose, wheels, movers, dt) and reflex_safe(pose, wheels, movers, dt, arena)


def _barrier(pose: tuple[float, float, float], wheels: tuple[float, float], movers: Sequence[Mover],
             dt: float = SAMPLE_TIME) -> bool:
    x, y, th = pose
    for q, v, gap in movers:
        d0 = math.dist((x, y), q)
        x1, y1, _ = laws.drive(x, y, th, wheels[0], wheels[1], dt)
        # Inside the gap: never closer (with the other's own motion taken out, so a robot
        # that drives into us does not forbid our every move).
        if d0 < gap and math.dist((x1, y1), q) < d0 - 1e-9:
            return False
        h0 = d0 - gap
        if h0 < 0:
            continue
        for n in HORIZON_STEPS:
            xn, yn, _ = laws.drive(x, y, th, wheels[0], wheels[1], n * dt)
            if math.dist((xn, yn), _moved(q, v, n * dt)) - gap < (1 - GAMMA) ** n * h0 - 1e-9:
                return False
    return True


def candidates(theta: float, heading: float, v_max: float, gain: float) -> list[tuple[float, float]]:
    """Commands nearest the wanted heading first: turns (right before left), then slower."""
    out = []
    for s in SPEEDS:
        for off in TURNS:
            out.append(laws.steer(theta, heading + off, v_max * s, gain))
    # On the spot: a pivot towards the wanted heading, then straight back.
    err = laws.wrap(heading - theta)
    out.append(laws.clamp_wheels(*laws.wheel_speeds(0.0, gain * err), v_max * 0.5))
    out.append((-0.3 * v_max, -0.3 * v_max))
    return out


def filter_command(pose: tuple[float, float, float], wanted: tuple[float, float], heading: float,
                   movers: Sequence[Mover], v_max: float, gain: float,
                   arena: Arena = None) -> tuple[float, float]:
    """The wanted wheels if safe, else the nearest safe alternative, else stop. With
    nobody near, the wanted wheels: the walls matter to it only for a reflex that robots
    set off (a wall's own reflex backs away from it)."""
    reach = HORIZON_STEPS[-1] * SAMPLE_TIME
    near = [m for m in movers if math.dist(pose[:2], m[0]) < m[2] + (v_max + laws.norm(m[1])) * reach + 1.0]
    if not near or safe(pose, wanted, near, arena=arena):
        return wanted
    for c in candidates(pose[2], heading, v_max, gain):
        if safe(pose, c, near, arena=arena):
            return c
    return 0.0, 0.0

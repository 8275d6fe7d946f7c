"""The paper's laws as pure functions of plain data (no I/O, no state).

Vectors are (x, y) tuples in cm; angles in rad; speeds in cm/s. The numbers
in brackets are the paper's equations; docs/algorithm.md maps each one here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from agents.const import REFLEX_ACTIONS, REFLEX_TABLE, WHEEL_BASE

Vec = tuple[float, float]


def wrap(angle: float) -> float:
    """Angle folded into [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def norm(v: Vec) -> float:
    return math.hypot(v[0], v[1])


def distance(a: Vec, b: Vec) -> float:
    """Eq. (2): Euclidean distance."""
    return math.hypot(a[0] - b[0], a[1] - b[1])


def bearing(frm: Vec, to: Vec) -> float:
    """Eq. (4)/(5): direction from one point to another (atan2, all quadrants)."""
    return math.atan2(to[1] - frm[1], to[0] - frm[0])


def error_angle(theta_target: float, theta: float) -> float:
    """Eq. (3): theta_e = theta_T - theta, wrapped."""
    return wrap(theta_target - theta)


def rotate(v: Vec, angle: float) -> Vec:
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def clamp_norm(v: Vec, limit: float) -> Vec:
    n = norm(v)
    if n <= limit or n == 0.0:
        return v
    return (v[0] * limit / n, v[1] * limit / n)


def pso_velocity(v: Vec, p: Vec, pbest: Vec, gbest: Vec, r: Sequence[float],
                 w: float, c1: float, c2: float) -> Vec:
    """Eq. (6): V(t+H) = w V(t) + c1 rand (pBest - P) + c2 rand (gBest - P).

    `r` holds four draws in [0, 1): (r1x, r1y, r2x, r2y), one per term and axis.
    """
    return (w * v[0] + c1 * r[0] * (pbest[0] - p[0]) + c2 * r[2] * (gbest[0] - p[0]),
            w * v[1] + c1 * r[1] * (pbest[1] - p[1]) + c2 * r[3] * (gbest[1] - p[1]))


def pso_position(p: Vec, v: Vec, h: float) -> Vec:
    """Eq. (7): P(t+H) = P(t) + V(t+H), with V a velocity (cm/s) held for H seconds."""
    return (p[0] + h * v[0], p[1] + h * v[1])


def nearest(p: Vec, points: Iterable[tuple[int, Vec]]) -> tuple[int, float] | None:
    """(id, distance) of the nearest point, ties to the lower id; Fig. 3's target choice."""
    best: tuple[float, int] | None = None
    for ident, q in points:
        key = (distance(p, q), ident)
        if best is None or key < best:
            best = key
    return None if best is None else (best[1], best[0])


def corridor_blocked(p: Vec, direction: float, points: Iterable[Vec], half_width: float,
                     length: float) -> bool:
    """Whether any point lies in the strip of `half_width` swept from p along
    `direction` for `length`: what a body would run into going that way."""
    c, s = math.cos(direction), math.sin(direction)
    for x, y in points:
        dx, dy = x - p[0], y - p[1]
        along = dx * c + dy * s
        if 0.0 < along < length and abs(dy * c - dx * s) < half_width:
            return True
    return False


def body_velocity(left: float, right: float, base: float = WHEEL_BASE) -> tuple[float, float]:
    """Eq. (1) as (forward speed, turn rate): v = (vL + vR)/2, omega = (vR - vL)/2L."""
    return (left + right) / 2, (right - left) / base


def wheel_speeds(v: float, omega: float, base: float = WHEEL_BASE) -> tuple[float, float]:
    """Inverse of `body_velocity`: (vL, vR) for a forward speed and turn rate."""
    return v - omega * base / 2, v + omega * base / 2


def drive(x: float, y: float, theta: float, left: float, right: float, dt: float,
          base: float = WHEEL_BASE) -> tuple[float, float, float]:
    """Eq. (1) integrated exactly over dt for constant wheel speeds (arc motion)."""
    v, omega = body_velocity(left, right, base)
    if abs(omega) < 1e-9:
        return x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta
    radius = v / omega
    th2 = theta + omega * dt
    return (x + radius * (math.sin(th2) - math.sin(theta)),
            y - radius * (math.cos(th2) - math.cos(theta)),
            wrap(th2))


def steer(heading: float, desired: float, v_max: float, gain: float,
          base: float = WHEEL_BASE) -> tuple[float, float]:
    """Wheel speeds that turn `heading` towards `desired` while driving.

    The turn rate is proportional to the error angle (what Eq. (3) minimises
    "in the next sampling"); forward speed falls with the cosine of the error
    and is zero beyond 90 deg, so the robot pivots before driving off course.
    Both wheels are scaled together to the motor limit, so the turn is kept.
    """
    err = wrap(desired - heading)
    v = v_max * max(0.0, math.cos(err))
    left, right = wheel_speeds(v, gain * err, base)
    return clamp_wheels(left, right, v_max)


def clamp_wheels(left: float, right: float, v_max: float) -> tuple[float, float]:
    """Scale both wheels by one factor so neither exceeds the motor limit."""
    m = max(abs(left), abs(right))
    if m <= v_max or m == 0.0:
        return left, right
    return left * v_max / m, right * v_max / m


def reflex(bits: int) -> tuple[float, float] | None:
    """Table 1: the wheel speeds the robot's reflex applies, or None when clear."""
    action = REFLEX_TABLE.get(bits & 0b111)
    return None if action is None else REFLEX_ACTIONS[action]

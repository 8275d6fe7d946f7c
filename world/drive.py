"""Every simulated body driven over one step at once: the reflex, then Eq. (1).

What world/sim.py did robot by robot with `laws.reflex` and `laws.drive`, as arrays
(a Python call per robot was most of the arena's step at 1000 robots). The same
bits: the arithmetic is elementwise in the order agents/laws.py writes it, and the
sines and cosines are `math`'s, taken per element (agents/vecpaper.py explains why).
"""

from __future__ import annotations

import math

import numpy as np

from agents import laws
from agents.const import WHEEL_BASE
from agents.vecpaper import each

# laws.reflex as a lookup by sensor bits (0..7): does a reflex run, and its wheels.
_REFLEX = [laws.reflex(bits) for bits in range(8)]
REFLEXES = np.array([w is not None for w in _REFLEX])
REFLEX_LEFT = np.array([0.0 if w is None else w[0] for w in _REFLEX])
REFLEX_RIGHT = np.array([0.0 if w is None else w[1] for w in _REFLEX])
# Bodies up to which a Python loop of the scalar laws costs less than the array calls
# (~1.5 us a body against ~40 us of numpy calls); the same bits either way.
SCALAR_MAX = 16


def wheels(n: int, commands: dict[int, tuple[float, float]], sensors: np.ndarray) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """Per robot the wheels it runs and whether its reflex ran: like the firmware, no
    fresh command means motors off, reflex included (a robot whose host is gone stays
    put); with one, the reflex overrides it."""
    if n <= SCALAR_MAX:
        return _wheels_few(n, commands, sensors)
    left, right = np.zeros(n), np.zeros(n)
    has = np.zeros(n, dtype=bool)
    if commands:
        rows = np.fromiter(commands.keys(), np.int64, len(commands))
        got = np.fromiter((w for lr in commands.values() for w in lr), float, 2 * len(commands)).reshape(-1, 2)
        left[rows], right[rows], has[rows] = got[:, 0], got[:, 1], True
    bits = sensors & 0b111
    reflexed = has & REFLEXES[bits]
    left = np.where(reflexed, REFLEX_LEFT[bits], left)
    right = np.where(reflexed, REFLEX_RIGHT[bits], right)
    return left, right, reflexed


def _wheels_few(n: int, commands: dict[int, tuple[float, float]], sensors: np.ndarray) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """`wheels` for a few robots, robot by robot."""
    left, right, ran = [0.0] * n, [0.0] * n, [False] * n
    bits = (sensors & 0b111).tolist()
    for i, (lw, rw) in commands.items():
        w = _REFLEX[bits[i]]
        if w is None:
            left[i], right[i] = float(lw), float(rw)
        else:
            left[i], right[i] = w
            ran[i] = True
    return np.array(left, dtype=float), np.array(right, dtype=float), np.array(ran, dtype=bool)


def drive(state: np.ndarray, left: np.ndarray, right: np.ndarray, dt: float,
          base: float = WHEEL_BASE) -> np.ndarray:
    """`laws.drive` of every row (x, y, theta) at once: the poses dt later."""
    if len(state) <= SCALAR_MAX:
        rows = [laws.drive(x, y, th, lw, rw, dt, base) for (x, y, th), lw, rw in
                zip(state.tolist(), left.tolist(), right.tolist(), strict=True)]
        return np.array(rows, dtype=float).reshape(len(rows), 3)
    x, y, th = state[:, 0], state[:, 1], state[:, 2]
    v, omega = (left + right) / 2, (right - left) / base  # laws.body_velocity
    straight = np.abs(omega) < 1e-9
    th2 = th + omega * dt
    s1, c1 = each(math.sin, th), each(math.cos, th)
    s2, c2 = each(math.sin, th2), each(math.cos, th2)
    with np.errstate(divide="ignore", invalid="ignore"):  # the straight rows' radius is not used
        radius = v / omega
        arc_x = x + radius * (s2 - s1)
        arc_y = y - radius * (c2 - c1)
    out = np.empty_like(state)
    out[:, 0] = np.where(straight, x + v * dt * c1, arc_x)
    out[:, 1] = np.where(straight, y + v * dt * s1, arc_y)
    out[:, 2] = np.where(straight, th, (th2 + math.pi) % (2 * math.pi) - math.pi)  # laws.wrap
    return out

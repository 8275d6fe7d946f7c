"""The yardstick for bench/scale.py: a plain numpy swarm step, no messages, no objects.

    .venv/bin/python bench/reference.py [--robots 1000] [--seconds 2]

n unicycles, each a PSO particle with its own pBest: one vectorised PSO update
(Eq. 6-7) towards pBest and the swarm's gBest, a cell-list neighbour query
(agents.grid.near_pairs) for robots in the corridor ahead, steering by the error
angle, exact arc integration of Eq. (1), and the fitness update. It does what
one lockstep tick of the swarm does in kind, with none of its bookkeeping, so
what the real step costs beyond it is overhead. Figures are steps per
CPU-second (`time.process_time`), which a busy machine disturbs less than wall time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.const import C1, C2, INERTIA, ROBOT_DIAMETER, SAMPLE_TIME, V_MAX, WHEEL_BASE
from agents.grid import near_pairs

LOOKAHEAD = 20.0  # cm, as the paper controller's robot corridor
GAIN = 4.0  # 1/s, turn rate per rad of heading error


class Swarm:
    def __init__(self, n: int, seed: int = 1) -> None:
        rng = np.random.default_rng(seed)
        side = max(60.0, 12.0 * np.sqrt(n) * 1.3)  # the bench scenarios' spacing, about
        self.rng = rng
        self.p = rng.uniform(0, side, (n, 2))
        self.theta = rng.uniform(-np.pi, np.pi, n)
        self.v = np.zeros((n, 2))
        self.target = np.array([side * 2.5, side * 2.0])
        self.pbest = self.p.copy()
        self.fit = np.hypot(*(self.p - self.target).T)

    def step(self) -> None:
        n = len(self.p)
        g = self.pbest[np.argmin(self.fit)]
        r = self.rng.random((n, 4))
        self.v = (INERTIA * self.v + C1 * r[:, :2] * (self.pbest - self.p) + C2 * r[:, 2:] * (g - self.p))
        heading = np.arctan2(self.v[:, 1], self.v[:, 0])
        # Robots in the corridor ahead: step aside by a quarter turn.
        i, j = near_pairs(self.p, np.hypot(LOOKAHEAD, ROBOT_DIAMETER + 1.0))
        me, other = np.concatenate([i, j]), np.concatenate([j, i])
        d = self.p[other] - self.p[me]
        c, s = np.cos(heading[me]), np.sin(heading[me])
        along, across = d[:, 0] * c + d[:, 1] * s, d[:, 1] * c - d[:, 0] * s
        hit = (along > 0) & (along < LOOKAHEAD) & (np.abs(across) < ROBOT_DIAMETER + 1.0)
        blocked = np.zeros(n, dtype=bool)
        blocked[me[hit]] = True
        heading = np.where(blocked, heading + np.pi / 2, heading)
        err = (heading - self.theta + np.pi) % (2 * np.pi) - np.pi
        fwd = V_MAX * np.maximum(0.0, np.cos(err))
        omega = np.clip(GAIN * err, -2 * V_MAX / WHEEL_BASE, 2 * V_MAX / WHEEL_BASE)
        th2 = self.theta + omega * SAMPLE_TIME
        straight = np.abs(omega) < 1e-9
        radius = np.where(straight, 0.0, fwd / np.where(straight, 1.0, omega))
        c0, s0 = np.cos(self.theta), np.sin(self.theta)
        self.p[:, 0] += np.where(straight, fwd * SAMPLE_TIME * c0, radius * (np.sin(th2) - s0))
        self.p[:, 1] += np.where(straight, fwd * SAMPLE_TIME * s0, -radius * (np.cos(th2) - c0))
        self.theta = (th2 + np.pi) % (2 * np.pi) - np.pi
        fit = np.hypot(*(self.p - self.target).T)
        better = fit < self.fit
        self.pbest[better], self.fit[better] = self.p[better], fit[better]


def steps_per_cpu_s(n: int, seconds: float = 1.0, min_steps: int = 20) -> float:
    """Reference steps per CPU-second at n robots, timed for at least `seconds` of CPU."""
    return rate(n, seconds, min_steps)[0]


def rate(n: int, seconds: float = 1.0, min_steps: int = 20) -> tuple[float, float]:
    """Reference (steps per CPU-second, steps per wall second) at n robots: the wall rate
    is the yardstick for figures timed on the wall clock (Zenoh runs), under the same load."""
    sw = Swarm(n)
    sw.step()  # warm-up: first-call costs are no part of a step
    t0, w0, k = time.process_time(), time.perf_counter(), 0
    while k < min_steps or time.process_time() - t0 < seconds:
        sw.step()
        k += 1
    return k / (time.process_time() - t0), k / (time.perf_counter() - w0)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--robots", type=int, default=1000)
    p.add_argument("--seconds", type=float, default=2.0)
    a = p.parse_args()
    print(f"{a.robots} robots: {steps_per_cpu_s(a.robots, a.seconds):.0f} reference steps per CPU-second")


if __name__ == "__main__":
    main()

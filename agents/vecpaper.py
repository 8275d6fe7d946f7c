"""The paper controller stepped for many agents at once, to the bit what each one's
`PaperController.step` gives.

A process hosting hundreds of agents (in-process runs, `swarm agent --ids`) steps
their controllers together (agents/together.py). Each keeps its own state and its
own rand(*) stream. What is per agent and cheap stays the scalar code: sensing,
the target, pBest and the claim, settling in the target area (`plan`), and the
drift round a sensed obstacle (`finish`). The costly middle is done as arrays:
the rand(*) draws, drawing again while the way is blocked, the corridor tests
against the robots in sight and remembered obstacle points, the step aside, the
velocity update and the wheels.

Same bits, not just close: the arithmetic is elementwise in the order agents/laws.py
writes it, and the transcendental functions whose values go on are `math`'s, applied
per element (numpy's atan2 and hypot differ from it in the last bit on this
machine's AVX-512 paths); the corridor tests, whose results are only yes or no, use
numpy's cos and sin. tests/test_vecpaper.py runs the five paper scenarios both ways.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from itertools import chain

import numpy as np

from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, WHEEL_BASE
from agents.controllers import ROBOT_LOOKAHEAD, Decision, Observation, PaperController, Plan
from agents.laws import Vec
from agents.messages import GBest, Pose, Target
from agents.steering import HEADING_STEP, ObstacleMemory

DRAWS = 64  # rand(*) draws (4 numbers each) read from a generator at once: the same stream
TWO_PI = 2 * math.pi
# free_heading's tries in its order: +1, -1, +2, -2, ... steps, up to half a turn
_TURNS = int(math.pi / HEADING_STEP + 1e-9)
TRIES = np.array([float(sign * k) for k in range(1, _TURNS + 1) for sign in (1, -1)]) * HEADING_STEP

Wheels = tuple[float, float, GBest | None]  # a decision's left, right and claim: all a group's Commands take


def each(f: Callable[..., float], *cols: np.ndarray) -> np.ndarray:
    """`f` of every element (of every column), as `math` computes it."""
    return np.fromiter(map(f, *(c.tolist() for c in cols)), float, len(cols[0]))


def pairs(xy: list[tuple[float, float]]) -> np.ndarray:
    """An (n, 2) array of n (x, y) tuples (np.array of tuples costs ~20x more)."""
    return np.fromiter(chain.from_iterable(xy), float, 2 * len(xy)).reshape(len(xy), 2)


def column(vals: list[float]) -> np.ndarray:
    return np.fromiter(vals, float, len(vals))


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % TWO_PI - math.pi  # laws.wrap, the same remainder


class Points:
    """Per agent, a run of points its corridor test looks at (robots or obstacle points)."""

    def __init__(self, runs: Sequence[Sequence[tuple[float, ...]]], half: np.ndarray, length: float,
                 width: int = 2) -> None:
        """`runs`: per agent its points, tuples of `width` numbers of which the first two are x, y."""
        self.count = np.fromiter(map(len, runs), np.int64, len(runs))
        self.start = np.cumsum(self.count) - self.count
        total = int(self.count.sum())
        flat = chain.from_iterable(chain.from_iterable(runs))
        self.xy = np.fromiter(flat, float, width * total).reshape(total, width)[:, :2]
        self.half = np.repeat(half, self.count)  # cm, half-width of the strip per point
        self.length = length  # cm ahead

    def hits(self, p: np.ndarray, q: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Per query (agent q, direction cos c, sin s): a point in its strip
        (laws.corridor_blocked)."""
        out = np.zeros(len(q), dtype=bool)
        cnt = self.count[q]
        total = int(cnt.sum())
        if total == 0:
            return out
        rep = np.repeat(np.arange(len(q)), cnt)
        pos = np.repeat(self.start[q] - (np.cumsum(cnt) - cnt), cnt) + np.arange(total)
        at = p[q][rep]
        dx, dy = self.xy[pos, 0] - at[:, 0], self.xy[pos, 1] - at[:, 1]
        cc, ss = c[rep], s[rep]
        along = dx * cc + dy * ss
        hit = (along > 0.0) & (along < self.length) & (np.abs(dy * cc - dx * ss) < self.half[pos])
        out[rep[hit]] = True
        return out


class Corridors:
    """`PaperController.blocked` for many (agent, direction) queries at once."""

    def __init__(self, p: np.ndarray, plans: list[Plan], memories: list[ObstacleMemory], lookahead: float) -> None:
        self.p = p
        self.robots = Points([pl.robots for pl in plans], np.full(len(plans), ROBOT_DIAMETER + 1.0),
                             ROBOT_LOOKAHEAD)
        self.memory = Points([m.points for m in memories], np.array([m.width for m in memories]), lookahead, 3)

    def blocked(self, q: np.ndarray, direction: np.ndarray) -> np.ndarray:
        # numpy's cos and sin: the same bits as math's on this machine (tests/test_vecpaper.py);
        # where they are not, a last-bit difference can flip a test only for a point
        # within ~1e-13 cm of a strip's edge. What is computed from angles stays math's.
        c, s = np.cos(direction), np.sin(direction)
        return self.memory.hits(self.p, q, c, s) | self.robots.hits(self.p, q, c, s)


class PaperBatch:
    """The controllers of a process's agents (same config), stepped together."""

    def __init__(self, ctrls: list[PaperController]) -> None:
        if not ctrls or any(type(c) is not PaperController or c.cfg != ctrls[0].cfg for c in ctrls):
            raise ValueError("a batch is of paper controllers with one config")
        self.ctrls = ctrls
        self.cfg = ctrls[0].cfg
        # Each row: values of one generator not yet used, buf[r, at[r]:end[r]]. Refilled
        # 4 * DRAWS at a time; room for what is left plus a step's every draw (1 + cfg.resample).
        self.buf = np.zeros((len(ctrls), 4 * DRAWS + 8 * (self.cfg.resample + 1)))
        self.at = np.zeros(len(ctrls), dtype=np.int64)
        self.end = np.zeros(len(ctrls), dtype=np.int64)
        self.finished = {"arrays": 0, "alone": 0}  # decisions past the draws, by which end
        self.planned = {"arrays": 0, "alone": 0}  # plans by plan_many, or by each controller's plan

    def step(self, rows: list[int], obss: list[Observation | Plan]) -> list[Decision]:
        """What `self.ctrls[r].step(obs)` gives for each row and its observation (or its
        plan already, from `plan_many`)."""
        return self._step(rows, obss, False)  # type: ignore[return-value]

    def wheels(self, rows: list[int], obss: list[Observation | Plan]) -> list[Wheels]:
        """`step`'s decisions as (left, right, claim) only, all that a group's one Commands
        item takes: the decisions finished as arrays are never made (a Decision is a
        frozen dataclass, ~1.3 us each), nor their reference points."""
        return self._step(rows, obss, True)  # type: ignore[return-value]

    def _step(self, rows: list[int], obss: list[Observation | Plan], bare: bool) -> list[Decision | Wheels]:
        out: list[Decision | Wheels | None] = [None] * len(rows)
        plans: list[Plan] = []
        where: list[int] = []
        for k, (r, obs) in enumerate(zip(rows, obss, strict=True)):
            if type(obs) is Plan:
                got: Plan | Decision = obs
            else:
                got = self.ctrls[r].plan(obs)  # type: ignore[arg-type]
                self.planned["alone"] += 1
            if isinstance(got, Decision):
                out[k] = (got.left, got.right, got.claim) if bare else got
            else:
                plans.append(got)
                where.append(k)
        if plans:
            for k, d in zip(where, self._draw_and_finish(np.array([rows[k] for k in where]), plans, bare),
                            strict=True):
                out[k] = d
        assert all(d is not None for d in out)
        return out  # type: ignore[return-value]

    def plan_many(self, rows: list[int], mes: list[Pose], robots: list[list[Vec]], targets: tuple[Target, ...],
                  gbests: list[Mapping[int, GBest]], stamp: float) -> list[Plan | None]:
        """`PaperController.plan` for agents whose plan only reads their pose, the robots
        in sight, the targets and gBest (no sensor firing, no obstacle remembered: the
        caller's choice), as arrays: the nearest target, pBest, the claim, the bearing.
        None for an agent inside its target area (it settles: the scalar plan, from its
        observation); pBest is then untouched, as plan has not begun for it."""
        ids = [t.target for t in targets]
        if not targets or len(set(ids)) != len(ids):
            return [None] * len(rows)  # no target: STOP; a repeated id: target_of's own rule
        cfg, m = self.cfg, len(rows)
        order = sorted(range(len(targets)), key=ids.__getitem__)  # ties go to the lower id
        tg = [targets[j] for j in order]
        px, py = column([me.x for me in mes]), column([me.y for me in mes])
        d = np.stack([each(math.hypot, px - t.x, py - t.y) for t in tg], axis=1)  # laws.distance per target
        near = d.argmin(axis=1)  # the first of equals: the lower id
        dist = d[np.arange(m), near]
        cx, cy = column([tg[j].x for j in near.tolist()]), column([tg[j].y for j in near.tolist()])
        inside = dist <= column([tg[j].radius for j in near.tolist()]) - ROBOT_RADIUS - cfg.park_margin
        theta_t = each(math.atan2, cy - py, cx - px)  # laws.bearing
        out: list[Plan | None] = [None] * m
        for k, (r, me, j, dk, ins, cxk, cyk, bear) in enumerate(zip(
                rows, mes, near.tolist(), dist.tolist(), inside.tolist(), cx.tolist(), cy.tolist(), theta_t.tolist(),
                strict=True)):
            if ins:
                continue
            tid, p = tg[j].target, (me.x, me.y)
            pb, gb, claim = self.ctrls[r].best(tid, p, dk, (cxk, cyk), gbests[k].get(tid), me.robot, stamp)
            out[k] = Plan(p, pb, gb, dk, bear, tid, claim, robots[k], me.theta, stamp)
            self.planned["arrays"] += 1
        return out

    def _peek(self, rows: np.ndarray, k: int) -> np.ndarray:
        """The next k rand(*) draws (4 values each) of each row, (len(rows), k, 4), not yet
        taken (`at` moves when they are): what k more calls of random(4) would give, since
        a generator's values come out the same however many are asked for at once."""
        short = rows[self.end[rows] - self.at[rows] < 4 * k]
        if short.size:  # their unread values moved to the front, then refilled
            width = self.buf.shape[1]
            cols = np.minimum(self.at[short][:, None] + np.arange(width), width - 1)
            self.buf[short] = self.buf[short[:, None], cols]
            self.end[short] -= self.at[short]
            self.at[short] = 0
            for r, end in zip(short.tolist(), self.end[short].tolist(), strict=True):
                more = -(-(4 * k - end) // (4 * DRAWS)) * 4 * DRAWS  # whole refills
                self.buf[r, end:end + more] = self.ctrls[r].rng.random(more)
                self.end[r] = end + more
        return self.buf[rows[:, None], self.at[rows][:, None] + np.arange(4 * k)].reshape(len(rows), k, 4)

    def _velocity(self, rnd: np.ndarray, p: np.ndarray, pb: np.ndarray, gb: np.ndarray,
                  vel: np.ndarray) -> np.ndarray:
        """Eq. (6) (laws.pso_velocity) for rows of rand(*) values rnd (..., 4) and the rows'
        p, pBest, gBest and velocity (..., 2), broadcast over what lies between."""
        w, c1, c2 = self.cfg.w, self.cfg.c1, self.cfg.c2
        x = w * vel[..., 0] + c1 * rnd[..., 0] * (pb[..., 0] - p[..., 0]) + c2 * rnd[..., 2] * (gb[..., 0] - p[..., 0])
        y = w * vel[..., 1] + c1 * rnd[..., 1] * (pb[..., 1] - p[..., 1]) + c2 * rnd[..., 3] * (gb[..., 1] - p[..., 1])
        return np.stack([x, y], axis=-1)

    @staticmethod
    def _direction(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        # laws.norm(v) > 1e-9 is only yes or no: numpy's hypot, within an ulp or two of
        # math's, and math's for a norm within a millionth of the threshold
        n = np.hypot(v[:, 0], v[:, 1])
        near = np.flatnonzero(np.abs(n - 1e-9) < 1e-15)
        if near.size:
            n[near] = each(math.hypot, v[near, 0], v[near, 1])
        return np.where(n > 1e-9, each(math.atan2, v[:, 1], v[:, 0]), fallback)

    def _draw_and_finish(self, rows: np.ndarray, plans: list[Plan], bare: bool) -> list[Decision | Wheels]:
        cfg, ctrls = self.cfg, [self.ctrls[r] for r in rows.tolist()]
        m = len(plans)
        p, pb, gb = pairs([pl.p for pl in plans]), pairs([pl.pb for pl in plans]), pairs([pl.gb for pl in plans])
        vel = pairs([c.velocity for c in ctrls])
        theta = column([pl.theta for pl in plans])
        ways = Corridors(p, plans, [c.memory for c in ctrls], cfg.lookahead)
        # PaperController.step: draw, and again while the way is blocked (cfg.resample times)
        v = self._velocity(self._peek(rows, 1)[:, 0], p, pb, gb, vel)
        self.at[rows] += 4
        heading = self._direction(v, theta)
        if cfg.resample:
            self._redraw(rows, ways, p, pb, gb, vel, theta, v, heading)
        out: list[Decision | Wheels | None] = [None] * m
        # A drift or a sensed obstacle ahead: the scalar end (few robots, near walls and obstacles)
        alone = [k for k, c in enumerate(ctrls) if c.drift.active or (
            c.memory.points and c.memory.blocked(plans[k].p, float(heading[k]), cfg.lookahead))]
        for k in alone:
            d = ctrls[k].finish(plans[k], (float(v[k, 0]), float(v[k, 1])), float(heading[k]))
            out[k] = (d.left, d.right, d.claim) if bare else d
        rest = np.ones(m, dtype=bool)
        rest[alone] = False
        q = np.flatnonzero(rest)  # the others, ascending
        self.finished["alone"] += len(alone)
        self.finished["arrays"] += int(q.size)
        if q.size:
            self._finish(q, plans, ctrls, ways, v, heading, out, bare)
        assert all(d is not None for d in out)
        return out  # type: ignore[return-value]

    def _redraw(self, rows: np.ndarray, ways: Corridors, p: np.ndarray, pb: np.ndarray, gb: np.ndarray,
                vel: np.ndarray, theta: np.ndarray, v: np.ndarray, heading: np.ndarray) -> None:
        """The draws again of the agents whose way is blocked, in one pass: each one's next
        cfg.resample draws at once, the first whose way is free taken (the last one, not
        tested, when none is), as many values used up as the loop of draws would."""
        live = np.flatnonzero(ways.blocked(np.arange(len(rows)), heading))
        if not live.size:
            return
        tries = self.cfg.resample
        rnd = self._peek(rows[live], tries)  # (live, tries, 4)
        vs = self._velocity(rnd, p[live, None], pb[live, None], gb[live, None], vel[live, None])
        hs = self._direction(vs.reshape(-1, 2), np.repeat(theta[live], tries)).reshape(len(live), tries)
        chosen = np.full(len(live), tries - 1)
        if tries > 1:
            free = ~ways.blocked(np.repeat(live, tries - 1), hs[:, :-1].ravel()).reshape(len(live), tries - 1)
            chosen = np.where(free.any(axis=1), free.argmax(axis=1), tries - 1)
        pick = np.arange(len(live))
        v[live], heading[live] = vs[pick, chosen], hs[pick, chosen]
        self.at[rows[live]] += 4 * (chosen + 1)

    def _finish(self, q: np.ndarray, plans: list[Plan], ctrls: list[PaperController], ways: Corridors,
                v: np.ndarray, heading: np.ndarray, out: list[Decision | Wheels | None], bare: bool) -> None:
        """PaperController.finish without a drift: the step aside (steering.free_heading),
        Eq. (3) and the wheels (laws.steer), for the agents at q; `bare`: (left, right,
        claim) only, not the Decision."""
        cfg = self.cfg
        h = heading[q]
        aside = ways.blocked(q, h)
        if aside.any():
            f = q[aside]
            tries = h[aside][:, None] + TRIES[None, :]
            free = ~ways.blocked(np.repeat(f, len(TRIES)), tries.ravel()).reshape(tries.shape)
            found = wrap(tries[np.arange(len(f)), free.argmax(axis=1)])
            # `free_heading(...) or wrap(heading + pi)`: none free, or found exactly 0.0
            h[aside] = np.where(free.any(axis=1) & (found != 0.0), found, wrap(h[aside] + math.pi))
        vq = v[q]
        n = each(math.hypot, vq[:, 0], vq[:, 1])
        over = ~((n <= cfg.v_max) | (n == 0.0))
        vq = np.where(over[:, None], vq * cfg.v_max / np.where(over, n, 1.0)[:, None], vq)  # laws.clamp_norm
        mine = [plans[k] for k in q.tolist()]
        theta_t, theta = column([pl.theta_t for pl in mine]), column([pl.theta for pl in mine])
        turn = wrap(theta_t - h)  # Eq. (3), laws.rotate
        c, s = each(math.cos, turn), each(math.sin, turn)
        vel_x, vel_y = c * vq[:, 0] - s * vq[:, 1], s * vq[:, 0] + c * vq[:, 1]
        err = wrap(h - theta)  # laws.steer
        ce = each(math.cos, err)
        fwd = cfg.v_max * np.where(ce > 0.0, ce, 0.0)
        omega = cfg.steer_gain * err
        left, right = fwd - omega * WHEEL_BASE / 2, fwd + omega * WHEEL_BASE / 2
        big = np.maximum(np.abs(left), np.abs(right))  # laws.clamp_wheels
        cut = ~((big <= cfg.v_max) | (big == 0.0))
        div = np.where(cut, big, 1.0)
        left = np.where(cut, left * cfg.v_max / div, left)
        right = np.where(cut, right * cfg.v_max / div, right)
        if bare:
            for k, vx, vy, lw, rw, pl in zip(q.tolist(), vel_x.tolist(), vel_y.tolist(), left.tolist(), right.tolist(),
                                             mine, strict=True):
                ctrls[k].velocity = (vx, vy)
                out[k] = (lw, rw, pl.claim)
            return
        p = pairs([pl.p for pl in mine])
        ref_x, ref_y = p[:, 0] + cfg.sample_time * vq[:, 0], p[:, 1] + cfg.sample_time * vq[:, 1]
        for k, vx, vy, lw, rw, rx, ry in zip(q.tolist(), vel_x.tolist(), vel_y.tolist(), left.tolist(),
                                               right.tolist(), ref_x.tolist(), ref_y.tolist(), strict=True):
            ctrls[k].velocity = (vx, vy)
            out[k] = Decision(lw, rw, plans[k].target, plans[k].claim, (rx, ry))

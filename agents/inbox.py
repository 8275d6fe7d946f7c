"""A process's one inbox of gBest claims, and one frame's claims ready for its agents.

Split from agents.sharing (the per-agent edge): what every hosted agent of a
process would otherwise hold and sort for itself, held and sorted once.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from agents import laws
from agents.messages import Frame, GBest

# A claim may be at most this many steps ahead of the newest frame we have: a
# process's claim of step k reaches us after our frame k - 1 at the earliest.
AHEAD_MAX = 2  # steps
HELD_MAX = 20_000  # claims waiting for their delay; more is a flood, not a network


FOLD_IN_PYTHON = 32  # claims in a frame up to which Ready.delay_sum adds in a Python loop
FOLD_CELLS = 1 << 18  # (edge, claim) sums Ready.delay_sums holds at once: 2 MB (a few such arrays live)


def claim_order(c: GBest) -> tuple[float, float, int, int]:
    return (c.step, c.stamp, c.robot, c.target)


class Ready:
    """One frame's claims for every agent of a process, in `Edge.deliver`'s order,
    with what lets each agent take the best of them without reading them all."""

    def __init__(self, frame: Frame, claims: list[GBest]) -> None:
        self.claims = claims
        self.delay_list = [frame.stamp - c.stamp for c in claims]
        self.delays = np.array(self.delay_list, dtype=float)
        self.own: dict[int, list[int]] = {}
        for i, c in enumerate(claims):
            self.own.setdefault(c.robot, []).append(i)
        # A claim stamped after the frame would be held, not delivered now.
        self.late = any(c.stamp > frame.stamp + 1e-9 for c in claims)
        self.latest = max((c.stamp for c in claims), default=-np.inf)
        self.targets = sorted({c.target for c in claims})
        self._valid: dict[object, bool] = {}
        self._ranked: dict[tuple[int, tuple[tuple[int, tuple[float, float]], ...]], list[int]] = {}

    def others(self, robot: int) -> list[GBest]:
        if robot not in self.own:
            return list(self.claims)
        return [c for c in self.claims if c.robot != robot]

    def delay_sum(self, start: float, robot: int) -> float:
        """`start` plus the others' delays added one by one, as `deliver` adds them
        (add.accumulate is a sequential fold, so the sum is the same to the bit)."""
        mine = self.own.get(robot)
        if len(self.claims) <= FOLD_IN_PYTHON:  # the same fold; numpy's calls cost more for a few
            out = start
            for i, delay in enumerate(self.delay_list):
                if not mine or i not in mine:
                    out += delay
            return out
        d = np.delete(self.delays, mine) if mine else self.delays
        return float(np.add.accumulate(np.concatenate(([start], d)))[-1]) if d.size else start

    def delay_sums(self, starts: list[float], robots: list[int]) -> list[float]:
        """`delay_sum(starts[i], robots[i])` for many edges at once: one sequential fold per
        row (add.accumulate along it), an edge's own claims adding 0.0 (which changes no
        sum), so each is the same to the bit; in blocks of rows, to bound the memory."""
        k = len(self.claims)
        if k <= FOLD_IN_PYTHON or len(starts) < 2:
            return [self.delay_sum(a, r) for a, r in zip(starts, robots, strict=True)]
        claimers = np.fromiter((c.robot for c in self.claims), np.int64, k)
        out: list[float] = []
        block = max(1, FOLD_CELLS // (k + 1))
        for a in range(0, len(starts), block):
            mine = np.array(robots[a:a + block])[:, None] == claimers[None, :]
            fold = np.empty((len(mine), k + 1))
            fold[:, 0] = starts[a:a + block]
            fold[:, 1:] = np.where(mine, 0.0, self.delays[None, :])
            out += np.add.accumulate(fold, axis=1)[:, -1].tolist()
        return out

    def valid(self, key: object, check: Callable[[GBest], bool]) -> bool:
        """Whether `check` passes every claim (once per key: the verdicts are the process's)."""
        if key not in self._valid:
            self._valid[key] = all(check(c) for c in self.claims)
        return self._valid[key]

    def best(self, target: int, centres: dict[int, tuple[float, float]], robot: int) -> GBest | None:
        """The claim for `target` from a robot other than `robot` that taking them one by
        one in order ends on: the least by `AgentCore._better`'s measure, the first of equals."""
        for i in self._rank(target, tuple(sorted(centres.items())), centres):
            if self.claims[i].robot != robot:
                return self.claims[i]
        return None

    def picks(self, centres: dict[int, tuple[float, float]]) -> list[tuple[int, GBest, GBest | None]]:
        """Per target (ascending): the claim `best` gives every robot but the top claim's
        own, and the one it gives that robot, so a process's agents need not rank again."""
        key, out = tuple(sorted(centres.items())), []
        for target in self.targets:
            ranked = [self.claims[i] for i in self._rank(target, key, centres)]  # never empty: a claim named it
            out.append((target, ranked[0], next((c for c in ranked if c.robot != ranked[0].robot), None)))
        return out

    def _rank(self, target: int, where: tuple[tuple[int, tuple[float, float]], ...],
              centres: dict[int, tuple[float, float]]) -> list[int]:
        key = (target, where)
        ranked = self._ranked.get(key)
        if ranked is None:
            centre = centres.get(target)
            rows = [i for i, c in enumerate(self.claims) if c.target == target]
            if centre is None:
                ranked = sorted(rows, key=lambda i: (self.claims[i].fitness, self.claims[i].robot, i))
            else:
                ranked = sorted(rows, key=lambda i: (laws.distance((self.claims[i].x, self.claims[i].y), centre),
                                                     self.claims[i].robot, i))
            self._ranked[key] = ranked
        return ranked


class ClaimBatch:
    """The gBest claims every agent of one process hears, held once.

    At the first step every agent claims, and with an inbox per agent every agent
    held and sorted every claim: n^2 work and memory (1.15 CPU-s at 1000 robots,
    103 at 5000). One inbox per process, sorted once per frame, serves every
    hosted agent. Only for the global topology without faults, where every agent's
    edge passes the same claims (agents.host decides).
    """

    def __init__(self, robots: int) -> None:
        self.robots = robots
        self.arrived: list[GBest] = []
        self.seq = -1
        self.epoch: int | None = None
        self.refused: Counter[int] = Counter()  # per claiming robot: its own claims no edge counts
        self.refused_total = 0
        self._at: tuple[int, int] | None = None
        self._ready: Ready | None = None

    def hear(self, claim: GBest) -> None:
        if claim.step > self.seq + AHEAD_MAX or len(self.arrived) >= HELD_MAX:
            self.refused[claim.robot] += 1
            self.refused_total += 1
            return
        self.arrived.append(claim)

    def new_epoch(self, epoch: int) -> None:
        if epoch != self.epoch:
            self.epoch, self.arrived, self.seq, self._at = epoch, [], -1, None

    def take(self, frame: Frame) -> Ready:
        """The claims of steps before `frame`, once per frame however many agents ask."""
        if self._ready is None or self._at != (frame.epoch, frame.seq):
            self._at, self.epoch, self.seq = (frame.epoch, frame.seq), frame.epoch, frame.seq
            ready = sorted((c for c in self.arrived if c.step < frame.seq), key=claim_order)
            self.arrived = [c for c in self.arrived if c.step >= frame.seq]
            self._ready = Ready(frame, ready)
        return self._ready

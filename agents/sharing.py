"""The gBest transport edge: which claims an agent hears, and what the link does to them.

Pure logic, no I/O. The Zenoh agent node, the multi-agent host and the
in-process runner all pass every claim they receive through an `Edge` and
hand the agent only what comes out, so topology and faults act identically in
every mode.

Claims are held until a frame after the step they were made in and handled
there in a fixed order: over Zenoh, claims from different processes arrive in
whatever order the network gives (a claim of step k may even overtake frame k),
and acting on arrival order would make lockstep runs irreproducible. Time is the frames'
(simulated) time, so a delay means the same thing in lockstep and real time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents import laws
from agents.config import SharingConfig
from agents.inbox import AHEAD_MAX, HELD_MAX, ClaimBatch, Ready, claim_order
from agents.messages import Frame, GBest

EDGE_STREAM = 0x6B35  # keeps this generator's draws apart from the controller's


def hears(cfg: SharingConfig, robots: int, receiver: int, claimer: int, frame: Frame | None) -> bool:
    """Whether `receiver` is linked to `claimer` under the topology. Radius uses both
    robots' poses in the frame; a robot not in it is out of reach."""
    if receiver == claimer:
        return True
    if cfg.topology == "global":
        return True
    if cfg.topology == "none":
        return False
    if cfg.topology == "ring":
        gap = (receiver - claimer) % robots
        return gap in (1, robots - 1)
    if frame is None:
        return False
    me, other = frame.pose(receiver), frame.pose(claimer)
    if me is None or other is None:
        return False
    return laws.distance((me.x, me.y), (other.x, other.y)) <= cfg.radius


@dataclass
class EdgeCounts:
    heard: int = 0  # claims from other robots that reached the edge
    out_of_range: int = 0  # dropped by the topology
    lost: int = 0  # dropped by the loss model
    delivered: int = 0
    delay_sum: float = 0.0  # s, over delivered claims
    refused: int = 0  # stamped too far ahead, or beyond what the edge holds

    def figures(self) -> dict[str, float]:
        return {"gbest_heard": self.heard, "gbest_out_of_range": self.out_of_range, "gbest_lost": self.lost,
                "gbest_delivered": self.delivered, "gbest_delay_sum_s": round(self.delay_sum, 6),
                "gbest_refused": self.refused}


@dataclass
class Edge:
    """One agent's receiving edge for gBest claims.

    The rule that keeps runs reproducible (docs/algorithm.md): a claim made at step
    s is handled at the first frame with seq > s (never at s itself, even when it
    overtook frame s on the way), and with delay at the first such frame whose
    stamp reaches its release time. Claims are drawn for loss and jitter in the
    order (step, stamp, robot, target) when their step is over, so arrival order
    changes nothing.
    """

    cfg: SharingConfig
    robot: int
    robots: int
    seed: int
    batch: ClaimBatch | None = None  # the process's one inbox (agents.host), else our own `arrived`
    counts: EdgeCounts = field(default_factory=EdgeCounts)
    arrived: list[GBest] = field(default_factory=list)  # not yet through the link
    held: list[tuple[float, GBest]] = field(default_factory=list)  # (release time, claim), delayed
    seq: int = -1  # newest frame's seq, -1 before any

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, self.robot, EDGE_STREAM]))

    @property
    def faulty(self) -> bool:
        return self.cfg.loss > 0 or self.cfg.delay > 0 or self.cfg.jitter > 0

    def figures(self) -> dict[str, float]:
        out = self.counts.figures()
        if self.batch is not None:  # what the shared inbox refused, we would have
            out["gbest_refused"] += self.batch.refused_total - self.batch.refused[self.robot]
        return out

    def hear(self, claim: GBest) -> None:
        # Our own claim is already in the agent: no link is involved.
        if claim.robot == self.robot:
            return
        if claim.step > self.seq + AHEAD_MAX or len(self.arrived) + len(self.held) >= HELD_MAX:
            self.counts.refused += 1
            return
        self.arrived.append(claim)

    def new_epoch(self, epoch: int) -> None:
        """The pose source restarted: steps start again, so nothing held stays valid."""
        self.arrived, self.held, self.seq = [], [], -1
        if self.batch is not None:
            self.batch.new_epoch(epoch)

    def deliver_batch(self, frame: Frame) -> Ready | None:
        """The process's batch for `frame` whole, counted as `deliver` would count it,
        when `deliver` would hand over exactly its claims from others in its order;
        else None (and nothing done: call `deliver`)."""
        if self.batch is None or self.held:
            return None
        ready = self.batch.take(frame)
        if ready.late:
            return None
        self.count_batch(ready, frame, ready.delay_sum(self.counts.delay_sum, self.robot))
        return ready

    def count_batch(self, ready: Ready, frame: Frame, delay_sum: float) -> None:
        """What `deliver_batch` counts for a batch it hands over whole, the delay sum it
        ends on given (`Ready.delay_sums` folds a host's edges at once)."""
        self.seq = frame.seq
        n = len(ready.claims) - len(ready.own.get(self.robot, ()))
        self.counts.heard += n
        self.counts.delivered += n
        self.counts.delay_sum = delay_sum

    def deliver(self, frame: Frame) -> list[GBest]:
        """Claims the agent gets before it handles `frame`, in a fixed order."""
        cfg = self.cfg
        self.seq = frame.seq
        if self.batch is not None:
            ready = self.batch.take(frame).others(self.robot)
        else:
            ready = sorted((c for c in self.arrived if c.step < frame.seq), key=claim_order)
            self.arrived = [c for c in self.arrived if c.step >= frame.seq]
        for c in ready:
            self.counts.heard += 1
            if not hears(cfg, self.robots, self.robot, c.robot, frame):
                self.counts.out_of_range += 1
                continue
            if self.faulty:
                # Both draws every time, so one claim's fate never shifts another's.
                lose, extra = self.rng.random(2)
                if lose < cfg.loss:
                    self.counts.lost += 1
                    continue
                self.held.append((c.stamp + cfg.delay + float(extra) * cfg.jitter, c))
            else:
                self.held.append((c.stamp, c))
        due = [(t, c) for t, c in self.held if t <= frame.stamp + 1e-9]
        if not due:
            return []
        self.held = [(t, c) for t, c in self.held if t > frame.stamp + 1e-9]
        for _, c in due:
            self.counts.delivered += 1
            self.counts.delay_sum += frame.stamp - c.stamp
        return [c for _, c in due]

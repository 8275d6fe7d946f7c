"""The gBest transport edge: which claims an agent hears, and what the link does to them.

Pure logic, no I/O. The Zenoh agent node, the multi-agent host and the
in-process runner all pass every claim they receive through an `Edge` and
hand the agent only what comes out, so topology and faults act identically in
every mode.

Claims are held until the agent's next frame and handled there in a fixed
order (stamp, robot, target): over Zenoh, claims from different processes
arrive in whatever order the network gives, and drawing loss and jitter in
arrival order would make lockstep runs irreproducible. Time is the frames'
(simulated) time, so a delay means the same thing in lockstep and real time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents import laws
from agents.config import SharingConfig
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

    def figures(self) -> dict[str, float]:
        return {"gbest_heard": self.heard, "gbest_out_of_range": self.out_of_range, "gbest_lost": self.lost,
                "gbest_delivered": self.delivered, "gbest_delay_sum_s": round(self.delay_sum, 6)}


@dataclass
class Edge:
    """One agent's receiving edge for gBest claims."""

    cfg: SharingConfig
    robot: int
    robots: int
    seed: int
    counts: EdgeCounts = field(default_factory=EdgeCounts)
    arrived: list[GBest] = field(default_factory=list)  # since the last frame
    held: list[tuple[float, GBest]] = field(default_factory=list)  # (release time, claim), delayed

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, self.robot, EDGE_STREAM]))

    @property
    def faulty(self) -> bool:
        return self.cfg.loss > 0 or self.cfg.delay > 0 or self.cfg.jitter > 0

    def hear(self, claim: GBest) -> None:
        # Our own claim is already in the agent: no link is involved.
        if claim.robot != self.robot:
            self.arrived.append(claim)

    def deliver(self, frame: Frame) -> list[GBest]:
        """Claims the agent gets before it handles `frame`, in a fixed order."""
        cfg = self.cfg
        for c in sorted(self.arrived, key=lambda c: (c.stamp, c.robot, c.target)):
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
        self.arrived = []
        due = [(t, c) for t, c in self.held if t <= frame.stamp + 1e-9]
        if not due:
            return []
        self.held = [(t, c) for t, c in self.held if t > frame.stamp + 1e-9]
        for _, c in due:
            self.counts.delivered += 1
            self.counts.delay_sum += frame.stamp - c.stamp
        return [c for _, c in due]

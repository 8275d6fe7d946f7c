"""The air between the coordinator and the robots: a seeded model, pure (time is an argument).

Each frame costs its 802.15.4 air time (gateway/budget.py, the link budget of
docs/benchmarks.md), the module's processing `latency`, and the serial time
from the module to its host at the configured baud. A unicast is retried up
to `retries` times when an attempt is lost (the MAC's acks), each attempt
costing its air time again; a broadcast gets one attempt per receiver and is
never acknowledged. Loss is drawn per attempt from one generator seeded by
the run, so a lockstep run gives the same losses every time. A robot in a
dropout hears nothing and is heard by no one.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Final

from gateway import budget

MAC_RETRIES: Final = 3  # 802.15.4 macMaxFrameRetries: an XBee retries a unicast 3 times
MODULE_LATENCY: Final = 0.002  # s, a module's serial-to-air processing each way (model figure)


@dataclass(frozen=True)
class RadioConfig:
    loss: float = 0.0  # probability one attempt is lost
    latency: float = MODULE_LATENCY  # s
    retries: int = MAC_RETRIES
    baud: int = 38400  # module <-> host serial, 8N1

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")
        if self.latency < 0 or self.retries < 0:
            raise ValueError("latency and retries must be >= 0")


@dataclass
class RadioCounts:
    frames: int = 0  # frames offered to the air (a broadcast counts once)
    delivered: int = 0  # receptions (a broadcast counts once per robot that got it)
    lost: int = 0  # unicasts lost after every retry, and broadcast receptions lost
    retried: int = 0  # extra unicast attempts
    dropped_out: int = 0  # frames to or from a robot in a dropout
    air_s: float = 0.0  # channel time used, s

    def figures(self, elapsed: float) -> dict[str, float]:
        return {"frames": self.frames, "delivered": self.delivered, "lost": self.lost,
                "retried": self.retried, "dropped_out": self.dropped_out, "air_s": round(self.air_s, 6),
                "air_use": round(self.air_s / elapsed, 6) if elapsed > 0 else 0.0}


@dataclass
class Radio:
    cfg: RadioConfig
    seed: int
    counts: RadioCounts = field(default_factory=RadioCounts)
    _rng: random.Random = field(init=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def serial_time(self, frame_bytes: int) -> float:
        return frame_bytes * budget.BITS_PER_BYTE / self.cfg.baud

    def unicast(self, now: float, rf_len: int, up: bool = True) -> float | None:
        """Arrival time of one unicast frame sent at `now`, or None if it never arrives."""
        self.counts.frames += 1
        if not up:
            self.counts.dropped_out += 1
            return None
        one = budget.air_time(rf_len, unicast=True)
        for attempt in range(self.cfg.retries + 1):
            self.counts.air_s += one
            if attempt:
                self.counts.retried += 1
            if self._rng.random() >= self.cfg.loss:
                self.counts.delivered += 1
                return now + self.cfg.latency + one * (attempt + 1)
        self.counts.lost += 1
        return None

    def broadcast(self, now: float, rf_len: int, receivers_up: list[bool]) -> list[float | None]:
        """Arrival time at each receiver of one broadcast sent at `now` (None: missed it)."""
        self.counts.frames += 1
        one = budget.air_time(rf_len, unicast=False)
        self.counts.air_s += one
        out: list[float | None] = []
        for up in receivers_up:
            if not up:
                self.counts.dropped_out += 1
                out.append(None)
            elif self._rng.random() >= self.cfg.loss:
                self.counts.delivered += 1
                out.append(now + self.cfg.latency + one)
            else:
                self.counts.lost += 1
                out.append(None)
        return out

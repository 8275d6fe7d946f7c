"""What goes out on the radio and when, and what comes back means. Pure: time is an argument.

Staleness rule: a command is forwarded only while it is at most `max_age`
(COMMAND_TIMEOUT, 200 ms) old, counted from when the gateway received it; the
firmware then holds it for its own 200 ms timeout, so a robot whose agent goes
silent stops at most 2 x 200 ms after that agent's last command.

Unicast mode sends a new command at once and repeats the latest fresh one every
`period` (40 ms) so that one lost frame does not stop a robot. Packed mode
broadcasts every robot with a fresh command, one PackedCommand per run of
consecutive ids, so a robot without a fresh command never gets a slot (one
frame when all are fresh). It broadcasts at once when every robot holds a fresh
command of one step not yet broadcast whole (what the agents of one frame
give), and otherwise once per `period` on a grid. The broadcast's payload seq
is the newest step it carries (WheelCommand.seq), not a count of broadcasts:
so what goes out for a step does not depend on the wall clock, and a
lockstep run is not held to the 40 ms cadence.

A robot reports the payload seq (u16) of the last command it applied; `applied`
maps it back to the agent's WheelCommand.seq, the number SensorReport.seq
carries on the bus.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Final

from agents import const
from agents.messages import WheelCommand
from gateway import payload as pl

UNICAST: Final = "unicast"
PACKED: Final = "packed"
MODES: Final = (UNICAST, PACKED)
SEQ_HISTORY: Final = 64  # payload seqs remembered per robot: > 200 ms of sends at any rate here
_EPS: Final = 1e-6  # s, so a wake-up at exactly the due time counts as due


@dataclass(frozen=True)
class Send:
    """One RF payload; robot None means broadcast."""

    robot: int | None
    data: bytes


def fresh(received: float, now: float, max_age: float = const.COMMAND_TIMEOUT) -> bool:
    """The staleness rule: may a command received at `received` still be forwarded at `now`?"""
    return now - received <= max_age


def unwrap_seq(low16: int, reference: int) -> int:
    """The largest number <= reference whose low 16 bits are low16 (reference itself if negative)."""
    full = reference - ((reference - low16) & 0xFFFF)
    return full if full >= 0 else low16


def pack_runs(speeds: dict[int, tuple[int, int]]) -> list[tuple[int, tuple[tuple[int, int], ...]]]:
    """(first id, slots) for each run of consecutive robot ids, at most PACKED_MAX_ROBOTS a run."""
    runs: list[tuple[int, tuple[tuple[int, int], ...]]] = []
    first, slots = -2, list[tuple[int, int]]()
    for rid in sorted(speeds):
        if rid == first + len(slots) and len(slots) < pl.PACKED_MAX_ROBOTS:
            slots.append(speeds[rid])
            continue
        if slots:
            runs.append((first, tuple(slots)))
        first, slots = rid, [speeds[rid]]
    if slots:
        runs.append((first, tuple(slots)))
    return runs


@dataclass
class _Latest:
    cmd: WheelCommand
    received: float
    sent: float | None = None


@dataclass
class Relay:
    robots: tuple[int, ...]
    mode: str = PACKED
    period: float = const.SAMPLE_TIME  # s
    max_age: float = const.COMMAND_TIMEOUT  # s
    latest: dict[int, _Latest] = field(default_factory=dict)
    expired: int = 0  # commands that aged out unsent or un-superseded: never forwarded again
    _history: dict[int, OrderedDict[int, int]] = field(default_factory=dict)
    _last_broadcast: float | None = None
    _whole_step: int | None = None  # the last step broadcast with a slot for every robot

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r} is not one of {MODES}")

    def offer(self, cmd: WheelCommand, now: float) -> None:
        """The latest command received for its robot (latest by arrival: agents publish in order)."""
        self.latest[cmd.robot] = _Latest(cmd, now)

    def _fresh(self, now: float) -> dict[int, _Latest]:
        out = {}
        for rid, item in list(self.latest.items()):
            if fresh(item.received, now, self.max_age):
                out[rid] = item
            else:
                self.expired += 1
                del self.latest[rid]
        return out

    def due(self, now: float) -> list[Send]:
        """Payloads to send now; call it whenever woken, it decides."""
        live = self._fresh(now)
        if self.mode == UNICAST:
            out = []
            for rid, item in sorted(live.items()):
                if item.sent is None or now - item.sent >= self.period - _EPS:
                    c = item.cmd
                    low = c.seq & 0xFFFF
                    out.append(Send(rid, pl.Command(low, pl.speed_to_mm_s(c.left),
                                                    pl.speed_to_mm_s(c.right)).encode()))
                    self._remember(rid, low, c.seq)
                    item.sent = now
            return out
        whole = self._whole(live)
        if whole is not None:
            self._whole_step, self._last_broadcast = whole, now  # the grid restarts here
        elif self._last_broadcast is not None and now - self._last_broadcast < self.period - _EPS:
            return []
        # Keep the broadcast cadence on its grid so wake-up jitter does not accumulate.
        elif self._last_broadcast is None or now - self._last_broadcast > 2 * self.period:
            self._last_broadcast = now
        else:
            self._last_broadcast += self.period
        if not live:
            return []
        seq = max(it.cmd.seq for it in live.values()) & 0xFFFF
        speeds = {rid: (pl.speed_to_mm_s(it.cmd.left), pl.speed_to_mm_s(it.cmd.right))
                  for rid, it in live.items()}
        for rid, it in live.items():
            self._remember(rid, seq, it.cmd.seq)
            it.sent = now
        return [Send(None, pl.PackedCommand(seq, first, slots).encode()) for first, slots in pack_runs(speeds)]

    def _whole(self, live: dict[int, _Latest]) -> int | None:
        """The step of one fresh command for every robot, if that step is not broadcast whole yet."""
        steps = {it.cmd.seq for it in live.values()}
        if len(steps) != 1 or set(live) != set(self.robots):
            return None
        step = steps.pop()
        return None if step == self._whole_step else step

    def next_due(self, now: float) -> float:
        """Seconds until `due` may have something to send (at most one period)."""
        if self.mode == PACKED:
            if self._last_broadcast is None or self._whole(self.latest) is not None:
                return 0.0
            return max(0.0, self._last_broadcast + self.period - now)
        waits = [0.0 if it.sent is None else it.sent + self.period - now for it in self.latest.values()]
        return max(0.0, min(waits, default=self.period))

    def _remember(self, robot: int, low16: int, seq: int) -> None:
        h = self._history.setdefault(robot, OrderedDict())
        h[low16] = seq
        h.move_to_end(low16)
        while len(h) > SEQ_HISTORY:
            h.popitem(last=False)

    def applied(self, robot: int, low16: int) -> int:
        """The agent's seq of the command a robot says it applied; 0 if it applied none we sent."""
        h = self._history.get(robot)
        if h and low16 in h:
            return h[low16]
        if self.mode == UNICAST and low16 != 0:
            # Sent before a gateway restart: agents' seqs only grow, so unwrap near the latest.
            got = self.latest.get(robot)
            return unwrap_seq(low16, got.cmd.seq) if got else low16
        return 0

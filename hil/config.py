"""The hardware-in-the-loop options, from an optional TOML file (docs/hil.md).

    [radio]
    mode = "unicast"        # the gateway's mode: unicast (default, bit-reproducible) or packed
    loss = 0.0              # probability one radio attempt is lost
    latency_ms = 2.0        # module processing, each way
    retries = 3             # unicast MAC retries
    [[dropout]]             # a robot's radio hears and sends nothing for a while
    robot = 1
    at_s = 3.0
    for_s = 1.0
    [[stall]]               # a robot's main loop hangs (its watchdog must reset it)
    robot = 2
    at_s = 4.0
    [[garbage]]             # noise on the gateway's serial line, and junk payloads to every robot
    at_s = 2.0
    bytes = 200
    frames = 5
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from agents.config import Table, read_toml
from gateway import relay
from hil.bodies import SLICE
from hil.radio import MAC_RETRIES, MODULE_LATENCY, RadioConfig


@dataclass(frozen=True)
class Dropout:
    robot: int
    at: float  # s simulated
    duration: float  # s

    def covers(self, robot: int, t: float) -> bool:
        return robot == self.robot and self.at <= t < self.at + self.duration


@dataclass(frozen=True)
class Stall:
    robot: int
    at: float  # s


@dataclass(frozen=True)
class Garbage:
    at: float  # s
    serial_bytes: int  # random bytes towards the gateway
    robot_frames: int  # well-checksummed frames of random RF data to every robot


@dataclass(frozen=True)
class HilConfig:
    radio: RadioConfig = field(default_factory=RadioConfig)
    mode: str = relay.UNICAST
    dropouts: tuple[Dropout, ...] = ()
    stalls: tuple[Stall, ...] = ()
    garbage: tuple[Garbage, ...] = ()
    slice: float = SLICE  # s between reads of the motor pins

    def link_up(self, robot: int, t: float) -> bool:
        return not any(d.covers(robot, t) for d in self.dropouts)


def load_hil_config(path: Path | None, robots: int) -> HilConfig:
    if path is None:
        return HilConfig()
    t = read_toml(path)
    t.reject_unknown({"radio", "dropout", "stall", "garbage"})
    r = t.table("radio")
    r.reject_unknown({"mode", "loss", "latency_ms", "retries"})
    radio = RadioConfig(loss=r.num("loss", 0.0, 0.0, 0.99),
                        latency=r.num("latency_ms", MODULE_LATENCY * 1e3, 0.0) / 1e3,
                        retries=r.whole("retries", MAC_RETRIES, 0))

    def robot(tb: Table) -> int:
        rid = tb.whole("robot", lo=0)
        if rid >= robots:
            raise tb.fail("robot", f"the scenario has robots 0..{robots - 1}")
        return rid

    dropouts = []
    for d in t.tables("dropout"):
        d.reject_unknown({"robot", "at_s", "for_s"})
        dropouts.append(Dropout(robot(d), d.num("at_s", lo=0.0), d.num("for_s", lo=0.0)))
    stalls = []
    for s in t.tables("stall"):
        s.reject_unknown({"robot", "at_s"})
        stalls.append(Stall(robot(s), s.num("at_s", lo=0.0)))
    garbage = []
    for g in t.tables("garbage"):
        g.reject_unknown({"at_s", "bytes", "frames"})
        garbage.append(Garbage(g.num("at_s", lo=0.0), g.whole("bytes", 0, 0), g.whole("frames", 0, 0)))
    return HilConfig(radio, r.text("mode", relay.UNICAST, relay.MODES), tuple(dropouts), tuple(stalls),
                     tuple(garbage))

"""Radio link budget: how many robots one XBee link serves at 25 Hz. Pure arithmetic.

Frame sizes are measured, not assumed: frames are built by the gateway's own
code (frames.tx_frame, Relay) and by digi-xbee for the reverse direction, with
seeded random commands and reports, so API-2 escaping is counted as it occurs.

Three resources must each fit in one 40 ms tick:

- serial down (host -> coordinator): commands; 8N1 = 10 bits a byte.
- serial up (coordinator -> host): robots' status reports as RX frames, plus a
  7-byte transmit status per unicast command (broadcasts ask for none).
- air (802.15.4 O-QPSK, 250 kbit/s = 32 us a byte, one channel shared by every
  robot and the coordinator): every command and every report as a MAC frame.
  Per frame: CCA 128 us + RX/TX turnaround 192 us + PHY header 6 B + MAC header
  (64-bit source; 64-bit or broadcast 16-bit destination) + FCS + the long
  inter-frame space 640 us; unicasts add the ACK (turnaround + 11 B). XBee's
  RN = 0 default means no backoff before the first attempt. The air figure is a
  model: contention between robots that transmit unsynchronised, retries and
  the module's own processing are not in it, so AIR_USABLE leaves room for them.

Each robot's own UART (robot side of its XBee) must also carry what it receives:
in packed mode the whole broadcast, in unicast its own command.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from digi.xbee.models.address import XBee64BitAddress
from digi.xbee.models.status import TransmitStatus
from digi.xbee.packets.raw import RX64Packet, TXStatusPacket

from agents import const
from agents.messages import WheelCommand
from gateway import frames, relay
from gateway import payload as pl

BITS_PER_BYTE: Final = 10  # 8N1: start + 8 data + stop
AIR_BYTE_S: Final = 32e-6  # s, 250 kbit/s
AIR_CCA_S: Final = 128e-6  # s, 8 symbols
AIR_TURNAROUND_S: Final = 192e-6  # s, 12 symbols
AIR_LIFS_S: Final = 640e-6  # s, frames longer than 18 bytes
AIR_PHY_BYTES: Final = 6  # preamble 4, SFD 1, length 1
AIR_ACK_BYTES: Final = 11  # PHY 6 + MAC ack 5
MAC_UNICAST_BYTES: Final = 2 + 1 + 2 + 8 + 8 + 2  # frame control, seq, PAN, dest64, src64, FCS
MAC_BROADCAST_BYTES: Final = 2 + 1 + 2 + 2 + 8 + 2  # dest 0xFFFF
AIR_USABLE: Final = 0.6  # fraction of air time planned; the rest for contention and retries
SAMPLES: Final = 400


@dataclass(frozen=True)
class Sizes:
    """Mean bytes on the serial line (escaped), measured over random frames."""

    command: float  # unicast command frame, host -> module
    tx_status: float  # transmit status, module -> host
    report: float  # RX frame carrying a robot's status, module -> host
    robot_command: float  # RX frame carrying a command, module -> robot (unicast)

    packed: dict[int, float]  # robots -> broadcast frame bytes per tick (host -> module), all frames
    robot_packed: dict[int, float]  # robots -> RX frame bytes each robot's UART receives per tick


def _mean(build: Callable[[random.Random], bytes], seed: int) -> float:
    rng = random.Random(seed)
    return sum(len(build(rng)) for _ in range(SAMPLES)) / SAMPLES


def _address(rng: random.Random) -> XBee64BitAddress:
    return XBee64BitAddress(bytearray([0x00, 0x13, 0xA2, 0x00]) + bytearray(rng.randbytes(4)))


def _speed(rng: random.Random) -> float:
    return rng.uniform(-const.V_MAX, const.V_MAX)


def measure_sizes(max_robots: int, family: str = frames.FAMILY_802154) -> Sizes:
    def command(rng: random.Random) -> bytes:
        data = pl.Command(rng.randrange(65536), pl.speed_to_mm_s(_speed(rng)), pl.speed_to_mm_s(_speed(rng)))
        return frames.tx_frame(family, _address(rng), data.encode(), rng.randrange(1, 256))

    def rx(data: bytes, rng: random.Random) -> bytes:
        return bytes(RX64Packet(_address(rng), rng.randrange(30, 90), 0, rf_data=bytearray(data)).output(escaped=True))

    def report(rng: random.Random) -> bytes:
        st = pl.Status(rng.randrange(max_robots), rng.randrange(8), rng.random() < 0.2, False, False,
                       rng.randrange(65536), rng.randrange(3), 0, 0)
        return rx(st.encode(), rng)

    def robot_command(rng: random.Random) -> bytes:
        return rx(pl.Command(rng.randrange(65536), pl.speed_to_mm_s(_speed(rng)), 0).encode(), rng)

    def tx_status(rng: random.Random) -> bytes:
        return bytes(TXStatusPacket(rng.randrange(1, 256), TransmitStatus.SUCCESS).output(escaped=True))

    packed: dict[int, float] = {}
    robot_packed: dict[int, float] = {}
    for n in range(1, max_robots + 1):
        r = relay.Relay(tuple(range(n)), relay.PACKED)
        rng = random.Random(n)
        down = robot = 0
        t = 0.0
        for k in range(SAMPLES // 4):
            for rid in range(n):
                r.offer(WheelCommand(rid, k, _speed(rng), _speed(rng)), t)
            for s in r.due(t):
                down += len(frames.tx_frame(family, frames.BROADCAST_64, s.data, frames.NO_STATUS_FRAME_ID))
                robot += len(rx(s.data, rng))
            t += const.SAMPLE_TIME
        packed[n], robot_packed[n] = down / (SAMPLES // 4), robot / (SAMPLES // 4)
    return Sizes(_mean(command, 1), _mean(tx_status, 2), _mean(report, 3), _mean(robot_command, 4),
                 packed, robot_packed)


def air_time(payload: float, unicast: bool) -> float:
    """Seconds of channel time for one frame carrying `payload` RF bytes."""
    mac = MAC_UNICAST_BYTES if unicast else MAC_BROADCAST_BYTES
    t = AIR_CCA_S + AIR_TURNAROUND_S + (AIR_PHY_BYTES + mac + payload) * AIR_BYTE_S + AIR_LIFS_S
    if unicast:
        t += AIR_TURNAROUND_S + AIR_ACK_BYTES * AIR_BYTE_S
    return t


@dataclass(frozen=True)
class Load:
    """Fractions of each resource used in one tick (1.0 = full)."""

    serial_down: float
    serial_up: float
    air: float  # of the planned AIR_USABLE share
    robot_uart: float

    def worst(self) -> tuple[float, str]:
        named = {"serial down": self.serial_down, "serial up": self.serial_up, "air": self.air,
                 "robot UART": self.robot_uart}
        name = max(named, key=lambda k: named[k])
        return named[name], name

    def fits(self) -> bool:
        return self.worst()[0] <= 1.0


def load(mode: str, robots: int, baud: int, report_hz: float, sizes: Sizes, tick: float = const.SAMPLE_TIME,
         robot_baud: int | None = None) -> Load:
    per_tick = baud / BITS_PER_BYTE * tick  # bytes
    robot_per_tick = (robot_baud or baud) / BITS_PER_BYTE * tick
    reports = robots * report_hz * tick  # report frames per tick
    up = reports * sizes.report
    air = reports * air_time(pl.STATUS_LEN, unicast=True)
    if mode == relay.UNICAST:
        down = robots * sizes.command
        up += robots * sizes.tx_status
        air += robots * air_time(pl.CMD_LEN, unicast=True)
        robot_rx = sizes.robot_command
    else:
        down = sizes.packed[robots]
        frames_per_tick = math.ceil(robots / pl.PACKED_MAX_ROBOTS)
        payload = pl.PACKED_HEADER_LEN * frames_per_tick + pl.PACKED_SLOT_LEN * robots
        air += frames_per_tick * air_time(payload / frames_per_tick, unicast=False)
        robot_rx = sizes.robot_packed[robots]
    return Load(down / per_tick, up / per_tick, air / (tick * AIR_USABLE), robot_rx / robot_per_tick)


def max_robots(mode: str, baud: int, report_hz: float, sizes: Sizes) -> tuple[int, str]:
    """The most robots that fit, and what runs out first at one more."""
    best = 0
    for n in range(1, max(sizes.packed) + 1):
        if not load(mode, n, baud, report_hz, sizes).fits():
            return best, load(mode, n, baud, report_hz, sizes).worst()[1]
        best = n
    return best, f"(>= {best}, table limit)"

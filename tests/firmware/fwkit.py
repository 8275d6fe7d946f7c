"""Builds the firmware, the host core library and the simavr harness once per session,
and drives the harness in lock-step.

Missing avr-gcc or simavr headers FAIL the tests (never skip): `make toolchain` installs them.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.packets.base import XBeePacket
from digi.xbee.packets.common import ReceivePacket, TransmitPacket
from digi.xbee.packets.raw import RX16Packet, RX64Packet

from gateway import payload as pl
from hil import robotsim as rs

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = rs.FIRMWARE
SENSOR_PINS = rs.SENSOR_PINS
SOURCE_64 = XBee64BitAddress.from_hex_string("0013A20040A1B2C3")
SOURCE_16 = XBee16BitAddress.from_hex_string("1234")


@dataclass(frozen=True)
class Build:
    elf: Path  # ROBOT_ID=0
    elf_id3: Path  # ROBOT_ID=3, for the packed broadcast slot
    elf_115200: Path  # BAUD=115200
    hex: Path
    robotsim: Path
    libcore: Path
    size_line: str


def _check_toolchain() -> None:
    try:
        rs.check_toolchain()
    except rs.BuildError as exc:
        pytest.fail(str(exc))


def _make(*args: str) -> str:
    try:
        return rs.make(*args)
    except rs.BuildError as exc:
        pytest.fail(str(exc))


@pytest.fixture(scope="session")
def build(tmp_path_factory: pytest.TempPathFactory) -> Build:
    _check_toolchain()
    out = tmp_path_factory.mktemp("fwbuild")  # per session (and per xdist worker): parallel-safe
    log = _make("-C", str(FIRMWARE), f"BUILD={out / 'id0'}")
    _make("-C", str(FIRMWARE), f"BUILD={out / 'id3'}", "ROBOT_ID=3")
    _make("-C", str(FIRMWARE), f"BUILD={out / 'b115200'}", "BAUD=115200")
    _make("-C", str(FIRMWARE), "host", f"BUILD={out / 'host'}")
    _make("-C", str(FIRMWARE / "sim"), f"BUILD={out / 'sim'}")
    size_line = next(line for line in log.splitlines() if line.startswith("flash:"))
    return Build(out / "id0" / "robot.elf", out / "id3" / "robot.elf", out / "b115200" / "robot.elf",
                 out / "id0" / "robot.hex", out / "sim" / "robotsim", out / "host" / "libcore.so", size_line)


# --- XBee frames -------------------------------------------------------------
def rx_frame(kind: int, data: bytes) -> bytes:
    """An escaped API-2 frame as the robot's XBee would deliver `data`, built with digi-xbee."""
    if kind == pl.FRAME_RX_PACKET:
        pkt: XBeePacket = ReceivePacket(SOURCE_64, SOURCE_16, 0, rf_data=data)
    elif kind == pl.FRAME_RX_64:
        pkt = RX64Packet(SOURCE_64, 40, 0, rf_data=data)
    elif kind == pl.FRAME_RX_16:
        pkt = RX16Packet(SOURCE_16, 40, 0, rf_data=data)
    else:
        raise ValueError(kind)
    return bytes(pkt.output(escaped=True))


def api2_frame(frame_data: bytes) -> bytes:
    """Any frame data as an escaped API-2 frame (an independent oracle, not digi-xbee)."""
    special = {pl.FRAME_START, pl.FRAME_ESCAPE, pl.FRAME_XON, pl.FRAME_XOFF}
    body = len(frame_data).to_bytes(2, "big") + frame_data + bytes([0xFF - (sum(frame_data) & 0xFF)])
    out = bytearray([pl.FRAME_START])
    for b in body:
        out += bytes([pl.FRAME_ESCAPE, b ^ pl.FRAME_ESCAPE_XOR]) if b in special else bytes([b])
    return bytes(out)


RX_KINDS = (pl.FRAME_RX_PACKET, pl.FRAME_RX_64, pl.FRAME_RX_16)


def split_frames(stream: bytes) -> tuple[list[bytes], bytes]:
    """Complete unescaped frames (0x7E .. checksum) in `stream`, and the unfinished rest."""
    frames: list[bytes] = []
    i = 0
    while True:
        start = stream.find(bytes([pl.FRAME_START]), i)
        if start < 0:
            return frames, b""
        raw = bytearray([pl.FRAME_START])
        j = start + 1
        while j < len(stream) and (len(raw) < 3 or len(raw) < 4 + (raw[1] << 8 | raw[2])):
            b = stream[j]
            if b == pl.FRAME_ESCAPE:
                if j + 1 >= len(stream):
                    break
                j += 1
                b = stream[j] ^ pl.FRAME_ESCAPE_XOR
            raw.append(b)
            j += 1
        if len(raw) < 3 or len(raw) < 4 + (raw[1] << 8 | raw[2]):
            return frames, stream[start:]
        frames.append(bytes(raw))
        i = j


def parse_status(frame: bytes) -> pl.Status:
    """A robot's 0x10 frame, parsed by digi-xbee, checked for the coordinator address."""
    pkt = TransmitPacket.create_packet(bytearray(frame), OperatingMode.API_MODE)  # bytes breaks rf_data
    assert pkt.x64bit_dest_addr == XBee64BitAddress.from_hex_string("0000000000000000")
    assert pkt.x16bit_dest_addr == XBee16BitAddress.from_hex_string("FFFE")
    assert pkt.frame_id == 0
    return pl.Status.decode(bytes(pkt.rf_data))


# --- The harness in lock-step (hil.robotsim, with the tests' status parsing) ---------
Motors = rs.Motors


class Sim(rs.RobotSim):
    def statuses_peek(self) -> list[pl.Status]:
        """Complete status frames so far, without consuming them."""
        return [parse_status(f) for f in split_frames(self.uart_out)[0]]

    def statuses(self) -> list[pl.Status]:
        frames, self.uart_out = split_frames(self.uart_out)
        return [parse_status(f) for f in frames]


@pytest.fixture
def sim(build: Build) -> Iterator[Sim]:
    s = Sim(build.robotsim, build.elf)
    try:
        s.run(5000)  # boot
        yield s
    finally:
        s.close()


@pytest.fixture
def sim_id3(build: Build) -> Iterator[Sim]:
    s = Sim(build.robotsim, build.elf_id3)
    try:
        s.run(5000)
        yield s
    finally:
        s.close()

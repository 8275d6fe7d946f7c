"""Builds the firmware, the host core library and the simavr harness once per session,
and drives the harness in lock-step.

Missing avr-gcc or simavr headers FAIL the tests (never skip): `make toolchain` installs them.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import shutil
import signal
import subprocess
import termios
import tty
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.packets.base import XBeePacket
from digi.xbee.packets.common import ReceivePacket, TransmitPacket
from digi.xbee.packets.raw import RX16Packet, RX64Packet

from agents import const
from gateway import payload as pl

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
REPLY_TIMEOUT = 20.0  # s wall, a harness reply slower than this means it hung
TOOLCHAIN_HINT = ("run `make toolchain` "
                  "(apt: gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config)")

# Sensor pins of the firmware (firmware/main.c): active low.
SENSOR_PINS = {const.SENSOR_LEFT: "C0", const.SENSOR_FRONT: "C1", const.SENSOR_RIGHT: "C2"}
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
    missing = [tool for tool in ("avr-gcc", "avr-objcopy", "avr-size", "gcc", "make", "pkg-config")
               if shutil.which(tool) is None]
    if missing:
        pytest.fail(f"firmware toolchain missing {missing}: {TOOLCHAIN_HINT}")
    for header in ("/usr/include/simavr/sim_avr.h", "/usr/include/simavr/parts/uart_pty.h",
                   "/usr/include/simavr/avr/avr_mcu_section.h"):
        if not Path(header).exists():
            pytest.fail(f"simavr header {header} missing: {TOOLCHAIN_HINT}")
    if subprocess.run(["pkg-config", "--exists", "simavr", "simavrparts"], check=False).returncode:
        pytest.fail(f"pkg-config knows no simavr/simavrparts: {TOOLCHAIN_HINT}")


def _make(*args: str) -> str:
    proc = subprocess.run(["make", "--no-print-directory", *args], check=False, capture_output=True,
                          text=True)
    if proc.returncode:
        pytest.fail(f"make {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout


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


# --- The harness in lock-step --------------------------------------------------
@dataclass(frozen=True)
class Motors:
    left_duty: int
    left_reverse: bool
    right_duty: int
    right_reverse: bool
    left_on: bool  # compare output connected
    right_on: bool

    @property
    def still(self) -> bool:
        return self.left_duty == 0 and self.right_duty == 0


class Sim:
    """One robotsim process; every call waits for its reply line with a deadline."""

    def __init__(self, robotsim: Path, elf: Path, *extra: str) -> None:
        self.proc = subprocess.Popen([str(robotsim), *extra, str(elf)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        assert self.proc.stdin and self.proc.stdout
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.proc.stdout, selectors.EVENT_READ)
        self._buf = b""
        self.uart_out = b""  # everything the robot sent, unparsed
        self.now_ns = 0

    def readline(self, timeout: float = REPLY_TIMEOUT) -> str:
        assert self.proc.stdout
        fd = self.proc.stdout.fileno()
        deadline = timeout
        while b"\n" not in self._buf:
            if not self._sel.select(deadline):
                raise TimeoutError("robotsim did not answer")
            chunk = os.read(fd, 65536)
            if not chunk:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise RuntimeError(f"robotsim exited: {err}")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode()

    def open_pty(self) -> int:
        """In --pty mode: the raw, flushed fd of the pty robotsim announces first."""
        line = self.readline().split()
        assert line[0] == "pty", line
        fd = os.open(line[1], os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        termios.tcflush(fd, termios.TCIOFLUSH)
        return fd

    def cmd(self, line: str) -> list[str]:
        assert self.proc.stdin
        self.proc.stdin.write(line.encode() + b"\n")
        self.proc.stdin.flush()
        reply = self.readline().split()
        assert reply and reply[0] == "ok", f"{line!r} -> {reply}"
        return reply[1:]

    def uart(self, data: bytes) -> None:
        for k in range(0, len(data), 2048):
            self.cmd("uart " + data[k : k + 2048].hex())

    def run(self, us: float) -> bytes:
        t, out = self.cmd(f"run {us}")
        self.now_ns = int(t)
        new = b"" if out == "-" else bytes.fromhex(out)
        self.uart_out += new
        return new

    def motors(self) -> Motors:
        v = [int(x) for x in self.cmd("motors")]
        return Motors(v[0], bool(v[1]), v[2], bool(v[3]), bool(v[4]), bool(v[5]))

    def set_sensors(self, bits: int) -> None:
        for bit, pin in SENSOR_PINS.items():
            self.cmd(f"pin {pin} {0 if bits & bit else 1}")  # active low

    def run_until(self, cond, limit_us: float, step_us: float = 100.0) -> bool:
        """Advance in steps until cond() holds; False if limit_us of sim time passed first."""
        t_end = self.now_ns + limit_us * 1000
        while self.now_ns < t_end:
            self.run(step_us)
            if cond():
                return True
        return False

    def statuses_peek(self) -> list[pl.Status]:
        """Complete status frames so far, without consuming them."""
        return [parse_status(f) for f in split_frames(self.uart_out)[0]]

    def statuses(self) -> list[pl.Status]:
        frames, self.uart_out = split_frames(self.uart_out)
        return [parse_status(f) for f in frames]

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                assert self.proc.stdin
                try:
                    self.proc.stdin.write(b"quit\n")
                    self.proc.stdin.flush()
                except BrokenPipeError:
                    pass
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.proc.wait(timeout=2)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            self._sel.close()
            for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                if f:
                    f.close()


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

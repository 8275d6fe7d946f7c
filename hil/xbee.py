"""A simulated XBee coordinator and the air behind it: gateway tests and hardware in the loop.

The gateway opens `path` (a symlink to a pty slave, like /dev/serial/by-id/...).
The simulator answers the AT queries XBeeDevice.open() sends, turns transmit
requests into receive frames for the addressed robot(s) and sends a transmit
status, and turns each robot's transmit requests into receive frames for the
gateway. Robots are either real firmware on a pty (robotsim --pty) or fakes
whose RF payloads the test reads and writes directly. With `on_transmit` set
(hardware in the loop), a transmit request is handed to it instead: the caller's
radio model decides when and whether it arrives, and answers the transmit
status with `transmit_status` once it knows.

`unplug()` closes the pty (the gateway's reads fail, as on a USB unplug) and
removes the symlink; `plug()` makes a new pty behind the same path.

Frames are cut with an independent little splitter, not gateway.frames, so the
gateway's framing is tested against something else; building and parsing the
frame contents uses digi-xbee, the reference the gateway is held to.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.status import ATCommandStatus, TransmitStatus
from digi.xbee.packets.common import (
    ATCommPacket,
    ATCommQueuePacket,
    ATCommResponsePacket,
    ReceivePacket,
    TransmitPacket,
    TransmitStatusPacket,
)
from digi.xbee.packets.raw import RX64Packet, TX64Packet, TXStatusPacket

START, ESC, XOR = 0x7E, 0x7D, 0x20
COORDINATOR = "0013A200400000AA"
BROADCAST = "000000000000FFFF"


class Cutter:
    """Unescaped frames from an API-2 stream; drops anything malformed silently."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.esc = False
        self.on = False

    def feed(self, data: bytes) -> list[bytes]:
        out = []
        for byte in data:
            b = byte
            if b == START:
                self.buf, self.on, self.esc = bytearray([b]), True, False
                continue
            if not self.on:
                continue
            if b == ESC:
                self.esc = True
                continue
            if self.esc:
                b ^= XOR
                self.esc = False
            self.buf.append(b)
            if len(self.buf) >= 3 and len(self.buf) == 4 + (self.buf[1] << 8 | self.buf[2]):
                self.on = False
                if sum(self.buf[3:]) & 0xFF == 0xFF:
                    out.append(bytes(self.buf))
        return out


@dataclass
class Robot:
    address: str
    fd: int = -1  # firmware pty; -1 for a fake
    received: list[bytes] = field(default_factory=list)  # RF payloads delivered to it
    reachable: bool = True  # False: unicasts to it fail with "no ACK"
    cutter: Cutter = field(default_factory=Cutter)


AT_ANSWERS: dict[str, bytes] = {
    "AP": bytes([2]),
    "HV": bytes([0x42, 0x00]),  # XBee3
    "VR": bytes([0x20, 0x0A]),  # 802.15.4 firmware 200A: digi-xbee reads RAW_802_15_4
    "SH": bytes.fromhex(COORDINATOR[:8]),
    "SL": bytes.fromhex(COORDINATOR[8:]),
    "NI": b"GATEWAY",
    "MY": bytes([0x00, 0x00]),
    "CE": bytes([1]),
}


@dataclass(frozen=True)
class Transmission:
    """A transmit request from the gateway, as the coordinator took it off the serial line."""

    kind: int  # 0x00 TX64 or 0x10 Transmit Request
    dest: str  # 64-bit address, upper-case hex; BROADCAST for a broadcast
    frame_id: int  # 0: the gateway wants no transmit status
    rf_data: bytes


class SimXBee:
    def __init__(self, path: Path, family: str = "802.15.4", api_mode: int = 2,
                 on_transmit: Callable[[Transmission], None] | None = None) -> None:
        self.path = path
        self.on_transmit = on_transmit
        self.family = family
        self.api_mode = api_mode
        self.robots: dict[str, Robot] = {}
        self.at_queries: list[str] = []
        self.from_gateway: list[bytes] = []  # every unescaped frame the gateway sent
        self.statuses_sent = 0
        self._lock = threading.Lock()
        self._master = -1
        self._slave = -1
        self._cutter = Cutter()
        self._stop = threading.Event()
        self.plug()
        self._thread = threading.Thread(target=self._run, name="sim-xbee", daemon=True)
        self._thread.start()

    # --- the gateway's side ----------------------------------------------------------
    def plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        self.path.symlink_to(os.ttyname(slave))
        with self._lock:
            self._master, self._slave, self._cutter = master, slave, Cutter()

    def unplug(self) -> None:
        with self._lock:
            master, slave, self._master, self._slave = self._master, self._slave, -1, -1
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        for fd in (master, slave):
            if fd >= 0:
                os.close(fd)

    @property
    def plugged(self) -> bool:
        return self._master >= 0

    def to_gateway(self, data: bytes) -> None:
        """Raw bytes towards the gateway (garbage, hand-made frames)."""
        with self._lock:
            if self._master >= 0:
                os.write(self._master, data)

    def robot_says(self, address: str, rf_data: bytes) -> None:
        """A robot's transmission as the coordinator delivers it to the gateway."""
        src = XBee64BitAddress.from_hex_string(address)
        pkt: RX64Packet | ReceivePacket
        if self.family == "802.15.4":
            pkt = RX64Packet(src, 40, 0, rf_data=bytearray(rf_data))
        else:
            pkt = ReceivePacket(src, XBee16BitAddress.from_hex_string("FFFE"), 0, rf_data=bytearray(rf_data))
        self.to_gateway(bytes(pkt.output(escaped=True)))

    # --- robots --------------------------------------------------------------------
    def add_robot(self, address: str, fd: int = -1) -> Robot:
        r = Robot(address.upper(), fd)
        self.robots[r.address] = r
        return r

    def _deliver(self, robot: Robot, rf_data: bytes) -> None:
        robot.received.append(rf_data)
        if robot.fd >= 0:
            src = XBee64BitAddress.from_hex_string(COORDINATOR)
            os.write(robot.fd, bytes(RX64Packet(src, 40, 0, rf_data=bytearray(rf_data)).output(escaped=True)))

    # --- the loop --------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            master = self._master
            fds = [r.fd for r in list(self.robots.values()) if r.fd >= 0] + ([master] if master >= 0 else [])
            try:
                ready, _, _ = select.select(fds, [], [], 0.02)
            except (OSError, ValueError):
                continue  # a pty closed under us by unplug(); the next pass sees the new set
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                if fd == master:
                    for frame in self._cutter.feed(data):
                        self._from_gateway(frame)
                else:
                    robot = next((r for r in list(self.robots.values()) if r.fd == fd), None)
                    if robot is None:
                        continue  # its pty was closed (unplug, teardown) after select() saw it
                    for frame in robot.cutter.feed(data):
                        if frame[3] == 0x10:  # the firmware's transmit request to the coordinator
                            pkt = TransmitPacket.create_packet(bytearray(frame), OperatingMode.API_MODE)
                            self.robot_says(robot.address, bytes(pkt.rf_data))

    def _reply(self, pkt: ATCommResponsePacket | TXStatusPacket | TransmitStatusPacket) -> None:
        self.to_gateway(bytes(pkt.output(escaped=self.api_mode == 2)))

    def _from_gateway(self, frame: bytes) -> None:
        self.from_gateway.append(frame)
        kind = frame[3]
        if kind in (0x08, 0x09):  # AT command, AT command queued (digi-xbee queries with apply=False)
            cls = ATCommPacket if kind == 0x08 else ATCommQueuePacket
            at = cls.create_packet(bytearray(frame), OperatingMode.API_MODE)
            self.at_queries.append(at.command)
            value = AT_ANSWERS.get(at.command)
            if at.command == "AP" and self.api_mode != 2:
                value = bytes([self.api_mode])
            status = ATCommandStatus.OK if value is not None else ATCommandStatus.INVALID_COMMAND
            self._reply(ATCommResponsePacket(at.frame_id, at.command, status,
                                             comm_value=bytearray(value) if value else None))
            return
        if kind == 0x00:
            tx64 = TX64Packet.create_packet(bytearray(frame), OperatingMode.API_MODE)
            dest, fid, rf = str(tx64.x64bit_dest_addr), tx64.frame_id, bytes(tx64.rf_data)
        elif kind == 0x10:
            txp = TransmitPacket.create_packet(bytearray(frame), OperatingMode.API_MODE)
            dest, fid, rf = str(txp.x64bit_dest_addr), txp.frame_id, bytes(txp.rf_data)
        else:
            return
        if self.on_transmit is not None:
            self.on_transmit(Transmission(kind, dest.upper(), fid, rf))
            return
        ok = True
        if dest == BROADCAST:
            for r in list(self.robots.values()):  # a snapshot: robots are added from another thread
                self._deliver(r, rf)
        elif dest in self.robots and self.robots[dest].reachable:
            self._deliver(self.robots[dest], rf)
        else:
            ok = False
        if fid:
            self.transmit_status(kind, fid, ok)

    def transmit_status(self, kind: int, frame_id: int, ok: bool) -> None:
        """The module's answer to a transmit request: delivered (acked) or not."""
        self.statuses_sent += 1
        st = TransmitStatus.SUCCESS if ok else TransmitStatus.NO_ACK
        if kind == 0x00:
            self._reply(TXStatusPacket(frame_id, st))
        else:
            self._reply(TransmitStatusPacket(frame_id, XBee16BitAddress.from_hex_string("FFFE"), 0, st))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.unplug()


def address(robot: int) -> str:
    """The 64-bit radio address of a robot's XBee in simulated runs."""
    return f"0013A20040A1B2{robot:02X}"


def robots_toml(path: Path, ids: list[int], mode: str, handshake: bool = True) -> Path:
    """A gateway robots file for simulated radios (deploy/robots.toml's format)."""
    lines = ["[radio]", "baud = 38400", f'mode = "{mode}"', f"handshake = {str(handshake).lower()}", ""]
    for rid in ids:
        lines += ["[[robots]]", f"id = {rid}", f'address = "{address(rid)}"', ""]
    path.write_text("\n".join(lines))
    return path


def to_robot(rf_data: bytes) -> bytes:
    """The escaped 0x80 frame a robot's XBee puts on its UART for an RF payload from the coordinator."""
    src = XBee64BitAddress.from_hex_string(COORDINATOR)
    return bytes(RX64Packet(src, 40, 0, rf_data=bytearray(rf_data)).output(escaped=True))


def from_robot(frame: bytes) -> bytes:
    """The RF payload of a robot's unescaped 0x10 transmit request."""
    return bytes(TransmitPacket.create_packet(bytearray(frame), OperatingMode.API_MODE).rf_data)

"""The radio payloads between host and P-2 robots, defined once.

This module is the single source of truth for the bytes inside XBee frames.
The firmware's `firmware/protocol.h` is generated from it
(`python -m gateway.header > firmware/protocol.h`, gateway/header.py) and a test checks
that the committed header still equals the generator output, so the two sides
cannot drift. Pure, no I/O. Every public integer constant below goes into the header, with
the comment on its line: adding one here is all it takes.

Payloads (all integers little endian, speeds in mm/s, positive = forward)::

    CMD (unicast, 7 bytes)
      0      1      2      3      4      5      6
    +------+------+------+------+------+------+------+
    | 0x01 |   seq u16   |  left i16   |  right i16  |
    +------+------+------+------+------+------+------+

    CMD_PACKED (broadcast, 5 + 2*count bytes, count <= 47 so <= 99 bytes)
      0      1      2      3       4       5      6      ...
    +------+------+------+-------+-------+------+------+---
    | 0x02 |   seq u16   | first | count | l i8 | r i8 | ... one slot per robot id
    +------+------+------+-------+-------+------+------+---
    robot `first + k` uses slot k; a robot outside [first, first+count) ignores it.

    STATUS (robot -> host, 12 bytes)
      0      1    2       3      4  5       6  7      8  9      10 11
    +------+----+-------+-------+-------+----------+----------+----------+
    | 0x81 | id | senso | flags | seq   | bad_csum | bad_len  | bad_type |
    +------+----+-------+-------+-------+----------+----------+----------+
    sensors: bit 2 left, bit 1 front, bit 0 right (1 = obstacle within 50 mm)
    flags:   bit 0 reflex driving the motors, bit 1 command timeout (motors
             stopped), bit 2 last reset was the watchdog
    counters are u16 and wrap.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from agents import const

# --- XBee API frame constants (API mode 2, escaped) --------------------------
FRAME_START: Final = 0x7E  # API frame delimiter
FRAME_ESCAPE: Final = 0x7D  # API mode 2: next byte is XORed with FRAME_ESCAPE_XOR
FRAME_XON: Final = 0x11  # escaped in API mode 2
FRAME_XOFF: Final = 0x13  # escaped in API mode 2
FRAME_ESCAPE_XOR: Final = 0x20

FRAME_TX_REQUEST: Final = 0x10  # robot -> coordinator (ZigBee / DigiMesh / 802.15.4 2.4)
FRAME_RX_PACKET: Final = 0x90  # ZigBee-style Receive Packet
FRAME_RX_64: Final = 0x80  # 802.15.4 legacy RX, 64-bit source address
FRAME_RX_16: Final = 0x81  # 802.15.4 legacy RX, 16-bit source address

# Offset of the RF data inside the (unescaped) frame data, which starts with the type byte:
# 0x90: type, src64 (8), src16 (2), options -> 12; 0x80: type, src64, rssi, options -> 11;
# 0x81: type, src16, rssi, options -> 5.
RX_PACKET_DATA_OFFSET: Final = 12  # RF data offset in frame data
RX_64_DATA_OFFSET: Final = 11
RX_16_DATA_OFFSET: Final = 5
# 0x10: type, frame id, dest64 (8), dest16 (2), radius, options -> 14.
TX_REQUEST_DATA_OFFSET: Final = 14
TX_DEST16_UNKNOWN: Final = 0xFFFE  # with dest64 = 0: "the coordinator"

MAX_RF_PAYLOAD: Final = 100  # bytes, 802.15.4 upper bound (PLATFORM.md: 94-100)
# The firmware buffers at most this much frame data; longer frames are "wrong length".
FRAME_MAX_DATA: Final = RX_PACKET_DATA_OFFSET + MAX_RF_PAYLOAD  # bytes of frame data buffered

# --- Payload types -----------------------------------------------------------
PAYLOAD_CMD: Final = 0x01
PAYLOAD_CMD_PACKED: Final = 0x02
PAYLOAD_STATUS: Final = 0x81

CMD_LEN: Final = 7
CMD_SEQ_OFFSET: Final = 1  # u16 LE
CMD_LEFT_OFFSET: Final = 3  # i16 LE, mm/s
CMD_RIGHT_OFFSET: Final = 5  # i16 LE, mm/s

PACKED_HEADER_LEN: Final = 5
PACKED_SEQ_OFFSET: Final = 1  # u16 LE
PACKED_FIRST_OFFSET: Final = 3  # u8 robot id of slot 0
PACKED_COUNT_OFFSET: Final = 4  # u8 number of slots
PACKED_SLOT_LEN: Final = 2  # left i8, right i8, mm/s
PACKED_MAX_ROBOTS: Final = (MAX_RF_PAYLOAD - PACKED_HEADER_LEN) // PACKED_SLOT_LEN

STATUS_LEN: Final = 12
STATUS_ID_OFFSET: Final = 1
STATUS_SENSORS_OFFSET: Final = 2
STATUS_FLAGS_OFFSET: Final = 3
STATUS_SEQ_OFFSET: Final = 4  # u16 LE
STATUS_BAD_CHECKSUM_OFFSET: Final = 6  # u16 LE
STATUS_BAD_LENGTH_OFFSET: Final = 8  # u16 LE
STATUS_BAD_TYPE_OFFSET: Final = 10  # u16 LE

STATUS_FLAG_REFLEX: Final = 0x01
STATUS_FLAG_TIMEOUT: Final = 0x02
STATUS_FLAG_WATCHDOG_RESET: Final = 0x04

SENSOR_LEFT: Final = const.SENSOR_LEFT  # sensor bit
SENSOR_FRONT: Final = const.SENSOR_FRONT  # sensor bit
SENSOR_RIGHT: Final = const.SENSOR_RIGHT  # sensor bit
SENSOR_MASK: Final = SENSOR_LEFT | SENSOR_FRONT | SENSOR_RIGHT

# --- Units -------------------------------------------------------------------
SPEED_UNIT: Final = 0.1  # cm/s per payload speed unit (payload speeds are mm/s)
V_MAX_MM_S: Final = round(const.V_MAX / SPEED_UNIT)  # mm/s at full duty
PWM_MAX: Final = 255  # duty at V_MAX_MM_S
COMMAND_TIMEOUT_MS: Final = round(const.COMMAND_TIMEOUT * 1000)  # ms without a valid command -> stop
STATUS_PERIOD_MS: Final = round(const.STATUS_PERIOD * 1000)  # ms between unsolicited status reports

_CMD = struct.Struct("<BHhh")
_PACKED_HEADER = struct.Struct("<BHBB")
_STATUS = struct.Struct("<BBBBHHHH")
assert _CMD.size == CMD_LEN and _PACKED_HEADER.size == PACKED_HEADER_LEN and _STATUS.size == STATUS_LEN


def speed_to_mm_s(speed: float) -> int:
    """A wheel speed in cm/s as payload units (mm/s), saturated at +-V_MAX."""
    mm = round(speed / SPEED_UNIT)
    return max(-V_MAX_MM_S, min(V_MAX_MM_S, mm))


def mm_s_to_duty(speed_mm_s: int) -> int:
    """The PWM duty (0..PWM_MAX) the firmware drives for a speed; same rounding as firmware."""
    mag = min(abs(speed_mm_s), V_MAX_MM_S)
    return (mag * PWM_MAX + V_MAX_MM_S // 2) // V_MAX_MM_S


def _check_seq(seq: int) -> None:
    if not 0 <= seq <= 0xFFFF:
        raise ValueError(f"seq {seq} is not a u16")


def _check_speed(name: str, value: int, limit: int) -> None:
    if not -limit <= value <= limit:
        raise ValueError(f"{name} speed {value} mm/s outside +-{limit} mm/s")


@dataclass(frozen=True)
class Command:
    """Unicast wheel command to one robot (speeds in mm/s)."""

    seq: int
    left: int
    right: int

    def encode(self) -> bytes:
        _check_seq(self.seq)
        _check_speed("left", self.left, V_MAX_MM_S)
        _check_speed("right", self.right, V_MAX_MM_S)
        return _CMD.pack(PAYLOAD_CMD, self.seq, self.left, self.right)

    @classmethod
    def decode(cls, data: bytes) -> Command:
        _expect_type(data, PAYLOAD_CMD)
        if len(data) != CMD_LEN:
            raise ValueError(f"command payload is {len(data)} bytes, expected {CMD_LEN}")
        _, seq, left, right = _CMD.unpack(data)
        return cls(seq, left, right)


@dataclass(frozen=True)
class PackedCommand:
    """Broadcast wheel commands for robots first_id .. first_id + len(speeds) - 1.

    Each slot is (left, right) in mm/s as int8; the firmware picks its own slot.
    """

    seq: int
    first_id: int
    speeds: tuple[tuple[int, int], ...]

    def encode(self) -> bytes:
        _check_seq(self.seq)
        if not 0 <= self.first_id <= 0xFF:
            raise ValueError(f"first robot id {self.first_id} is not a u8")
        if not 1 <= len(self.speeds) <= PACKED_MAX_ROBOTS:
            raise ValueError(f"{len(self.speeds)} slots, expected 1..{PACKED_MAX_ROBOTS}")
        if self.first_id + len(self.speeds) > 0x100:
            raise ValueError("robot ids beyond 255")
        out = bytearray(_PACKED_HEADER.pack(PAYLOAD_CMD_PACKED, self.seq, self.first_id, len(self.speeds)))
        for left, right in self.speeds:
            _check_speed("left", left, V_MAX_MM_S)
            _check_speed("right", right, V_MAX_MM_S)
            out += struct.pack("<bb", left, right)
        return bytes(out)

    @classmethod
    def decode(cls, data: bytes) -> PackedCommand:
        _expect_type(data, PAYLOAD_CMD_PACKED)
        if len(data) < PACKED_HEADER_LEN:
            raise ValueError(f"packed command is {len(data)} bytes, shorter than its header")
        _, seq, first, count = _PACKED_HEADER.unpack_from(data)
        if count == 0:
            raise ValueError("packed command with 0 slots")
        want = PACKED_HEADER_LEN + PACKED_SLOT_LEN * count
        if len(data) != want:
            raise ValueError(f"packed command is {len(data)} bytes, {count} slots need {want}")
        speeds = tuple(struct.iter_unpack("<bb", data[PACKED_HEADER_LEN:]))
        return cls(seq, first, tuple((int(a), int(b)) for a, b in speeds))

    def slot(self, robot_id: int) -> tuple[int, int] | None:
        """The (left, right) for robot_id, None when this frame carries no slot for it."""
        k = robot_id - self.first_id
        return self.speeds[k] if 0 <= k < len(self.speeds) else None


@dataclass(frozen=True)
class Status:
    """A robot's report: sensors, flags, last applied command seq and bad-frame counters."""

    robot_id: int
    sensors: int
    reflex_active: bool
    timed_out: bool
    watchdog_reset: bool
    last_seq: int
    bad_checksum: int
    bad_length: int
    bad_type: int

    @property
    def flags(self) -> int:
        return (
            (STATUS_FLAG_REFLEX if self.reflex_active else 0)
            | (STATUS_FLAG_TIMEOUT if self.timed_out else 0)
            | (STATUS_FLAG_WATCHDOG_RESET if self.watchdog_reset else 0)
        )

    def encode(self) -> bytes:
        if not 0 <= self.robot_id <= 0xFF:
            raise ValueError(f"robot id {self.robot_id} is not a u8")
        if self.sensors & ~SENSOR_MASK:
            raise ValueError(f"sensor bits {self.sensors:#x} outside {SENSOR_MASK:#x}")
        _check_seq(self.last_seq)
        for name in ("bad_checksum", "bad_length", "bad_type"):
            if not 0 <= getattr(self, name) <= 0xFFFF:
                raise ValueError(f"{name} {getattr(self, name)} is not a u16")
        return _STATUS.pack(
            PAYLOAD_STATUS, self.robot_id, self.sensors, self.flags, self.last_seq,
            self.bad_checksum, self.bad_length, self.bad_type,
        )  # fmt: skip

    @classmethod
    def decode(cls, data: bytes) -> Status:
        _expect_type(data, PAYLOAD_STATUS)
        if len(data) != STATUS_LEN:
            raise ValueError(f"status payload is {len(data)} bytes, expected {STATUS_LEN}")
        _, rid, sensors, flags, seq, bad_csum, bad_len, bad_type = _STATUS.unpack(data)
        if sensors & ~SENSOR_MASK:
            raise ValueError(f"sensor bits {sensors:#x} outside {SENSOR_MASK:#x}")
        known = STATUS_FLAG_REFLEX | STATUS_FLAG_TIMEOUT | STATUS_FLAG_WATCHDOG_RESET
        if flags & ~known:
            raise ValueError(f"unknown status flags {flags:#x}")
        return cls(
            rid, sensors, bool(flags & STATUS_FLAG_REFLEX), bool(flags & STATUS_FLAG_TIMEOUT),
            bool(flags & STATUS_FLAG_WATCHDOG_RESET), seq, bad_csum, bad_len, bad_type,
        )  # fmt: skip


Payload = Command | PackedCommand | Status


def _expect_type(data: bytes, want: int) -> None:
    if not data:
        raise ValueError("empty payload")
    if data[0] != want:
        raise ValueError(f"payload type {data[0]:#04x}, expected {want:#04x}")


def decode(data: bytes) -> Payload:
    """Any payload, dispatched on its type byte; ValueError names what is wrong."""
    if not data:
        raise ValueError("empty payload")
    decoders: dict[int, Callable[[bytes], Payload]] = {
        PAYLOAD_CMD: Command.decode,
        PAYLOAD_CMD_PACKED: PackedCommand.decode,
        PAYLOAD_STATUS: Status.decode,
    }
    dec = decoders.get(data[0])
    if dec is None:
        raise ValueError(f"unknown payload type {data[0]:#04x}")
    return dec(data)


def reflex_table_mm_s() -> list[tuple[int, int]]:
    """Table 1 indexed by sensor bits, (left, right) in mm/s; index 0 (all clear) is (0, 0)."""
    rows = [(0, 0)]
    for bits in range(1, 8):
        left, right = const.REFLEX_ACTIONS[const.REFLEX_TABLE[bits]]
        rows.append((speed_to_mm_s(left), speed_to_mm_s(right)))
    return rows

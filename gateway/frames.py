"""XBee API frames on the host side: split a byte stream, build and parse with digi-xbee.

Pure: bytes in, bytes or packet objects out; no port, no thread, no clock.

digi-xbee builds and parses frames but its stream reader lives inside a serial
port subclass and drops bad frames without counting them. `FrameSplitter` is
therefore the one piece written here: it only finds frame boundaries in an
API-2 (escaped) stream and counts what it throws away; every frame it passes
on is decoded by digi-xbee's own packet factory, and every frame we send is
built by digi-xbee's packet classes.

Frame families, chosen by the coordinator module's protocol::

    family     send (host -> module)        status       receive (module -> host)
    802.15.4   0x00 TX Request 64-bit       0x89         0x80 RX 64-bit, 0x81 RX 16-bit
    zigbee     0x10 Transmit Request        0x8B         0x90 Receive Packet
    (either family's receive frames are accepted: an XBee3 802.15.4 module can emit both)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

from digi.xbee.exception import InvalidPacketException
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.status import TransmitStatus
from digi.xbee.packets import factory
from digi.xbee.packets.base import XBeeAPIPacket, XBeePacket
from digi.xbee.packets.common import ReceivePacket, TransmitPacket, TransmitStatusPacket
from digi.xbee.packets.raw import RX16Packet, RX64Packet, TX64Packet, TXStatusPacket

from gateway import payload as pl

FAMILY_802154: Final = "802.15.4"
FAMILY_ZIGBEE: Final = "zigbee"
FAMILIES: Final = (FAMILY_802154, FAMILY_ZIGBEE)

BROADCAST_64: Final = XBee64BitAddress.BROADCAST_ADDRESS  # 0x000000000000FFFF
UNKNOWN_16: Final = XBee16BitAddress.UNKNOWN_ADDRESS  # 0xFFFE: let the module resolve it
NO_STATUS_FRAME_ID: Final = 0  # the module sends no transmit status for frame id 0
TX_OPTIONS: Final = 0x00  # MAC acks and retries on (unicast); broadcasts are never acked

# AT responses and node-identification frames can be longer than any robot frame;
# a length beyond this is a corrupted length field, not a frame.
HOST_FRAME_MAX_DATA: Final = 512
_HEADER_LEN: Final = 3  # start byte and 16-bit length


def address64(text: str) -> XBee64BitAddress:
    """'0013A20040A1B2C3' (16 hex digits, optional separators) as an address; ValueError otherwise."""
    digits = text.replace(":", "").replace("-", "").replace(" ", "")
    if len(digits) != 16 or any(c not in "0123456789abcdefABCDEF" for c in digits):
        raise ValueError(f"{text!r} is not a 64-bit address of 16 hex digits")
    return XBee64BitAddress.from_hex_string(digits)


def address16(text: str) -> XBee16BitAddress:
    digits = text.removeprefix("0x")
    if len(digits) != 4 or any(c not in "0123456789abcdefABCDEF" for c in digits):
        raise ValueError(f"{text!r} is not a 16-bit address of 4 hex digits")
    return XBee16BitAddress.from_hex_string(digits)


@dataclass
class FrameSplitter:
    """Unescaped frames (0x7E .. checksum) out of an API-2 byte stream.

    Resyncs on every unescaped 0x7E: in API 2 the start byte is always escaped
    inside a frame, so a bare 0x7E can only begin a new one, and a frame it
    interrupts was cut short. Counts what it discards; checksums are checked here
    so that a corrupted frame is counted as such rather than as a parse failure.
    """

    max_data: int = HOST_FRAME_MAX_DATA
    counts: dict[str, int] = field(default_factory=lambda: {
        "frames": 0, "bad_checksum": 0, "bad_length": 0, "truncated": 0, "garbage_bytes": 0})
    _buf: bytearray = field(default_factory=bytearray)
    _in_frame: bool = False
    _escape: bool = False

    def feed(self, data: bytes) -> list[bytes]:
        out: list[bytes] = []
        for byte in data:
            b = byte
            if b == pl.FRAME_START:
                if self._in_frame:
                    self.counts["truncated"] += 1
                self._buf = bytearray([b])
                self._in_frame, self._escape = True, False
                continue
            if not self._in_frame:
                self.counts["garbage_bytes"] += 1
                continue
            if self._escape:
                b ^= pl.FRAME_ESCAPE_XOR
                self._escape = False
            elif b == pl.FRAME_ESCAPE:
                self._escape = True
                continue
            self._buf.append(b)
            frame = self._step()
            if frame is not None:
                out.append(frame)
        return out

    def _step(self) -> bytes | None:
        buf = self._buf
        if len(buf) < _HEADER_LEN:
            return None
        length = buf[1] << 8 | buf[2]
        if length == 0 or length > self.max_data:
            self.counts["bad_length"] += 1
            self._in_frame = False
            return None
        if len(buf) < _HEADER_LEN + length + 1:
            return None
        self._in_frame = False
        data = buf[_HEADER_LEN:-1]
        if (sum(data) + buf[-1]) & 0xFF != 0xFF:
            self.counts["bad_checksum"] += 1
            return None
        self.counts["frames"] += 1
        return bytes(buf)


# --- Building (host -> module) -------------------------------------------------
def tx_frame(family: str, dest: XBee64BitAddress, rf_data: bytes, frame_id: int) -> bytes:
    """An escaped transmit request carrying `rf_data` to `dest` (BROADCAST_64 for all)."""
    if len(rf_data) > pl.MAX_RF_PAYLOAD:
        raise ValueError(f"RF payload of {len(rf_data)} bytes exceeds {pl.MAX_RF_PAYLOAD}")
    data = bytearray(rf_data)  # digi-xbee's rf_data breaks on bytes (firmware/README.md)
    pkt: XBeePacket
    if family == FAMILY_802154:
        pkt = TX64Packet(frame_id, dest, TX_OPTIONS, rf_data=data)
    elif family == FAMILY_ZIGBEE:
        pkt = TransmitPacket(frame_id, dest, UNKNOWN_16, 0, TX_OPTIONS, rf_data=data)
    else:
        raise ValueError(f"unknown frame family {family!r}")
    return bytes(pkt.output(escaped=True))


# --- Parsing (module -> host) ----------------------------------------------------
@dataclass(frozen=True)
class Received:
    """RF data from a remote radio; exactly one of source64/source16 is known."""

    source64: XBee64BitAddress | None
    source16: XBee16BitAddress | None
    data: bytes
    rssi: int | None  # -dBm, legacy 802.15.4 frames only


@dataclass(frozen=True)
class TxResult:
    frame_id: int
    ok: bool
    status: str


@dataclass(frozen=True)
class Other:
    """A well-formed frame the gateway has no use for (modem status, AT response, ...)."""

    frame_type: int


Inbound = Received | TxResult | Other


def parse(frame: bytes) -> Inbound:
    """One unescaped frame (from FrameSplitter) as what it means; ValueError if digi-xbee rejects it."""
    try:
        pkt = factory.build_frame(bytearray(frame), OperatingMode.API_MODE)
    except InvalidPacketException as exc:
        raise ValueError(f"frame type {frame[3] if len(frame) > 3 else -1:#04x}: {exc}") from None
    if isinstance(pkt, ReceivePacket):
        return Received(pkt.x64bit_source_addr, None, bytes(pkt.rf_data), None)
    if isinstance(pkt, RX64Packet):
        return Received(pkt.x64bit_source_addr, None, bytes(pkt.rf_data), pkt.rssi)
    if isinstance(pkt, RX16Packet):
        return Received(None, pkt.x16bit_source_addr, bytes(pkt.rf_data), pkt.rssi)
    if isinstance(pkt, TXStatusPacket):
        st = pkt.transmit_status
        return TxResult(pkt.frame_id, st == TransmitStatus.SUCCESS, st.description)
    if isinstance(pkt, TransmitStatusPacket):
        st = pkt.transmit_status
        return TxResult(pkt.frame_id, st == TransmitStatus.SUCCESS, st.description)
    if isinstance(pkt, XBeeAPIPacket):
        return Other(pkt.get_frame_type_value())
    return Other(frame[3])

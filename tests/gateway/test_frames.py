"""Pure framing: the splitter against digi-xbee's frames, resync, building and parsing."""

from __future__ import annotations

import random

import pytest
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.status import TransmitStatus
from digi.xbee.packets.common import ReceivePacket, TransmitPacket, TransmitStatusPacket
from digi.xbee.packets.raw import RX16Packet, RX64Packet, TX64Packet, TXStatusPacket

from gateway import frames
from gateway import payload as pl

SRC = XBee64BitAddress.from_hex_string("0013A20040A1B2C3")
# Every byte API 2 escapes, in the address, the payload and (for some seqs) the checksum.
NASTY = pl.Status(0x7E, 0b111, True, True, False, 0x7D13, 0x1111, 0x7E7E, 0x137D).encode()


def rx64(data: bytes, src: XBee64BitAddress = SRC) -> bytes:
    return bytes(RX64Packet(src, 40, 0, rf_data=bytearray(data)).output(escaped=True))


def test_splitter_gives_digi_frames_back_unescaped():
    raw = [rx64(NASTY),
           bytes(ReceivePacket(SRC, XBee16BitAddress.from_hex_string("7D7E"), 0,
                               rf_data=bytearray(NASTY)).output(escaped=True)),
           bytes(TXStatusPacket(0x7E, TransmitStatus.NO_ACK).output(escaped=True))]
    sp = frames.FrameSplitter()
    out = sp.feed(b"".join(raw))
    assert out == [bytes(RX64Packet(SRC, 40, 0, rf_data=bytearray(NASTY)).output()),
                   bytes(ReceivePacket(SRC, XBee16BitAddress.from_hex_string("7D7E"), 0,
                                       rf_data=bytearray(NASTY)).output()),
                   bytes(TXStatusPacket(0x7E, TransmitStatus.NO_ACK).output())]
    assert sp.counts == {"frames": 3, "bad_checksum": 0, "bad_length": 0, "truncated": 0, "garbage_bytes": 0}


def test_splitter_byte_at_a_time_equals_all_at_once():
    stream = b"".join(rx64(pl.Status(i, i % 8, False, False, False, i * 977, 0, 0, 0).encode()) for i in range(30))
    a, b = frames.FrameSplitter(), frames.FrameSplitter()
    whole = a.feed(stream)
    single = [f for k in range(len(stream)) for f in b.feed(stream[k : k + 1])]
    assert whole == single and len(whole) == 30


def test_splitter_resyncs_and_counts():
    good = rx64(NASTY)
    bad_sum = bytearray(good)
    bad_sum[-1] = (bad_sum[-1] + 1) & 0xFF
    if bad_sum[-1] in (0x7E, 0x7D, 0x11, 0x13):
        bad_sum[-1] = (bad_sum[-1] + 1) & 0xFF
    huge_len = bytes([pl.FRAME_START, 0x40, 0x00, 0x80, 0x01])  # 16 KiB claimed
    stream = b"\x00\x11noise" + good[:9] + bytes(bad_sum) + huge_len + good + good[:-1]
    sp = frames.FrameSplitter()
    out = sp.feed(stream)
    assert out == [sp_frame for sp_frame in frames.FrameSplitter().feed(good)]
    assert sp.counts["truncated"] == 1  # good[:9] cut by the bad-checksum frame's start
    assert sp.counts["bad_checksum"] == 1 and sp.counts["bad_length"] == 1
    assert sp.counts["garbage_bytes"] >= 7
    assert sp.feed(good[-1:]) == out  # the last frame completes


def test_random_corruption_never_yields_a_bad_frame():
    rng = random.Random(11)
    good = [rx64(pl.Status(1, rng.randrange(8), False, False, False, rng.randrange(65536), 0, 0, 0).encode())
            for _ in range(200)]
    stream = bytearray()
    for g in good:
        f = bytearray(g)
        if rng.random() < 0.3:
            f[rng.randrange(1, len(f))] ^= 1 << rng.randrange(8)
        stream += f + rng.randbytes(rng.randrange(3))
    sp = frames.FrameSplitter()
    for f in sp.feed(bytes(stream)):
        assert sum(f[3:]) & 0xFF == 0xFF  # checksum over frame data + checksum byte
        frames.parse(f)  # digi-xbee accepts every frame that passes
    assert sp.counts["frames"] >= 100


@pytest.mark.parametrize("family", frames.FAMILIES)
def test_tx_frame_is_digi_xbees_own(family: str):
    dest = XBee64BitAddress.from_hex_string("0013A2004011137D")
    data = pl.Command(0x7E7D, 94, -94).encode()
    raw = frames.tx_frame(family, dest, data, 0x13)
    unesc = frames.FrameSplitter().feed(raw)[0]
    if family == frames.FAMILY_802154:
        p = TX64Packet.create_packet(bytearray(unesc), OperatingMode.API_MODE)
        assert (p.frame_id, p.x64bit_dest_addr, bytes(p.rf_data)) == (0x13, dest, data)
    else:
        q = TransmitPacket.create_packet(bytearray(unesc), OperatingMode.API_MODE)
        assert (q.frame_id, q.x64bit_dest_addr, q.x16bit_dest_addr) == (0x13, dest, frames.UNKNOWN_16)
        assert bytes(q.rf_data) == data
    with pytest.raises(ValueError):
        frames.tx_frame(family, dest, bytes(pl.MAX_RF_PAYLOAD + 1), 1)


def test_parse_kinds():
    def one(pkt) -> frames.Inbound:
        return frames.parse(frames.FrameSplitter().feed(bytes(pkt.output(escaped=True)))[0])

    assert one(RX64Packet(SRC, 40, 0, rf_data=bytearray(b"ab"))) == frames.Received(SRC, None, b"ab", 40)
    s16 = XBee16BitAddress.from_hex_string("0005")
    assert one(RX16Packet(s16, 40, 0, rf_data=bytearray(b"c"))) == frames.Received(None, s16, b"c", 40)
    assert one(ReceivePacket(SRC, s16, 0, rf_data=bytearray(b"d"))) == frames.Received(SRC, None, b"d", None)
    assert one(TXStatusPacket(9, TransmitStatus.SUCCESS)).ok
    r = one(TransmitStatusPacket(9, s16, 3, TransmitStatus.NO_ACK))
    assert isinstance(r, frames.TxResult) and not r.ok and r.frame_id == 9
    assert isinstance(frames.parse(bytes([0x7E, 0, 2, 0x8A, 0x00, 0x75])), frames.Other)  # modem status


def test_addresses():
    assert str(frames.address64("00:13:a2:00:40:a1:b2:c3")) == "0013A20040A1B2C3"
    for bad in ("0013A20040A1B2", "0013A20040A1B2ZZ", ""):
        with pytest.raises(ValueError):
            frames.address64(bad)
    assert str(frames.address16("0x00FF")) == "00FF"
    with pytest.raises(ValueError):
        frames.address16("12345")

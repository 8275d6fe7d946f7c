"""The gateway's logic with no I/O: commands, frames and link events in, puts and writes out."""

from __future__ import annotations

import random

from digi.xbee.models.address import XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.status import TransmitStatus
from digi.xbee.packets.raw import RX64Packet, TX64Packet, TXStatusPacket

from agents import keys
from agents.messages import SensorReport, WheelCommand
from gateway import frames, relay
from gateway import payload as pl
from gateway.config import GatewayConfig, RobotRadio
from gateway.node import GatewayNode, LinkFigures

A0 = XBee64BitAddress.from_hex_string("0013A20040A1B200")
A1 = XBee64BitAddress.from_hex_string("0013A20040A1B201")


def node(mode: str = relay.UNICAST) -> GatewayNode:
    return GatewayNode(GatewayConfig("loop://", (RobotRadio(0, A0), RobotRadio(1, A1)), mode=mode))


def unescape(data: bytes) -> bytes:
    return frames.FrameSplitter().feed(data)[0]


def checksummed(frame_data: bytes) -> bytes:
    """An unescaped frame as the splitter passes it on: start, length, data, checksum."""
    return bytes([0x7E]) + len(frame_data).to_bytes(2, "big") + frame_data + bytes([0xFF - (sum(frame_data) & 0xFF)])


def test_command_to_write_and_transmit_status():
    g = node()
    g.on_command(keys.cmd_key(1), WheelCommand(1, 7, 4.7, -9.4).encode(), 0.0)
    [w] = g.due(0.0)
    pkt = TX64Packet.create_packet(bytearray(unescape(w.data)), OperatingMode.API_MODE)
    assert pkt.x64bit_dest_addr == A1 and w.robot == 1 and w.frame_id == pkt.frame_id > 0
    assert pl.Command.decode(bytes(pkt.rf_data)) == pl.Command(7, 47, -94)
    g.written(w, True, 0.0)
    assert g.due(0.01) == []  # the relay repeats only every period
    status = bytes(TXStatusPacket(w.frame_id, TransmitStatus.SUCCESS).output())
    assert g.on_serial(status, 0.02) == []
    assert g.count.tx_ok == 1 and g.pending == {}
    g.written(g.due(0.05)[0], False, 0.05)
    assert g.count.frames_unsent == 1 and g.count.frames_sent == 1


def test_status_frame_to_sensor_report():
    g = node()
    st = pl.Status(1, 0b010, True, False, False, 0, 0, 0, 0)
    raw = bytes(RX64Packet(A1, 40, 0, rf_data=bytearray(st.encode())).output())
    [(key, payload)] = g.on_serial(raw, 1.0)
    rep = SensorReport.decode(payload)
    assert key == keys.sensors_key(1) and (rep.robot, rep.bits, rep.reflex) == (1, 0b010, True)
    wrong = bytes(RX64Packet(A0, 40, 0, rf_data=bytearray(st.encode())).output())  # robot 1's status from 0
    assert g.on_serial(wrong, 1.0) == [] and g.count.id_mismatch == 1


def test_receive_frames_without_rf_data_are_counted_not_fatal():
    g = node()
    for kind, head in ((0x80, A1.address + bytes([40, 0])), (0x81, bytes([0x12, 0x34, 40, 0])),
                       (0x90, A1.address + bytes([0xFF, 0xFE, 0]))):
        assert g.on_serial(checksummed(bytes([kind]) + bytes(head)), 0.0) == []
    c = g.count
    assert c.bad_frame + c.bad_payload + c.unknown_source == 3 and c.reports == 0


def test_random_checksummed_frames_of_every_type_never_stop_the_gateway():
    rng = random.Random(16)
    g = node(relay.PACKED)
    n = 0
    for kind in range(256):
        for _ in range(12):
            g.on_serial(checksummed(bytes([kind]) + rng.randbytes(rng.randrange(0, 40))), 0.0)
            n += 1
    c = g.count
    handled = (c.bad_frame + c.other_frames + c.tx_ok + c.tx_failed + c.reports + c.unknown_source
               + c.bad_payload + c.id_mismatch)
    assert handled == n
    fig = g.stats(0.0, LinkFigures()).figures
    assert fig["other_frames"] == c.other_frames > 0  # frames of unused types are published
    assert fig["bad_frame"] == c.bad_frame > 0


def test_link_event_adopts_the_modules_family():
    from gateway.link import ModuleInfo

    g = node()
    g.on_link(True, "open", ModuleInfo("0013A200400000AA", "ZigBee", frames.FAMILY_ZIGBEE, "4061", "XBee3"))
    g.on_command(keys.cmd_key(0), WheelCommand(0, 1, 1.0, 1.0).encode(), 0.0)
    assert unescape(g.due(0.0)[0].data)[3] == 0x10  # a ZigBee transmit request now
    assert g.stats(0.0, LinkFigures(up=True, connects=1)).figures["link_up"] == 1.0

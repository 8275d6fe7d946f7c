"""Garbage, corrupted and cut frames on the port, and the port vanishing (USB unplug)."""

from __future__ import annotations

import random
from pathlib import Path

import zenoh
from gwkit import Publisher, Seen, address, robots_toml, start_gateway
from swarmkit import dump_logs, wait_for

from gateway import payload as pl
from hil.xbee import SimXBee
from swarm.launch import Fleet

T = 15.0  # s wall


def status(robot: int, bits: int, seq: int = 0) -> bytes:
    return pl.Status(robot, bits, bits != 0, False, False, seq, 0, 0, 0).encode()


def test_resyncs_after_garbage_bad_checksums_and_truncation(tmp_path: Path, fleet: Fleet, router: str,
                                                            client: zenoh.Session, sim_xbee: SimXBee, seen: Seen):
    sim_xbee.add_robot(address(0))
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "packed"))
    wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
    from digi.xbee.models.address import XBee64BitAddress
    from digi.xbee.packets.raw import RX64Packet

    def good(bits: int) -> bytes:
        src = XBee64BitAddress.from_hex_string(address(0))
        return bytes(RX64Packet(src, 40, 0, rf_data=bytearray(status(0, bits))).output(escaped=True))

    rng = random.Random(5)
    stream = bytearray()
    sent_bits = []
    n_bad_sum = n_cut = 0
    for k in range(40):
        bits = k % 8
        frame = bytearray(good(bits))
        r = rng.random()
        if r < 0.25:
            frame[-1] ^= 0x01  # checksum (never an escape pair: flipping bit 0 of a checksum byte)
            if frame[-2] == pl.FRAME_ESCAPE:
                frame[-1] ^= 0x01  # leave escaped checksums alone; keep it good
                sent_bits.append(bits)
            else:
                n_bad_sum += 1
        elif r < 0.45:
            stream += frame[: rng.randrange(4, len(frame) - 2)]  # cut short by the next frame's 0x7E
            n_cut += 1
            frame = bytearray(good(bits))
            sent_bits.append(bits)
        else:
            sent_bits.append(bits)
        stream += bytes(b for b in rng.randbytes(rng.randrange(0, 12)) if b != pl.FRAME_START)  # line noise
        stream += frame
    sim_xbee.to_gateway(bytes(stream))
    try:
        wait_for(lambda: len(seen.reports_of(0)) >= len(sent_bits), T, "every intact report published")
        assert [r.bits for r in seen.reports_of(0)] == sent_bits
        wait_for(lambda: (seen.figure("reports") or 0) >= len(sent_bits), T, "stats caught up")
        assert seen.figure("bad_checksum") == n_bad_sum
        assert seen.figure("truncated") == n_cut
        assert (seen.figure("garbage_bytes") or 0) > 0
        assert seen.figure("bad_frames") == n_bad_sum + n_cut
    except AssertionError:
        print(dump_logs(fleet))
        raise
    # wrong-length / unknown payloads and unknown sources are counted, not published
    sim_xbee.robot_says(address(0), b"\x81\x00")
    sim_xbee.robot_says("0013A200DEADBEEF", status(0, 1))
    sim_xbee.robot_says(address(0), status(3, 1))  # robot 0's radio, robot 3's firmware
    wait_for(lambda: seen.figure("bad_payload") == 1 and seen.figure("unknown_source") == 1
             and seen.figure("id_mismatch") == 1, T, "bad payloads counted")
    assert len(seen.reports_of(0)) == len(sent_bits)


def test_survives_unplug_and_replug(tmp_path: Path, fleet: Fleet, router: str, client: zenoh.Session,
                                    sim_xbee: SimXBee, seen: Seen):
    robot = sim_xbee.add_robot(address(0))
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "unicast"))
    try:
        wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
        with Publisher(client, {0: (3.0, 3.0)}):
            wait_for(lambda: len(robot.received) > 3, T, "commands flowing")
            sim_xbee.unplug()
            wait_for(lambda: seen.figure("link_up") == 0.0, T, "the gateway to notice the unplug")
            wait_for(lambda: (seen.figure("frames_unsent") or 0) > 0, T, "commands counted as unsent")
            n = len(robot.received)
            sim_xbee.plug()  # a new pty behind the same path, like udev's by-id link
            wait_for(lambda: seen.figure("link_up") == 1.0 and seen.figure("connects") == 2.0, T,
                     "the link back without a restart")
            wait_for(lambda: len(robot.received) > n + 3, T, "commands flowing again")
        sim_xbee.robot_says(address(0), status(0, 4, 1))
        wait_for(lambda: any(r.bits == 4 for r in seen.reports_of(0)), T, "reports flowing again")
        assert fleet.children["gateway"].proc.poll() is None
        fleet.stop(["gateway"])
        assert fleet.children["gateway"].proc.returncode == 0  # SIGTERM: loop ends, zenoh session closed
    except AssertionError:
        print(dump_logs(fleet))
        raise


def test_missing_port_is_named_at_start_and_retried_visibly(tmp_path: Path, fleet: Fleet, router: str,
                                                             client: zenoh.Session, seen: Seen):
    """`swarm gateway --port /dev/does-not-exist`: says so at once, keeps saying so, and a plug works."""
    port = tmp_path / "does-not-exist"
    start_gateway(fleet, router, str(port), robots_toml(tmp_path / "r.toml", [0], "unicast"))
    log = fleet.log_dir / "gateway.log" if fleet.log_dir else None
    assert log is not None

    def lines() -> list[str]:
        return [ln for ln in log.read_text(errors="replace").splitlines() if "does not exist" in ln]

    try:
        wait_for(lines, T, "the missing port named")
        assert "retrying every 0.5 s" in lines()[0]
        wait_for(lambda: len(lines()) >= 2, T, "a second notice while it keeps retrying")
        assert " for " in lines()[1]  # how long it has been trying
        sim = SimXBee(port)  # plugged in
        try:
            wait_for(lambda: seen.figure("link_up") == 1.0, T, "the link up once the port exists")
            # A well-formed receive frame with no RF data (digi-xbee: rf_data None) is counted, not fatal.
            sim.to_gateway(bytes.fromhex("7e000b80") + bytes.fromhex(address(0)) + bytes([40, 0])
                           + bytes([0xFF - ((0x80 + sum(bytes.fromhex(address(0))) + 40) & 0xFF)]))
            wait_for(lambda: (seen.figure("bad_frames") or 0) >= 1 or (seen.figure("bad_payload") or 0) >= 1, T,
                     "the empty receive frame counted")
            assert fleet.children["gateway"].proc.poll() is None
        finally:
            sim.close()
    except AssertionError:
        print(dump_logs(fleet))
        raise

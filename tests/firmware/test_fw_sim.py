"""The real firmware ELF in simavr, in lock-step: times below are SIMULATED time."""

from __future__ import annotations

import os
import random
import select
import time

import pytest
from fwkit import RX_KINDS, Build, Motors, Sim, api2_frame, parse_status, rx_frame, split_frames

from agents import const
from gateway import payload as pl

REG_WDTCSR = 0x60
WDE = 0x08


def cmd(seq: int, left: int, right: int, kind: int = pl.FRAME_RX_PACKET) -> bytes:
    return rx_frame(kind, pl.Command(seq, left, right).encode())


def duty_of(speed_cm_s: float) -> int:
    return round(abs(speed_cm_s) / const.V_MAX * pl.PWM_MAX)


def send_and_wait(sim: Sim, frame: bytes, want: tuple[int, int, int, int]) -> None:
    sim.uart(frame)
    got: list[Motors] = []

    def ok() -> bool:
        got.append(m := sim.motors())
        return (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == want

    # a frame of n bytes takes n * 260 us at 38400 baud
    assert sim.run_until(ok, limit_us=len(frame) * 300 + 2000), got[-1:]


@pytest.mark.parametrize("kind", RX_KINDS)
def test_command_frame_sets_duty_and_direction(sim: Sim, kind: int):
    send_and_wait(sim, cmd(0x7E11, 94, -47, kind), (255, False, 128, True))
    m = sim.motors()
    assert m.left_on and m.right_on
    send_and_wait(sim, cmd(0x7E12, -20, 0, kind), (pl.mm_s_to_duty(-20), True, 0, False))
    m = sim.motors()
    assert m.left_on and not m.right_on  # duty 0: compare output disconnected, no 1/256 spike
    sim.run(250_000)  # past several 5 Hz reports, and the timeout
    last = sim.statuses()[-1]
    assert last.last_seq == 0x7E12 and last.timed_out


def test_boot_state_is_still_and_watchdog_armed(sim: Sim):
    m = sim.motors()
    assert m.still and not m.left_on and not m.right_on
    assert int(sim.cmd(f"peek {REG_WDTCSR}")[0]) & WDE
    sim.run(10_000)  # a 26-byte frame takes ~7 ms at 38400 baud
    first = sim.statuses()[0]  # reported at boot
    assert first == pl.Status(0, 0, False, True, False, 0, 0, 0, 0)


def test_sensor_edge_gives_reflex_within_1ms_and_report(sim: Sim):
    send_and_wait(sim, cmd(1, 60, 60), (pl.mm_s_to_duty(60), False, pl.mm_s_to_duty(60), False))
    sim.run(1000)
    sim.statuses()  # drain
    t0 = sim.now_ns
    sim.set_sensors(const.SENSOR_FRONT)
    sim.run(1000)
    left, right = const.REFLEX_ACTIONS[const.REFLEX_TABLE[const.SENSOR_FRONT]]  # slow backward
    m = sim.motors()
    assert (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == (
        duty_of(left), True, duty_of(right), True)
    assert sim.run_until(lambda: any(s.sensors == const.SENSOR_FRONT for s in sim.statuses_peek()),
                         limit_us=20_000)
    report = next(s for s in sim.statuses() if s.sensors == const.SENSOR_FRONT)
    assert report.reflex_active and not report.timed_out and report.last_seq == 1
    # well before the next periodic report would be due
    assert sim.now_ns - t0 < 15_000_000


def test_all_sensor_combinations_match_const(sim: Sim):
    for seq, bits in enumerate(range(8)):
        sim.set_sensors(0)
        send_and_wait(sim, cmd(seq, 30, -30), (pl.mm_s_to_duty(30), False, pl.mm_s_to_duty(-30), True))
        sim.set_sensors(bits)
        sim.run(1000)
        m = sim.motors()
        if bits == 0:
            assert (m.left_duty, m.right_duty, m.left_reverse, m.right_reverse) == (
                pl.mm_s_to_duty(30), pl.mm_s_to_duty(-30), False, True)
            continue
        left, right = const.REFLEX_ACTIONS[const.REFLEX_TABLE[bits]]
        assert abs(m.left_duty - duty_of(left)) <= 1 and abs(m.right_duty - duty_of(right)) <= 1, bits
        assert (m.left_reverse, m.right_reverse) == (left < 0, right < 0), bits
        assert m.left_on and m.right_on


def test_command_timeout_stops_motors(sim: Sim):
    send_and_wait(sim, cmd(3, 50, 50), (pl.mm_s_to_duty(50), False, pl.mm_s_to_duty(50), False))
    t_applied = sim.now_ns
    sim.run(pl.COMMAND_TIMEOUT_MS * 1000 - 3000)
    assert not sim.motors().still
    assert sim.run_until(lambda: sim.motors().still, limit_us=5000)
    stopped_after_ms = (sim.now_ns - t_applied) / 1e6
    assert pl.COMMAND_TIMEOUT_MS - 3 <= stopped_after_ms <= pl.COMMAND_TIMEOUT_MS + 2
    sim.run(10_000)  # the timeout is reported at once
    assert sim.statuses()[-1].timed_out
    # the reflex does not move a robot whose host went silent
    sim.set_sensors(const.SENSOR_LEFT)
    sim.run(2000)
    assert sim.motors().still


def test_periodic_reports_at_5hz(sim: Sim):
    sim.run(1_000_000)
    n = len(sim.statuses())
    assert 1000 // pl.STATUS_PERIOD_MS - 1 <= n <= 1000 // pl.STATUS_PERIOD_MS + 1


def test_fuzz_never_moves_and_is_counted(sim: Sim):
    rng = random.Random(7)
    good = cmd(9, 94, 94)
    stream = bytearray()
    for _ in range(60):
        choice = rng.random()
        if choice < 0.4:
            bad = bytearray(good)
            bad[rng.randrange(3, len(bad))] ^= 1 << rng.randrange(8)  # after the length
            stream += bad
        elif choice < 0.6:
            stream += good[: rng.randrange(4, len(good) - 1)]  # cut short
        elif choice < 0.8:  # well-formed frame of a type the robot must ignore
            stream += api2_frame(bytes([rng.choice((0x10, 0x8B, 0x88, 0x00))]) + bytes(11) +
                                 pl.Command(9, 94, 94).encode())
        else:
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
    sim.uart(bytes(stream))
    transfer_us = len(stream) * 300
    t_end = sim.now_ns + transfer_us * 1000 + 5_000_000
    while sim.now_ns < t_end:
        sim.run(2000)
        assert sim.motors().still
    sim.run(250_000)
    last = sim.statuses()[-1]
    assert last.last_seq == 0 and last.timed_out
    assert last.bad_checksum > 0 and last.bad_length > 0 and last.bad_type > 0
    # and the parser is still in sync for a good frame
    send_and_wait(sim, good, (255, False, 255, False))


def test_packed_broadcast_uses_own_slot(sim_id3: Sim):
    other = pl.PackedCommand(1, 4, ((90, 90),) * 10).encode()  # ids 4..13: not robot 3
    sim_id3.uart(rx_frame(pl.FRAME_RX_64, other))
    sim_id3.run(10_000)
    assert sim_id3.motors().still
    mine = pl.PackedCommand(2, 1, ((90, 90), (90, 90), (-40, 70), (90, 90))).encode()
    send_and_wait(sim_id3, rx_frame(pl.FRAME_RX_64, mine),
                  (pl.mm_s_to_duty(-40), True, pl.mm_s_to_duty(70), False))
    sim_id3.run(250_000)
    st = sim_id3.statuses()
    assert st[-1].robot_id == 3
    assert any(s.last_seq == 2 and not s.timed_out for s in st)


def test_pty_mode_real_time(build: Build):
    """The gateway's view: bytes through a pty, time paced to the wall clock."""
    s = Sim(build.robotsim, build.elf, "--pty")
    fd = -1
    try:
        fd = s.open_pty()
        os.write(fd, cmd(0x4242, 47, -94))
        deadline = time.monotonic() + 5.0
        m = s.motors()
        while time.monotonic() < deadline and m.still:
            select.select([], [], [], 0.01)  # pace the poll; the condition is the exit
            m = s.motors()
        assert (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == (128, False, 255, True)
        stream = b""
        statuses: list[pl.Status] = []
        while time.monotonic() < deadline and not any(x.last_seq == 0x4242 for x in statuses):
            r, _, _ = select.select([fd], [], [], 0.1)
            if r:
                stream += os.read(fd, 4096)
                frames, stream = split_frames(stream)
                statuses += [parse_status(f) for f in frames]
        assert any(x.last_seq == 0x4242 for x in statuses)
        # Front sensor while the clock runs by itself. The reflex needs a live host link, so
        # keep commanding like a gateway would (every 40 ms, well inside the 200 ms timeout).
        s.cmd("pin C1 0")
        deadline = time.monotonic() + 5.0
        want = duty_of(const.REFLEX_SLOW_SPEED)
        seq = 0x4243
        m = s.motors()
        while time.monotonic() < deadline and m.left_duty != want:
            os.write(fd, cmd(seq, 47, -94))
            seq += 1
            select.select([], [], [], const.SAMPLE_TIME)
            m = s.motors()
        assert (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == (want, True, want, True)
    finally:
        if fd >= 0:
            os.close(fd)
        s.close()


def test_image_fits_and_hex_is_flash_only(build: Build):
    # "flash: N bytes (..) RAM: M bytes (..)"
    words = build.size_line.split()
    flash, ram = int(words[1]), int(words[words.index("RAM:") + 1])
    assert flash < 4096 and ram < 1024 - 256  # leave the stack a quarter of RAM
    top = 0
    for line in build.hex.read_text().split():
        n, addr, rtype = int(line[1:3], 16), int(line[3:7], 16), int(line[7:9], 16)
        if rtype == 0:
            top = max(top, addr + n)
        assert rtype in (0, 1), "no extended-address records: everything below 64 KiB"
    assert top == flash, "the HEX holds exactly .text + .data (no .mmcu)"


def test_115200_baud_build(build: Build):
    s = Sim(build.robotsim, build.elf_115200)
    try:
        s.run(5000)
        frame = cmd(5, -94, 10)
        s.uart(frame)
        # 115200 baud: ~87 us a byte, so the whole frame is in well within 2.5 ms
        s.run(len(frame) * 87 + 500)
        m = s.motors()
        assert (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == (
            255, True, pl.mm_s_to_duty(10), False)
    finally:
        s.close()

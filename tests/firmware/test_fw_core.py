"""The portable firmware core (parser, reflex, motor mapping, status) compiled with the host
gcc and driven through ctypes: every sensor combination, every frame type, malformed and
random streams. A corrupted frame must never reach the motors."""

from __future__ import annotations

import ctypes
import random

import pytest
from fwkit import RX_KINDS, Build, api2_frame, parse_status, rx_frame, split_frames

from agents import const
from gateway import payload as pl


class Core:
    def __init__(self, path: str) -> None:
        self.lib = ctypes.CDLL(path)
        self.lib.shim_init.argtypes = [ctypes.c_uint8]
        self.lib.shim_feed.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint16,
                                       ctypes.POINTER(ctypes.c_uint8)]
        self.lib.shim_tick.argtypes = [ctypes.c_uint16]
        self.lib.shim_set_sensors.argtypes = [ctypes.c_uint8]
        self.lib.shim_speed_to_motor.argtypes = [ctypes.c_int16, ctypes.c_uint8 * 2]
        self.lib.shim_reflex_speeds.argtypes = [ctypes.c_uint8, ctypes.c_int16 * 2]
        self.lib.shim_status_frame.restype = ctypes.c_size_t
        self.lib.shim_status_frame_max.restype = ctypes.c_size_t
        self.init()

    def init(self, robot_id: int = 0) -> None:
        self.lib.shim_init(robot_id)

    def feed(self, data: bytes, now_ms: int = 0) -> tuple[int, int]:
        """(frames applied, largest duty seen after any byte)."""
        peak = ctypes.c_uint8(0)
        n = self.lib.shim_feed(data, len(data), now_ms, ctypes.byref(peak))
        return n, peak.value

    def tick(self, now_ms: int) -> bool:
        return bool(self.lib.shim_tick(now_ms))

    def sensors(self, bits: int) -> None:
        self.lib.shim_set_sensors(bits)

    def motors(self) -> tuple[int, int, int, int]:
        out = (ctypes.c_uint8 * 4)()
        self.lib.shim_motors(out)
        return tuple(out)  # type: ignore[return-value]

    def state(self) -> dict[str, int]:
        out = (ctypes.c_int32 * 7)()
        self.lib.shim_state(out)
        keys = ("last_seq", "bad_checksum", "bad_length", "bad_type", "timed_out", "left", "right")
        return dict(zip(keys, out, strict=True))

    def status(self) -> pl.Status:
        buf = (ctypes.c_uint8 * self.lib.shim_status_frame_max())()
        n = self.lib.shim_status_frame(buf)
        frames, rest = split_frames(bytes(buf[:n]))
        assert len(frames) == 1 and rest == b""
        return parse_status(frames[0])


@pytest.fixture(scope="module")
def core(build: Build) -> Core:
    return Core(str(build.libcore))


@pytest.fixture(autouse=True)
def _fresh(core: Core) -> None:
    core.init()


def cmd(seq: int, left: int, right: int, kind: int = pl.FRAME_RX_PACKET) -> bytes:
    return rx_frame(kind, pl.Command(seq, left, right).encode())


def expect(left: int, right: int) -> tuple[int, int, int, int]:
    return (pl.mm_s_to_duty(left), int(left < 0 and pl.mm_s_to_duty(left) > 0),
            pl.mm_s_to_duty(right), int(right < 0 and pl.mm_s_to_duty(right) > 0))


@pytest.mark.parametrize("kind", RX_KINDS)
def test_each_rx_frame_type_applies(core: Core, kind: int):
    assert core.feed(cmd(0x7E7D, 94, -47, kind)) == (1, 255)  # seq needs escaping
    assert core.motors() == expect(94, -47) == (255, 0, 128, 1)
    st = core.state()
    assert st["last_seq"] == 0x7E7D and st["timed_out"] == 0
    assert (st["bad_checksum"], st["bad_length"], st["bad_type"]) == (0, 0, 0)


@pytest.mark.parametrize("ftype", [0x00, 0x01, 0x10, 0x88, 0x89, 0x8A, 0x8B, 0x91, 0xFF])
def test_other_frame_types_counted_not_applied(core: Core, ftype: int):
    # A well-formed frame of another type whose tail would be a valid command.
    data = bytes([ftype]) + bytes(11) + pl.Command(1, 50, 50).encode()
    assert core.feed(api2_frame(data)) == (0, 0)
    assert core.state()["bad_type"] == 1


@pytest.mark.parametrize(
    ("data", "counter"),
    [
        (pl.Command(1, 10, 10).encode()[:-1], "bad_length"),
        (pl.Command(1, 10, 10).encode() + b"\x00", "bad_length"),
        (bytes([0x42]) + pl.Command(1, 10, 10).encode()[1:], "bad_type"),
        (bytes([pl.PAYLOAD_STATUS]) + bytes(11), "bad_type"),  # robots never obey status payloads
        (bytes.fromhex("02 0100 00 00"), "bad_length"),  # zero slots
        (bytes.fromhex("02 0100 00 02 0a0a"), "bad_length"),  # count says 2, one slot present
        (bytes.fromhex("02 0100"), "bad_length"),  # shorter than the header
    ],
)
def test_malformed_payloads_counted_not_applied(core: Core, data: bytes, counter: str):
    for kind in RX_KINDS:
        core.init()
        assert core.feed(rx_frame(kind, data)) == (0, 0)
        assert core.state()[counter] == 1


def test_empty_rf_data_is_bad_length(core: Core):
    assert core.feed(rx_frame(pl.FRAME_RX_PACKET, b"")) == (0, 0)
    assert core.state()["bad_length"] == 1


def test_bad_checksum_never_applied(core: Core):
    frame = bytearray(cmd(5, 40, 40))
    frame[-1] ^= 0x01
    assert core.feed(bytes(frame)) == (0, 0)
    assert core.state()["bad_checksum"] == 1


def test_length_limits_and_resync(core: Core):
    # length 0, and one over the buffer, then a truncated frame: all rejected, the next good one applies
    stream = bytes.fromhex("7e0000ff") + bytes([0x7E, 0, pl.FRAME_MAX_DATA + 1]) + bytes(20)
    stream += bytes.fromhex("7e01000000") + cmd(9, 20, -20)[:8]  # cut short by the next 0x7E
    stream += b"\x55\xaa junk \x7d\x7d" + cmd(10, 30, 30)
    applied, _ = core.feed(stream)
    assert applied == 1
    st = core.state()
    assert st["last_seq"] == 10 and core.motors() == expect(30, 30)
    assert st["bad_length"] == 4  # 0, too long, 0x0100 (>255), truncated


def test_longest_packed_frame_fits(core: Core):
    core.init(robot_id=pl.PACKED_MAX_ROBOTS - 1)
    speeds = tuple((i, -i) for i in range(pl.PACKED_MAX_ROBOTS))
    frame = rx_frame(pl.FRAME_RX_PACKET, pl.PackedCommand(3, 0, speeds).encode())
    assert core.feed(frame)[0] == 1
    assert core.motors() == expect(pl.PACKED_MAX_ROBOTS - 1, -(pl.PACKED_MAX_ROBOTS - 1))


@pytest.mark.parametrize("robot_id", [0, 3, 7, 200])
def test_packed_finds_own_slot(core: Core, robot_id: int):
    core.init(robot_id)
    speeds = tuple((10 + k, -10 - k) for k in range(5))
    for first in range(0, 10):
        core.init(robot_id)
        data = pl.PackedCommand(77, first, speeds).encode()
        applied, _ = core.feed(rx_frame(pl.FRAME_RX_64, data))
        slot = pl.PackedCommand.decode(data).slot(robot_id)
        assert applied == (slot is not None)
        assert core.motors() == (expect(*slot) if slot else (0, 0, 0, 0))
        st = core.state()
        assert (st["bad_checksum"], st["bad_length"], st["bad_type"]) == (0, 0, 0)


def test_speed_mapping_matches_python(core: Core):
    out = (ctypes.c_uint8 * 2)()
    for v in range(-300, 301):
        core.lib.shim_speed_to_motor(v, out)
        duty = pl.mm_s_to_duty(v)
        assert (out[0], out[1]) == (duty, int(v < 0 and duty > 0)), v
    core.lib.shim_speed_to_motor(-32768, out)
    assert tuple(out) == (255, 1)


def test_reflex_table_matches_const(core: Core):
    out = (ctypes.c_int16 * 2)()
    for bits in range(1, 8):
        core.lib.shim_reflex_speeds(bits, out)
        left, right = const.REFLEX_ACTIONS[const.REFLEX_TABLE[bits]]
        assert tuple(out) == (pl.speed_to_mm_s(left), pl.speed_to_mm_s(right)), bits


@pytest.mark.parametrize("bits", range(8))
def test_every_sensor_combination_overrides_command(core: Core, bits: int):
    core.feed(cmd(1, 60, 70))
    core.sensors(bits)
    if bits:
        left, right = const.REFLEX_ACTIONS[const.REFLEX_TABLE[bits]]
        assert core.motors() == expect(pl.speed_to_mm_s(left), pl.speed_to_mm_s(right))
        assert core.lib.shim_reflex_active() == 1
    else:
        assert core.motors() == expect(60, 70)
        assert core.lib.shim_reflex_active() == 0
    core.sensors(0)
    assert core.motors() == expect(60, 70)  # host command resumes when clear


@pytest.mark.parametrize("bits", range(8))
def test_no_motion_without_host(core: Core, bits: int):
    core.sensors(bits)  # never got a command
    assert core.motors() == (0, 0, 0, 0)
    core.feed(cmd(1, 60, 70), now_ms=1000)
    assert core.tick(1000 + pl.COMMAND_TIMEOUT_MS)
    assert core.motors() == (0, 0, 0, 0) and not core.lib.shim_reflex_active()


def test_command_timeout_and_wrap(core: Core):
    core.feed(cmd(1, 60, 70), now_ms=1000)
    assert not core.tick(1000 + pl.COMMAND_TIMEOUT_MS - 1)
    assert core.motors() == expect(60, 70)
    assert core.tick(1000 + pl.COMMAND_TIMEOUT_MS)
    assert core.motors() == (0, 0, 0, 0)
    assert not core.tick(1000 + pl.COMMAND_TIMEOUT_MS + 1)  # reported once
    core.feed(cmd(2, 60, 70), now_ms=65500)  # the u16 ms counter wraps at 65536
    assert not core.tick(100) and core.motors() == expect(60, 70)
    assert core.tick((65500 + pl.COMMAND_TIMEOUT_MS) % 65536)


def test_status_frame_parsed_by_digi(core: Core):
    core.init(robot_id=9)
    core.feed(cmd(0x1311, 10, 10))  # seq bytes that need escaping
    bad = bytearray(cmd(5, 1, 1))
    bad[-1] ^= 0xFF
    core.feed(bytes(bad))
    core.sensors(const.SENSOR_LEFT | const.SENSOR_RIGHT)
    st = core.status()
    assert st == pl.Status(9, 0b101, True, False, False, 0x1311, 1, 0, 0)


def test_random_streams_never_move(core: Core):
    rng = random.Random(1234)
    for _ in range(50):
        core.init()
        data = bytes(rng.randrange(256) for _ in range(2000))
        assert core.feed(data) == (0, 0)
        # Streams rich in frame bytes, to reach deep parser states.
        data = bytes(rng.choice((0x7E, 0x7D, 0x90, 0x80, 0x81, 0x01, 0x02, 0x00, rng.randrange(256)))
                     for _ in range(2000))
        assert core.feed(data) == (0, 0)


def test_corrupted_frames_never_move(core: Core):
    rng = random.Random(99)
    frames = [cmd(rng.randrange(65536), 90, -90, kind) for kind in RX_KINDS]
    frames.append(rx_frame(pl.FRAME_RX_PACKET, pl.PackedCommand(1, 0, ((90, 90),) * 10).encode()))
    checked = 0
    for frame in frames:
        for pos in range(len(frame)):
            for _ in range(8):
                bad = bytearray(frame)
                bad[pos] = (bad[pos] + rng.randrange(1, 256)) & 0xFF
                core.init()
                applied, peak = core.feed(bytes(bad))
                assert (applied, peak) == (0, 0), (frame.hex(), pos, bad.hex())
                checked += 1
            # dropping a byte must not pass either
            core.init()
            assert core.feed(frame[:pos] + frame[pos + 1 :]) == (0, 0)
    assert checked > 500

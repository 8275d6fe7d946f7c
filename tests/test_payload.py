"""gateway.payload: golden bytes, round trips, malformed input, and the generated C header."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest

from agents import const
from gateway import header
from gateway import payload as pl

ROOT = Path(__file__).resolve().parents[1]


def test_command_golden_bytes():
    # type 01, seq 0x1234 LE, left -94 = 0xffa2 LE, right 47 = 0x002f LE
    assert pl.Command(0x1234, -94, 47).encode() == bytes.fromhex("01 3412 a2ff 2f00")
    assert pl.Command.decode(bytes.fromhex("01 3412 a2ff 2f00")) == pl.Command(0x1234, -94, 47)


def test_packed_golden_bytes():
    cmd = pl.PackedCommand(seq=7, first_id=2, speeds=((10, -10), (-94, 94)))
    assert cmd.encode() == bytes.fromhex("02 0700 02 02 0af6 a25e")
    assert cmd.slot(2) == (10, -10)
    assert cmd.slot(3) == (-94, 94)
    assert cmd.slot(1) is None and cmd.slot(4) is None


def test_status_golden_bytes():
    st = pl.Status(robot_id=3, sensors=0b101, reflex_active=True, timed_out=False, watchdog_reset=True,
                   last_seq=0xBEEF, bad_checksum=1, bad_length=0x0203, bad_type=0xFFFF)
    assert st.flags == pl.STATUS_FLAG_REFLEX | pl.STATUS_FLAG_WATCHDOG_RESET
    assert st.encode() == bytes.fromhex("81 03 05 05 efbe 0100 0302 ffff")


def test_packed_fits_40_robots_in_one_802154_frame():
    speeds = tuple((i - 20, 20 - i) for i in range(40))
    data = pl.PackedCommand(1, 0, speeds).encode()
    assert len(data) <= pl.MAX_RF_PAYLOAD
    assert pl.PACKED_MAX_ROBOTS >= 40
    full = pl.PackedCommand(1, 0, ((0, 0),) * pl.PACKED_MAX_ROBOTS).encode()
    assert len(full) <= pl.MAX_RF_PAYLOAD


def test_round_trips_random():
    rng = random.Random(4)
    v = pl.V_MAX_MM_S
    for _ in range(300):
        c = pl.Command(rng.randrange(0x10000), rng.randint(-v, v), rng.randint(-v, v))
        assert pl.decode(c.encode()) == c
        n = rng.randint(1, pl.PACKED_MAX_ROBOTS)
        p = pl.PackedCommand(rng.randrange(0x10000), rng.randrange(256 - n),
                             tuple((rng.randint(-v, v), rng.randint(-v, v)) for _ in range(n)))
        assert pl.decode(p.encode()) == p
        s = pl.Status(rng.randrange(256), rng.randrange(8), rng.random() < 0.5, rng.random() < 0.5,
                      rng.random() < 0.5, rng.randrange(0x10000), rng.randrange(0x10000),
                      rng.randrange(0x10000), rng.randrange(0x10000))
        assert pl.decode(s.encode()) == s


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", "empty"),
        (bytes([0x55]), "unknown payload type"),
        (bytes.fromhex("01 3412 a2ff 2f"), "expected 7"),
        (bytes.fromhex("01 3412 a2ff 2f00 00"), "expected 7"),
        (bytes.fromhex("02 0100 00"), "shorter than its header"),
        (bytes.fromhex("02 0100 00 00"), "0 slots"),
        (bytes.fromhex("02 0100 00 02 0101"), "2 slots need 9"),
        (bytes.fromhex("81 03 05 01 efbe 0100 0302 ff"), "expected 12"),
        (bytes.fromhex("81 03 08 01 efbe 0100 0302 ffff"), "sensor bits"),
        (bytes.fromhex("81 03 01 80 efbe 0100 0302 ffff"), "unknown status flags"),
    ],
)
def test_decode_rejects_malformed(data: bytes, reason: str):
    with pytest.raises(ValueError, match=reason):
        pl.decode(data)


def test_decode_wrong_type_for_class():
    with pytest.raises(ValueError, match="expected 0x01"):
        pl.Command.decode(pl.Status(0, 0, False, False, False, 0, 0, 0, 0).encode())


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda: pl.Command(0x10000, 0, 0), "u16"),
        (lambda: pl.Command(-1, 0, 0), "u16"),
        (lambda: pl.Command(0, pl.V_MAX_MM_S + 1, 0), "left speed"),
        (lambda: pl.Command(0, 0, -pl.V_MAX_MM_S - 1), "right speed"),
        (lambda: pl.PackedCommand(0, 0, ()), "slots"),
        (lambda: pl.PackedCommand(0, 0, ((0, 0),) * (pl.PACKED_MAX_ROBOTS + 1)), "slots"),
        (lambda: pl.PackedCommand(0, 255, ((0, 0), (0, 0))), "beyond 255"),
        (lambda: pl.PackedCommand(0, 0, ((200, 0),)), "left speed"),
        (lambda: pl.Status(256, 0, False, False, False, 0, 0, 0, 0), "robot id"),
        (lambda: pl.Status(0, 8, False, False, False, 0, 0, 0, 0), "sensor bits"),
        (lambda: pl.Status(0, 0, False, False, False, 0, 0x10000, 0, 0), "bad_checksum"),
    ],
)
def test_encode_rejects_out_of_range(make, reason: str):
    with pytest.raises(ValueError, match=reason):
        make().encode()


def test_units_follow_const():
    assert pl.V_MAX_MM_S == 94 == round(const.V_MAX * 10)
    assert round(const.COMMAND_TIMEOUT * 1000) == pl.COMMAND_TIMEOUT_MS == 200
    assert pl.speed_to_mm_s(const.V_MAX) == pl.V_MAX_MM_S
    assert pl.speed_to_mm_s(-100.0) == -pl.V_MAX_MM_S
    assert pl.mm_s_to_duty(pl.V_MAX_MM_S) == pl.PWM_MAX
    assert pl.mm_s_to_duty(0) == 0
    assert pl.mm_s_to_duty(-47) == 128


def test_reflex_table_matches_const():
    table = pl.reflex_table_mm_s()
    assert table[0] == (0, 0)
    for bits, action in const.REFLEX_TABLE.items():
        left, right = const.REFLEX_ACTIONS[action]
        assert table[bits] == (round(left * 10), round(right * 10))


def test_committed_header_matches_generator():
    committed = (ROOT / "firmware" / "protocol.h").read_text()
    assert committed == header.generate_header(), (
        "firmware/protocol.h is stale: run `python -m gateway.header > firmware/protocol.h`"
    )
    out = subprocess.run([sys.executable, "-m", "gateway.header"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    assert out == committed


def test_header_constants_are_every_public_integer_of_the_payload_module():
    got = [name for name, _, _ in header.constants()]
    want = {k for k, v in vars(pl).items()
            if k.isupper() and not k.startswith("_") and isinstance(v, int) and not isinstance(v, bool)}
    assert set(got) == want and len(got) == len(want)
    assert got[0] == "FRAME_START" and "SENSOR_FRONT" in got and "SPEED_UNIT" not in got  # a float
    assert dict((n, c) for n, _, c in header.constants())["CMD_SEQ_OFFSET"] == "u16 LE"  # its line's comment

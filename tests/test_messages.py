"""Wire types: golden bytes, round trips and every kind of malformed input."""

import math

import msgpack
import pytest

from agents.messages import (
    SCHEMA_VERSION,
    BadMessage,
    CameraImage,
    Frame,
    GBest,
    Limits,
    Pose,
    SensorReport,
    Stats,
    Target,
    WheelCommand,
)

LIMITS = Limits(width=200.0, height=150.0, robots=6, targets=2)

# Golden bytes: a change here changes the wire, and the schema version must move with it.
GOLDEN = {
    WheelCommand(3, 17, 4.5, -2.25):
        "85a17602a5726f626f7403a373657111a46c656674cb4012000000000000a57269676874cbc002000000000000",
    GBest(0, 2, 12.5, 100.0, 50.0, 1.0, 25):
        "88a17602a674617267657400a5726f626f7402a76669746e657373cb4029000000000000a178cb4059000000000000"
        "a179cb4049000000000000a57374616d70cb3ff0000000000000a47374657019",
    SensorReport(1, 5, True, 9, 0.5):
        "86a17602a5726f626f7401a46269747305a67265666c6578c3a373657109a57374616d70cb3fe0000000000000",
    Frame(7, 0.28, (Pose(0, 10.0, 20.0, 0.5, 0.28),), (Target(0, 160.0, 110.0, 25.0),), 3):
        "86a17602a373657107a57374616d70cb3fd1eb851eb851eca565706f636803a5706f736573919500cb402400000000"
        "0000cb4034000000000000cb3fe0000000000000cb3fd1eb851eb851eca774617267657473919400cb406400000000"
        "0000cb405b800000000000cb4039000000000000",
    CameraImage(4, 0.16, b"\xff\xd8\xff\xd9"):  # the JPEG start and end markers only
        "84a17602a373657104a57374616d70cb3fc47ae147ae147ba46a706567c404ffd8ffd9",
}


@pytest.mark.parametrize("msg", list(GOLDEN), ids=lambda m: type(m).__name__)
def test_golden_bytes_and_round_trip(msg):
    data = msg.encode()
    assert data.hex() == GOLDEN[msg]
    assert type(msg).decode(data, LIMITS) == msg


@pytest.mark.parametrize(("fields", "reason"), [
    ({"seq": 1, "stamp": 0.0, "jpeg": "\xff\xd8"}, "JPEG"),  # text, not bytes
    ({"seq": 1, "stamp": 0.0, "jpeg": b"\x89PNG\r\n"}, "JPEG"),
    ({"seq": 1, "stamp": 0.0}, "jpeg"),
    ({"seq": -1, "stamp": 0.0, "jpeg": b"\xff\xd8"}, "seq"),
])
def test_camera_image_refuses_what_is_not_a_jpeg_of_a_step(fields, reason):
    with pytest.raises(BadMessage, match=reason):
        CameraImage.decode(msgpack.packb({"v": SCHEMA_VERSION, **fields}, use_bin_type=True))


def test_stats_round_trip():
    s = Stats("agent/3", {"swarm/frame": 2}, {"steps": 10.0})
    assert Stats.decode(s.encode()) == s


def _raw(**fields):
    return msgpack.packb({"v": SCHEMA_VERSION, **fields})


CMD = {"robot": 1, "seq": 3, "left": 1.0, "right": 2.0}


@pytest.mark.parametrize(("payload", "reason"), [
    (b"\xc1\xff garbage", "not msgpack"),
    (b"", "not msgpack"),
    (msgpack.packb([1, 2, 3]), "not a map"),
    (msgpack.packb({**CMD, "v": 99}), "schema version"),
    (msgpack.packb(CMD), "schema version"),
    (_raw(**{**CMD, "left": "fast"}), "not a number"),
    (_raw(**{**CMD, "left": math.nan}), "not finite"),
    (_raw(**{**CMD, "right": math.inf}), "not finite"),
    (_raw(**{**CMD, "left": True}), "not a number"),
    (_raw(**{**CMD, "robot": 42}), "unknown robot"),
    (_raw(**{**CMD, "robot": -1}), "outside"),
    (_raw(**{**CMD, "seq": 1.5}), "not an integer"),
    (_raw(**{**CMD, "left": 1e6}), "beyond"),
    (_raw(robot=1, seq=3, left=1.0), "missing field 'right'"),
])
def test_bad_commands_are_rejected_with_a_reason(payload, reason):
    with pytest.raises(BadMessage, match=reason):
        WheelCommand.decode(payload, LIMITS)


@pytest.mark.parametrize(("poses", "reason"), [
    ([[0, 500.0, 20.0, 0.0, 0.0]], "outside the arena"),
    ([[0, 10.0, -50.0, 0.0, 0.0]], "outside the arena"),
    ([[9, 10.0, 20.0, 0.0, 0.0]], "unknown robot"),
    ([[0, 10.0, 20.0, 0.0]], "has 4 items"),
    ([[0, 10.0, 20.0, math.nan, 0.0]], "not finite"),
    ([[0, 1.0, 1.0, 0.0, 0.0], [0, 2.0, 2.0, 0.0, 0.0]], "twice"),
    ("poses", "not a list"),
])
def test_bad_frames_are_rejected(poses, reason):
    with pytest.raises(BadMessage, match=reason):
        Frame.decode(_raw(seq=1, stamp=0.0, epoch=1, poses=poses, targets=[]), LIMITS)


def test_bad_gbest_and_sensors():
    with pytest.raises(BadMessage, match="negative"):
        GBest.decode(_raw(target=0, robot=1, fitness=-1.0, x=1.0, y=1.0, stamp=0.0, step=0), LIMITS)
    with pytest.raises(BadMessage, match="unknown target"):
        GBest.decode(_raw(target=7, robot=1, fitness=1.0, x=1.0, y=1.0, stamp=0.0, step=0), LIMITS)
    with pytest.raises(BadMessage, match="outside"):
        SensorReport.decode(_raw(robot=1, bits=8, reflex=False, seq=0, stamp=0.0), LIMITS)
    with pytest.raises(BadMessage, match="not a bool"):
        SensorReport.decode(_raw(robot=1, bits=1, reflex=1, seq=0, stamp=0.0), LIMITS)


def test_gbest_ties_go_to_the_lower_robot_id():
    a, b = GBest(0, 1, 5.0, 0, 0, 0), GBest(0, 2, 5.0, 0, 0, 0)
    assert a.beats(b) and not b.beats(a) and a.beats(None)


# Values a fuzzer found that decoded as valid messages (issue 14, item 9): every one is a drop.
HUGE_STAMP, HUGE_SEQ = 9.2e18, 2**63 - 1
GOOD_POSE = [0, 10.0, 20.0, 0.5, 0.28]


@pytest.mark.parametrize(("decoder", "fields", "reason"), [
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": 1e308, "poses": [], "targets": []}, "stamp"),
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": -HUGE_STAMP, "poses": [], "targets": []}, "stamp"),
    (Frame.decode, {"epoch": 1, "seq": HUGE_SEQ, "stamp": 1.0, "poses": [], "targets": []}, "seq"),
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": 1.0, "poses": [[0, 10.0, 20.0, 0.5, HUGE_STAMP]], "targets": []},
     "stamp"),
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": 1.0, "poses": [[0, 10.0, 20.0, 1e300, 1.0]], "targets": []},
     "theta"),
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": 0.1, "poses": [GOOD_POSE], "targets": []}, "after its frame"),
    (Frame.decode, {"epoch": 1, "seq": 1, "stamp": 1.0, "poses": [], "targets": [[0, 10.0, 20.0, 1e308]]}, "radius"),
    (WheelCommand.decode, {"robot": 1, "seq": HUGE_SEQ, "left": 1.0, "right": 1.0}, "seq"),
    (WheelCommand.decode, {"robot": 1, "seq": 1, "left": 9.5, "right": 1.0}, "beyond"),  # v_max 9.4 cm/s
    (GBest.decode, {"target": 0, "robot": 1, "fitness": 1e308, "x": 1.0, "y": 1.0, "stamp": 1.0, "step": 0},
     "diagonal"),
    (GBest.decode, {"target": 0, "robot": 1, "fitness": 1.0, "x": 1.0, "y": 1.0, "stamp": HUGE_STAMP, "step": 0},
     "stamp"),
    (GBest.decode, {"target": 0, "robot": 1, "fitness": 1.0, "x": 1.0, "y": 1.0, "stamp": -1.0, "step": 0},
     "stamp"),
    (SensorReport.decode, {"robot": 1, "bits": 1, "reflex": False, "seq": HUGE_SEQ, "stamp": 1.0}, "seq"),
    (SensorReport.decode, {"robot": 1, "bits": 1, "reflex": False, "seq": 1, "stamp": -HUGE_STAMP}, "stamp"),
    (Stats.decode, {"process": "agent/1", "dropped": {}, "figures": {"gbest_delay_s": 1e308}}, "figures"),
    (Stats.decode, {"process": "agent/1", "dropped": {"k": HUGE_SEQ}, "figures": {}}, "dropped"),
    (Stats.decode, {"process": "agent/1", "dropped": {}, "figures": {str(i): 1.0 for i in range(300)}},
     "entries"),
])
def test_values_beyond_what_a_run_allows_are_refused(decoder, fields, reason):
    with pytest.raises(BadMessage, match=reason):
        decoder(_raw(**fields), LIMITS)


def test_the_bounds_leave_every_real_value_through():
    diag = LIMITS.diagonal
    assert math.isclose(diag, math.hypot(220.0, 170.0))
    assert GBest.decode(_raw(target=0, robot=1, fitness=diag, x=1.0, y=1.0, stamp=1.7e9, step=9),
                        LIMITS).fitness == diag
    assert WheelCommand.decode(_raw(robot=1, seq=2**40, left=-9.4, right=9.4), LIMITS).right == 9.4

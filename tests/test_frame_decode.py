"""Frame.decode's typed path (msgspec, poses checked as one array) against the
field-by-field decode it falls back to: the same frame or the same reason, on
seeded frames with one value broken at a time."""

import math
import random

import msgpack
import pytest

from agents.messages import SCHEMA_VERSION, BadMessage, Frame, Limits, codec

LIMITS = Limits(320.0, 240.0, 8)
BAD = [math.nan, math.inf, -math.inf, -1.0, 1e9, 2**63, 2**64 - 1, -(2**63), True, "x", None, 1e300, 300.0, -30.0,
       [1.0], 7, 8]


def _frame(rng):
    n = rng.randint(0, 8)
    poses = [[i, rng.uniform(0, 320), rng.uniform(0, 240), rng.uniform(-3.2, 3.2), rng.choice([1.0, 0.5, 0])]
             for i in rng.sample(range(8), n)]
    return {"v": SCHEMA_VERSION, "seq": 3, "stamp": 1.0, "epoch": 1, "poses": poses,
            "targets": [[0, 100.0, 100.0, 25.0]]}


def _outcome(decode, data, limits):
    try:
        return decode(data, limits)
    except BadMessage as exc:
        return str(exc)


@pytest.mark.parametrize("limits", [LIMITS, None])
def test_typed_decode_gives_the_checked_decodes_frame_or_reason(limits):
    rng = random.Random(13)
    kinds = {"frame": 0, "reason": 0}
    for _ in range(1500):
        o = _frame(rng)
        if o["poses"] and rng.random() < 0.9:
            row = rng.choice(o["poses"])
            row[rng.randrange(len(row))] = rng.choice(BAD)
            if rng.random() < 0.1:
                row.pop()
        elif rng.random() < 0.5:
            o[rng.choice(["v", "seq", "stamp", "epoch", "targets"])] = rng.choice(BAD)
        data = msgpack.packb(o)
        fast, checked = _outcome(Frame.decode, data, limits), _outcome(Frame._decode_checked, data, limits)
        assert fast == checked, o
        kinds["reason" if isinstance(fast, str) else "frame"] += 1
    assert min(kinds.values()) > 100, kinds  # both outcomes exercised


def test_encode_is_the_rows_packed_as_before():
    rng = random.Random(5)
    for _ in range(50):
        f = Frame.decode(msgpack.packb(_frame(rng)), LIMITS)
        rows = {"seq": f.seq, "stamp": f.stamp, "epoch": f.epoch, "poses": [p.row() for p in f.poses],
                "targets": [t.row() for t in f.targets]}
        assert f.encode() == codec.pack(rows)

"""The robots' and agents' messages (SensorReport, WheelCommand, GBest): the typed
decode against the field-by-field one it falls back to, the same message or the
same reason on seeded maps with one value broken at a time; and encode writes the
bytes codec.pack wrote."""

import math
import random

import msgpack
import pytest

from agents.messages import SCHEMA_VERSION, BadMessage, GBest, Limits, SensorReport, WheelCommand, codec

LIMITS = Limits(320.0, 240.0, 8, targets=3, v_max=12.0)
BAD = [math.nan, math.inf, -math.inf, -1.0, -0.0, 1e9, 2**63, 2**63 - 1, 2**64 - 1, -(2**63), True, False, "x",
       None, 1e300, 300.0, -30.0, [1.0], 7, 8, 3, 12.0, 12.5, 2**53, 2**53 + 1, 2.0, 5e9]


def _sensors(rng):
    return {"robot": rng.randrange(8), "bits": rng.randrange(8), "reflex": rng.random() < 0.5,
            "seq": rng.randrange(100), "stamp": rng.uniform(0, 50)}


def _cmd(rng):
    return {"robot": rng.randrange(8), "seq": rng.randrange(100), "left": rng.uniform(-12, 12),
            "right": rng.choice([rng.uniform(-12, 12), 0, 12])}


def _gbest(rng):
    return {"target": rng.randrange(3), "robot": rng.randrange(8), "fitness": rng.uniform(0, 300),
            "x": rng.uniform(-5, 325), "y": rng.uniform(-5, 245), "stamp": rng.uniform(0, 50),
            "step": rng.randrange(100)}


def _outcome(decode, data, limits):
    try:
        return decode(data, limits)
    except BadMessage as exc:
        return str(exc)


@pytest.mark.parametrize("limits", [LIMITS, None])
@pytest.mark.parametrize(("kind", "make"), [(SensorReport, _sensors), (WheelCommand, _cmd), (GBest, _gbest)])
def test_typed_decode_gives_the_checked_decodes_message_or_reason(kind, make, limits):
    rng = random.Random(17)
    outcomes = {"message": 0, "reason": 0}
    for _ in range(1500):
        o = {"v": SCHEMA_VERSION, **make(rng)}
        r = rng.random()
        if r < 0.7:
            o[rng.choice(list(o))] = rng.choice(BAD)
        elif r < 0.75:
            del o[rng.choice(list(o))]
        elif r < 0.8:
            o["extra"] = 1  # unknown fields are ignored by both
        data = msgpack.packb(o)
        if r > 0.97:
            data = rng.choice([data + b"\x00", data[:-1], b"\x93\x01\x02\x03", b"", b"\xc1"])
        fast, checked = _outcome(kind.decode, data, limits), _outcome(kind._decode_checked, data, limits)
        assert fast == checked, (o, data)
        fields = [f for f in o if f not in {"v", "extra"}]
        assert type(fast) is str or all(type(getattr(fast, f)) is type(getattr(checked, f)) for f in fields)
        outcomes["reason" if isinstance(fast, str) else "message"] += 1
    assert min(outcomes.values()) > 200, outcomes  # both outcomes exercised


@pytest.mark.parametrize(("kind", "make"), [(SensorReport, _sensors), (WheelCommand, _cmd), (GBest, _gbest)])
def test_encode_is_codec_pack_byte_for_byte(kind, make):
    rng = random.Random(3)
    for _ in range(200):
        o = make(rng)
        msg = kind.decode(codec.pack(o), None)
        assert msg.encode() == codec.pack({f: getattr(msg, f) for f in o})

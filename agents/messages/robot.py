"""What robots and agents say: a body's `SensorReport`, an agent's `WheelCommand`, a
gBest claim (`GBest`).

Each decodes typed first (msgspec, the types checked in C) and checks the bounds in
one expression; anything that path does not accept is decoded again field by field
(`_decode_checked`), which gives the reason: the same message or the same reason
either way (tests/test_robot_decode.py). Encoding writes the same msgpack as
`codec.pack`, byte for byte."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import msgspec

from agents.messages import codec as w
from agents.messages.codec import BadMessage, Limits


@dataclass(frozen=True)
class SensorReport:
    """What a robot's body reports, on its own sensors key.

    `bits`: the three proximity sensors, bit 2 left, bit 1 front, bit 0 right
    (agents.const.SENSOR_*). `reflex`: the body is running its Table 1 reflex in
    place of the host's command now, i.e. a sensor fires and a fresh command is
    being applied (a stopped robot runs no reflex). `seq`: the seq of the last
    command the body applied (0 before any). `stamp`: when the bits were read, on
    the pose source's clock where there is one (the world's simulated time), else
    the reporting process's monotonic clock (the gateway) - agents use only bits.
    """

    KIND: ClassVar[str] = "sensors"
    robot: int
    bits: int
    reflex: bool
    seq: int
    stamp: float

    def encode(self) -> bytes:
        return _ENC.encode({"v": w.SCHEMA_VERSION, "robot": self.robot, "bits": self.bits, "reflex": self.reflex,
                            "seq": self.seq, "stamp": self.stamp})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> SensorReport:
        h = w.HANDED
        if data is h.payload and type(m := h.msg) is cls and type(m.robot) is int and type(m.bits) is int \
                and type(m.reflex) is bool and type(m.seq) is int and type(m.stamp) is float and _sensors_ok(m, limits):
            return m  # handed by the in-memory bus: what the bytes decode to
        try:
            o = _SENSORS.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return cls._decode_checked(data, limits)
        if o.v == w.SCHEMA_VERSION and _sensors_ok(o, limits):
            return cls(o.robot, o.bits, o.reflex, o.seq, o.stamp)
        return cls._decode_checked(data, limits)

    @classmethod
    def _decode_checked(cls, data: bytes, limits: Limits | None) -> SensorReport:
        o = w.unpack(data, cls.KIND)
        m = cls(w.integer(w.field(o, "robot"), "robot"), w.integer(w.field(o, "bits"), "bits", 0, w.SENSOR_BITS_MAX),
                w.boolean(w.field(o, "reflex"), "reflex"), w.seq(w.field(o, "seq")), w.stamp(w.field(o, "stamp")))
        if limits:
            limits.check_robot(m.robot)
        return m


@dataclass(frozen=True)
class WheelCommand:
    """Left and right wheel speeds (cm/s, signed) for one robot; `seq` is the
    frame sequence number the command answers."""

    KIND: ClassVar[str] = "cmd"
    LIMIT: ClassVar[float] = 100.0  # cm/s, far beyond any motor: a larger value is a bug
    robot: int
    seq: int
    left: float
    right: float

    def encode(self) -> bytes:
        return _ENC.encode({"v": w.SCHEMA_VERSION, "robot": self.robot, "seq": self.seq, "left": self.left,
                            "right": self.right})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> WheelCommand:
        h = w.HANDED
        if data is h.payload and type(m := h.msg) is cls and type(m.robot) is int and type(m.seq) is int \
                and type(m.left) is float and type(m.right) is float and _cmd_ok(m, limits):
            return m  # handed by the in-memory bus: what the bytes decode to
        try:
            o = _CMD.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return cls._decode_checked(data, limits)
        if o.v == w.SCHEMA_VERSION and _cmd_ok(o, limits):
            return cls(o.robot, o.seq, o.left, o.right)
        return cls._decode_checked(data, limits)

    @classmethod
    def _decode_checked(cls, data: bytes, limits: Limits | None) -> WheelCommand:
        o = w.unpack(data, cls.KIND)
        m = cls(w.integer(w.field(o, "robot"), "robot"), w.seq(w.field(o, "seq")),
                w.number(w.field(o, "left"), "left"), w.number(w.field(o, "right"), "right"))
        top = wheel_top(limits)
        if abs(m.left) > top or abs(m.right) > top:
            raise BadMessage(f"wheel speed ({m.left}, {m.right}) beyond {top:.6g} cm/s")
        if limits:
            limits.check_robot(m.robot)
        return m


@dataclass(frozen=True)
class GBest:
    """A claim: `robot` held its pBest (x, y) (cm) for `target` with `fitness` (the
    distance from (x, y) to the target's centre at `stamp`, cm; lower is better).
    `stamp` is the frame time the claim was made at, `step` that frame's seq: a
    claim made at step k is applied by every receiver before step k + 1 at the
    earliest, whatever order the network delivers it in (agents/sharing.py)."""

    KIND: ClassVar[str] = "gbest"
    target: int
    robot: int
    fitness: float
    x: float
    y: float
    stamp: float
    step: int = -1  # set by the agent core from its frame; -1 (not sendable) until then

    def encode(self) -> bytes:
        return _ENC.encode({"v": w.SCHEMA_VERSION, "target": self.target, "robot": self.robot,
                            "fitness": self.fitness, "x": self.x, "y": self.y, "stamp": self.stamp, "step": self.step})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> GBest:
        try:
            o = _GBEST.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return cls._decode_checked(data, limits)
        if o.v == w.SCHEMA_VERSION and 0 <= o.step <= w.SEQ_MAX and 0.0 <= o.stamp <= w.STAMP_MAX and (
                (0 <= o.robot < limits.robots and 0 <= o.target < limits.targets and 0.0 <= o.fitness <= limits.diagonal
                 and -limits.margin <= o.x <= limits.width + limits.margin
                 and -limits.margin <= o.y <= limits.height + limits.margin) if limits else
                (0 <= o.robot < _INT_END and 0 <= o.target < _INT_END and 0.0 <= o.fitness < math.inf
                 and math.isfinite(o.x) and math.isfinite(o.y))):
            return cls(o.target, o.robot, o.fitness, o.x, o.y, o.stamp, o.step)
        return cls._decode_checked(data, limits)

    @classmethod
    def _decode_checked(cls, data: bytes, limits: Limits | None) -> GBest:
        o = w.unpack(data, cls.KIND)
        m = cls(w.integer(w.field(o, "target"), "target"), w.integer(w.field(o, "robot"), "robot"),
                w.number(w.field(o, "fitness"), "fitness"), w.number(w.field(o, "x"), "x"),
                w.number(w.field(o, "y"), "y"), w.stamp(w.field(o, "stamp")),
                w.integer(w.field(o, "step"), "step", 0, w.SEQ_MAX))
        if m.fitness < 0:
            raise BadMessage(f"fitness {m.fitness} is negative")
        if limits:
            if m.fitness > limits.diagonal:
                raise BadMessage(f"fitness {m.fitness:.6g} beyond the arena's diagonal {limits.diagonal:.1f} cm")
            limits.check_robot(m.robot)
            limits.check_target(m.target)
            limits.check_xy(m.x, m.y)
        return m

    def beats(self, other: GBest | None) -> bool:
        """Strictly better; ties go to the lower robot id so every agent agrees."""
        if other is None:
            return True
        return (self.fitness, self.robot) < (other.fitness, other.robot)


def _sensors_ok(o: _WireSensors | SensorReport, limits: Limits | None) -> bool:
    return (0 <= o.robot < (limits.robots if limits else _INT_END) and 0 <= o.bits <= w.SENSOR_BITS_MAX
            and 0 <= o.seq <= w.SEQ_MAX and 0.0 <= o.stamp <= w.STAMP_MAX)


def wheel_top(limits: Limits | None) -> float:
    """cm/s, the fastest wheel speed a command may carry: the limits' v_max, with room for
    the clamp's rounding."""
    return WheelCommand.LIMIT if limits is None else limits.v_max * (1 + 1e-9)


def _cmd_ok(o: _WireCmd | WheelCommand, limits: Limits | None) -> bool:
    top = wheel_top(limits)
    return (0 <= o.robot < (limits.robots if limits else _INT_END) and 0 <= o.seq <= w.SEQ_MAX
            and abs(o.left) <= top and abs(o.right) <= top)


# The wire maps, typed: msgspec checks the types (no bool for an int or a float), the
# decoders above the bounds. Unknown fields are ignored, as the checked decode does.
_INT_END = 2**63  # w.integer's bound


class _WireSensors(msgspec.Struct):
    v: Any
    robot: int
    bits: int
    reflex: bool
    seq: int
    stamp: float


class _WireCmd(msgspec.Struct):
    v: Any
    robot: int
    seq: int
    left: float
    right: float


class _WireGBest(msgspec.Struct):
    v: Any
    target: int
    robot: int
    fitness: float
    x: float
    y: float
    stamp: float
    step: int


_SENSORS = msgspec.msgpack.Decoder(_WireSensors)
_CMD = msgspec.msgpack.Decoder(_WireCmd)
_GBEST = msgspec.msgpack.Decoder(_WireGBest)
_ENC = msgspec.msgpack.Encoder()

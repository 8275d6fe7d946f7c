"""Wire types, defined once: frozen dataclasses with msgpack encode/decode.

Every message is a msgpack map carrying the schema version under "v".
`decode` checks structure, types and finiteness, and bounds every number by
what any run allows (stamps and sequence numbers, `STAMP_MAX`, `SEQ_MAX`);
given `Limits`, also that robot ids are known, positions lie in the arena,
fitness within its diagonal and wheel speeds within v_max. Anything else
raises `BadMessage` with a reason; callers count and drop it (see `agents.bus`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import msgpack

from agents import const

SCHEMA_VERSION = 2  # 2: GBest.step, Frame.epoch
SENSOR_BITS_MAX = const.SENSOR_LEFT | const.SENSOR_FRONT | const.SENSOR_RIGHT
# Stamps are seconds of simulated or wall time: never negative, and 2**32 s (year
# 2106 as Unix time) is past any run. Beyond them a value can only be forged or
# corrupt, and would overflow the sums and differences readers make of it.
STAMP_MAX = float(2**32)  # s
SEQ_MAX = 2**53  # exact as a float; at 25 Hz, millions of years of frames
FIGURE_MAX = 1e15  # a stats figure (counts, seconds) beyond this is not a measurement
THETA_MAX = 64 * math.pi  # rad; headings are wrapped, this leaves room for a source that does not
STATS_ENTRIES_MAX = 256  # keys per stats map: a process has a few dozen


class BadMessage(ValueError):
    """A payload that is not a valid message; the text is the reason."""


@dataclass(frozen=True)
class Limits:
    """What a receiver knows to check against: the arena and the robot ids."""

    width: float
    height: float
    robots: int
    targets: int = 64
    # Poses may sit a little outside the walls (tracker noise); beyond this they are wrong.
    margin: float = const.POSE_MARGIN  # cm
    v_max: float = const.V_MAX  # cm/s, no wheel command is faster (agents clamp to it)

    @property
    def diagonal(self) -> float:
        """cm, the longest distance between two points a message may name: bounds fitness."""
        return math.hypot(self.width + 2 * self.margin, self.height + 2 * self.margin)

    def check_robot(self, robot: int) -> None:
        if not 0 <= robot < self.robots:
            raise BadMessage(f"unknown robot id {robot}")

    def check_target(self, target: int) -> None:
        if not 0 <= target < self.targets:
            raise BadMessage(f"unknown target id {target}")

    def check_xy(self, x: float, y: float) -> None:
        m = self.margin
        if not (-m <= x <= self.width + m and -m <= y <= self.height + m):
            raise BadMessage(f"position ({x:.1f}, {y:.1f}) outside the arena")


def _num(v: Any, name: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise BadMessage(f"{name} is {type(v).__name__}, not a number")
    f = float(v)  # msgpack integers are at most 64 bits: always a float
    if not math.isfinite(f):
        raise BadMessage(f"{name} is not finite")
    if not lo <= f <= hi:
        raise BadMessage(f"{name} = {f:.6g} outside [{lo:.6g}, {hi:.6g}]")
    return f


def _stamp(v: Any, name: str = "stamp") -> float:
    return _num(v, name, 0.0, STAMP_MAX)


def _seq(v: Any) -> int:
    return _int(v, "seq", 0, SEQ_MAX)


def _int(v: Any, name: str, lo: int = 0, hi: int = 2**63 - 1) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise BadMessage(f"{name} is {type(v).__name__}, not an integer")
    if not lo <= v <= hi:
        raise BadMessage(f"{name} = {v} outside [{lo}, {hi}]")
    return v


def _bool(v: Any, name: str) -> bool:
    if not isinstance(v, bool):
        raise BadMessage(f"{name} is {type(v).__name__}, not a bool")
    return v


def _list(v: Any, name: str, length: int | None = None) -> list[Any]:
    if not isinstance(v, list):
        raise BadMessage(f"{name} is {type(v).__name__}, not a list")
    if length is not None and len(v) != length:
        raise BadMessage(f"{name} has {len(v)} items, not {length}")
    return v


def _unpack(data: bytes, kind: str) -> dict[str, Any]:
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise BadMessage(f"not msgpack: {exc.__class__.__name__}") from None
    if not isinstance(obj, dict):
        raise BadMessage(f"{kind} is {type(obj).__name__}, not a map")
    if obj.get("v") != SCHEMA_VERSION:
        raise BadMessage(f"unknown schema version {obj.get('v')!r}")
    return obj


def _field(obj: dict[str, Any], name: str) -> Any:
    try:
        return obj[name]
    except KeyError:
        raise BadMessage(f"missing field {name!r}") from None


def _pack(obj: dict[str, Any]) -> bytes:
    return msgpack.packb({"v": SCHEMA_VERSION, **obj}, use_bin_type=True)


@dataclass(frozen=True)
class Pose:
    """A robot as seen from above at `stamp` (s): x, y (cm), heading theta (rad)."""

    robot: int
    x: float
    y: float
    theta: float
    stamp: float

    def row(self) -> list[float | int]:
        return [self.robot, self.x, self.y, self.theta, self.stamp]

    @classmethod
    def from_row(cls, row: Any, limits: Limits | None) -> Pose:
        r = _list(row, "pose", 5)
        p = cls(_int(r[0], "robot"), _num(r[1], "x"), _num(r[2], "y"),
                _num(r[3], "theta", -THETA_MAX, THETA_MAX), _stamp(r[4]))
        if limits:
            limits.check_robot(p.robot)
            limits.check_xy(p.x, p.y)
        return p


@dataclass(frozen=True)
class Target:
    """A circular target area, centre (cm) and radius (cm)."""

    target: int
    x: float
    y: float
    radius: float

    def row(self) -> list[float | int]:
        return [self.target, self.x, self.y, self.radius]

    @classmethod
    def from_row(cls, row: Any, limits: Limits | None) -> Target:
        r = _list(row, "target", 4)
        t = cls(_int(r[0], "target"), _num(r[1], "x"), _num(r[2], "y"), _num(r[3], "radius"))
        if t.radius <= 0:
            raise BadMessage(f"target radius {t.radius} is not positive")
        if limits:
            if t.radius > limits.diagonal:
                raise BadMessage(f"target radius {t.radius:.6g} beyond the arena's diagonal")
            limits.check_target(t.target)
            limits.check_xy(t.x, t.y)
        return t


@dataclass(frozen=True)
class Frame:
    """One overhead frame: every robot's last pose and the target areas.

    `seq`: the frame's number within its epoch, +1 per frame (the world's step k;
    the tracker's camera frames). `stamp`: the pose source's clock (s): simulated
    time in the world; for the tracker a video file's own clock (frame index / fps)
    or a live camera's arrival time (Unix s); every pose stamp is on the same clock.
    A pose whose stamp is older than the frame's was not seen in this frame: it is
    ageing. `epoch`: which run of the pose source this is (its start time in ns, so
    it only grows); within one epoch seq and stamp both advance, and a frame that
    does not is a replay (agents drop it).
    """

    KIND: ClassVar[str] = "frame"
    seq: int
    stamp: float
    poses: tuple[Pose, ...]
    targets: tuple[Target, ...]
    epoch: int = 0

    def encode(self) -> bytes:
        return _pack({"seq": self.seq, "stamp": self.stamp, "epoch": self.epoch,
                      "poses": [p.row() for p in self.poses],
                      "targets": [t.row() for t in self.targets]})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> Frame:
        o = _unpack(data, cls.KIND)
        poses = tuple(Pose.from_row(r, limits) for r in _list(_field(o, "poses"), "poses"))
        targets = tuple(Target.from_row(r, limits) for r in _list(_field(o, "targets"), "targets"))
        if len({p.robot for p in poses}) != len(poses):
            raise BadMessage("a robot appears twice in one frame")
        m = cls(_seq(_field(o, "seq")), _stamp(_field(o, "stamp")), poses, targets,
                _int(_field(o, "epoch"), "epoch"))
        if any(p.stamp > m.stamp for p in poses):
            raise BadMessage("a pose is stamped after its frame")
        return m

    def advances(self, epoch: int, seq: int, stamp: float) -> bool:
        """Whether this frame is newer than the last one taken, (epoch, seq, stamp):
        a later epoch, or the same epoch with both seq and stamp moved on."""
        if self.epoch != epoch:
            return self.epoch > epoch
        return self.seq > seq and self.stamp > stamp

    def pose(self, robot: int) -> Pose | None:
        for p in self.poses:
            if p.robot == robot:
                return p
        return None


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
        return _pack({"robot": self.robot, "bits": self.bits, "reflex": self.reflex,
                      "seq": self.seq, "stamp": self.stamp})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> SensorReport:
        o = _unpack(data, cls.KIND)
        m = cls(_int(_field(o, "robot"), "robot"), _int(_field(o, "bits"), "bits", 0, SENSOR_BITS_MAX),
                _bool(_field(o, "reflex"), "reflex"), _seq(_field(o, "seq")), _stamp(_field(o, "stamp")))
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
        return _pack({"robot": self.robot, "seq": self.seq, "left": self.left, "right": self.right})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> WheelCommand:
        o = _unpack(data, cls.KIND)
        m = cls(_int(_field(o, "robot"), "robot"), _seq(_field(o, "seq")),
                _num(_field(o, "left"), "left"), _num(_field(o, "right"), "right"))
        top = cls.LIMIT if limits is None else limits.v_max * (1 + 1e-9)  # rounding in the clamp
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
        return _pack({"target": self.target, "robot": self.robot, "fitness": self.fitness,
                      "x": self.x, "y": self.y, "stamp": self.stamp, "step": self.step})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> GBest:
        o = _unpack(data, cls.KIND)
        m = cls(_int(_field(o, "target"), "target"), _int(_field(o, "robot"), "robot"),
                _num(_field(o, "fitness"), "fitness"), _num(_field(o, "x"), "x"),
                _num(_field(o, "y"), "y"), _stamp(_field(o, "stamp")),
                _int(_field(o, "step"), "step", 0, SEQ_MAX))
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


@dataclass(frozen=True)
class Stats:
    """A process's counters, on its own stats key (the key, not `process`, says who
    sent it). `dropped`: messages refused per key since start. `figures`: named
    counters since start; every agent, alone or hosted, publishes agents.node.AGENT_FIGURES."""

    KIND: ClassVar[str] = "stats"
    process: str
    dropped: dict[str, int]
    figures: dict[str, float]

    def encode(self) -> bytes:
        return _pack({"process": self.process, "dropped": self.dropped, "figures": self.figures})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> Stats:
        o = _unpack(data, cls.KIND)
        process = _field(o, "process")
        if not isinstance(process, str):
            raise BadMessage("process is not a string")
        dropped, figures = _field(o, "dropped"), _field(o, "figures")
        if not isinstance(dropped, dict) or not isinstance(figures, dict):
            raise BadMessage("dropped and figures must be maps")
        if len(dropped) > STATS_ENTRIES_MAX or len(figures) > STATS_ENTRIES_MAX:
            raise BadMessage(f"more than {STATS_ENTRIES_MAX} entries in a stats map")
        return cls(process, {str(k): _int(v, f"dropped[{k}]", 0, SEQ_MAX) for k, v in dropped.items()},
                   {str(k): _num(v, f"figures[{k}]", -FIGURE_MAX, FIGURE_MAX) for k, v in figures.items()})


@dataclass(frozen=True)
class CameraImage:
    """An overhead camera image on keys.CAMERA, JPEG-encoded as a USB camera's MJPG
    stream is: the world's rendering of step `seq` at `stamp` (simulated s), which the
    tracker reads as a camera frame (--hil --camera). The whole message stays under
    const.MAX_MESSAGE_SIZE, which the bus enforces."""

    KIND: ClassVar[str] = "camera"
    seq: int
    stamp: float
    jpeg: bytes

    def encode(self) -> bytes:
        return _pack({"seq": self.seq, "stamp": self.stamp, "jpeg": self.jpeg})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> CameraImage:
        o = _unpack(data, cls.KIND)
        jpeg = _field(o, "jpeg")
        if not isinstance(jpeg, bytes) or not jpeg.startswith(b"\xff\xd8"):
            raise BadMessage("jpeg is not JPEG bytes")
        return cls(_seq(_field(o, "seq")), _stamp(_field(o, "stamp")), jpeg)


@dataclass(frozen=True)
class RunEnd:
    """The world's last word on keys.END: why the run ended, at `stamp` (simulated s)."""

    KIND: ClassVar[str] = "end"
    reason: str
    stamp: float

    def encode(self) -> bytes:
        return _pack({"reason": self.reason, "stamp": self.stamp})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> RunEnd:
        o = _unpack(data, cls.KIND)
        reason = _field(o, "reason")
        if not isinstance(reason, str):
            raise BadMessage("reason is not a string")
        return cls(reason, _stamp(_field(o, "stamp")))

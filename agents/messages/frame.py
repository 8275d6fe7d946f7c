"""What pose sources publish on keys.FRAME: `Frame`, its `Pose`s and `Target`s."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import msgspec

from agents.messages import codec as w
from agents.messages.codec import BadMessage, Limits


class Pose(msgspec.Struct, frozen=True, array_like=True):
    """A robot as seen from above at `stamp` (s): x, y (cm), heading theta (rad).

    A Struct laid out as its wire row, so a frame's poses decode in C (Frame.decode)."""

    robot: int
    x: float
    y: float
    theta: float
    stamp: float

    def row(self) -> list[float | int]:
        return [self.robot, self.x, self.y, self.theta, self.stamp]

    @classmethod
    def from_row(cls, row: Any, limits: Limits | None) -> Pose:
        r = w.array(row, "pose", 5)
        p = cls(w.integer(r[0], "robot"), w.number(r[1], "x"), w.number(r[2], "y"),
                w.number(r[3], "theta", -w.THETA_MAX, w.THETA_MAX), w.stamp(r[4]))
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
        r = w.array(row, "target", 4)
        t = cls(w.integer(r[0], "target"), w.number(r[1], "x"), w.number(r[2], "y"), w.number(r[3], "radius"))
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
        # The same bytes as w.pack of the rows; msgspec writes each Pose as its row in C.
        return _ENCODER.encode({"v": w.SCHEMA_VERSION, "seq": self.seq, "stamp": self.stamp, "epoch": self.epoch,
                                "poses": self.poses, "targets": [t.row() for t in self.targets]})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> Frame:
        """Typed decode (msgspec, poses straight into Structs) with the bounds checked in
        one pass; anything it does
        not accept is decoded again field by field, which gives the reason."""
        try:
            o = _WIRE.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return cls._decode_checked(data, limits)
        m = cls._fast(o, limits)
        return cls._decode_checked(data, limits) if m is None else m

    @classmethod
    def _fast(cls, o: _WireFrame, limits: Limits | None) -> Frame | None:
        """The frame, or None when a check fails (the checked decode names which)."""
        if o.v != w.SCHEMA_VERSION:
            return None
        try:
            seq, stamp, epoch = w.seq(o.seq), w.stamp(o.stamp), w.integer(o.epoch, "epoch")
            targets = tuple(Target.from_row(r, limits) for r in o.targets)
        except BadMessage:
            return None
        rows = o.poses
        ids = [p.robot for p in rows]
        if rows and (min(ids) < 0 or max(ids) >= (limits.robots if limits else 2**63) or len(set(ids)) != len(ids)
                     or not _poses_ok(rows, stamp, limits)):
            return None
        return cls(seq, stamp, tuple(rows), targets, epoch)

    @classmethod
    def _decode_checked(cls, data: bytes, limits: Limits | None) -> Frame:
        o = w.unpack(data, cls.KIND)
        poses = tuple(Pose.from_row(r, limits) for r in w.array(w.field(o, "poses"), "poses"))
        targets = tuple(Target.from_row(r, limits) for r in w.array(w.field(o, "targets"), "targets"))
        if len({p.robot for p in poses}) != len(poses):
            raise BadMessage("a robot appears twice in one frame")
        m = cls(w.seq(w.field(o, "seq")), w.stamp(w.field(o, "stamp")), poses, targets,
                w.integer(w.field(o, "epoch"), "epoch"))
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


def _poses_ok(poses: list[Pose], stamp: float, limits: Limits | None) -> bool:
    """The checks of Pose.from_row, pose by pose (NaN fails every comparison)."""
    top = min(w.STAMP_MAX, stamp)
    for p in poses:
        if not (math.isfinite(p.x) and math.isfinite(p.y) and -w.THETA_MAX <= p.theta <= w.THETA_MAX
                and 0.0 <= p.stamp <= top):
            return False
        if limits and not (-limits.margin <= p.x <= limits.width + limits.margin
                           and -limits.margin <= p.y <= limits.height + limits.margin):
            return False
    return True


class _WireFrame(msgspec.Struct):
    """A frame as it is on the wire; numbers are checked by `Frame._fast`, not here."""

    v: Any
    seq: Any
    stamp: Any
    epoch: Any
    poses: list[Pose]
    targets: list[Any]


_WIRE = msgspec.msgpack.Decoder(_WireFrame)
_ENCODER = msgspec.msgpack.Encoder()

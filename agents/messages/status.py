"""A process's counters (`Stats`), the world's end of run (`RunEnd`) and the camera
image it renders for the tracker (`CameraImage`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from agents.messages import codec as w
from agents.messages.codec import BadMessage, Limits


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
        return w.pack({"process": self.process, "dropped": self.dropped, "figures": self.figures})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> Stats:
        o = w.unpack(data, cls.KIND)
        process = w.field(o, "process")
        if not isinstance(process, str):
            raise BadMessage("process is not a string")
        dropped, figures = w.field(o, "dropped"), w.field(o, "figures")
        if not isinstance(dropped, dict) or not isinstance(figures, dict):
            raise BadMessage("dropped and figures must be maps")
        if len(dropped) > w.STATS_ENTRIES_MAX or len(figures) > w.STATS_ENTRIES_MAX:
            raise BadMessage(f"more than {w.STATS_ENTRIES_MAX} entries in a stats map")
        return cls(process, {str(k): w.integer(v, f"dropped[{k}]", 0, w.SEQ_MAX) for k, v in dropped.items()},
                   {str(k): w.number(v, f"figures[{k}]", -w.FIGURE_MAX, w.FIGURE_MAX) for k, v in figures.items()})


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
        return w.pack({"seq": self.seq, "stamp": self.stamp, "jpeg": self.jpeg})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> CameraImage:
        o = w.unpack(data, cls.KIND)
        jpeg = w.field(o, "jpeg")
        if not isinstance(jpeg, bytes) or not jpeg.startswith(b"\xff\xd8"):
            raise BadMessage("jpeg is not JPEG bytes")
        return cls(w.seq(w.field(o, "seq")), w.stamp(w.field(o, "stamp")), jpeg)


@dataclass(frozen=True)
class RunEnd:
    """The world's last word on keys.END: why the run ended, at `stamp` (simulated s)."""

    KIND: ClassVar[str] = "end"
    reason: str
    stamp: float

    def encode(self) -> bytes:
        return w.pack({"reason": self.reason, "stamp": self.stamp})

    @classmethod
    def decode(cls, data: bytes, limits: Limits | None = None) -> RunEnd:
        o = w.unpack(data, cls.KIND)
        reason = w.field(o, "reason")
        if not isinstance(reason, str):
            raise BadMessage("reason is not a string")
        return cls(reason, w.stamp(w.field(o, "stamp")))

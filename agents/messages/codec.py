"""What every message shares: the msgpack envelope with its schema version, the
bounds any run allows, `BadMessage`, `Limits`, and the checked readers of fields
that the message modules decode with."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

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


class Handed:
    """The payload the in-memory bus is delivering now and the typed message it encodes
    (runtime.Put.msg): a decode of that very bytes object in this process may take the
    message (its types and bounds checked) instead of parsing the bytes. One slot: the
    bus delivers one put at a time. Over Zenoh nothing is handed and every payload is parsed."""

    payload: object = None
    msg: object = None


HANDED = Handed()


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


def number(v: Any, name: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise BadMessage(f"{name} is {type(v).__name__}, not a number")
    f = float(v)  # msgpack integers are at most 64 bits: always a float
    if not math.isfinite(f):
        raise BadMessage(f"{name} is not finite")
    if not lo <= f <= hi:
        raise BadMessage(f"{name} = {f:.6g} outside [{lo:.6g}, {hi:.6g}]")
    return f


def stamp(v: Any, name: str = "stamp") -> float:
    return number(v, name, 0.0, STAMP_MAX)


def seq(v: Any) -> int:
    return integer(v, "seq", 0, SEQ_MAX)


def integer(v: Any, name: str, lo: int = 0, hi: int = 2**63 - 1) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise BadMessage(f"{name} is {type(v).__name__}, not an integer")
    if not lo <= v <= hi:
        raise BadMessage(f"{name} = {v} outside [{lo}, {hi}]")
    return v


def boolean(v: Any, name: str) -> bool:
    if not isinstance(v, bool):
        raise BadMessage(f"{name} is {type(v).__name__}, not a bool")
    return v


def array(v: Any, name: str, length: int | None = None) -> list[Any]:
    if not isinstance(v, list):
        raise BadMessage(f"{name} is {type(v).__name__}, not a list")
    if length is not None and len(v) != length:
        raise BadMessage(f"{name} has {len(v)} items, not {length}")
    return v


def unpack(data: bytes, kind: str) -> dict[str, Any]:
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise BadMessage(f"not msgpack: {exc.__class__.__name__}") from None
    if not isinstance(obj, dict):
        raise BadMessage(f"{kind} is {type(obj).__name__}, not a map")
    if obj.get("v") != SCHEMA_VERSION:
        raise BadMessage(f"unknown schema version {obj.get('v')!r}")
    return obj


def field(obj: dict[str, Any], name: str) -> Any:
    try:
        return obj[name]
    except KeyError:
        raise BadMessage(f"missing field {name!r}") from None


def pack(obj: dict[str, Any]) -> bytes:
    return msgpack.packb({"v": SCHEMA_VERSION, **obj}, use_bin_type=True)

"""`swarm echo KEY` and `swarm hz KEY`: decoded messages and rates on any key, like `ros2 topic`.

Read-only on the bus: subscribers only. Each key is decoded with the wire
type its key space says (agents/keys.py, agents/messages/); a payload that
does not decode is shown with the reason, never fatal.
"""

from __future__ import annotations

import dataclasses
import json
import queue
import sys
import time
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh

from agents import keys
from agents.bus import Stop, session_for
from agents.config import ZenohConfig
from agents.messages import BadMessage, Frame, GBest, SensorReport, Stats, WheelCommand

DECODERS: tuple[tuple[str, Callable[[bytes], Any]], ...] = (
    (keys.FRAME, Frame.decode), (keys.SENSORS_ALL, SensorReport.decode), (keys.CMD_ALL, WheelCommand.decode),
    (keys.GBEST_ALL, GBest.decode), (keys.STATS_ALL, Stats.decode),
)


def decode(key: str, payload: bytes) -> dict[str, Any]:
    """A message as a plain map, with its type's name; `error` where it did not decode."""
    ke = zenoh.KeyExpr(key)
    for pattern, dec in DECODERS:
        if zenoh.KeyExpr(pattern).intersects(ke):
            try:
                msg = dec(payload)
            except BadMessage as exc:
                return {"error": str(exc), "bytes": len(payload)}
            return {"type": type(msg).__name__, **_plain(msg)}
    return {"error": "no message type for this key", "bytes": len(payload)}


def _plain(v: Any) -> Any:
    """Messages as maps all the way down: dataclasses and Structs (a frame's Poses)."""
    if isinstance(v, msgspec.Struct):
        return {f: _plain(getattr(v, f)) for f in v.__struct_fields__}
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def _samples(cfg: ZenohConfig, key: str, on: Callable[[str, bytes, float], bool]) -> int:
    """Feed (key, payload, receive time) to `on` until it returns False or a signal; exit code."""
    stop = Stop().install()
    inbox: queue.Queue[tuple[str, bytes, float]] = queue.Queue(10_000)

    def put(s: zenoh.Sample) -> None:
        if not inbox.full():
            inbox.put_nowait((str(s.key_expr), s.payload.to_bytes(), time.monotonic()))

    try:
        ke = zenoh.KeyExpr(key)
    except zenoh.ZError as exc:
        print(f"swarm: {key!r} is not a key expression: {exc}", file=sys.stderr)
        return 2
    with session_for(cfg) as s:
        sub = s.declare_subscriber(ke, zenoh.handlers.Callback(put, indirect=False))
        try:
            while not stop:
                try:
                    item = inbox.get(timeout=0.1)
                except queue.Empty:
                    if not on("", b"", time.monotonic()):
                        return 0
                    continue
                if not on(*item):
                    return 0
        finally:
            sub.undeclare()
    return 130


def echo(cfg: ZenohConfig, key: str, count: int = 0) -> int:
    seen = 0

    def on(k: str, payload: bytes, _: float) -> bool:
        nonlocal seen
        if not k:
            return True
        seen += 1
        print(json.dumps({"key": k, **decode(k, payload)}, default=str), flush=True)
        return not count or seen < count

    return _samples(cfg, key, on)


def hz(cfg: ZenohConfig, key: str, count: int = 0, window: float = 1.0) -> int:
    """Per key: messages per second over each window, and the mean size."""
    per: dict[str, list[int]] = {}
    start, total = time.monotonic(), 0

    def on(k: str, payload: bytes, now: float) -> bool:
        nonlocal start, total
        if k:
            n = per.setdefault(k, [0, 0])
            n[0] += 1
            n[1] += len(payload)
            total += 1
        if now - start >= window:
            for kk, (msgs, size) in sorted(per.items()):
                print(f"{kk}: {msgs / (now - start):.1f} Hz, {size / max(msgs, 1):.0f} B avg", flush=True)
            if not per:
                print(f"{key}: no messages in {now - start:.1f} s", flush=True)
            per.clear()
            start = now
        return not count or total < count

    return _samples(cfg, key, on)

"""Recordings of bus traffic in MCAP: record, read, replay, and the poses in one.

One MCAP channel per key, payloads as they were on the wire (msgpack, the
wire types of agents.messages), log time in ns: the receive time on the
wall clock over Zenoh, simulated time in the in-process mode. Liveliness and
queries are not pub/sub traffic and are not recorded.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np
import zenoh
from mcap.reader import make_reader
from mcap.writer import Writer

from agents import keys
from agents.bus import Stop
from agents.messages import BadMessage, Frame

ENCODING = "msgpack"
EVERYTHING = f"{keys.ROOT}/**"


class McapLog:
    """An MCAP file open for writing; safe to feed from zenoh's threads."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[bytes] = path.open("wb")
        self._w = Writer(self._fh)
        self._w.start(profile="", library="pso-swarm")
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self.count = 0

    def write(self, key: str, payload: bytes, t_ns: int) -> None:
        with self._lock:
            ch = self._channels.get(key)
            if ch is None:
                ch = self._channels[key] = self._w.register_channel(key, ENCODING, schema_id=0)
            self._w.add_message(ch, log_time=t_ns, data=payload, publish_time=t_ns, sequence=self.count)
            self.count += 1

    def close(self) -> None:
        with self._lock:
            self._w.finish()
            self._fh.close()


@contextmanager
def recording(session: zenoh.Session, path: Path) -> Iterator[McapLog]:
    """Everything published under the swarm's root while the block runs."""
    log = McapLog(path)
    def on_sample(s: zenoh.Sample) -> None:
        log.write(str(s.key_expr), s.payload.to_bytes(), time.time_ns())

    sub = session.declare_subscriber(EVERYTHING, zenoh.handlers.Callback(on_sample, indirect=False))
    try:
        yield log
    finally:
        sub.undeclare()
        log.close()


def read(path: Path) -> Iterator[tuple[str, bytes, int]]:
    """(key, payload, log time ns) in log-time order."""
    with path.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            yield channel.topic, message.data, message.log_time


def frames(path: Path) -> list[Frame]:
    """Every decodable frame of a recording, in order; a hardware run's included."""
    out = []
    for key, payload, _ in read(path):
        if key == keys.FRAME:
            try:
                out.append(Frame.decode(payload))
            except BadMessage:
                continue
    return out


def pose_track(fs: list[Frame]) -> tuple[list[int], np.ndarray]:
    """(robot ids, frames x robots x 3 array of x, y, theta); NaN where a robot was not seen."""
    robots = sorted({p.robot for f in fs for p in f.poses})
    col = {r: i for i, r in enumerate(robots)}
    out = np.full((len(fs), len(robots), 3), np.nan)
    for k, f in enumerate(fs):
        for p in f.poses:
            out[k, col[p.robot]] = (p.x, p.y, p.theta)
    return robots, out


def replay(session: zenoh.Session, path: Path, speed: float, stop: Stop) -> int:
    """Publish a recording again on its keys, paced by its log times (speed 0: flat out)."""
    sent, t0, wall0 = 0, None, time.monotonic()
    pubs: dict[str, zenoh.Publisher] = {}
    for key, payload, t_ns in read(path):
        if stop:
            break
        t0 = t_ns if t0 is None else t0
        if speed > 0:
            wait = (t_ns - t0) / 1e9 / speed - (time.monotonic() - wall0)
            if wait > 0:
                stop.event.wait(wait)
        pub = pubs.get(key)
        if pub is None:
            pub = pubs[key] = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)
        sent += 1
    for p in pubs.values():
        p.undeclare()
    return sent


def plot(path: Path, out: Path, width: float | None = None, height: float | None = None) -> list[Path]:
    """trajectories.png and snapshots.png of a recording, from its frames alone.

    The arena's size comes from the caller (a scenario or site file) or, for a
    recording with no file beside it, from the extent of what was seen."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from agents.const import ROBOT_RADIUS

    fs = frames(path)
    if not fs:
        raise ValueError(f"{path}: no frames recorded")
    robots, track = pose_track(fs)
    xy = track[..., :2]
    targets = [(f.stamp, t) for f in fs for t in f.targets]
    if width is None or height is None:
        pts = np.concatenate([xy.reshape(-1, 2), np.array([[t.x, t.y] for _, t in targets] or [[0.0, 0.0]])])
        width, height = float(np.nanmax(pts[:, 0])) + 10, float(np.nanmax(pts[:, 1])) + 10
    colours = plt.get_cmap("tab10")
    out.mkdir(parents=True, exist_ok=True)

    def arena(ax: plt.Axes, upto: int) -> None:
        assert width is not None and height is not None
        ax.add_patch(Rectangle((0, 0), width, height, fill=False, lw=2, color="black"))
        for t in fs[upto].targets:
            ax.add_patch(Circle((t.x, t.y), t.radius, color="tab:red", alpha=0.25))
        ax.set_xlim(-5, width + 5)
        ax.set_ylim(-5, height + 5)
        ax.set_aspect("equal")
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("y [cm]")

    def robots_upto(ax: plt.Axes, k: int, lw: float) -> None:
        for j in range(len(robots)):
            c = colours(j % 10)
            ax.plot(xy[: k + 1, j, 0], xy[: k + 1, j, 1], color=c, lw=lw)
            last = xy[: k + 1, j][~np.isnan(xy[: k + 1, j, 0])]
            if len(last):
                ax.add_patch(Circle(tuple(last[-1]), ROBOT_RADIUS, color=c, alpha=0.8))

    fig, ax = plt.subplots(figsize=(8, 6.2))
    arena(ax, len(fs) - 1)
    robots_upto(ax, len(fs) - 1, 1.2)
    ax.set_title(f"{path.name}: {len(robots)} robots, {len(fs)} frames, t = {fs[-1].stamp - fs[0].stamp:.1f} s")
    fig.tight_layout()
    paths = [out / "trajectories.png", out / "snapshots.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    steps = np.linspace(0, len(fs) - 1, 4).astype(int)
    fig, axes = plt.subplots(1, 4, figsize=(16.8, 3.6))
    for ax, k in zip(axes, steps, strict=True):
        arena(ax, int(k))
        robots_upto(ax, int(k), 1.0)
        ax.set_title(f"t = {fs[k].stamp - fs[0].stamp:.1f} s")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=90)
    plt.close(fig)
    return paths

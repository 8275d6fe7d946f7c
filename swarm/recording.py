"""Recordings of bus traffic in MCAP: record, read, replay, and the poses in one.

One MCAP channel per key, payloads as they were on the wire (msgpack, the
wire types of agents.messages), log time in ns: the receive time on the
wall clock over Zenoh, simulated time in the in-process mode. Liveliness and
queries are not pub/sub traffic and are not recorded.

Beside them, channels in Foxglove's well-known protobuf schemas
(swarm/foxglove.py: /scene, a SceneUpdate per frame, every (n / 50)th frame
for n > 100 robots; /robots, PosesInFrame per frame),
so Foxglove and Lichtblick draw a recording without a plug-in, and a
"pso-swarm.arena" metadata record (arena size, home, obstacles, target
paths) so `swarm plot` draws the arena it ran in. Readers of older files,
which have only the msgpack channels, are unaffected.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np
import zenoh
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.schema import register_schema

from agents import keys
from agents.bus import Stop
from agents.messages import BadMessage, Frame, GBest
from swarm import foxglove
from swarm.viewstate import Static

if TYPE_CHECKING:
    from world.plot import Picture

ENCODING = "msgpack"
EVERYTHING = f"{keys.ROOT}/**"
ARENA_METADATA = "pso-swarm.arena"


def _is(pattern: str, key: str) -> bool:
    return bool(zenoh.KeyExpr(pattern).intersects(zenoh.KeyExpr(key)))


class McapLog:
    """An MCAP file open for writing; safe to feed from zenoh's threads."""

    def __init__(self, path: Path, static: Static | None = None) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._fh: IO[bytes] = path.open("wb")
        self._w = Writer(self._fh)
        self._w.start(profile="", library="pso-swarm")
        self._static = static
        if static is not None:
            self._w.add_metadata(ARENA_METADATA, {"arena": json.dumps(static.__dict__)})
        self._channels: dict[str, int] = {}
        self._kinds: dict[str, str] = {}
        self._fg: dict[str, int] = {}
        self._gbest: dict[int, GBest] = {}
        self.frames = 0  # frames seen, for a caller waiting on the last one
        self.ended = False  # the world's end announcement is in: nothing of the run comes after it
        self._lock = threading.Lock()
        self.count = 0

    def _kind(self, key: str) -> str:
        kind = self._kinds.get(key)
        if kind is None:
            kind = self._kinds[key] = ("frame" if key == keys.FRAME else
                                       "gbest" if _is(keys.GBEST_ALL, key) else "")
        return kind

    def _foxglove(self, topic: str, msg: object, t_ns: int) -> None:
        ch = self._fg.get(topic)
        if ch is None:
            ch = self._fg[topic] = self._w.register_channel(topic, "protobuf", register_schema(self._w, type(msg)))
        self._w.add_message(ch, log_time=t_ns, data=msg.SerializeToString(),  # type: ignore[attr-defined]
                            publish_time=t_ns, sequence=self.count)

    def write(self, key: str, payload: bytes, t_ns: int) -> None:
        with self._lock:
            ch = self._channels.get(key)
            if ch is None:
                ch = self._channels[key] = self._w.register_channel(key, ENCODING, schema_id=0)
            self._w.add_message(ch, log_time=t_ns, data=payload, publish_time=t_ns, sequence=self.count)
            self.count += 1
            self.ended = self.ended or key == keys.END
            kind = self._kind(key)
            try:
                if kind == "gbest":
                    g = GBest.decode(payload)
                    if g.beats(self._gbest.get(g.target)):
                        self._gbest[g.target] = g
                elif kind == "frame":
                    f = Frame.decode(payload)
                    first = self.frames == 0
                    self.frames += 1
                    if first or self.frames % foxglove.scene_stride(len(f.poses)) == 0:
                        self._foxglove(foxglove.SCENE_TOPIC, foxglove.scene(
                            f, self._gbest, self._static if first else None), t_ns)
                    self._foxglove(foxglove.POSES_TOPIC, foxglove.poses(f), t_ns)
            except BadMessage:
                pass  # kept as it came on its own channel; nothing to draw

    def close(self) -> None:
        with self._lock:
            self._w.finish()
            self._fh.close()


@contextmanager
def recording(session: zenoh.Session, path: Path, static: Static | None = None) -> Iterator[McapLog]:
    """Everything published under the swarm's root while the block runs."""
    log = McapLog(path, static)
    def on_sample(s: zenoh.Sample) -> None:
        log.write(str(s.key_expr), s.payload.to_bytes(), time.time_ns())

    sub = session.declare_subscriber(EVERYTHING, zenoh.handlers.Callback(on_sample, indirect=False))
    try:
        yield log
    finally:
        sub.undeclare()
        log.close()


def read(path: Path) -> Iterator[tuple[str, bytes, int]]:
    """(key, payload, log time ns) of the bus traffic, in log-time order."""
    with path.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            if channel.message_encoding == ENCODING:
                yield channel.topic, message.data, message.log_time


def static_of(path: Path) -> Static | None:
    """The arena a recording was made in, if it says (recordings before it did not)."""
    with path.open("rb") as fh:
        for m in make_reader(fh).iter_metadata():
            if m.name == ARENA_METADATA:
                d = json.loads(m.metadata["arena"])
                return Static(d["width"], d["height"], tuple(d["home"]) if d["home"] else None,
                              [tuple(o) for o in d["obstacles"]],
                              {int(k): [tuple(p) for p in v] for k, v in d["paths"].items()})
    return None


def plot_folder(path: Path) -> Path:
    """Where `swarm plot` writes by default: beside the recording, not over the run's own pictures."""
    return path.parent / f"{path.stem}-plot"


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


def sim_times(messages: Iterator[tuple[str, bytes, int]]) -> Iterator[tuple[str, bytes, float | None]]:
    """(key, payload, simulated time s) where a message is a frame, else None: what replay paces by.

    The log times are the recorder's wall clock over Zenoh (a lockstep run goes
    faster than real time), so only the frames' own stamps say how fast the run went."""
    for key, payload, _ in messages:
        t = None
        if key == keys.FRAME:
            with suppress(BadMessage):
                t = Frame.decode(payload).stamp
        yield key, payload, t


def replay(session: zenoh.Session, path: Path, speed: float, stop: Stop) -> int:
    """Publish a recording again on its keys, paced by simulated time (speed 0: flat out)."""
    sent, t0, wall0 = 0, None, time.monotonic()
    pubs: dict[str, zenoh.Publisher] = {}
    for key, payload, t in sim_times(read(path)):
        if stop:
            break
        if t is not None and speed > 0:
            t0 = t if t0 is None else t0
            wait = (t - t0) / speed - (time.monotonic() - wall0)
            if wait > 0 and stop.event.wait(wait):
                break
        pub = pubs.get(key)
        if pub is None:
            pub = pubs[key] = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)
        sent += 1
    for p in pubs.values():
        p.undeclare()
    return sent


def picture(path: Path, scenario: Path | None = None) -> Picture:
    """What `swarm plot` draws: the frames, in the arena a scenario file or the recording names.

    A recording from before the arena was written into it, with no file given,
    is drawn in the extent of what was seen."""
    from world.plot import Picture

    fs = frames(path)
    if not fs:
        raise ValueError(f"{path}: no frames recorded")
    if scenario is not None:
        from world.scenario import load_scenario

        st: Static | None = Static.of(load_scenario(scenario))
    else:
        st = static_of(path)
    robots, track = pose_track(fs)
    n_targets = max(len(f.targets) for f in fs)
    tg = np.full((len(fs), n_targets, 3), np.nan)
    for k, f in enumerate(fs):
        for j, t in enumerate(f.targets):
            tg[k, j] = (t.x, t.y, t.radius)
    if st is None or st.width is None or st.height is None:
        pts = np.concatenate([track[..., :2].reshape(-1, 2), tg[..., :2].reshape(-1, 2)])
        width, height = float(np.nanmax(pts[:, 0])) + 10, float(np.nanmax(pts[:, 1])) + 10
        st = Static(width, height) if st is None else Static(width, height, st.home, st.obstacles, st.paths)
    assert st.width is not None and st.height is not None
    times = np.array([f.stamp - fs[0].stamp for f in fs])
    return Picture(f"{path.name}: {len(robots)} robots, {len(fs)} frames, t = {times[-1]:.1f} s",
                   st.width, st.height, robots, track[..., :2], times, tg, st.home, list(st.obstacles),
                   list(st.paths.values()))


def plot(path: Path, out: Path, scenario: Path | None = None) -> list[Path]:
    """trajectories.png and snapshots.png of a recording, in `out`."""
    from world.plot import snapshots, trajectories

    pic = picture(path, scenario)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "trajectories.png", out / "snapshots.png"]
    trajectories(pic, paths[0])
    snapshots(pic, paths[1])
    return paths

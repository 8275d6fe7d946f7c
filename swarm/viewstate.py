"""What `swarm view` draws, as plain data: fed decoded bus messages, gives JSON snapshots.

No I/O here (swarm/view.py owns zenoh and the web server). Frames are kept
as the latest one only and folded in when a snapshot is taken, so a view
at 1000 robots costs one decode per page update, not per frame, and can
never fall behind the bus: trails are sampled at the page's rate.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from agents import keys
from agents.bus import Drops
from agents.const import ROBOT_RADIUS
from agents.messages import Frame, GBest, Stats
from world.scenario import Scenario

TRAIL_POINTS = 3000  # points over all robots' trails together: 60 each at 50 robots, 3 at 1000
TRAIL_MIN = 3  # fewest points a robot's trail keeps
TARGET_TRACK = 400  # points of a moving target's observed path


@dataclass
class Static:
    """What is not on the wire, from a scenario file when given: the arena's furniture."""

    width: float | None = None
    height: float | None = None
    home: tuple[float, float, float, float] | None = None
    obstacles: list[tuple[float, float, float, float]] = field(default_factory=list)
    paths: dict[int, list[tuple[float, float]]] = field(default_factory=dict)

    @classmethod
    def of(cls, sc: Scenario) -> Static:
        h = sc.home
        return cls(sc.limits.width, sc.limits.height, (h.x0, h.y0, h.x1, h.y1),
                   [(r.x0, r.y0, r.x1, r.y1) for r in sc.obstacles],
                   {i: [(t.x, t.y), *t.path] for i, t in enumerate(sc.targets) if t.path})


class ViewState:
    """Safe to feed from zenoh's threads; `snapshot` is called by the page's timer."""

    def __init__(self, static: Static | None = None) -> None:
        self.static = static or Static()
        self.drops = Drops()
        self._lock = threading.Lock()
        self._frame_raw: bytes | None = None
        self._frames_in = 0
        self._gbest: dict[int, GBest] = {}
        self._stats: dict[str, Stats] = {}
        self._alive: set[tuple[str, str]] = set()
        self._lost: set[tuple[str, str]] = set()
        self._trails: dict[int, deque[tuple[float, float]]] = {}
        self._target_track: dict[int, deque[tuple[float, float]]] = {}
        self._reached: set[int] = set()
        self._frame: Frame | None = None
        self._frame_at: float | None = None  # wall clock of the last frame: a stopped run shows as quiet
        self._seen = (-1.0, -1.0)  # furthest x, y seen: the arena's extent when no scenario says it

    # --- inputs, from zenoh's threads -------------------------------------------------
    def on_frame(self, payload: bytes) -> None:
        with self._lock:
            self._frame_raw = payload
            self._frames_in += 1
            self._frame_at = time.monotonic()

    def on_gbest(self, key: str, payload: bytes) -> None:
        msg = self.drops.decode(key, payload, GBest.decode, None)
        if msg is None:
            return
        with self._lock:
            if msg.beats(self._gbest.get(msg.target)):
                self._gbest[msg.target] = msg

    def on_stats(self, key: str, payload: bytes) -> None:
        msg = self.drops.decode(key, payload, Stats.decode, None)
        if msg is not None:
            with self._lock:
                self._stats[msg.process] = msg

    def on_alive(self, key: str, alive: bool) -> None:
        try:
            who = keys.alive_role_id(key)
        except ValueError as exc:
            self.drops.add(key, str(exc))
            return
        with self._lock:
            if alive:
                self._alive.add(who)
                self._lost.discard(who)
            elif who in self._alive:
                self._alive.discard(who)
                self._lost.add(who)

    # --- output, on the page's timer ------------------------------------------------------
    def _fold_frame(self) -> Frame | None:
        """Decode the latest frame (if new) and add it to the trails."""
        raw, self._frame_raw = self._frame_raw, None
        if raw is None:
            return self._frame
        f = self.drops.decode(keys.FRAME, raw, Frame.decode, None)
        if f is None:
            return self._frame
        if self._frame is not None and f.seq < self._frame.seq:  # a new run (or a replay) began
            self._trails.clear()
            self._target_track.clear()
            self._reached.clear()
            self._gbest.clear()
        self._frame = f
        keep = max(TRAIL_MIN, TRAIL_POINTS // max(1, len(f.poses)))
        for p in f.poses:
            trail = self._trails.get(p.robot)
            if trail is None or trail.maxlen != keep:
                trail = self._trails[p.robot] = deque(trail or (), maxlen=keep)
            trail.append((round(p.x, 1), round(p.y, 1)))
            if any(math.hypot(p.x - t.x, p.y - t.y) <= t.radius for t in f.targets):
                self._reached.add(p.robot)
            self._seen = (max(self._seen[0], p.x), max(self._seen[1], p.y))
        for t in f.targets:
            track = self._target_track.setdefault(t.target, deque(maxlen=TARGET_TRACK))
            if not track or track[-1] != (t.x, t.y):
                track.append((round(t.x, 1), round(t.y, 1)))
            self._seen = (max(self._seen[0], t.x + t.radius), max(self._seen[1], t.y + t.radius))
        return f

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            f = self._fold_frame()
            st = self.static
            robots = [] if f is None else [
                {"id": p.robot, "x": round(p.x, 2), "y": round(p.y, 2), "theta": round(p.theta, 3),
                 "age": round(f.stamp - p.stamp, 2), "trail": list(self._trails.get(p.robot, ()))}
                for p in f.poses]
            targets = [] if f is None else [
                {"id": t.target, "x": t.x, "y": t.y, "r": t.radius,
                 "path": st.paths.get(t.target, []), "track": list(self._target_track.get(t.target, ()))}
                for t in f.targets]
            agents_alive = sum(r == keys.ROLE_AGENT for r, _ in self._alive)
            agents_lost = sum(r == keys.ROLE_AGENT for r, _ in self._lost)
            health = [{"process": name, "dropped": sum(s.dropped.values()),
                       "alive": tuple(name.split("/", 1)) in self._alive if "/" in name else None,
                       "figures": {k: round(v, 3) for k, v in sorted(s.figures.items())}}
                      for name, s in sorted(self._stats.items())]
            roles = sorted({r for r, _ in self._alive | self._lost})
            return {
                "seq": None if f is None else f.seq,
                "t": None if f is None else round(f.stamp, 2),
                "frames_in": self._frames_in,
                "quiet_s": None if self._frame_at is None else round(time.monotonic() - self._frame_at, 1),
                "arena": {"width": st.width or max(10.0, self._seen[0] + 10),
                          "height": st.height or max(10.0, self._seen[1] + 10),
                          "home": st.home, "obstacles": st.obstacles, "robot_radius": ROBOT_RADIUS},
                "robots": robots,
                "targets": targets,
                "gbest": [{"target": g.target, "robot": g.robot, "fitness": round(g.fitness, 2),
                           "x": round(g.x, 2), "y": round(g.y, 2)} for _, g in sorted(self._gbest.items())],
                "counts": {"robots": len(robots), "reached": len(self._reached), "alive": agents_alive,
                           "lost": agents_lost},
                "processes": {r: {"alive": sum(rr == r for rr, _ in self._alive),
                                  "lost": sum(rr == r for rr, _ in self._lost)} for r in roles},
                "health": health,
                "view_dropped": sum(self.drops.counts.values()),
            }

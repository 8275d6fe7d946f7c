"""The tracker process: camera frames in, `Frame` messages out on keys.FRAME.

It publishes exactly what the simulated world publishes (agents cannot tell
which is talking), holds the tracker liveliness token and answers for its
counters like every other process. A robot not seen keeps its last pose and
old stamp (`PoseBook`). Every image goes through the same I/O-free step
(tracker/core.py); the runners here feed it from a camera, a video file or, with
`--camera lockstep`, the world's rendered images on keys.CAMERA (the only source
it subscribes to, so the only one with drops to count).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np
import zenoh

from agents import keys
from agents.bus import Drops, Inbox, Stop, session_for
from agents.config import ConfigError, ZenohConfig
from agents.const import STATS_PERIOD
from agents.messages import CameraImage, Frame, RunEnd, Stats
from tracker import geometry as g
from tracker.arena import ArenaConfig, load_arena
from tracker.calibrate import load_calibration
from tracker.core import TrackerCore
from tracker.preview import annotate

log = logging.getLogger(__name__)

PREVIEW_PERIOD = 1.0  # s wall, how often --preview's PNG is rewritten
CAMERA_GIVE_UP = 5.0  # s wall without a frame from a live camera before the tracker stops
LOCKSTEP = "lockstep"  # --camera lockstep: the world's rendered images on keys.CAMERA (--hil --camera)
LOCKSTEP_FPS = 25.0  # only the --video-out file's frame rate in lockstep


class SourceError(ConfigError):
    """A camera, file or stream that cannot be read. A ConfigError: the command line
    named something unusable, so the CLI reports it the same way (exit 2)."""


@dataclass(frozen=True)
class TrackerConfig:
    camera: str  # device index, video file, stream URL or LOCKSTEP
    arena: ArenaConfig
    intrinsics: g.Intrinsics | None  # None: estimated from the fixed markers (uncalibrated)
    zenoh: ZenohConfig
    dump: Path | None = None
    preview: Path | None = None
    video_out: Path | None = None
    pace: bool = True  # read a video file at its own frame rate, like a camera


def load_config(camera: str, arena: Path, calibration: Path | None, zenoh: ZenohConfig,
                dump: Path | None = None, preview: Path | None = None, video_out: Path | None = None,
                pace: bool = True) -> TrackerConfig:
    return TrackerConfig(camera, load_arena(arena), load_calibration(calibration) if calibration else None,
                         zenoh, dump, preview, video_out, pace)


def open_source(source: str) -> tuple[cv2.VideoCapture, bool]:
    """The capture and whether it is a file (finite, with its own clock)."""
    # OpenCV's own warnings on a failed open say less than our error does.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    if source.isdigit():
        cap = cv2.VideoCapture(int(source))
        if not cap.isOpened():
            raise SourceError(f"camera {source}: no such camera (or it is busy)")
        return cap, False
    if "://" in source:
        cap = cv2.VideoCapture(source)
        if not cap.isOpened():
            raise SourceError(f"{source}: cannot open the stream")
        return cap, False
    path = Path(source)
    if not path.is_file():
        raise SourceError(f"{source}: no such file (give a device index, a video file or a stream URL)")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise SourceError(f"{source}: not a readable video file")
    return cap, True


class _Outputs:
    """--dump, --preview and --video-out, closed on every exit path."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.dump: IO[str] | None = cfg.dump.open("w") if cfg.dump else None
        self.video: cv2.VideoWriter | None = None
        self.preview_at = 0.0
        self.last_preview: np.ndarray | None = None

    def poses(self, frame: Frame) -> None:
        if self.dump is None:
            return
        for p in frame.poses:
            self.dump.write(json.dumps({"seq": frame.seq, "frame_stamp": frame.stamp, "robot": p.robot,
                                        "x": p.x, "y": p.y, "theta": p.theta, "stamp": p.stamp,
                                        "seen": p.stamp == frame.stamp}) + "\n")

    @property
    def wants_image(self) -> bool:
        return self.cfg.preview is not None or self.cfg.video_out is not None

    def image(self, img: np.ndarray, fps: float) -> None:
        if self.cfg.video_out is not None:
            if self.video is None:
                h, w = img.shape[:2]
                self.video = cv2.VideoWriter(str(self.cfg.video_out), cv2.VideoWriter.fourcc(*"MJPG"), fps, (w, h))
                if not self.video.isOpened():
                    raise SourceError(f"{self.cfg.video_out}: cannot write a video there")
            self.video.write(img)
        if self.cfg.preview is not None:
            self.last_preview = img
            if time.monotonic() >= self.preview_at:
                self.write_preview()
                self.preview_at = time.monotonic() + PREVIEW_PERIOD

    def write_preview(self) -> None:
        if self.cfg.preview is None or self.last_preview is None:
            return
        # Written aside and renamed, so a viewer never sees half a PNG.
        tmp = self.cfg.preview.with_name(self.cfg.preview.name + ".tmp.png")
        cv2.imwrite(str(tmp), self.last_preview)
        os.replace(tmp, self.cfg.preview)

    def close(self) -> None:
        self.write_preview()
        if self.dump is not None:
            self.dump.close()
        if self.video is not None:
            self.video.release()


class TrackerNode:
    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.core = TrackerCore(cfg.arena, cfg.intrinsics, epoch=time.time_ns())  # later than any earlier run's
        self.bad_images = 0  # lockstep images that could not be decoded or did not fit the calibration
        self.drops = Drops()  # lockstep only: the camera loop subscribes to nothing

    def stats(self) -> Stats:
        st = self.core.stats()
        return Stats(st.process, dict(self.drops.counts), st.figures | {"bad_images": self.bad_images})

    def run(self, stop: Stop) -> None:
        cfg = self.cfg
        lockstep = cfg.camera == LOCKSTEP
        cap, is_file = (None, False) if lockstep else open_source(cfg.camera)
        out = _Outputs(cfg)
        try:
            fps = LOCKSTEP_FPS if cap is None else cap.get(cv2.CAP_PROP_FPS)
            fps = fps if 1.0 <= fps <= 1000.0 else 30.0
            with session_for(cfg.zenoh) as s:
                # A camera cannot wait: a slow link drops a frame rather than stall the capture.
                # In lockstep the world waits for every frame instead, so none may be dropped.
                pub = s.declare_publisher(keys.FRAME, congestion_control=zenoh.CongestionControl.BLOCK
                                          if lockstep else zenoh.CongestionControl.DROP)
                stats_key = keys.stats_key(keys.ROLE_TRACKER, 0)
                stats_q = s.declare_queryable(stats_key, lambda q: q.reply(stats_key, self.stats().encode()))
                images = Inbox()
                if cap is None:  # subscribed before the token: the world sends step 0 once it sees the token
                    images.subscribe(s, keys.CAMERA, CameraImage.KIND)
                    images.subscribe(s, keys.END, RunEnd.KIND)
                token = s.liveliness().declare_token(keys.alive_key(keys.ROLE_TRACKER, 0))
                try:
                    if cap is None:
                        log.info("tracker reading the world's rendered images (lockstep)")
                        self._lockstep(stop, images, out, lambda f: pub.put(f.encode()))
                    else:
                        log.info("tracker reading %s (%s, %.1f fps)", cfg.camera, "file" if is_file else "live", fps)
                        self._loop(stop, cap, is_file, fps, out, lambda f: pub.put(f.encode()),
                                   lambda: s.put(stats_key, self.stats().encode()))
                    s.put(stats_key, self.stats().encode())
                finally:
                    token.undeclare()
                    stats_q.undeclare()
                    pub.undeclare()
        finally:
            out.close()
            if cap is not None:
                cap.release()
        st = self.stats().figures
        log.info("tracker done: %d frames, robots seen %.1f %%, %.1f ms a frame", self.core.frames,
                 100 * st["seen_fraction"], st["ms_per_frame"])

    def _lockstep(self, stop: Stop, inbox: Inbox, out: _Outputs, publish: Any) -> None:
        """The lockstep image source: the world's rendered image of step k in, frame k out,
        until the world announces the end. Bad images are counted, never fatal."""
        while not stop:
            item = inbox.get(0.1)
            if item is None:
                continue
            key, payload, kind = item
            if kind == RunEnd.KIND:
                return
            msg = self.drops.decode(key, payload, CameraImage.decode, None)
            if msg is None:
                self.bad_images += 1
                continue
            img = cv2.imdecode(np.frombuffer(msg.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
            if img is None:
                self.bad_images += 1
                log.warning("image %d: not a decodable JPEG", msg.seq)
                continue
            try:
                self.step(img, msg.stamp, publish, out, LOCKSTEP_FPS, msg.seq)
            except SourceError as exc:
                self.bad_images += 1
                log.warning("image %d: %s", msg.seq, exc)

    def _loop(self, stop: Stop, cap: cv2.VideoCapture, is_file: bool, fps: float, out: _Outputs,
              publish: Any, publish_stats: Any) -> None:
        wall0 = time.monotonic()
        last_frame_at = wall0
        stats_at = wall0 + STATS_PERIOD
        index = 0
        while not stop:
            ok, img = cap.read()
            if not ok:
                if is_file:
                    if index == 0:
                        raise SourceError(f"{self.cfg.camera}: no frames could be decoded")
                    return
                if time.monotonic() - last_frame_at > CAMERA_GIVE_UP:
                    raise SourceError(f"{self.cfg.camera}: no frame for {CAMERA_GIVE_UP:.0f} s")
                stop.event.wait(0.01)
                continue
            last_frame_at = time.monotonic()
            # A file's frames carry its own clock; a live frame is stamped when it arrives.
            stamp = index / fps if is_file else time.time()
            if is_file and self.cfg.pace:
                left = wall0 + index / fps - time.monotonic()
                if left > 0 and stop.event.wait(left):
                    return
            index += 1
            self.step(img, stamp, publish, out, fps)
            if time.monotonic() >= stats_at:
                publish_stats()
                stats_at = time.monotonic() + STATS_PERIOD

    def step(self, img: np.ndarray, stamp: float, publish: Any, out: _Outputs, fps: float,
             seq: int | None = None) -> Frame:
        try:
            seen = self.core.step(img, stamp, seq)
        except ValueError as exc:
            raise SourceError(f"{self.cfg.camera}: {exc}") from None
        publish(seen.frame)
        out.poses(seen.frame)
        if out.wants_image:
            out.image(annotate(img, self.cfg.arena, self.core.locator.intrinsics, seen.located, seen.detections,
                               stamp), fps)
        return seen.frame


def main(cfg: TrackerConfig) -> int:
    node = TrackerNode(cfg)
    node.run(Stop().install())
    core = node.core
    if core.frames and core.no_arena == core.frames:  # a whole video and not one robot placed: say so, fail
        print(f"swarm tracker: the arena was placed in none of {core.frames} frames: {core.trouble}",
              file=sys.stderr)
        return 1
    return 0

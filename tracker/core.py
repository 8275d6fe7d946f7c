"""The tracker's per-image step, apart from any camera or bus: (image, stamp) in,
the Frame out. The camera loop and the lockstep image source (tracker/node.py)
are runners around it, like the agent's and the world's nodes.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from agents import keys
from agents.messages import Frame, Stats
from tracker import geometry as g
from tracker.arena import ArenaConfig
from tracker.detect import Detection, Detector
from tracker.locate import Located, Locator, PoseBook

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Seen:
    """One image's outcome: the frame to publish, and what it came from (for previews)."""

    frame: Frame
    located: Located
    detections: list[Detection]


class TrackerCore:
    """Detect, locate, book: the same for a live camera, a video file and rendered images.
    Its only clock reading is the time it spends (the ms_per_frame figure)."""

    def __init__(self, arena: ArenaConfig, intrinsics: g.Intrinsics | None, epoch: int) -> None:
        self.arena = arena
        self.detector = Detector(arena.dictionary)
        self.locator = Locator(arena, intrinsics)
        self.book = PoseBook(arena, epoch=epoch)
        self.frames = 0
        self.sightings = 0
        self.rejected = 0
        self.no_arena = 0  # frames the arena could not be placed in (published without robots)
        self.trouble = ""  # why, the last time
        self.busy = 0.0  # s wall spent detecting and locating

    def stats(self) -> Stats:
        n = max(1, self.frames)
        return Stats(f"{keys.ROLE_TRACKER}/0", {}, {
            "frames": self.frames, "sightings": self.sightings, "rejected": self.rejected,
            "no_arena_frames": self.no_arena, "seen_fraction": self.sightings / (n * self.arena.robots),
            "ms_per_frame": 1000 * self.busy / n})

    def step(self, img: np.ndarray, stamp: float, seq: int | None = None) -> Seen:
        """One image taken at `stamp`. `seq`: the frame's number where the image source
        numbers its images (lockstep: the world's step); by default the next one.
        Raises ValueError when the image size does not fit the calibration."""
        t0 = time.perf_counter()
        h, w = img.shape[:2]
        if self.locator.intrinsics is not None and self.locator.intrinsics.size != (w, h):
            self.locator.intrinsics = self.locator.intrinsics.scaled((w, h))
        detections = self.detector.detect(img)
        located = self.locator.locate(detections, (w, h))
        self.busy += time.perf_counter() - t0
        if located.camera is None:
            self.no_arena += 1
            if self.no_arena in (1, 100):
                log.warning("cannot place the arena (frame %d): %s", self.frames, located.trouble)
            self.trouble = located.trouble
        if seq is not None:
            self.book.seq = seq
        frame = self.book.frame(stamp, located.robots, located.targets)
        self.frames += 1
        self.sightings += len(located.robots)
        self.rejected += located.rejected
        return Seen(frame, located, detections)

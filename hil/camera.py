"""The overhead camera in the loop (--hil --camera): the rig, the rendering, the score.

The run writes an arena file and a calibration for the real `swarm tracker`
(`--camera lockstep`); the world renders each step's image through the same rig
(tracker/render.py: the robots' markers at their height, the fixed markers, the
calibration's lens, uneven light, blur, noise), JPEG-encodes it as a USB camera's
MJPG would be, and scores the tracker's frame against its own truth.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from agents.messages import CameraImage, Frame, Pose, Target
from tracker import geometry as g
from tracker import render
from tracker.arena import ArenaConfig, load_arena
from tracker.calibrate import BoardSpec, load_calibration, save_calibration
from world.scenario import Scenario

ARENA_NAME = "arena.toml"  # in the run directory: the tracker's arena file
CALIBRATION_NAME = "camera.toml"  # the rig's intrinsics, as `swarm tracker calibrate` writes them
SIZE = (1600, 1200)  # px; a 4 cm marker comes out ~24 px wide, like 1080p from 2.5 m (PLATFORM.md)
FOCAL = 0.72  # focal length / image width (~70 deg across)
FIXED_OUT = 8.0  # cm: the fixed markers' centres this far outside the walls, clear of every robot
FIXED_SIZE = 10.0  # cm
ROBOT_MARKER0 = 10  # robot i wears marker 10 + i (DICT_4X4_50: 40 robots)
TARGET_MARKER0 = 4  # with a moving target, target j wears floor marker 4 + j (up to 6 targets)
TARGET_SIZE = 6.0  # cm
MARGIN = 1.12  # the view is this much wider than the fixed markers' extent
TILT = 3.0  # deg, the camera's tilt off vertical
JPEG_QUALITY = 92  # a 1600x1200 frame ~400 kB, under the bus's 1 MB message limit
RNG_SALT = 0xCA3E  # the renderer's generator: scenario seed ^ this


def arena_toml(sc: Scenario) -> str:
    w, h = sc.limits.width, sc.limits.height
    if sc.robots > 40:
        raise ValueError(f"--camera: DICT_4X4_50 has markers for 40 robots, the scenario has {sc.robots}")
    o = FIXED_OUT
    fixed = "".join(f"[[corners.markers]]\nid = {i}\nx = {x!r}\ny = {y!r}\nheading = 90.0\n"
                    for i, (x, y) in enumerate([(-o, -o), (w + o, -o), (w + o, h + o), (-o, h + o)]))
    targets = "".join(f"[[targets]]\nx = {t.x!r}\ny = {t.y!r}\nradius = {t.radius!r}\n" for t in sc.targets)
    if any(t.path and t.speed > 0 for t in sc.targets):  # a camera knows where a target is only by seeing it
        if len(sc.targets) > ROBOT_MARKER0 - TARGET_MARKER0:
            raise ValueError(f"--camera: markers for {ROBOT_MARKER0 - TARGET_MARKER0} moving-target runs' targets, "
                             f"the scenario has {len(sc.targets)}")
        ids = list(range(TARGET_MARKER0, TARGET_MARKER0 + len(sc.targets)))
        targets += f"[target_markers]\nids = {ids}\nsize = {TARGET_SIZE!r}\nheight = 0.0\n"
    return ("# The rig of a `swarm run --hil --camera`, written by the run (hil/camera.py).\n"
            f"[arena]\nwidth = {w!r}\nheight = {h!r}\n[markers]\ndictionary = \"DICT_4X4_50\"\n"
            f"[corners]\nsize = {FIXED_SIZE!r}\nheight = 0.0\n{fixed}"
            f"[robots]\ncount = {sc.robots}\nmarkers = {list(range(ROBOT_MARKER0, ROBOT_MARKER0 + sc.robots))}\n"
            "size = 4.0\nheight = 8.0\nheading_offset = 0.0\n"
            f"{targets}[tracker]\ndrop_after = 2.0\n")


def rig_for(arena: ArenaConfig) -> render.Rig:
    """A camera over the arena's centre, high enough that every fixed marker is in view,
    tilted a little, with a mild barrel lens: fixed by the arena, no draw."""
    w, h = SIZE
    f = FOCAL * w
    k = np.array([[f, 0, (w - 1) / 2 + 4.0], [0, f, (h - 1) / 2 - 3.0], [0, 0, 1]])
    dist = np.array([-0.08, 0.02, 0.0, 0.0, 0.0])
    span_x = arena.width + 2 * (FIXED_OUT + FIXED_SIZE / 2)
    span_y = arena.height + 2 * (FIXED_OUT + FIXED_SIZE / 2)
    z = MARGIN * max(span_x * f / w, span_y * f / h)
    tilt = math.radians(TILT)
    centre = np.array([arena.width / 2, arena.height / 2, 0.0])
    eye = centre + np.array([z * math.tan(tilt), 0.0, z])
    return render.Rig(g.Intrinsics(k, dist, SIZE), g.CameraPose.look_at(eye, centre, yaw=math.radians(1.5)))


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")  # renamed in place: a reader never sees half a file
    tmp.write_text(text)
    os.replace(tmp, path)


def write_rig(out: Path, sc: Scenario) -> tuple[Path, Path]:
    """The arena file and calibration for the run in `out`; the same bytes every time."""
    out.mkdir(parents=True, exist_ok=True)
    arena_path, cal_path = out / ARENA_NAME, out / CALIBRATION_NAME
    _write(arena_path, arena_toml(sc))
    tmp = out / (CALIBRATION_NAME + ".new")
    save_calibration(tmp, rig_for(load_arena(arena_path)).intrinsics, 0.0, 0,
                     BoardSpec())
    os.replace(tmp, cal_path)
    return arena_path, cal_path


class Camera:
    """The world's camera: renders step k and scores the tracker's frame k."""

    def __init__(self, out: Path, sc: Scenario) -> None:
        arena_path, cal_path = out / ARENA_NAME, out / CALIBRATION_NAME
        if not (arena_path.is_file() and cal_path.is_file()):
            write_rig(out, sc)
        self.arena = load_arena(arena_path)
        rig = rig_for(self.arena)
        # The tracker reads the calibration file; the lens we render with must be that one.
        self.rig = render.Rig(load_calibration(cal_path), rig.pose)
        self.rng = np.random.default_rng(sc.seed ^ RNG_SALT)
        self.renderer = render.Renderer(self.arena, self.rig, self.rng, noise_pool=True)
        self.truth: dict[int, tuple[Pose, ...]] = {}  # step -> the poses rendered, until scored
        self.frames = self.missing = self.seen = self.expected = 0
        self.err_mm: list[float] = []
        self.heading_deg: list[float] = []
        self.target_truth: dict[int, tuple[Target, ...]] = {}
        self.target_err_mm: list[float] = []  # moving-target runs: published target centre vs truth
        self.render_s = 0.0
        self.max_bytes = 0

    def image(self, k: int, t: float, poses: tuple[Pose, ...], targets: tuple[Target, ...] = ()) -> CameraImage:
        t0 = time.perf_counter()
        img = self.renderer.render_robots([render.RobotTruth(p.robot, p.x, p.y, p.theta) for p in poses], self.rng,
                                          [(tg.target, tg.x, tg.y) for tg in targets])
        self.target_truth[k] = targets
        ok, buf = cv2.imencode(".jpg", img[:, :, 0], [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        assert ok, "OpenCV could not encode a JPEG"
        self.render_s += time.perf_counter() - t0
        self.truth[k] = poses
        self.max_bytes = max(self.max_bytes, len(buf))
        return CameraImage(k, t, buf.tobytes())

    def score(self, k: int, frame: Frame | None) -> None:
        """Score the tracker's frame for image k (None: it never came); once per image."""
        if k not in self.truth:
            return  # scored already (a late frame after the lockstep wait gave up), or not ours
        truth = self.truth.pop(k)
        moved = self.target_truth.pop(k, ())
        self.frames += 1
        self.expected += len(truth)
        if frame is None:
            self.missing += 1
            return
        for tg in moved if self.arena.target_markers else ():
            got_t = next((x for x in frame.targets if x.target == tg.target), None)
            if got_t is not None:
                self.target_err_mm.append(10 * math.hypot(got_t.x - tg.x, got_t.y - tg.y))
        for p in truth:
            got = frame.pose(p.robot)
            if got is None or got.stamp != frame.stamp:  # not seen in this image: an old pose ageing
                continue
            self.seen += 1
            self.err_mm.append(10 * math.hypot(got.x - p.x, got.y - p.y))
            self.heading_deg.append(math.degrees(abs(g.wrap_angle(got.theta - p.theta))))

    def flush(self) -> None:
        """The images no frame came back for (real time: the tracker fell behind) count as missing."""
        for k in sorted(self.truth):
            self.score(k, None)

    def figures(self, tracker_stats: dict[str, float]) -> dict[str, Any]:
        def pct(v: list[float], q: float) -> float | None:
            return float(np.percentile(v, q)) if v else None

        return {"frames": self.frames, "frames_missing": self.missing,
                "detection_rate": self.seen / max(1, self.expected),
                "pose_error_mm": {"p50": pct(self.err_mm, 50), "p95": pct(self.err_mm, 95),
                                  "max": max(self.err_mm, default=None)},
                "heading_error_deg": {"p50": pct(self.heading_deg, 50), "p95": pct(self.heading_deg, 95),
                                      "max": max(self.heading_deg, default=None)},
                "target_error_mm": {"p50": pct(self.target_err_mm, 50), "p95": pct(self.target_err_mm, 95),
                                    "max": max(self.target_err_mm, default=None)},
                "image_size": list(SIZE), "jpeg_bytes_max": self.max_bytes,
                "render_ms_per_frame": 1000 * self.render_s / max(1, self.frames),
                "tracker": tracker_stats}

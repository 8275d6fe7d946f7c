"""`swarm tracker calibrate` recovers a known lens from ChArUco views in a video file."""

from __future__ import annotations

import math
import subprocess

import cv2
import numpy as np
import pytest
from trackerkit import HD, arena

from agents.config import ConfigError
from swarm.launch import swarm_cmd
from tracker import geometry as g
from tracker import render
from tracker.calibrate import BoardSpec, load_calibration, parse_squares
from tracker.detect import Detector
from tracker.locate import Locator

VIEWS = 22
HOLD = 5  # frames each view is held: the calibrator takes one frame in five


def board_poses(rng: np.random.Generator, intr: g.Intrinsics, spec: BoardSpec) -> list[g.CameraPose]:
    """The board held 45-70 cm from the lens, tilted up to 35 deg, its centre spread over the image."""
    cols, rows = spec.squares
    centre = np.array([cols * spec.square / 2, rows * spec.square / 2, 0.0])
    k = intr.matrix
    out = []
    for i in range(VIEWS):
        axis = rng.normal(size=2)
        axis = np.array([*(axis / np.linalg.norm(axis)), 0.0])
        rot, _ = cv2.Rodrigues(axis * math.radians(rng.uniform(10, 35)))
        z = rng.uniform(45, 70)
        # A 4x4 grid of image spots and a few random ones, so the corners constrain distortion.
        u = (0.12 + 0.76 * ((i % 4) / 3)) * HD[0] if i < 16 else rng.uniform(0.2, 0.8) * HD[0]
        v = (0.15 + 0.7 * ((i // 4 % 4) / 3)) * HD[1] if i < 16 else rng.uniform(0.2, 0.8) * HD[1]
        p = np.array([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z])
        out.append(g.CameraPose(rot, p - rot @ centre))
    return out


def test_calibrate_from_a_video_recovers_the_lens(tmp_path):
    rng = np.random.default_rng(71)
    a = arena()
    rig = render.random_rig(a, HD, rng)
    ren = render.Renderer(a, rig, rng, blur=0.7, noise=2.0)
    spec = BoardSpec()
    video = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 25.0, HD)
    try:
        for pose in board_poses(rng, rig.intrinsics, spec):
            img = render.board_view(ren, spec.board(), pose, rng)
            for _ in range(HOLD):
                writer.write(img)
    finally:
        writer.release()
    out = tmp_path / "camera.toml"
    proc = subprocess.run(swarm_cmd("tracker", "calibrate", "--camera", str(video), "--calibration", str(out)),
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    got = load_calibration(out)
    true = rig.intrinsics
    assert got.size == HD
    assert got.matrix[0, 0] == pytest.approx(true.matrix[0, 0], rel=0.01)
    assert got.matrix[1, 1] == pytest.approx(true.matrix[1, 1], rel=0.01)
    # What matters downstream: pixels map to nearly the same rays under both models.
    grid = np.stack(np.meshgrid(np.linspace(50, HD[0] - 50, 12), np.linspace(50, HD[1] - 50, 8)), -1).reshape(-1, 2)
    ray_err = np.abs(g.normalise(got, grid) - g.normalise(true, grid)).max() * true.matrix[0, 0]
    # The proof: the arena tracked through the calibrated model meets the 1 mm bar.
    errs = []
    detector, locator = Detector(a.dictionary), Locator(a, got)
    for _ in range(4):
        truth = render.random_robots(a, rng)
        seen = locator.locate(detector.detect(ren.render(truth, rng)), HD).robots
        errs += [10 * math.hypot(seen[r.robot][0] - r.x, seen[r.robot][1] - r.y) for r in truth if r.robot in seen]
    p95 = float(np.percentile(errs, 95))
    print(f"calibration: fx {got.matrix[0, 0]:.1f} (true {true.matrix[0, 0]:.1f}), worst ray error "
          f"{ray_err:.2f} px at the image corners, tracking p95 {p95:.2f} mm")
    assert ray_err < 4.0  # px, at the extreme corners, where few views reach
    assert len(errs) >= 22
    assert p95 <= 1.0  # mm


def test_calibration_with_too_few_views_says_so(tmp_path):
    video = tmp_path / "blank.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 25.0, (640, 480))
    for _ in range(20):
        writer.write(np.full((480, 640, 3), 128, np.uint8))
    writer.release()
    proc = subprocess.run(swarm_cmd("tracker", "calibrate", "--camera", str(video), "--calibration",
                                    str(tmp_path / "c.toml")), capture_output=True, text=True, timeout=30, check=False)
    assert proc.returncode == 2
    assert "views" in proc.stderr and "Traceback" not in proc.stderr


def test_board_squares_are_parsed_strictly():
    assert parse_squares("7x5") == (7, 5)
    for bad in ("7", "7x", "2x5", "axb"):
        with pytest.raises(ConfigError):
            parse_squares(bad)

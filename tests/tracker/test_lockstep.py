"""The --hil --camera image path without processes: the world's camera renders a step,
JPEG over the wire type, the tracker's per-image step reads it, the camera scores it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from agents.messages import CameraImage, Pose, Target
from hil.camera import Camera
from tracker import render
from tracker.calibrate import load_calibration
from tracker.core import TrackerCore
from world.scenario import load_scenario
from world.sim import make_arena

ROOT = Path(__file__).resolve().parents[2]
PAPER_1 = ROOT / "scenarios" / "paper-1-one-target.toml"


def _poses(k: int) -> tuple[Pose, ...]:
    """Six robots spread over the arena, turning: step k's truth."""
    return tuple(Pose(i, 25.0 + 30 * i + 0.5 * k, 30.0 + 15 * i, 0.4 * i + 0.05 * k, 0.04 * k) for i in range(6))


def _images(out: Path, steps: int) -> list[bytes]:
    cam = Camera(out, load_scenario(PAPER_1))
    return [cam.image(k, 0.04 * k, _poses(k)).encode() for k in range(steps)]


def test_rendered_steps_are_tracked_to_the_millimetre_under_the_step_numbers(tmp_path: Path):
    sc = load_scenario(PAPER_1)
    cam = Camera(tmp_path, sc)
    core = TrackerCore(cam.arena, load_calibration(tmp_path / "camera.toml"), epoch=1)
    home = make_arena(sc).poses()  # the start: six robots packed in the home corner
    for k in range(8):
        truth = home if k == 0 else _poses(k)
        msg = CameraImage.decode(cam.image(k + 100, 0.04 * k, truth).encode())
        img = cv2.imdecode(np.frombuffer(msg.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        seen = core.step(img, msg.stamp, msg.seq)
        assert seen.frame.seq == k + 100 and seen.frame.stamp == msg.stamp  # the world's step, its clock
        cam.score(msg.seq, seen.frame)
    f = cam.figures(core.stats().figures)
    assert f["frames"] == 8 and f["frames_missing"] == 0
    assert f["detection_rate"] >= 47 / 48, f
    assert f["pose_error_mm"]["p95"] <= 2.0, f
    assert f["jpeg_bytes_max"] < 900_000  # under the bus's 1 MB message limit, with room


def test_a_missing_frame_counts_and_an_unseen_robot_is_a_miss(tmp_path: Path):
    cam = Camera(tmp_path, load_scenario(PAPER_1))
    cam.image(0, 0.0, _poses(0))
    cam.score(0, None)
    img = cam.image(1, 0.04, _poses(1))
    core = TrackerCore(cam.arena, load_calibration(tmp_path / "camera.toml"), epoch=1)
    blank = np.zeros((1200, 1600), np.uint8)  # the lens covered: nothing found
    assert img.seq == 1
    cam.score(1, core.step(blank, 0.04, 1).frame)
    f = cam.figures({})
    assert f["frames_missing"] == 1 and f["detection_rate"] == 0.0 and f["pose_error_mm"]["p95"] is None


def test_the_same_seed_renders_the_same_images(tmp_path: Path):
    a, b = _images(tmp_path / "a", 3), _images(tmp_path / "b", 3)
    assert a == b
    assert (tmp_path / "a" / "camera.toml").read_bytes() == (tmp_path / "b" / "camera.toml").read_bytes()
    sc = replace(load_scenario(PAPER_1), seed=2)
    assert Camera(tmp_path / "c", sc).image(0, 0.0, _poses(0)).jpeg != CameraImage.decode(a[0]).jpeg


def test_rendering_only_around_the_robots_gives_the_full_render(tmp_path: Path):
    cam = Camera(tmp_path, load_scenario(PAPER_1))
    quiet = render.Renderer(cam.arena, cam.rig, np.random.default_rng(1), noise=0.0)
    truth = [render.RobotTruth(p.robot, p.x, p.y, p.theta) for p in _poses(3)]
    truth[0] = render.RobotTruth(0, 1.0, 2.0, 0.3)  # half over the wall, where the lens bends most
    full = quiet.render(truth, np.random.default_rng(2)).astype(int)
    fast = quiet.render_robots(truth, np.random.default_rng(2)).astype(int)
    assert np.abs(full - fast).max() <= 1  # float rounding only
    assert np.abs(full - quiet.render([], np.random.default_rng(2)).astype(int)).max() > 100  # robots drawn


def test_a_moving_target_is_published_where_the_camera_sees_its_marker(tmp_path: Path):
    """paper-5's target moves: its rig gives it a floor marker, the world renders it where the
    target is now, and the tracker publishes that position (not the arena file's start)."""
    sc = load_scenario(ROOT / "scenarios" / "paper-5-moving-target.toml")
    cam = Camera(tmp_path, sc)
    assert cam.arena.target_markers == (4,)
    core = TrackerCore(cam.arena, load_calibration(tmp_path / "camera.toml"), epoch=1)
    start = sc.targets[0]
    for k, (x, y) in enumerate([(start.x, start.y), (120.0, 125.0), (60.0, 100.0)]):
        moved = (Target(0, x, y, start.radius),)
        msg = cam.image(k, 0.04 * k, _poses(k), moved)
        img = cv2.imdecode(np.frombuffer(msg.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        frame = core.step(img, msg.stamp, msg.seq).frame
        cam.score(k, frame)
        (got,) = frame.targets
        assert abs(got.x - x) < 0.2 and abs(got.y - y) < 0.2 and got.radius == start.radius, (got, x, y)
    f = cam.figures({})
    assert f["target_error_mm"]["max"] <= 2.0 and f["detection_rate"] >= 17 / 18, f
    # Paper-1's target stands still: no marker, the file's position, as before.
    assert Camera(tmp_path / "p1", load_scenario(PAPER_1)).arena.target_markers == ()

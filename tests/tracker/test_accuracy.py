"""Accuracy on synthetic 1080p frames with known ground truth (issue 6, test 1).

Pinhole camera 2.3-2.7 m up with 2-8 deg tilt, lens distortion, uneven light,
Gaussian blur of sigma 0.5-1 px (a focused camera), sensor noise, some JPEG; 4 cm
robot markers 8 cm above the floor. Softer images than that cost detections, not
accuracy: at sigma 1.1 px with JPEG one rig in six lost ~25 % of its markers.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from trackerkit import HD, arena

from tracker import geometry as g
from tracker import render
from tracker.detect import Detector
from tracker.locate import Locator


def run_trials(height: float, seed: int, rigs: int = 6, frames: int = 6,
               calibrated: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    a = arena(height)
    rng = np.random.default_rng(seed)
    detector = Detector(a.dictionary)
    found, total, pos, head = 0, 0, [], []
    for k in range(rigs):
        rig = render.random_rig(a, HD, rng)
        ren = render.Renderer(a, rig, rng, blur=rng.uniform(0.5, 1.0), noise=rng.uniform(2, 5),
                              jpeg=90 if k % 2 else None)
        locator = Locator(a, rig.intrinsics if calibrated else None)
        for _ in range(frames):
            truth = render.random_robots(a, rng)
            img = ren.render(truth, rng)
            got = locator.locate(detector.detect(img), HD).robots
            for r in truth:
                total += 1
                if r.robot in got:
                    found += 1
                    x, y, th = got[r.robot]
                    pos.append(10 * math.hypot(x - r.x, y - r.y))  # mm
                    head.append(abs(math.degrees(g.wrap_angle(th - r.theta))))
    return found / total, np.array(pos), np.array(head)


@pytest.mark.parametrize("height", [8.0, 5.0, 0.0])
def test_accuracy_meets_the_bar_with_raised_markers(height):
    detected, pos, head = run_trials(height, seed=600 + int(height))
    p95, h95 = np.percentile(pos, 95), np.percentile(head, 95)
    print(f"height {height} cm: detected {100 * detected:.1f} %, position p95 {p95:.2f} mm, "
          f"median {np.median(pos):.2f} mm, heading p95 {h95:.2f} deg")
    assert detected >= 0.98
    assert p95 <= 1.0
    assert h95 <= 2.0


def test_a_floor_homography_would_miss_by_centimetres():
    """Why the height correction exists: mapping 8 cm-high markers through the floor
    plane puts them 2-4 cm off; through their own plane, well under a millimetre."""
    a = arena(8.0)
    rng = np.random.default_rng(61)
    rig = render.random_rig(a, HD, rng, tilt_deg=(6.0, 8.0))
    truth = render.random_robots(a, rng)
    floor, own = [], []
    for r in truth:
        pix = g.project(rig.intrinsics, rig.pose, g.marker_corners(r.x, r.y, a.robot_size, r.theta, 8.0))
        n = g.normalise(rig.intrinsics, pix)
        for z, out in ((0.0, floor), (8.0, own)):
            x, y, _ = g.marker_pose(g.rays_to_plane(rig.pose, n, z))
            out.append(math.hypot(x - r.x, y - r.y))
    assert max(floor) > 1.0  # cm
    assert max(own) < 1e-6


def test_uncalibrated_camera_still_tracks_within_a_few_millimetres():
    """No calibration file: the focal length comes from one view of the fixed markers and
    distortion is ignored, so the figure is looser; calibrate for the 1 mm bar."""
    a = arena(8.0)
    rng = np.random.default_rng(62)
    detector = Detector(a.dictionary)
    errs = []
    for _ in range(3):
        rig = render.random_rig(a, HD, rng, distortion=False, tilt_deg=(5.0, 8.0))
        ren = render.Renderer(a, rig, rng)
        locator = Locator(a, None)
        for _ in range(2):
            truth = render.random_robots(a, rng)
            got = locator.locate(detector.detect(ren.render(truth, rng)), HD).robots
            errs += [10 * math.hypot(got[r.robot][0] - r.x, got[r.robot][1] - r.y) for r in truth if r.robot in got]
    print(f"uncalibrated: position p95 {np.percentile(errs, 95):.2f} mm over {len(errs)}")
    assert len(errs) >= 30
    assert np.percentile(errs, 95) <= 10.0


def test_intrinsics_scale_to_another_resolution():
    k = np.array([[1400.0, 0, 959.5], [0, 1400.0, 539.5], [0, 0, 1]])
    intr = g.Intrinsics(k, np.zeros(5), HD)
    half = intr.scaled((960, 540))
    assert half.matrix[0, 0] == pytest.approx(700.0)
    assert half.matrix[0, 2] == pytest.approx(479.5)
    with pytest.raises(ValueError, match="aspect ratio"):
        intr.scaled((640, 480))
    assert replace(intr).scaled(HD) is not None

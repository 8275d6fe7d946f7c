"""The arena file's errors, and the pose book's honest ageing, without a camera."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from trackerkit import DEPLOY_ARENA, arena

from agents.config import ConfigError, ZenohConfig, load_agent_config
from tracker import geometry as g
from tracker.arena import load_arena
from tracker.detect import Detection
from tracker.locate import Locator, PoseBook


def test_the_deployed_arena_file_is_also_an_agent_site_file():
    a = load_arena(DEPLOY_ARENA)
    assert a.robots == 6 and len(a.corners) == 4 and a.robot_height == 8.0
    agent = load_agent_config(DEPLOY_ARENA, 5, ZenohConfig())
    assert agent.limits == a.limits


@pytest.mark.parametrize(("edit", "needle"), [
    (("markers = [10, 11, 12, 13, 14, 15]", "markers = [10, 10, 12, 13, 14, 15]"), "robots.markers: two robots"),
    (("markers = [10, 11, 12, 13, 14, 15]", "markers = [10, 11, 12, 13, 14, 99]"), "robots.markers[5]"),
    (("markers = [10, 11, 12, 13, 14, 15]", "markers = [1, 11, 12, 13, 14, 15]"), "also fixed corner markers"),
    (("count = 6", "count = 5"), "robots.count"),
    (('dictionary = "DICT_4X4_50"', 'dictionary = "DICT_NOPE"'), "markers.dictionary"),
    (("size = 4.0 ", "size = -4.0 "), "robots.size"),
    (("x = 160.0", "x = 260.0"), "targets[0].x"),
    (("drop_after = 2.0", "drop_afte = 2.0"), "tracker.drop_afte: unknown key"),
    (("[arena]", "[arena\n"), "not valid TOML"),
    (("id = 1\n", "id = 60\n"), "corners.markers[1].id: marker id 60 is not in 0..49"),
    (("width = 200.0", "width = 200.0\ndepth = 1.0"), "arena.depth: unknown key"),
    (("\n[arena]\n", "\n[controller]\nw = 2.0\n[arena]\n"), "controller.w: must be <= 1.5"),  # the agents' keys
])
def test_bad_arena_files_name_the_key_and_the_reason(tmp_path, edit, needle):
    p = tmp_path / "arena.toml"
    text = DEPLOY_ARENA.read_text()
    assert edit[0] in text
    p.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError, match=None) as err:
        load_arena(p)
    assert needle in str(err.value) and str(p) in str(err.value)


def test_unseen_robots_age_then_leave_the_frames():
    a = replace(arena(), drop_after=0.5)
    book = PoseBook(a)
    f0 = book.frame(0.0, {0: (10.0, 20.0, 0.1), 1: (50.0, 60.0, 0.2)})
    assert [p.robot for p in f0.poses] == [0, 1] and all(p.stamp == 0.0 for p in f0.poses)
    f1 = book.frame(0.3, {1: (51.0, 60.0, 0.2)})
    p0 = f1.pose(0)
    assert p0 is not None and p0.stamp == 0.0 and (p0.x, p0.y) == (10.0, 20.0)  # ageing, not re-seen
    f2 = book.frame(0.6, {1: (52.0, 60.0, 0.2)})
    assert f2.pose(0) is None and f2.pose(1) is not None
    assert [f0.seq, f1.seq, f2.seq] == [0, 1, 2] and f2.targets == a.targets


def test_locator_rejects_duplicates_and_markers_outside_the_arena():
    a = arena(8.0)
    intr = g.Intrinsics(np.array([[1400.0, 0, 959.5], [0, 1400.0, 539.5], [0, 0, 1]]), np.zeros(5), (1920, 1080))
    cam = g.CameraPose.look_at(np.array([100.0, 75.0, 250.0]), np.array([100.0, 75.0, 0.0]))
    fixed = [Detection(c.id, g.project(intr, cam, g.marker_corners(c.x, c.y, a.corner_size, c.heading)))
             for c in a.corners]

    def robot(marker: int, x: float, y: float) -> Detection:
        return Detection(marker, g.project(intr, cam, g.marker_corners(x, y, a.robot_size, 0.3, a.robot_height)))

    loc = Locator(a, intr)
    got = loc.locate([*fixed, robot(10, 40, 50), robot(11, 80, 50), robot(11, 90, 60), robot(12, 300, 50)],
                     intr.size)
    assert set(got.robots) == {0} and got.rejected == 3
    assert got.robots[0] == pytest.approx((40.0, 50.0, 0.3), abs=1e-6)
    # Without the fixed markers the last camera pose still places robots.
    again = loc.locate([robot(10, 41, 50)], intr.size)
    assert again.robots[0][0] == pytest.approx(41.0, abs=1e-6)
    assert Locator(a, intr).locate([robot(10, 41, 50)], intr.size).camera is None


def test_a_lens_too_distorted_to_place_says_calibrate():
    # Every fixed marker found, through a strongly barrel-distorted lens, with no calibration:
    # the estimated pinhole model cannot fit the corners (issue 14, item 13).
    a = arena(8.0)
    k = np.array([[1400.0, 0, 959.5], [0, 1400.0, 539.5], [0, 0, 1]])
    bent = g.Intrinsics(k, np.array([-0.45, 0.25, 0.0, 0.0, 0.0]), (1920, 1080))
    cam = g.CameraPose.look_at(np.array([100.0, 75.0, 250.0]), np.array([100.0, 75.0, 0.0]))
    fixed = [Detection(c.id, g.project(bent, cam, g.marker_corners(c.x, c.y, a.corner_size, c.heading)))
             for c in a.corners]
    got = Locator(a, None).locate(fixed, bent.size)
    assert got.camera is None
    assert got.camera_rms > 3.0
    assert f"all {len(a.corners)} fixed markers" in got.trouble and "swarm tracker calibrate" in got.trouble
    # Too few markers is another trouble, and says so.
    few = Locator(a, None).locate(fixed[:1], bent.size)
    assert few.camera is None and f"1 of {len(a.corners)} fixed markers" in few.trouble

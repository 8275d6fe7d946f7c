"""A recorded video read back through `swarm tracker --camera FILE` (issue 6, test 2),
honest ageing of robots not seen, previews, and clear errors for bad inputs."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import cv2
import pytest
from trackerkit import arena, arena_file, calibration_file, write_video

from swarm.launch import free_port, swarm_cmd

FRAMES = 30
HIDDEN_ROBOT = 5
HIDDEN_FROM = 10  # robot 5 leaves the picture at frame 10 and never returns
FPS = 25.0
DROP_AFTER = 0.4  # s: 10 frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("video")
    video = tmp / "arena.avi"
    rig, truth = write_video(video, arena(), FRAMES, seed=66,
                             hidden=lambda k, r: r == HIDDEN_ROBOT and k >= HIDDEN_FROM, fps=FPS)
    return video, rig, truth


def tracker_cmd(video: Path, tmp: Path, *extra: str) -> list[str]:
    return swarm_cmd("tracker", "--camera", str(video), "--arena", str(arena_file(tmp, DROP_AFTER)),
                     "--listen", f"tcp/127.0.0.1:{free_port()}", *extra)


def test_video_file_poses_match_ground_truth_and_unseen_robots_age(recording, tmp_path):
    video, rig, truth = recording
    dump, preview, annotated = tmp_path / "poses.jsonl", tmp_path / "preview.png", tmp_path / "seen.avi"
    proc = subprocess.run(tracker_cmd(video, tmp_path, "--calibration", str(calibration_file(tmp_path, rig.intrinsics)),
                                      "--dump", str(dump), "--preview", str(preview),
                                      "--video-out", str(annotated), "--no-pace"),
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in dump.read_text().splitlines()]
    by_frame: dict[int, dict[int, dict]] = {}
    for r in rows:
        by_frame.setdefault(r["seq"], {})[r["robot"]] = r
    assert sorted(by_frame) == list(range(FRAMES))
    errs, seen, expected = [], 0, 0
    for k, shown in enumerate(truth):
        assert by_frame[k][0]["frame_stamp"] == pytest.approx(k / FPS)
        for t in shown:
            expected += 1
            p = by_frame[k].get(t.robot)
            if p is not None and p["seen"]:
                seen += 1
                errs.append(10 * math.hypot(p["x"] - t.x, p["y"] - t.y))
    errs.sort()
    print(f"video: seen {100 * seen / expected:.1f} %, position p95 {errs[int(0.95 * (len(errs) - 1))]:.2f} mm")
    assert seen / expected >= 0.98
    assert errs[int(0.95 * (len(errs) - 1))] <= 1.5  # mm; MJPG costs a little over the raw frames
    # The hidden robot keeps its last pose with its old stamp, then leaves the frames.
    last_seen = (HIDDEN_FROM - 1) / FPS
    for k in range(HIDDEN_FROM, FRAMES):
        p = by_frame[k].get(HIDDEN_ROBOT)
        age = k / FPS - last_seen
        if age < DROP_AFTER - 1e-6:
            assert p is not None and not p["seen"] and p["stamp"] == pytest.approx(last_seen), k
        elif age > DROP_AFTER + 1e-6:  # exactly at the limit either way is fine
            assert p is None, k
    img = cv2.imread(str(preview))
    assert img is not None and img.shape == (1080, 1920, 3)
    cap = cv2.VideoCapture(str(annotated))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == FRAMES
    cap.release()


@pytest.mark.parametrize("what", ["no camera", "no file", "bad video", "bad arena", "no arena", "bad calibration"])
def test_bad_inputs_exit_2_with_a_clear_message_and_no_traceback(tmp_path, what):
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all" * 100)
    bad_arena = tmp_path / "bad.toml"
    bad_arena.write_text((Path(arena_file(tmp_path)).read_text()).replace("markers = [10, 11", "markers = [0, 11"))
    bad_cal = tmp_path / "cal.toml"
    bad_cal.write_text("[camera]\nwidth = 1920\nheight = 1080\nfx = 1000.0\n")
    good = str(arena_file(tmp_path))
    argv, needle = {
        "no camera": (["--camera", "7", "--arena", good], "camera 7"),
        "no file": (["--camera", str(tmp_path / "missing.avi"), "--arena", good], "missing.avi: no such file"),
        "bad video": (["--camera", str(junk), "--arena", good], "junk.avi"),
        "bad arena": (["--camera", "7", "--arena", str(bad_arena)], "robots.markers"),
        "no arena": (["--camera", "7", "--arena", str(tmp_path / "none.toml")], "none.toml: no such file"),
        "bad calibration": (["--camera", "7", "--arena", good, "--calibration", str(bad_cal)], "camera.fy"),
    }[what]
    proc = subprocess.run(swarm_cmd("tracker", *argv), capture_output=True, text=True, timeout=30, check=False)
    assert proc.returncode == 2, proc.stderr
    assert needle in proc.stderr
    assert "Traceback" not in proc.stderr

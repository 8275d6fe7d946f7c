"""Shared pieces of the tracker tests: a test arena, synthetic rigs and videos."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from tracker import geometry as g
from tracker import render
from tracker.arena import ArenaConfig, load_arena
from tracker.calibrate import BoardSpec, save_calibration

ROOT = Path(__file__).resolve().parents[2]
DEPLOY_ARENA = ROOT / "deploy" / "arena.toml"
HD = (1920, 1080)


def arena_file(tmp: Path, drop_after: float = 0.4, height: float = 8.0) -> Path:
    """The deployed arena file with a short drop time and a chosen marker height."""
    text = DEPLOY_ARENA.read_text()
    text = text.replace("drop_after = 2.0", f"drop_after = {drop_after}")
    text = text.replace("height = 8.0 ", f"height = {height} ")
    p = tmp / "arena.toml"
    p.write_text(text)
    return p


def arena(height: float = 8.0) -> ArenaConfig:
    return replace(load_arena(DEPLOY_ARENA), robot_height=height)


def calibration_file(tmp: Path, intr: g.Intrinsics) -> Path:
    p = tmp / "camera.toml"
    save_calibration(p, intr, 0.0, 0, BoardSpec())
    return p


def walk(start: list[render.RobotTruth], k: int, a: ArenaConfig) -> list[render.RobotTruth]:
    """Robot i drives a slow circle: frame k's ground truth, deterministic."""
    out = []
    for r in start:
        phase = 0.05 * k + r.robot
        x = min(max(r.x + 3 * math.cos(phase), 10.0), a.width - 10)
        y = min(max(r.y + 3 * math.sin(phase), 10.0), a.height - 10)
        out.append(render.RobotTruth(r.robot, x, y, g.wrap_angle(r.theta + 0.03 * k)))
    return out


def write_video(path: Path, a: ArenaConfig, frames: int, seed: int, hidden: Callable[[int, int], bool],
                fps: float = 25.0) -> tuple[render.Rig, list[list[render.RobotTruth]]]:
    """An MJPG .avi of robots walking, robot r left out of frame k when hidden(k, r);
    returns the rig and each frame's ground truth (visible robots only)."""
    rng = np.random.default_rng(seed)
    rig = render.random_rig(a, HD, rng)
    ren = render.Renderer(a, rig, rng)
    start = render.random_robots(a, rng, spacing=20.0, margin=15.0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, HD)
    assert writer.isOpened()
    truth = []
    try:
        for k in range(frames):
            shown = [r for r in walk(start, k, a) if not hidden(k, r.robot)]
            writer.write(ren.render(shown, rng))
            truth.append(shown)
    finally:
        writer.release()
    return rig, truth



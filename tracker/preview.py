"""What the tracker saw, drawn over the camera image for a person to check."""

from __future__ import annotations

import math

import cv2
import numpy as np

from tracker import geometry as g
from tracker.arena import ArenaConfig
from tracker.detect import Detection
from tracker.locate import Located

ARENA_COLOUR = (0, 200, 255)  # BGR
TARGET_COLOUR = (255, 160, 0)
ROBOT_COLOUR = (0, 255, 0)
FIXED_COLOUR = (255, 0, 255)


def _polyline(img: np.ndarray, intr: g.Intrinsics, cam: g.CameraPose, pts: np.ndarray,
              colour: tuple[int, int, int], closed: bool = True) -> None:
    pix = g.project(intr, cam, pts)
    cv2.polylines(img, [np.round(pix).astype(np.int32).reshape(-1, 1, 2)], closed, colour, 2, cv2.LINE_AA)


def annotate(image: np.ndarray, arena: ArenaConfig, intr: g.Intrinsics | None, located: Located,
             detections: list[Detection], stamp: float) -> np.ndarray:
    out = image.copy()
    robot_of = arena.robot_of()
    fixed = {c.id for c in arena.corners}
    for d in detections:
        colour = ROBOT_COLOUR if d.id in robot_of else FIXED_COLOUR if d.id in fixed else (0, 0, 255)
        cv2.polylines(out, [np.round(d.corners).astype(np.int32).reshape(-1, 1, 2)], True, colour, 1,
                      cv2.LINE_AA)
    cam = located.camera
    if cam is not None and intr is not None:
        # Edges sampled densely so lens distortion bends them as it bends the image.
        s = np.linspace(0, 1, 40)
        w, h = arena.width, arena.height
        edge = np.concatenate([np.column_stack([s * w, 0 * s]), np.column_stack([w + 0 * s, s * h]),
                               np.column_stack([(1 - s) * w, h + 0 * s]), np.column_stack([0 * s, (1 - s) * h])])
        _polyline(out, intr, cam, np.column_stack([edge, np.zeros(len(edge))]), ARENA_COLOUR)
        a = np.linspace(0, 2 * math.pi, 60)
        for t in arena.targets:
            circle = np.column_stack([t.x + t.radius * np.cos(a), t.y + t.radius * np.sin(a), 0 * a])
            _polyline(out, intr, cam, circle, TARGET_COLOUR)
        z = arena.robot_height
        for robot, (x, y, th) in located.robots.items():
            tip = (x + 6 * math.cos(th), y + 6 * math.sin(th))
            c, p = g.project(intr, cam, np.array([[x, y, z], [tip[0], tip[1], z]]))
            cv2.arrowedLine(out, tuple(int(v) for v in np.round(c)), tuple(int(v) for v in np.round(p)),
                            ROBOT_COLOUR, 2, cv2.LINE_AA, tipLength=0.3)
            cv2.putText(out, f"{robot}", (int(c[0]) + 12, int(c[1]) - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.8,
                        ROBOT_COLOUR, 2, cv2.LINE_AA)
    status = (f"t={stamp:.2f}s robots {len(located.robots)}/{arena.robots}"
              + ("" if cam is not None else "  NO ARENA FRAME (fixed markers not seen)"))
    cv2.putText(out, status, (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    return out

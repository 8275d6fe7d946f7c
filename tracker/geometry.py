"""Pure geometry of an overhead camera: no capture, no network.

Frames. The arena frame has x along the width, y along the height (both cm, on
the floor) and z up. A marker's *heading* is the direction its top edge faces
(from its centre towards the midpoint of the edge between ArUco corners 0 and
1); its corners, in ArUco order, are top-left, top-right, bottom-right,
bottom-left as printed.

Why not a floor homography: robot-top markers sit 5-8 cm above the floor, and a
homography fitted to floor markers then puts them 2-4 cm off (PLATFORM.md). We
solve the camera pose from the fixed corner markers once per frame (solvePnP
with the intrinsics), then intersect each robot-marker corner's viewing ray
with the plane at the robot markers' height. That is exact for a flat marker
at a known height and better conditioned than a per-marker solvePnP, whose
depth from a 20-pixel square is poor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from agents.laws import wrap

# cv2's stubs type arrays loosely (Mat | ndarray of any dtype); float64 arrays in practice.
F64 = NDArray[Any]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera matrix and OpenCV distortion coefficients for one image size (w, h)."""

    matrix: F64
    dist: F64
    size: tuple[int, int]

    @classmethod
    def guess(cls, size: tuple[int, int]) -> Intrinsics:
        """A starting point for an uncalibrated camera: principal point at the centre, no distortion."""
        w, h = size
        f = 0.8 * w
        return cls(np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]]), np.zeros(5), size)

    def scaled(self, size: tuple[int, int]) -> Intrinsics:
        """The same lens at another resolution of the same sensor (same aspect ratio)."""
        if size == self.size:
            return self
        sx, sy = size[0] / self.size[0], size[1] / self.size[1]
        if abs(sx - sy) > 0.01 * sx:
            raise ValueError(f"calibrated at {self.size[0]}x{self.size[1]}, frames are {size[0]}x{size[1]}: "
                             "a different aspect ratio needs its own calibration")
        m = self.matrix.copy()
        m[0, :] *= sx
        m[1, :] *= sy
        # Pixel centres sit at integers: the scaled principal point shifts by half a pixel.
        m[0, 2] = (self.matrix[0, 2] + 0.5) * sx - 0.5
        m[1, 2] = (self.matrix[1, 2] + 0.5) * sy - 0.5
        return Intrinsics(m, self.dist, size)


@dataclass(frozen=True)
class CameraPose:
    """Arena -> camera: x_cam = R @ x_arena + t (cm)."""

    rotation: F64
    translation: F64

    @property
    def centre(self) -> F64:
        return -self.rotation.T @ self.translation

    @property
    def rvec(self) -> F64:
        r, _ = cv2.Rodrigues(self.rotation)
        return r.reshape(3)

    @classmethod
    def from_rvec(cls, rvec: F64, tvec: F64) -> CameraPose:
        r, _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))
        return cls(r, np.asarray(tvec, np.float64).reshape(3))

    @classmethod
    def look_at(cls, eye: F64, target: F64, yaw: float = 0.0) -> CameraPose:
        """A camera at `eye` looking at `target`, its image x axis as close as it gets to the
        arena direction `yaw` (rad); yaw 0 shows the arena the right way up."""
        z = np.asarray(target, float) - np.asarray(eye, float)
        z /= np.linalg.norm(z)
        hint = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        x = hint - (hint @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        r = np.stack([x, y, z])
        return cls(r, -r @ np.asarray(eye, float))


def marker_corners(x: float, y: float, size: float, heading: float, z: float = 0.0) -> F64:
    """Arena coordinates (4, 3) of a square marker's corners in ArUco order."""
    up = np.array([math.cos(heading), math.sin(heading)]) * size / 2
    right = np.array([up[1], -up[0]])
    c = np.array([x, y])
    pts = [c + up - right, c + up + right, c - up + right, c - up - right]
    return np.array([[p[0], p[1], z] for p in pts])


def marker_pose(corners: F64) -> tuple[float, float, float]:
    """(x, y, heading) of a marker from its corners' arena (x, y) in ArUco order."""
    p = np.asarray(corners, float)[:, :2]
    centre = p.mean(axis=0)
    up = (p[0] + p[1] - p[2] - p[3]) / 2
    right = (p[1] + p[2] - p[0] - p[3]) / 2
    # Both edge pairs vote: right turned a quarter left is up.
    d = up + np.array([-right[1], right[0]])
    return float(centre[0]), float(centre[1]), math.atan2(d[1], d[0])


def project(intr: Intrinsics, pose: CameraPose, points: F64, distort: bool = True) -> F64:
    """Image pixels (N, 2) of arena points (N, 3)."""
    dist = intr.dist if distort else np.zeros(5)
    img, _ = cv2.projectPoints(np.asarray(points, np.float64).reshape(-1, 1, 3), pose.rvec,
                               pose.translation, intr.matrix, dist)
    return img.reshape(-1, 2)


def normalise(intr: Intrinsics, pixels: F64) -> F64:
    """Undistorted normalised image coordinates (N, 2) of pixels (N, 2)."""
    pts = np.asarray(pixels, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(pts, intr.matrix, intr.dist).reshape(-1, 2)


def rays_to_plane(pose: CameraPose, normalised: F64, z: float) -> F64:
    """Where the viewing rays through normalised image points meet the plane at height z:
    arena (x, y) as (N, 2)."""
    n = np.asarray(normalised, float).reshape(-1, 2)
    rays = np.column_stack([n, np.ones(len(n))]) @ pose.rotation  # R.T @ ray, row-wise
    c = pose.centre
    s = (z - c[2]) / rays[:, 2]
    return (c[None, :2] + s[:, None] * rays[:, :2]).astype(np.float64)


def solve_camera(intr: Intrinsics, pixels: F64, arena: F64,
                 guess: CameraPose | None = None) -> tuple[CameraPose, float]:
    """Camera pose from >= 4 coplanar or general arena points and their pixels, and the
    reprojection rms (px)."""
    obj = np.asarray(arena, np.float64).reshape(-1, 1, 3)
    img = np.asarray(pixels, np.float64).reshape(-1, 1, 2)
    if guess is not None:
        rvec, tvec = guess.rvec.reshape(3, 1).copy(), guess.translation.reshape(3, 1).copy()
    else:
        planar = np.ptp(obj[:, 0, 2]) < 1e-9
        flag = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_SQPNP
        ok, rvec, tvec = cv2.solvePnP(obj, img, intr.matrix, intr.dist, flags=flag)
        if not ok:
            raise ValueError("solvePnP found no camera pose")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, intr.matrix, intr.dist, rvec, tvec)
    pose = CameraPose.from_rvec(rvec, tvec)
    err = project(intr, pose, obj.reshape(-1, 3)) - img.reshape(-1, 2)
    return pose, float(np.sqrt((err**2).sum(axis=1).mean()))


def estimate_intrinsics(size: tuple[int, int], pixels: F64, arena: F64) -> Intrinsics:
    """Focal length from one view of coplanar points (principal point at the centre, square
    pixels, no distortion): a fallback when the camera was never calibrated. One view
    fixes the focal length only as well as the view is tilted; calibrate for real work."""
    guess = Intrinsics.guess(size)
    obj = [np.asarray(arena, np.float32).reshape(-1, 3)]
    img = [np.asarray(pixels, np.float32).reshape(-1, 2)]
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
             | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    _, m, _, _, _ = cv2.calibrateCamera(obj, img, size, guess.matrix.copy(), np.zeros(5), flags=flags)
    return Intrinsics(np.asarray(m, np.float64), np.zeros(5), size)


wrap_angle = wrap  # one definition, agents.laws

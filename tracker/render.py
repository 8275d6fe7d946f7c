"""Synthetic overhead frames with known ground truth, for tests and the benchmark.

A pinhole camera (with lens distortion) above the arena; every flat thing
(floor, fixed markers, robot tops at their height, a ChArUco board) is warped
in through the homography of its own plane, then the image gets uneven light,
distortion, blur and sensor noise. Every random draw comes from the caller's
generator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RectBivariateSpline

from agents.const import ROBOT_DIAMETER
from tracker import geometry as g
from tracker.arena import ArenaConfig
from tracker.detect import dictionary

Image = NDArray[np.uint8]
# cv2's stubs type every array loosely; these modules pass float32 images around.
Floats = NDArray[Any]
POOL_PAD = 64  # px: a pooled noise field is this much larger than the image each way


@dataclass(frozen=True)
class Rig:
    intrinsics: g.Intrinsics
    pose: g.CameraPose


@dataclass(frozen=True)
class RobotTruth:
    robot: int
    x: float  # cm, marker centre
    y: float  # cm
    theta: float  # rad, robot heading


def random_rig(arena: ArenaConfig, size: tuple[int, int], rng: np.random.Generator,
               height: tuple[float, float] = (230.0, 270.0), tilt_deg: tuple[float, float] = (2.0, 8.0),
               distortion: bool = True) -> Rig:
    """A camera 2.3-2.7 m up, tilted a few degrees, turned a little, looking at the arena centre."""
    w, h = size
    f = 0.72 * w * rng.uniform(0.97, 1.03)  # ~67 deg horizontal field: the arena and its markers fit
    k = np.array([[f, 0, (w - 1) / 2 + rng.uniform(-10, 10)], [0, f, (h - 1) / 2 + rng.uniform(-10, 10)],
                  [0, 0, 1]])
    dist = (np.array([rng.uniform(-0.12, -0.05), rng.uniform(0.0, 0.05), 0.0, 0.0, 0.0])
            if distortion else np.zeros(5))
    z = rng.uniform(*height)
    tilt = math.radians(rng.uniform(*tilt_deg))
    az = rng.uniform(0, 2 * math.pi)
    centre = np.array([arena.width / 2, arena.height / 2, 0.0])
    eye = centre + np.array([z * math.tan(tilt) * math.cos(az), z * math.tan(tilt) * math.sin(az), z])
    pose = g.CameraPose.look_at(eye, centre + np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), 0]),
                                yaw=math.radians(rng.uniform(-4, 4)))
    return Rig(g.Intrinsics(k, dist, size), pose)


def random_robots(arena: ArenaConfig, rng: np.random.Generator, spacing: float = 12.0,
                  margin: float = 10.0) -> list[RobotTruth]:
    """Every robot somewhere on the floor, apart from each other and clear of the fixed markers."""
    out: list[RobotTruth] = []
    keep_out = [(c.x, c.y) for c in arena.corners]
    while len(out) < arena.robots:
        x = rng.uniform(margin, arena.width - margin)
        y = rng.uniform(margin, arena.height - margin)
        theta = rng.uniform(-math.pi, math.pi)
        if all(math.hypot(x - r.x, y - r.y) >= spacing for r in out) and \
                all(math.hypot(x - cx, y - cy) >= arena.corner_size + spacing for cx, cy in keep_out):
            out.append(RobotTruth(len(out), x, y, theta))
    return out


def _plane_homography(rig: Rig, z: float) -> Floats:
    """Arena (x, y) on the plane at height z -> ideal (undistorted) pixels."""
    r, t = rig.pose.rotation, rig.pose.translation
    return rig.intrinsics.matrix @ np.column_stack([r[:, 0], r[:, 1], r[:, 2] * z + t])


def _paste(canvas: Floats, tex: Floats, mask: Floats,
           dst: Floats) -> None:
    """Warp `tex` so its outer corners (TL, TR, BR, BL) land on pixels `dst`, blending by `mask`."""
    h, w = tex.shape
    x0, y0 = np.floor(dst.min(axis=0)).astype(int) - 2
    x1, y1 = np.ceil(dst.max(axis=0)).astype(int) + 2
    ch, cw = canvas.shape
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, cw), min(y1, ch)
    if x1 <= x0 or y1 <= y0:
        return
    # Pixel centres sit at integers, so a texture's outer edges are at -0.5 and size-0.5.
    src = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]], np.float32)
    hm = cv2.getPerspectiveTransform(src, (dst - [x0, y0]).astype(np.float32))
    size = (int(x1 - x0), int(y1 - y0))
    warped = cv2.warpPerspective(tex, hm, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    alpha = cv2.warpPerspective(mask, hm, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    roi = canvas[y0:y1, x0:x1]
    roi += alpha * (warped - roi)


def _marker_tile(dict_name: str, marker_id: int, cell: int, pad_cells: float,
                 disc: bool) -> tuple[Floats, Floats, float]:
    """A white tile (disc or square) with the marker centred on it, its mask, and the tile's
    side in marker-side units."""
    d = dictionary(dict_name)
    cells = d.markerSize + 2
    marker = cv2.aruco.generateImageMarker(d, marker_id, cells * cell, borderBits=1)
    pad = max(1, round(pad_cells * cell))
    side = cells * cell + 2 * pad
    tile = np.full((side, side), 245.0, np.float32)
    tile[pad:pad + cells * cell, pad:pad + cells * cell] = marker.astype(np.float32) * (230 / 255) + 12
    mask = np.ones((side, side), np.float32)
    if disc:
        yy, xx = np.mgrid[0:side, 0:side]
        r = (side - 1) / 2
        mask = np.clip(r + 0.5 - np.hypot(xx - r, yy - r), 0, 1).astype(np.float32)
    return tile, mask, side / (cells * cell)


MAP_STEP = 16  # px between the lens map's exact points; a cubic spline fills in the rest


def _lens_maps(intr: g.Intrinsics) -> tuple[Floats, Floats]:
    """For each distorted pixel, the ideal pixel it sees: cv2.initInverseRectificationMap's
    maps (to 0.0003 px), from the exact points on a MAP_STEP grid and a spline between them.
    The smooth lens needs no more; the per-pixel solve took 1-2 s per renderer."""
    w, h = intr.size
    xs, ys = np.arange(0, w + MAP_STEP, MAP_STEP, dtype=float), np.arange(0, h + MAP_STEP, MAP_STEP, dtype=float)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(grid, intr.matrix, intr.dist, None, intr.matrix).reshape(len(ys), len(xs), 2)
    px, py = np.arange(w, dtype=float), np.arange(h, dtype=float)
    mx, my = (RectBivariateSpline(ys, xs, ideal[..., i])(py, px).astype(np.float32) for i in (0, 1))
    return mx, my


class Renderer:
    """Frames of one arena seen by one rig. Costly set-up (floor, light, distortion maps)
    happens once."""

    def __init__(self, arena: ArenaConfig, rig: Rig, rng: np.random.Generator, blur: float = 0.8,
                 noise: float = 3.0, jpeg: int | None = None, noise_pool: bool = False) -> None:
        self.arena, self.rig, self.blur, self.noise, self.jpeg = arena, rig, blur, noise, jpeg
        w, h = rig.intrinsics.size
        intr = rig.intrinsics
        # Floor: mottled grey at 2 px/cm; the world beyond the arena is darker.
        ppc = 2.0
        fw, fh = int(arena.width * ppc), int(arena.height * ppc)
        blobs = cv2.resize(rng.uniform(-1, 1, (fh // 20 + 2, fw // 20 + 2)).astype(np.float32), (fw, fh),
                           interpolation=cv2.INTER_CUBIC)
        floor = (135 + 18 * blobs + rng.normal(0, 4, (fh, fw))).astype(np.float32)
        # Floor texture row 0 is the arena's far edge (y = height): images have y down.
        to_tex = np.array([[ppc, 0, -0.5], [0, -ppc, arena.height * ppc - 0.5], [0, 0, 1]])
        hm = _plane_homography(rig, 0.0) @ np.linalg.inv(to_tex)
        self.base = cv2.warpPerspective(floor, hm, (w, h), flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_CONSTANT, borderValue=70.0)
        f = intr.matrix[0, 0]
        centre_depth = float(np.linalg.norm(rig.pose.centre))
        self._cell = {size: max(2, math.ceil(size * f / centre_depth / (dictionary(arena.dictionary).markerSize + 2)))
                      for size in (arena.corner_size, arena.robot_size, arena.target_size)}
        for c in arena.corners:
            self._put(self.base, c.id, arena.corner_size, c.x, c.y, c.heading, arena.corner_height, 0.5,
                      disc=False)
        # Uneven light: a tilted gradient, a soft hot spot and vignetting, 0.55-1.2 of nominal.
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        gx, gy = rng.uniform(-0.25, 0.25, 2)
        spot = np.exp(-(((xx - rng.uniform(0, w)) ** 2 + (yy - rng.uniform(0, h)) ** 2) / (2 * (0.25 * w) ** 2)))
        vignette = 1 - 0.25 * (((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (w / 2)) ** 2)
        self.light = np.clip((0.85 + gx * (xx / w - 0.5) + gy * (yy / h - 0.5) + 0.25 * spot) * vignette,
                             0.5, 1.25).astype(np.float32)
        # noise_pool: each frame's sensor noise is a window of one larger field drawn once, at an
        # offset drawn per frame. Fresh normal draws for 1600x1200 took 26 ms a frame, more than
        # everything else a frame costs; a lockstep run renders one every step.
        self._pool: Floats | None = None
        if noise_pool:
            self._pool = rng.normal(0.0, noise, (h + POOL_PAD, w + POOL_PAD)).astype(np.float32)
        self._background: Floats | None = None  # render_robots: the floor and fixed markers through the optics
        self._maps: tuple[Floats, Floats] | None = None
        if np.any(intr.dist):
            self._maps = _lens_maps(intr)

    def _put(self, canvas: Floats, marker_id: int, size: float, x: float, y: float,
             heading: float, z: float, pad_cells: float, disc: bool) -> Floats:
        """Paste one marker tile; returns its outer corners in ideal (undistorted) pixels."""
        tile, mask, scale = _marker_tile(self.arena.dictionary, marker_id, self._cell[size], pad_cells, disc)
        corners = g.marker_corners(x, y, size * scale, heading, z)
        dst = cv2.perspectiveTransform(corners[:, :2].reshape(-1, 1, 2), _plane_homography(self.rig, z)).reshape(4, 2)
        _paste(canvas, tile, mask, dst)
        return dst

    def _robots(self, img: Floats, robots: list[RobotTruth]) -> list[Floats]:
        a = self.arena
        cells = dictionary(a.dictionary).markerSize + 2
        pad = (ROBOT_DIAMETER / a.robot_size - 1) * cells / 2  # the 7 cm robot top around the marker
        return [self._put(img, a.robot_markers[r.robot], a.robot_size, r.x, r.y, r.theta - a.heading_offset,
                          a.robot_height, pad, disc=True) for r in robots]

    def _targets(self, img: Floats, targets: Sequence[tuple[int, float, float]]) -> list[Floats]:
        """Target j's floor marker at (x, y), facing +y; under the robots, which may hide it."""
        a = self.arena
        return [self._put(img, a.target_markers[j], a.target_size, x, y, math.pi / 2, a.target_height, 0.5,
                          disc=False) for j, x, y in targets if j < len(a.target_markers)]

    def render(self, robots: list[RobotTruth], rng: np.random.Generator,
               targets: Sequence[tuple[int, float, float]] = ()) -> Image:
        img = self.base.copy()
        self._targets(img, targets)
        self._robots(img, robots)
        return self.finish(img, rng)

    def render_robots(self, robots: list[RobotTruth], rng: np.random.Generator,
                      targets: Sequence[tuple[int, float, float]] = ()) -> Image:
        """The same image as `render`, but light, lens and blur run only around each robot, over
        a background put through them once (the floor and fixed markers do not move): ~3x faster
        at 1600x1200, for a lockstep run that renders every step."""
        if self._background is None:
            self._background = self._optics(self.base)
        ideal = self.base.copy()
        quads = self._targets(ideal, targets) + self._robots(ideal, robots)
        lit = ideal * self.light
        img = self._background.copy()
        h, w = img.shape
        p = math.ceil(4 * self.blur) + 1  # the blur kernel's reach: pixels outside it are unchanged
        for quad in quads:
            x0, y0, x1, y1 = self._distorted_box(quad)
            # The box padded by the kernel's reach, blurred, and only its unpadded middle kept.
            bx0, by0, bx1, by1 = max(x0 - p, 0), max(y0 - p, 0), min(x1 + p, w), min(y1 + p, h)
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
            if x1 <= x0 or y1 <= y0:
                continue
            if self._maps is not None:
                roi = cv2.remap(lit, self._maps[0][by0:by1, bx0:bx1], self._maps[1][by0:by1, bx0:bx1],
                                cv2.INTER_LINEAR, borderValue=0.0)
            else:
                roi = lit[by0:by1, bx0:bx1]
            if self.blur > 0:
                roi = cv2.GaussianBlur(roi, (0, 0), self.blur)
            img[y0:y1, x0:x1] = roi[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0]
        return self._sensor(img, rng)

    def _distorted_box(self, quad: Floats) -> tuple[int, int, int, int]:
        """Where an ideal-pixel quad lands in the distorted image: a bounding box, with a margin."""
        intr = self.rig.intrinsics
        x0, y0 = quad.min(axis=0)
        x1, y1 = quad.max(axis=0)
        xs, ys = np.meshgrid(np.linspace(x0, x1, 3), np.linspace(y0, y1, 3))
        pts = np.stack([xs.ravel(), ys.ravel()], axis=1)
        if np.any(intr.dist):
            k = intr.matrix
            rays = np.column_stack([(pts[:, 0] - k[0, 2]) / k[0, 0], (pts[:, 1] - k[1, 2]) / k[1, 1],
                                    np.ones(len(pts))])
            pts, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, intr.dist)
            pts = pts.reshape(-1, 2)
        lo, hi = np.floor(pts.min(axis=0)).astype(int) - 3, np.ceil(pts.max(axis=0)).astype(int) + 3
        return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])

    def _optics(self, ideal: Floats) -> Floats:
        """Light, lens, blur: everything a frame goes through but the sensor noise."""
        img = ideal * self.light
        if self._maps is not None:
            img = cv2.remap(img, self._maps[0], self._maps[1], cv2.INTER_LINEAR, borderValue=0.0)
        if self.blur > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur)
        return img

    def finish(self, ideal: Floats, rng: np.random.Generator) -> Image:
        return self._sensor(self._optics(ideal), rng)

    def _sensor(self, img: Floats, rng: np.random.Generator) -> Image:
        if self._pool is not None:
            dy, dx = rng.integers(0, POOL_PAD, 2)
            img += self._pool[dy:dy + img.shape[0], dx:dx + img.shape[1]]
        else:
            img += rng.normal(0.0, self.noise, img.shape).astype(np.float32)
        out: Any = np.clip(img, 0, 255).astype(np.uint8)  # cv2 gives back its own loose array type
        if self.jpeg is not None:
            _, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg])
            out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        return cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)


def board_view(renderer: Renderer, board: cv2.aruco.CharucoBoard, pose: g.CameraPose,
               rng: np.random.Generator, px_per_square: int = 60) -> Image:
    """A ChArUco board (board coordinates: x right, y down, cm) held where `pose` puts it
    (board -> camera), over a plain background, through the renderer's lens and light."""
    cols, rows = board.getChessboardSize()
    sq = board.getSquareLength()
    tex = board.generateImage((cols * px_per_square, rows * px_per_square), marginSize=0).astype(np.float32)
    tex = tex * (230 / 255) + 12
    corners = np.array([[0, 0, 0], [cols * sq, 0, 0], [cols * sq, rows * sq, 0], [0, rows * sq, 0]], float)
    rig = renderer.rig
    dst = g.project(rig.intrinsics, pose, corners, distort=False)
    w, h = rig.intrinsics.size
    canvas = np.full((h, w), 90.0, np.float32)
    _paste(canvas, tex, np.ones_like(tex), dst)
    return renderer.finish(canvas, rng)

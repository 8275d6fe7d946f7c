"""`swarm tracker calibrate`: camera intrinsics and lens distortion from a ChArUco board.

Show the board to the camera (live or in a video file) at many places and
tilts, covering the image corners where distortion is largest. Frames are
taken at most every `every` frames when enough board corners are seen; the
result is written as TOML that `swarm tracker --calibration` reads.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from agents.bus import Stop
from agents.config import ConfigError, read_toml
from tracker import geometry as g
from tracker.detect import dictionary

log = logging.getLogger(__name__)

MIN_CORNERS = 12  # board corners a view needs to constrain distortion
MIN_VIEWS = 8


@dataclass(frozen=True)
class BoardSpec:
    squares: tuple[int, int] = (7, 5)  # columns, rows
    square: float = 3.0  # cm
    marker: float = 2.2  # cm
    dictionary: str = "DICT_5X5_100"

    def board(self) -> cv2.aruco.CharucoBoard:
        return cv2.aruco.CharucoBoard(self.squares, self.square, self.marker, dictionary(self.dictionary))


@dataclass(frozen=True)
class CalibrateConfig:
    camera: str
    out: Path
    board: BoardSpec = BoardSpec()
    views: int = 25  # views to collect before solving
    every: int = 5  # frames between views, so views differ


def parse_squares(text: str) -> tuple[int, int]:
    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--squares {text!r}: expected COLUMNSxROWS, e.g. 7x5") from None
    if c < 3 or r < 3:
        raise ConfigError(f"--squares {text!r}: a board needs at least 3x3 squares")
    return c, r


def save_calibration(path: Path, intr: g.Intrinsics, rms: float, views: int, board: BoardSpec) -> None:
    k, d = intr.matrix, intr.dist.reshape(-1)
    path.write_text(
        "# Camera intrinsics, written by `swarm tracker calibrate`; read by `swarm tracker --calibration`.\n"
        f"# ChArUco board {board.squares[0]}x{board.squares[1]}, squares {board.square} cm, "
        f"markers {board.marker} cm, {board.dictionary}; {views} views.\n"
        "[camera]\n"
        f"width = {intr.size[0]}   # px, the image size calibrated; other sizes of the same aspect scale\n"
        f"height = {intr.size[1]}\n"
        f"fx = {float(k[0, 0])!r}  # px\nfy = {float(k[1, 1])!r}\ncx = {float(k[0, 2])!r}\ncy = {float(k[1, 2])!r}\n"
        f"dist = [{', '.join(repr(float(v)) for v in d)}]  # OpenCV order: k1, k2, p1, p2, k3\n"
        f"rms = {float(rms)!r}  # px, reprojection error of the fit\n")


def load_calibration(path: Path) -> g.Intrinsics:
    t = read_toml(path)
    c = t.table("camera")
    c.reject_unknown({"width", "height", "fx", "fy", "cx", "cy", "dist", "rms"})
    w, h = c.whole("width", lo=1), c.whole("height", lo=1)
    fx, fy = c.num("fx", lo=1.0), c.num("fy", lo=1.0)
    cx, cy = c.num("cx", lo=0.0, hi=float(w)), c.num("cy", lo=0.0, hi=float(h))
    dist = c.nums("dist")
    if len(dist) not in (4, 5, 8, 12, 14):
        raise c.fail("dist", f"OpenCV takes 4, 5, 8, 12 or 14 coefficients, got {len(dist)}")
    return g.Intrinsics(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), np.array(dist), (w, h))


def collect(frames: list[np.ndarray], spec: BoardSpec) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Object and image points of every frame that shows enough of the board."""
    board = spec.board()
    detector = cv2.aruco.CharucoDetector(board)
    objs, imgs = [], []
    for f in frames:
        grey = f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
        ch_corners, ch_ids, _, _ = detector.detectBoard(grey)
        if ch_ids is None or len(ch_ids) < MIN_CORNERS:
            continue
        # ChArUco corners are one array, not the per-marker list the stub describes.
        obj, img = board.matchImagePoints(ch_corners, ch_ids)  # type: ignore[call-overload]
        if obj is None or len(obj) < MIN_CORNERS:
            continue
        objs.append(obj.astype(np.float32))
        imgs.append(img.astype(np.float32))
    return objs, imgs


def solve(objs: list[np.ndarray], imgs: list[np.ndarray], size: tuple[int, int]) -> tuple[g.Intrinsics, float]:
    if len(objs) < MIN_VIEWS:
        raise ConfigError(f"only {len(objs)} views showed the board well enough; {MIN_VIEWS} are needed")
    rms, k, d, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None)
    return g.Intrinsics(np.asarray(k, np.float64), np.asarray(d, np.float64).reshape(-1), size), float(rms)


def main(cfg: CalibrateConfig) -> int:
    from tracker.node import SourceError, open_source

    stop = Stop().install()
    cap, is_file = open_source(cfg.camera)
    board = cfg.board.board()
    detector = cv2.aruco.CharucoDetector(board)
    kept: list[np.ndarray] = []
    size: tuple[int, int] | None = None
    index = 0
    try:
        while not stop and len(kept) < cfg.views:
            ok, img = cap.read()
            if not ok:
                if is_file:
                    break
                raise SourceError(f"{cfg.camera}: stopped delivering frames")
            index += 1
            if index % cfg.every:
                continue
            size = (img.shape[1], img.shape[0])
            grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            _, ids, _, _ = detector.detectBoard(grey)
            if ids is not None and len(ids) >= MIN_CORNERS:
                kept.append(grey)
                log.info("view %d/%d: %d board corners", len(kept), cfg.views, len(ids))
    finally:
        cap.release()
    if size is None:
        raise SourceError(f"{cfg.camera}: no frames could be decoded")
    objs, imgs = collect(kept, cfg.board)
    intr, rms = solve(objs, imgs, size)
    save_calibration(cfg.out, intr, rms, len(objs), cfg.board)
    log.info("calibrated from %d views: rms %.3f px, fx %.1f fy %.1f; wrote %s", len(objs), rms,
             intr.matrix[0, 0], intr.matrix[1, 1], cfg.out)
    return 0

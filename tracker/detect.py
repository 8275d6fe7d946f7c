"""ArUco detection: an image in, marker corners in pixels out."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Detection:
    id: int
    corners: NDArray[np.float64]  # (4, 2) pixels, ArUco order


def dictionary(name: str) -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


class Detector:
    """cv2.aruco.ArucoDetector with contour corner refinement: as accurate as the AprilTag
    refinement on 4 cm markers at 1080p and ~40x faster (PLATFORM.md)."""

    def __init__(self, dictionary_name: str) -> None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
        # A 4 cm marker at 2.5 m is ~22 px, under 4 px a cell. Reading its bits at 8 px/cell
        # (default 4) and only from the middle 40 % of each cell (default 74 %), since blur bleeds
        # across cell edges, took synthetic 1080p detection from ~96 % to ~99 %.
        params.perspectiveRemovePixelPerCell = 8
        params.perspectiveRemoveIgnoredMarginPerCell = 0.3
        self._detector = cv2.aruco.ArucoDetector(dictionary(dictionary_name), params)

    def detect(self, image: NDArray[np.uint8]) -> list[Detection]:
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return []
        return [Detection(int(i), np.asarray(c, np.float64).reshape(4, 2))
                for i, c in zip(ids.reshape(-1), corners, strict=True)]

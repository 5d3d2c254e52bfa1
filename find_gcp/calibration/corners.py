"""Find a calibration board's corners in one photo."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

from .boards import CHARUCO, BoardSpec
from . import _opencv

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoardView:
    """The board corners found in one photo."""

    #: the photo's path (or any label)
    image: str
    #: photo size (width, height) in pixels
    size: Tuple[int, int]
    #: corner ids (ChArUco ids, or chessboard corner indices), (N,)
    ids: np.ndarray = field(repr=False)
    #: pixel (col, row) of each corner, OpenCV convention, (N, 2) float64
    image_points: np.ndarray = field(repr=False)
    #: board-frame (x, y, 0) of each corner in metres, (N, 3) float64
    object_points: np.ndarray = field(repr=False)

    @property
    def count(self) -> int:
        return int(len(self.ids))


class BoardDetector:
    """Detects one board in many photos; build once, the OpenCV detector is reused."""

    def __init__(self, spec: BoardSpec) -> None:
        self.spec = spec
        self._objects = spec.corner_object_points()
        self._detector = _opencv.charuco_detector(spec.opencv_board()) if spec.kind == CHARUCO else None

    def detect(self, gray: np.ndarray, image: str = "") -> BoardView:
        """All corners found (possibly none) in an 8-bit grayscale image."""
        if gray.ndim != 2:
            raise ValueError("BoardDetector.detect wants a single-channel image")
        size = (int(gray.shape[1]), int(gray.shape[0]))
        if self._detector is not None:
            points, ids, n_markers = _opencv.detect_charuco(self._detector, gray)
            logger.debug("%s: %d markers, %d ChArUco corners", image, n_markers, len(ids))
        else:
            found = _opencv.find_chessboard(gray, self.spec.inner_corners)
            if found is None:
                points, ids = np.zeros((0, 2)), np.zeros(0, dtype=int)
            else:
                points, ids = found, np.arange(len(found))
        return BoardView(image, size, ids, points, self._objects[ids])


def collinear(points: np.ndarray, tolerance: float = 0.02) -> bool:
    """True when the points (N, 2) lie close to one line, relative to their spread.

    A single row of ChArUco corners gives no homography, and calibrateCamera's initialisation
    fails on it with an unhelpful assertion; such views are rejected up front.
    """
    if len(points) < 3:
        return True
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    return bool(s[1] <= tolerance * s[0])

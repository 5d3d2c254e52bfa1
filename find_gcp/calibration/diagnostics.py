"""A diagnostics picture of a calibration: coverage grid, corners, magnified residuals."""

from __future__ import annotations

import os
from typing import Union

import cv2
import numpy as np

from ..errors import CalibrationError
from .calibrate import Calibration


def draw_diagnostics(cal: Calibration, scale: float = 100.0) -> np.ndarray:
    """BGR image of the photo frame: cells green where corners were found, red where not; each
    corner a dot with its residual drawn ``scale`` times longer (residuals are sub-pixel)."""
    w, h = cal.camera.size
    img = np.full((h, w, 3), 255, np.uint8)
    cov = cal.coverage
    gx, gy = cov.grid
    for r in range(gy):
        for c in range(gx):
            x0, x1 = c * w // gx, (c + 1) * w // gx
            y0, y1 = r * h // gy, (r + 1) * h // gy
            img[y0:y1, x0:x1] = (200, 240, 200) if cov.counts[r, c] else (200, 200, 255)
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (150, 150, 150), 1)
    for view, res in zip(cal.views, cal.residuals):
        for (x, y), (dx, dy) in zip(view.image_points, res):
            p0 = (int(round(x)), int(round(y)))
            cv2.line(img, p0, (int(round(x + scale * dx)), int(round(y + scale * dy))), (200, 0, 0), 1, cv2.LINE_AA)
            cv2.circle(img, p0, 1, (0, 0, 0), -1)
    m = cal.camera
    lines = [f"RMS {m.rms:.3f} px, {len(cal.views)} views, model {m.model}; residuals x{scale:g}",
             f"coverage {cov.covered_fraction:.0%} of cells, reach {cov.reach:.0%} of half-diagonal"]
    size = max(0.4, w / 1600)
    for i, text in enumerate(lines):
        y = int((i + 1) * 30 * size * 1.5)
        cv2.putText(img, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, size, (0, 0, 0), max(1, int(2 * size)), cv2.LINE_AA)
    return img


def write_diagnostics(cal: Calibration, path: Union[str, os.PathLike]) -> None:
    path = os.fspath(path)
    if not cv2.imwrite(path, draw_diagnostics(cal)):
        raise CalibrationError(f"{path}: cannot write the diagnostics image (use .png or .jpg)")

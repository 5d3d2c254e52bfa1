"""Calibrate a camera from board views: reject bad views, choose a model the coverage supports,
report what the numbers mean."""

from __future__ import annotations

import datetime
import logging
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .. import __version__
from ..errors import CalibrationError
from . import coverage as coverage_mod
from .boards import BoardSpec
from .corners import BoardView, collinear
from .model import MODELS, CameraModel

logger = logging.getLogger(__name__)

#: OpenCV flags per distortion model
MODEL_FLAGS = {"full": 0, "fix-k3": cv2.CALIB_FIX_K3, "fix-k2k3": cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3}
#: names of calibrateCameraExtended's stdDeviationsIntrinsics, in order
STD_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class CalibrationSettings:
    #: "auto" (from coverage) or a key of MODEL_FLAGS
    model: str = "auto"
    #: fewest corners a view needs: below ~8 its pose barely constrains anything
    min_corners: int = 8
    #: fewest views kept; calibration from fewer is not trustworthy
    min_views: int = 3
    #: a view is an outlier when its RMS exceeds this many times the median view RMS ...
    outlier_factor: float = 3.0
    #: ... and this absolute floor in pixels (sharp synthetic views all sit near 0.1 px)
    outlier_floor_px: float = 1.0

    def __post_init__(self) -> None:
        if self.model != "auto" and self.model not in MODEL_FLAGS:
            raise CalibrationError(f"unknown model {self.model!r}: use auto, {', '.join(MODEL_FLAGS)}")


@dataclass(frozen=True)
class Rejected:
    image: str
    reason: str


@dataclass(frozen=True)
class Calibration:
    """What a calibration produced, beyond the model: for the report and the diagnostics image."""

    camera: CameraModel
    views: Tuple[BoardView, ...]
    rejected: Tuple[Rejected, ...]
    coverage: coverage_mod.Coverage
    #: residual (detected - reprojected) px per kept view, (N, 2) each
    residuals: Tuple[np.ndarray, ...] = field(repr=False)
    std_intrinsics: Dict[str, float] = field(default_factory=dict)
    warnings: Tuple[str, ...] = ()


def _run_opencv(views: Sequence[BoardView], size: Tuple[int, int], flags: int):
    obj = [v.object_points.astype(np.float32).reshape(-1, 1, 3) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    try:
        out = cv2.calibrateCameraExtended(obj, img, size, None, None, flags=flags)
    except cv2.error as exc:
        raise CalibrationError(f"OpenCV could not calibrate from these views ({str(exc).strip().splitlines()[-1]}); "
                               "take more photos with the board filling more of the frame at varied angles") from exc
    rms, K, dist, rvecs, tvecs, std_int, _std_ext, per_view = out
    residuals = []
    for v, r, t in zip(views, rvecs, tvecs):
        proj, _ = cv2.projectPoints(v.object_points.reshape(-1, 1, 3), r, t, K, dist)
        residuals.append(v.image_points - proj.reshape(-1, 2))
    return float(rms), K, dist.reshape(-1), np.asarray(std_int).reshape(-1), residuals


def calibrate(views: Sequence[BoardView], *, board: Optional[BoardSpec] = None,
              settings: CalibrationSettings = CalibrationSettings()) -> Calibration:
    """Calibrate from the board views of one camera (all at one image size)."""
    if not views:
        raise CalibrationError("no photos to calibrate from")
    sizes = sorted({v.size for v in views})
    if len(sizes) > 1:
        listing = ", ".join(f"{w}x{h}" for w, h in sizes)
        raise CalibrationError(f"photos of several sizes ({listing}): a calibration is for one camera at one size; "
                               "calibrate each size separately")
    size = sizes[0]
    rejected: List[Rejected] = []
    usable: List[BoardView] = []
    for v in views:
        if v.count == 0:
            rejected.append(Rejected(v.image, "board not found"))
        elif v.count < settings.min_corners:
            rejected.append(Rejected(v.image, f"too few corners ({v.count} < {settings.min_corners})"))
        elif collinear(v.image_points):
            rejected.append(Rejected(v.image, "corners on one line (a single row of the board)"))
        else:
            usable.append(v)
    _check_enough(usable, rejected, settings, len(views))

    cov = coverage_mod.measure([v.image_points for v in usable], size)
    model = cov.supported_model() if settings.model == "auto" else settings.model
    warnings: List[str] = []
    if not all(cov.corner_cells_covered):
        warnings.append("the board never reached some image corners (see the coverage grid): distortion there is "
                        "extrapolated; add photos with the board in each corner of the frame")
    if settings.model == "auto" and model != "full":
        warnings.append(f"coverage reaches {cov.reach:.0%} of the half-diagonal: using the constrained model "
                        f"'{model}' ({MODELS[model]}) rather than extrapolating the full one")

    rms, K, dist, std, residuals = _run_opencv(usable, size, MODEL_FLAGS[model])
    per_view = [float(np.sqrt(np.mean(np.sum(r * r, axis=1)))) for r in residuals]
    limit = max(settings.outlier_factor * float(np.median(per_view)), settings.outlier_floor_px)
    keep = [i for i, e in enumerate(per_view) if e <= limit]
    if len(keep) < len(usable):
        for i, e in enumerate(per_view):
            if e > limit:
                rejected.append(Rejected(usable[i].image, f"outlier: RMS {e:.2f} px > {limit:.2f} px "
                                                          "(blur, a bent board or a misdetection)"))
        usable = [usable[i] for i in keep]
        _check_enough(usable, rejected, settings, len(views))
        rms, K, dist, std, residuals = _run_opencv(usable, size, MODEL_FLAGS[model])
        per_view = [float(np.sqrt(np.mean(np.sum(r * r, axis=1)))) for r in residuals]

    std_named = {n: float(s) for n, s in zip(STD_NAMES, std)}
    coverage_after = coverage_mod.measure([v.image_points for v in usable], size)
    diagnostics = {
        "views_used": len(usable), "views_given": len(views),
        "rejected": [{"image": r.image, "reason": r.reason} for r in rejected],
        "std_intrinsics": std_named, "coverage": coverage_after.to_dict(), "warnings": list(warnings),
    }
    provenance = {"tool": f"find-gcp {__version__}", "opencv": cv2.__version__,
                  "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                  "method": f"cv2.calibrateCameraExtended, model {model}", "images": [v.image for v in usable]}
    camera = CameraModel(size[0], size[1], K, dist[:5] if len(dist) > 5 and not np.any(dist[5:]) else dist, model,
                         rms, list(zip([v.image for v in usable], per_view)), board, provenance, diagnostics)
    for w in warnings:
        logger.warning("%s", w)
    return Calibration(camera, tuple(usable), tuple(rejected), coverage_after, tuple(residuals), std_named,
                       tuple(warnings))


def _check_enough(usable: Sequence[BoardView], rejected: Sequence[Rejected], settings: CalibrationSettings,
                  total: int) -> None:
    if len(usable) >= settings.min_views:
        return
    reasons = "; ".join(f"{r.image}: {r.reason}" for r in rejected[:5]) + (" ..." if len(rejected) > 5 else "")
    raise CalibrationError(f"only {len(usable)} of {total} photos are usable, at least {settings.min_views} are needed"
                           + (f" ({reasons})" if reasons else "")
                           + "; photograph the whole board, sharp, from 10-20 positions and angles")

"""``CameraModel``: a calibrated camera as a value that records how it was made."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

from ..errors import CalibrationError
from .boards import BoardSpec

#: how many distortion coefficients OpenCV models have: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1-s4 [tx ty]]]]
OPENCV_DIST_SIZES = (4, 5, 8, 12, 14)
#: distortion models: name -> (coefficients estimated, what it means)
MODELS = {
    "full": "k1 k2 p1 p2 k3 (OpenCV's default five-coefficient Brown model)",
    "fix-k3": "k1 k2 p1 p2, k3 held at 0 (coverage too thin for the 6th-order term)",
    "fix-k2k3": "k1 p1 p2, k2 and k3 held at 0 (views only near the image centre)",
    "pinhole": "no distortion (an undistorted image)",
    "external": "read from a file written by another tool",
}


def _freeze(mapping: Optional[Mapping[str, Any]]) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


def _rebuild(*fields: Any) -> "CameraModel":
    return CameraModel(*fields)


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics and distortion of one camera at one image size (OpenCV conventions: pixel
    (0, 0) is the centre of the top-left pixel, distortion in OpenCV's coefficient order)."""

    #: image size the model is valid for, pixels
    width: int
    height: int
    #: 3x3 camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
    K: Tuple[Tuple[float, float, float], ...]
    #: OpenCV distortion coefficients (4, 5, 8, 12 or 14 of them)
    dist: Tuple[float, ...]
    #: which distortion model was estimated (a key of MODELS)
    model: str = "full"
    #: overall RMS reprojection error of the calibration, pixels (None when unknown)
    rms: Optional[float] = None
    #: (image, RMS px) of every view the calibration kept
    per_view_errors: Tuple[Tuple[str, float], ...] = ()
    #: the board the camera was calibrated with
    board: Optional[BoardSpec] = None
    #: how the model was made: tool, versions, date, inputs
    provenance: Mapping[str, Any] = field(default_factory=dict)
    #: calibration diagnostics (JSON-able): coverage, rejected views, standard deviations
    diagnostics: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CalibrationError(f"camera model: image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CalibrationError(f"camera model: camera matrix must be 3x3, finite, with fx, fy > 0; got {K.tolist()}")
        object.__setattr__(self, "K", tuple(tuple(float(v) for v in row) for row in K))
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if dist.size not in OPENCV_DIST_SIZES or not np.all(np.isfinite(dist)):
            raise CalibrationError(f"camera model: expected 4, 5, 8, 12 or 14 finite distortion coefficients, "
                                   f"got {dist.size}")
        object.__setattr__(self, "dist", tuple(float(v) for v in dist))
        if self.model not in MODELS:
            raise CalibrationError(f"camera model: unknown distortion model {self.model!r}; one of {', '.join(MODELS)}")
        object.__setattr__(self, "per_view_errors", tuple((str(n), float(e)) for n, e in self.per_view_errors))
        object.__setattr__(self, "provenance", _freeze(self.provenance))
        object.__setattr__(self, "diagnostics", _freeze(self.diagnostics))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraModel):
            return NotImplemented
        return (self.width, self.height, self.K, self.dist, self.model, self.rms, self.per_view_errors, self.board,
                dict(self.provenance), dict(self.diagnostics)) == (
            other.width, other.height, other.K, other.dist, other.model, other.rms, other.per_view_errors,
            other.board, dict(other.provenance), dict(other.diagnostics))

    def __reduce__(self):
        # the read-only mapping views do not pickle; worker processes get models by pickle
        return (_rebuild, (self.width, self.height, self.K, self.dist, self.model, self.rms, self.per_view_errors,
                           self.board, dict(self.provenance), dict(self.diagnostics)))

    # ---- numpy views and conveniences ---------------------------------------------------

    @property
    def K_array(self) -> np.ndarray:
        return np.array(self.K, dtype=np.float64)

    @property
    def dist_array(self) -> np.ndarray:
        return np.array(self.dist, dtype=np.float64)

    @property
    def size(self) -> Tuple[int, int]:
        return self.width, self.height

    @property
    def dist5(self) -> Tuple[float, float, float, float, float]:
        """k1 k2 p1 p2 k3 (k3 = 0 for a 4-coefficient model)."""
        d = self.dist + (0.0,) * (5 - len(self.dist)) if len(self.dist) < 5 else self.dist
        return tuple(d[:5])  # type: ignore[return-value]

    def replace(self, **changes: Any) -> "CameraModel":
        return replace(self, **changes)

    def scaled_to(self, width: int, height: int) -> "CameraModel":
        """The same camera for a resized photo (same aspect ratio): a 4000x3000 calibration used on
        2000x1500 copies. Pixel centres scale about the image's outer edge, not pixel (0, 0)."""
        if (width, height) == self.size:
            return self
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise CalibrationError(f"photo size {width}x{height} has another aspect ratio than the camera model "
                                   f"({self.width}x{self.height}): cropped photos need their own calibration")
        K = self.K_array
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        prov = dict(self.provenance)
        prov["scaled_from"] = [self.width, self.height]
        return replace(self, width=width, height=height, K=K, provenance=prov)

    # ---- files --------------------------------------------------------------------------

    def save(self, path: Union[str, os.PathLike], *, kind: Optional[str] = None, camera_id: Optional[str] = None) -> None:
        """Write by extension (.yml/.yaml/.xml: OpenCV; .json: find-gcp JSON) or ``kind``
        ("opencv", "json", "odm"; ODM needs ``camera_id``)."""
        from . import camera_files

        camera_files.save(self, path, kind=kind, camera_id=camera_id)

    @classmethod
    def load(cls, path: Union[str, os.PathLike]) -> "CameraModel":
        """Read OpenCV YAML/XML (any tool's), find-gcp JSON or ODM/OpenSfM cameras.json."""
        from . import camera_files

        return camera_files.load(path)

"""A pinhole camera with OpenCV's Brown distortion, placed in a local survey frame.

Frames (names chain like ``T_ab · T_bc = T_ac``):

- world: local east-north-up metres, x east, y north, z up; the ground is the plane z = 0.
- camera: OpenCV's, x right, y down, z along the optical axis.
- pixels: OpenCV's, the centre of the top-left pixel is (0, 0), col right, row down.

``R`` and ``t`` map world to camera: ``X_cam = R @ X_world + t``. The camera centre in the
world is ``-R.T @ t``.

Distortion is OpenCV's five-coefficient model (k1 k2 p1 p2 k3). Projection goes through
``cv2.projectPoints`` so the truth of every synthetic image is exactly what OpenCV would
compute; the inverse (pixel -> ray) starts from ``cv2.undistortPoints`` and polishes the
result with Newton steps on the forward model, because OpenCV's fixed-point undistortion stops
after a few iterations and leaves errors of 0.01-0.1 px at strong distortion -- enough to blur
the "exact" truth that calibration tests rely on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

import cv2
import numpy as np

Matrix3 = Tuple[Tuple[float, float, float], Tuple[float, float, float], Tuple[float, float, float]]


def _as_tuple_matrix(value, shape: Tuple[int, ...], name: str):
    arr = np.asarray(value, dtype=np.float64)
    if arr.size != int(np.prod(shape)):
        raise ValueError(f"Camera.{name}: expected {shape} values, got shape {arr.shape}")
    arr = arr.reshape(shape)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Camera.{name}: values must be finite, got {arr.tolist()}")
    if len(shape) == 1:
        return tuple(float(v) for v in arr)
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera (OpenCV model) looking at the world.

    Arrays given to the constructor are converted to nested tuples so the value hashes,
    compares and serialises; use the ``*_array`` properties for numpy.
    """

    #: image size in pixels
    width: int
    height: int
    #: 3x3 intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], OpenCV pixel convention
    K: Matrix3
    #: world -> camera rotation (rows are the camera axes in world coordinates)
    R: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    #: world -> camera translation, metres
    t: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: OpenCV distortion k1 k2 p1 p2 k3
    dist: Tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"Camera: image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "K", _as_tuple_matrix(self.K, (3, 3), "K"))
        object.__setattr__(self, "R", _as_tuple_matrix(self.R, (3, 3), "R"))
        object.__setattr__(self, "t", _as_tuple_matrix(self.t, (3,), "t"))
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if dist.size > 5 or np.any(dist[5:] != 0):
            raise ValueError(f"Camera.dist: the 5-coefficient model (k1 k2 p1 p2 k3) is supported, got {dist.size}")
        dist = np.concatenate([dist, np.zeros(5 - dist.size)])
        object.__setattr__(self, "dist", _as_tuple_matrix(dist, (5,), "dist"))
        R = self.R_array
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("Camera.R: must be a rotation matrix (orthonormal, det +1)")
        K = self.K_array
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0:
            raise ValueError(f"Camera.K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {self.K}")

    # ---- numpy views -------------------------------------------------------------------

    @property
    def K_array(self) -> np.ndarray:
        return np.array(self.K, dtype=np.float64)

    @property
    def R_array(self) -> np.ndarray:
        return np.array(self.R, dtype=np.float64)

    @property
    def t_array(self) -> np.ndarray:
        return np.array(self.t, dtype=np.float64)

    @property
    def dist_array(self) -> np.ndarray:
        return np.array(self.dist, dtype=np.float64)

    @property
    def has_distortion(self) -> bool:
        return any(v != 0.0 for v in self.dist)

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates."""
        return -self.R_array.T @ self.t_array

    # ---- construction ------------------------------------------------------------------

    @classmethod
    def nadir(
        cls,
        width: int,
        height: int,
        focal_px: float,
        x: float,
        y: float,
        altitude: float,
        yaw_deg: float = 0.0,
        tilt_deg: float = 0.0,
        tilt_azimuth_deg: float = 0.0,
        *,
        dist: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0),
        principal_point: Tuple[float, float] | None = None,
    ) -> "Camera":
        """A drone camera at (x, y, altitude) looking down at the plane z = 0.

        ``yaw_deg`` is the compass heading of the image top (0 = north, 90 = east), so with
        yaw 0 the photo reads like a north-up map: east to the right. ``tilt_deg`` swings the
        optical axis away from straight down towards the compass direction
        ``tilt_azimuth_deg``. The principal point defaults to the image centre,
        ((width - 1) / 2, (height - 1) / 2) in OpenCV's pixel convention.
        """
        if altitude <= 0:
            raise ValueError(f"Camera.nadir: altitude must be above the ground (> 0), got {altitude}")
        if not 0 <= tilt_deg < 90:
            raise ValueError(f"Camera.nadir: tilt_deg must be in [0, 90), got {tilt_deg}")
        yaw = math.radians(yaw_deg)
        # Camera axes in world coordinates for a level camera: image right, image down, view.
        up_dir = np.array([math.sin(yaw), math.cos(yaw), 0.0])
        right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])
        cam_to_world = np.column_stack([right, -up_dir, [0.0, 0.0, -1.0]])
        if tilt_deg:
            az = math.radians(tilt_azimuth_deg)
            towards = np.array([math.sin(az), math.cos(az), 0.0])
            # Rotating (0, 0, -1) about this horizontal axis by +tilt moves it towards `towards`.
            axis = np.cross([0.0, 0.0, -1.0], towards)
            tilt_rot, _ = cv2.Rodrigues(axis * math.radians(tilt_deg))
            cam_to_world = tilt_rot @ cam_to_world
        R = cam_to_world.T
        C = np.array([x, y, altitude], dtype=np.float64)
        if principal_point is None:
            principal_point = ((width - 1) / 2.0, (height - 1) / 2.0)
        K = ((focal_px, 0.0, principal_point[0]), (0.0, focal_px, principal_point[1]), (0.0, 0.0, 1.0))
        return cls(width, height, K, R, -R @ C, tuple(dist))

    # ---- projection --------------------------------------------------------------------

    def depth(self, points_xyz) -> np.ndarray:
        """Distance along the optical axis of each world point (negative: behind the camera)."""
        pts = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
        return pts @ self.R_array[2] + self.t[2]

    def project(self, points_xyz) -> np.ndarray:
        """Pixel (col, row) of each world point, distortion included, as an (N, 2) array.

        Points behind the camera have no image: they come back as NaN.
        """
        pts = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return np.zeros((0, 2))
        rvec, _ = cv2.Rodrigues(self.R_array)
        uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, self.t_array, self.K_array, self.dist_array)
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        uv[self.depth(pts) <= 0] = np.nan
        return uv

    def normalized_coordinates(self, cols, rows) -> Tuple[np.ndarray, np.ndarray]:
        """Undistorted normalised image coordinates (x/z, y/z in the camera frame) of pixels."""
        cols = np.asarray(cols, dtype=np.float64)
        rows = np.asarray(rows, dtype=np.float64)
        shape = np.broadcast_shapes(cols.shape, rows.shape)
        cols = np.broadcast_to(cols, shape).reshape(-1)
        rows = np.broadcast_to(rows, shape).reshape(-1)
        K = self.K_array
        if not self.has_distortion:
            # K is upper triangular: invert it by hand, exact and fast on millions of samples.
            yn = (rows - K[1, 2]) / K[1, 1]
            xn = (cols - K[0, 2] - K[0, 1] * yn) / K[0, 0]
            return xn.reshape(shape), yn.reshape(shape)
        src = np.stack([cols, rows], axis=-1).reshape(-1, 1, 2)
        start = np.asarray(cv2.undistortPoints(src, K, self.dist_array), dtype=np.float64).reshape(-1, 2)
        yd = (rows - K[1, 2]) / K[1, 1]
        xd = (cols - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        xn, yn = _newton_undistort(xd, yd, start[:, 0], start[:, 1], self.dist)
        return xn.reshape(shape), yn.reshape(shape)

    def pixel_rays(self, cols, rows) -> np.ndarray:
        """World direction of the ray through each pixel, shape (..., 3), z-component scaled to
        camera depth 1 (not unit length), so ``centre + s * ray`` is at depth s."""
        xn, yn = self.normalized_coordinates(cols, rows)
        cam = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
        return cam @ self.R_array  # (R.T @ v) for each row vector v

    def pixels_to_plane(self, cols, rows, z: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """World (x, y) where each pixel's ray meets the horizontal plane at height ``z``.

        Rays parallel to the plane or meeting it behind the camera give NaN.
        """
        xn, yn = self.normalized_coordinates(cols, rows)
        return self.normalized_to_plane(xn, yn, z)

    def normalized_to_plane(self, xn, yn, z: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """World (x, y) where the rays of normalized (undistorted) image coordinates meet the
        plane at height ``z``; NaN where they miss it. Split from :meth:`pixels_to_plane` so a
        caller rendering many poses of one lens can compute ``normalized_coordinates`` once."""
        R = self.R_array
        C = self.centre
        # Ray direction in the world: R.T @ (xn, yn, 1), written out to avoid an (N, 3) temporary.
        dx = R[0, 0] * xn + R[1, 0] * yn + R[2, 0]
        dy = R[0, 1] * xn + R[1, 1] * yn + R[2, 1]
        dz = R[0, 2] * xn + R[1, 2] * yn + R[2, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z - C[2]) / dz
        s = np.where(s > 0, s, np.nan)
        return C[0] + s * dx, C[1] + s * dy

    def ground_sample_distance(self, z: float = 0.0) -> float:
        """Metres per pixel at the principal point on the plane at height ``z``."""
        K = self.K_array
        c, r = K[0, 2], K[1, 2]
        x0, y0 = self.pixels_to_plane(np.array([c, c + 1.0]), np.array([r, r]), z)
        return float(math.hypot(x0[1] - x0[0], y0[1] - y0[0]))


def _distort(xn, yn, dist):
    k1, k2, p1, p2, k3 = dist
    r2 = xn * xn + yn * yn
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return xd, yd


def _newton_undistort(xd, yd, xn, yn, dist, iterations: int = 6, tol: float = 1e-13):
    """Refine undistorted coordinates (xn, yn) so that distort(xn, yn) == (xd, yd).

    Newton converges quadratically from OpenCV's estimate, so two or three steps reach the
    tolerance (normalised units: 1e-13 is ~1e-10 px); stop there, each step costs as much as
    the whole rest of the ray computation.
    """
    k1, k2, p1, p2, k3 = dist
    xn = xn.copy()
    yn = yn.copy()
    for _ in range(iterations):
        r2 = xn * xn + yn * yn
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d r2
        fx = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn) - xd
        fy = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn - yd
        # Jacobian of the distortion map.
        a = radial + 2 * xn * xn * dradial + 2 * p1 * yn + 6 * p2 * xn
        b = 2 * xn * yn * dradial + 2 * p1 * xn + 2 * p2 * yn
        c = 2 * xn * yn * dradial + 2 * p1 * xn + 2 * p2 * yn
        d = radial + 2 * yn * yn * dradial + 6 * p1 * yn + 2 * p2 * xn
        finite = np.isfinite(fx) & np.isfinite(fy)
        if not finite.any() or max(np.abs(fx[finite]).max(), np.abs(fy[finite]).max()) < tol:
            break
        det = a * d - b * c
        with np.errstate(divide="ignore", invalid="ignore"):
            step_x = (d * fx - b * fy) / det
            step_y = (a * fy - c * fx) / det
        ok = np.isfinite(step_x) & np.isfinite(step_y)
        xn = np.where(ok, xn - np.where(ok, step_x, 0), xn)
        yn = np.where(ok, yn - np.where(ok, step_y, 0), yn)
    return xn, yn

"""Adapter from find_gcp.synthetic (cameras, plane renderer) to calibration-board photos.

The board lies in the world plane z = 0 with the board frame as the world frame (x right,
y down the board, metres), so a view's truth is exactly ``camera.project(object points)``.
The renderer takes a texture of world (x, y) in metres; the board layout samples in mm.
"""

from __future__ import annotations

import math
from typing import List, Tuple

import cv2
import numpy as np

from find_gcp.calibration.boards import BoardSpec
from find_gcp.synthetic.camera import Camera
from find_gcp.synthetic.render import render_plane

#: a consumer-drone-like lens: fairly strong barrel distortion, small tangential terms
TRUE_DIST = (-0.12, 0.09, 0.0006, -0.0004, -0.02)


def board_texture(spec: BoardSpec, black: float = 25.0, white: float = 230.0):
    layout = spec.layout()

    def texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return black + (white - black) * layout.sample(x * 1000.0, y * 1000.0)

    return texture


def look_at(K, size: Tuple[int, int], dist, eye, target, up=(0.0, -1.0, 0.0)) -> Camera:
    """A camera at world point ``eye`` looking at ``target``; image 'up' towards ``up``."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # image right
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # image down
    R = np.stack([x, y, z])
    return Camera(size[0], size[1], K, R, -R @ eye, dist)


def views_covering(spec: BoardSpec, K, size, dist, *, n: int, spread: float, distance: float,
                   seed: int = 0) -> List[Camera]:
    """Cameras looking at the board from varied angles with the board's image shifted around
    the frame: ``spread`` 0 keeps it at the centre, 1 pushes it to the edges and corners."""
    rng = np.random.default_rng(seed)
    bw, bh = (v / 1000.0 for v in spec.size_mm)
    centre = np.array([bw / 2, bh / 2, 0.0])
    fx = float(np.asarray(K)[0][0])
    cams = []
    # Board positions in the image: corners and edges first, so few views still cover the frame.
    spots = [(-1, -1), (1, 1), (1, -1), (-1, 1), (0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    for i in range(n):
        sx, sy = spots[i % len(spots)]
        tilt = math.radians(rng.uniform(15, 35))
        az = rng.uniform(0, 2 * math.pi)
        d = distance * rng.uniform(0.9, 1.1)
        eye = centre + d * np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), -math.cos(tilt)])
        cam = look_at(K, size, dist, eye, centre, up=(math.sin(rng.uniform(-0.3, 0.3)), -1.0, 0.0))
        # Aim off-centre: rotate the camera so the board lands at the spot.
        off_x = spread * sx * (size[0] * 0.36) / fx
        off_y = spread * sy * (size[1] * 0.36) / fx
        Rspot, _ = cv2.Rodrigues(np.array([-off_y, off_x, 0.0]))
        R = Rspot.T @ cam.R_array
        cams.append(Camera(size[0], size[1], K, R, -R @ eye, dist))
    return cams


def render_view(camera: Camera, spec: BoardSpec, supersample: int = 3, noise: float = 1.0,
                seed: int = 0) -> np.ndarray:
    img = render_plane(camera, board_texture(spec), supersample=supersample, miss=128.0)
    if noise:
        img = img + np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def model_error(true_cam: Camera, K, dist, size, step: int = 20) -> Tuple[float, float]:
    """(max, corner-max) distance in px between where the true and the estimated intrinsics
    send the same ray, over a pixel grid covering the whole image (and at its 4 corners)."""
    w, h = size
    cols, rows = np.meshgrid(np.linspace(0, w - 1, w // step + 1), np.linspace(0, h - 1, h // step + 1))
    xn, yn = true_cam.normalized_coordinates(cols.ravel(), rows.ravel())
    rays = np.stack([xn, yn, np.ones_like(xn)], axis=1)
    est, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), np.asarray(K, float),
                               np.asarray(dist, float))
    err = np.hypot(est.reshape(-1, 2)[:, 0] - cols.ravel(), est.reshape(-1, 2)[:, 1] - rows.ravel())
    grid = err.reshape(cols.shape)
    corners = max(grid[0, 0], grid[0, -1], grid[-1, 0], grid[-1, -1])
    return float(err.max()), float(corners)


class SharedRays:
    """Stand-in for a Camera inside ``render_plane``: the pixel -> ray mapping depends only on
    the intrinsics, so it is computed once per tile and reused for every pose of the same
    lens (the renderer asks for the same sub-sample tiles in the same order each time).

    The ray/plane intersection is the Camera's own (``Camera.normalized_to_plane``); only the
    cache lives here.
    """

    def __init__(self) -> None:
        self._cache = {}

    def wrap(self, camera: Camera):
        cache = self._cache
        intrinsics = (camera.width, camera.height, camera.K, camera.dist)

        class _View:
            width, height = camera.width, camera.height

            @staticmethod
            def pixels_to_plane(cols, rows, z=0.0):
                key = (intrinsics, cols.size, float(cols[0]), float(rows[0]), float(cols[-1]), float(rows[-1]))
                if key not in cache:
                    cache[key] = camera.normalized_coordinates(cols, rows)
                xn, yn = cache[key]
                return camera.normalized_to_plane(xn, yn, z)

        return _View()


_SHARED = SharedRays()


def render_fast(camera: Camera, spec: BoardSpec, supersample: int = 3, noise: float = 1.0, seed: int = 0):
    img = render_plane(_SHARED.wrap(camera), board_texture(spec), supersample=supersample, miss=128.0)
    if noise:
        img = img + np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)

"""Supersampled inverse-mapping renderer, and the textures of a survey scene.

The renderer knows nothing about cameras or markers: it asks a *shader* for the value at
sub-pixel positions and averages ``s x s`` of them per pixel. A shader is
``shade(cols, rows) -> values`` on flat float64 arrays of pixel coordinates (OpenCV
convention) returning shape (N,) or (N, C). ``plane_shader`` turns any plane texture
``f(x, y)`` seen through a :class:`~find_gcp.synthetic.camera.Camera` into a shader, and
``homography_shader`` does the same for a 2D homography, so one renderer serves drone views,
unit-test patches and (later) calibration boards seen through a distorted lens.

Why inverse mapping with point samples: every marker edge is a step in the world, so each
rendered pixel is exactly the fraction of its sub-samples that land on white. The anti-aliasing
is then a known function of the geometry and the true marker corners and centre are the exact
projections of the world ones -- what detection tests measure against.

Memory stays bounded by rendering in tiles of at most ``max_samples`` sub-samples.
"""

from __future__ import annotations

import logging
import math
import statistics
from dataclasses import dataclass
from typing import Callable, Optional, Tuple

import cv2
import numpy as np

logger = logging.getLogger(__name__)

Shader = Callable[[np.ndarray, np.ndarray], np.ndarray]
Texture = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: pixel box (col0, row0, col1, row1), end-exclusive
Box = Tuple[int, int, int, int]

#: sub-samples per tile: ~1M keeps each temporary array near 8 MB
DEFAULT_MAX_SAMPLES = 1 << 20


def subsample_offsets(s: int) -> np.ndarray:
    """Offsets of the ``s`` sub-samples along one axis around a pixel centre: (i + 0.5)/s - 0.5."""
    if s < 1:
        raise ValueError(f"supersample must be >= 1, got {s}")
    return (np.arange(s, dtype=np.float64) + 0.5) / s - 0.5


def render_samples(
    size: Tuple[int, int],
    shade: Shader,
    *,
    supersample: int = 1,
    box: Optional[Box] = None,
    channels: Optional[int] = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
) -> np.ndarray:
    """Render ``box`` (default: the whole ``size = (width, height)`` image) with ``shade``.

    Returns float32 of shape (rows, cols) or (rows, cols, C), the box's pixels only.
    ``channels`` is learnt from the first tile when not given.
    """
    width, height = size
    c0, r0, c1, r1 = box if box is not None else (0, 0, width, height)
    c0, r0 = max(0, int(c0)), max(0, int(r0))
    c1, r1 = min(width, int(c1)), min(height, int(r1))
    n_cols, n_rows = max(0, c1 - c0), max(0, r1 - r0)
    offsets = subsample_offsets(supersample)
    s2 = supersample * supersample
    out: Optional[np.ndarray] = None
    if channels is not None:
        out = np.zeros((n_rows, n_cols) if channels == 0 else (n_rows, n_cols, channels), np.float32)
    if n_cols == 0 or n_rows == 0:
        return out if out is not None else np.zeros((n_rows, n_cols), np.float32)
    tile_rows = max(1, max_samples // (n_cols * s2))
    # Split wide boxes into column tiles too when one row alone exceeds the budget.
    tile_cols = n_cols if tile_rows > 1 else max(1, max_samples // s2)
    for tr in range(r0, r1, tile_rows):
        tr1 = min(r1, tr + tile_rows)
        for tc in range(c0, c1, tile_cols):
            tc1 = min(c1, tc + tile_cols)
            rows = np.arange(tr, tr1, dtype=np.float64)
            cols = np.arange(tc, tc1, dtype=np.float64)
            # Sample grid ordered (row, sub-row, col, sub-col) so the average is a reshape.
            rr = (rows[:, None] + offsets[None, :]).reshape(-1)
            cc = (cols[:, None] + offsets[None, :]).reshape(-1)
            grid_r = np.repeat(rr, cc.size)
            grid_c = np.tile(cc, rr.size)
            values = np.asarray(shade(grid_c, grid_r), dtype=np.float64)
            nr, nc = tr1 - tr, tc1 - tc
            if values.ndim == 1:
                tile = values.reshape(nr, supersample, nc, supersample).mean(axis=(1, 3))
            else:
                tile = values.reshape(nr, supersample, nc, supersample, -1).mean(axis=(1, 3))
            if out is None:
                shape = (n_rows, n_cols) + tile.shape[2:]
                out = np.zeros(shape, np.float32)
            out[tr - r0 : tr1 - r0, tc - c0 : tc1 - c0] = tile
    assert out is not None
    return out


def plane_shader(camera, texture: Texture, z: float = 0.0, miss: float = 0.0) -> Shader:
    """Shader for a texture on the world plane at height ``z`` seen through ``camera``.

    Samples whose ray misses the plane (above the horizon) get ``miss``.
    """

    def shade(cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        x, y = camera.pixels_to_plane(cols, rows, z)
        hit = np.isfinite(x)
        if hit.all():
            return texture(x, y)
        values = np.asarray(texture(np.where(hit, x, 0.0), np.where(hit, y, 0.0)), dtype=np.float64)
        mask = hit if values.ndim == 1 else hit[:, None]
        return np.where(mask, values, miss)

    return shade


def homography_shader(H_plane_to_image, texture: Texture) -> Shader:
    """Shader for a texture on a plane mapped into the image by the 3x3 homography ``H``."""
    Hinv = np.linalg.inv(np.asarray(H_plane_to_image, dtype=np.float64).reshape(3, 3))

    def shade(cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        w = Hinv[2, 0] * cols + Hinv[2, 1] * rows + Hinv[2, 2]
        x = (Hinv[0, 0] * cols + Hinv[0, 1] * rows + Hinv[0, 2]) / w
        y = (Hinv[1, 0] * cols + Hinv[1, 1] * rows + Hinv[1, 2]) / w
        return texture(x, y)

    return shade


def render_plane(camera, texture: Texture, *, z: float = 0.0, supersample: int = 1, box: Optional[Box] = None,
                 miss: float = 0.0) -> np.ndarray:
    """Render a plane texture through a camera: float32 (height, width[, C])."""
    return render_samples((camera.width, camera.height), plane_shader(camera, texture, z, miss),
                          supersample=supersample, box=box)


# ---- ground texture -------------------------------------------------------------------------

_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


def _hash_uniform(ix: np.ndarray, iy: np.ndarray, salt: int) -> np.ndarray:
    """Deterministic uniform [0, 1) value per integer lattice point (splitmix64 finaliser).

    A hash, not a random generator, so that any part of the world gets the same texture no
    matter which photo asks for it.
    """
    with np.errstate(over="ignore"):
        h = (ix.astype(np.int64).astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
             ^ iy.astype(np.int64).astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
             ^ np.uint64(salt & 0xFFFFFFFFFFFFFFFF) * np.uint64(0x165667B19E3779F9))
        h ^= h >> np.uint64(30)
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(27)
        h *= np.uint64(0x94D049BB133111EB)
        h ^= h >> np.uint64(31)
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


#: above this many lattice points an octave is replaced by its mean: its cells are then far
#: smaller than a pixel (a view towards the horizon) and would only alias anyway
_MAX_LATTICE = 4_000_000


def value_noise(x: np.ndarray, y: np.ndarray, cell: float, salt: int) -> np.ndarray:
    """Smooth value noise in [0, 1] with lattice spacing ``cell`` metres, defined everywhere.

    The lattice values come from a hash of the integer cell coordinates; between them
    ``cv2.remap`` interpolates bicubically, which is far faster than evaluating the hash for
    every sample. Flat arrays in, flat float64 out.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.size == 0:
        return np.zeros(x.shape)
    u = x / cell
    v = y / cell
    iu0, iv0 = math.floor(np.min(u)) - 2, math.floor(np.min(v)) - 2
    iu1, iv1 = math.floor(np.max(u)) + 3, math.floor(np.max(v)) + 3
    nu, nv = iu1 - iu0 + 1, iv1 - iv0 + 1
    if nu * nv > _MAX_LATTICE or nu >= 32000 or nv >= 32000:
        return np.full(x.shape, 0.5)
    gu, gv = np.meshgrid(np.arange(iu0, iu1 + 1), np.arange(iv0, iv1 + 1))
    lattice = _hash_uniform(gu, gv, salt).astype(np.float32)
    # remap wants float32 maps; the offsets from the lattice origin stay small (< 32000) so
    # float32 keeps ~1e-3 cell precision, and remap itself resolves 1/32 cell: plenty for a
    # texture.
    # remap limits maps to < SHRT_MAX rows and columns: lay the samples out as rows of 1024.
    n = x.size
    width = 1024
    padded = -(-n // width) * width
    map_x = np.zeros(padded, np.float32)
    map_y = np.zeros(padded, np.float32)
    map_x[:n] = (u - iu0).reshape(-1)
    map_y[:n] = (v - iv0).reshape(-1)
    map_x = map_x.reshape(-1, width)
    map_y = map_y.reshape(-1, width)
    chunk = 16384  # rows per call, below SHRT_MAX
    out = np.empty(map_x.shape, np.float32)
    for i in range(0, map_x.shape[0], chunk):
        out[i : i + chunk] = cv2.remap(lattice, map_x[i : i + chunk], map_y[i : i + chunk], cv2.INTER_CUBIC,
                                       borderMode=cv2.BORDER_REPLICATE)
    out = out.reshape(-1)[:n]
    return np.clip(out.reshape(x.shape).astype(np.float64), 0.0, 1.0)


def _noise_quantile(q: float, std: float) -> float:
    """Approximate q-quantile of value noise (mean 0.5, the given std, roughly normal), so that
    a coverage fraction turns into a threshold."""
    q = min(max(q, 1e-6), 1 - 1e-6)
    return 0.5 + std * statistics.NormalDist().inv_cdf(q)


def _smoothstep(e0: float, e1: float, v: np.ndarray) -> np.ndarray:
    t = np.clip((v - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


@dataclass(frozen=True)
class PathFeature:
    """A straight gravel path or track: the one straight feature the ground may have.

    Its edges are soft (``edge_m``) so it cannot form a sharp square corner like a marker's.
    """

    #: a point on the path's centre line, world metres
    x: float
    y: float
    #: compass bearing of the path (0 = north-south)
    bearing_deg: float
    width_m: float = 2.5
    #: mean grey level of the path surface
    level: float = 165.0
    edge_m: float = 0.25


@dataclass(frozen=True)
class GroundTexture:
    """Procedural grass/soil ground in world coordinates, deterministic from ``seed``.

    Multi-octave value noise around ``mean`` plus darker bushes (large, soft) and stones
    (small), optionally a path. Everything is smooth at the scale of a marker cell, so the
    texture cannot contain a black square with a sharp grid of cells -- nothing ArUco-like.
    Call it as a texture, ``ground(x, y) -> intensity``; ``layers`` also gives a 0..1
    "soil" weight that the scene uses to tint grass green and soil brown.
    """

    seed: int = 0
    #: mean grey level and the amplitude of the noise around it
    mean: float = 120.0
    contrast: float = 34.0
    #: lattice spacings of the noise octaves in metres, coarse to fine, with their weights
    octaves: Tuple[float, ...] = (8.0, 2.0, 0.5, 0.15, 0.05)
    weights: Tuple[float, ...] = (0.35, 0.25, 0.2, 0.12, 0.08)
    #: fraction of the ground covered by dark bushes, and their darkening factor
    bushes: float = 0.08
    bush_dark: float = 0.55
    #: fraction covered by stones (small, dark-ish)
    stones: float = 0.03
    path: Optional[PathFeature] = None

    def __post_init__(self) -> None:
        if len(self.octaves) != len(self.weights):
            raise ValueError("GroundTexture: octaves and weights must have the same length")

    def _salt(self, k: int) -> int:
        return (self.seed * 1_000_003 + k * 7919) & 0xFFFFFFFFFFFFFFFF

    def layers(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(intensity 0..255, soil weight 0..1) at world points."""
        total = sum(self.weights)
        n = np.zeros(np.shape(x))
        for k, (cell, w) in enumerate(zip(self.octaves, self.weights)):
            n += (w / total) * value_noise(x, y, cell, self._salt(k))
        # Value noise sums pile up near 0.5; stretch back to roughly [-1, 1].
        level = self.mean + self.contrast * 2.5 * (n - 0.5)
        soil = _smoothstep(0.45, 0.65, value_noise(x, y, 6.0, self._salt(101)))
        if self.bushes > 0:
            b = value_noise(x, y, 1.5, self._salt(102)) * 0.7 + value_noise(x, y, 0.4, self._salt(103)) * 0.3
            thr = _noise_quantile(1.0 - self.bushes, 0.187)
            m = _smoothstep(thr - 0.04, thr + 0.06, b)
            # Foliage: light and shade inside the canopy, so a bush is not a flat dark blob.
            canopy = 1 + 0.5 * (value_noise(x, y, 0.12, self._salt(106)) - 0.5)
            level = level * (1 - m + m * self.bush_dark * canopy)
        if self.stones > 0:
            s = value_noise(x, y, 0.12, self._salt(104))
            thr = _noise_quantile(1.0 - self.stones, 0.245)
            level = level * (1 - 0.3 * _smoothstep(thr, thr + 0.06, s))
        if self.path is not None:
            p = self.path
            b = math.radians(p.bearing_deg)
            # Distance from the centre line (direction (sin b, cos b)).
            d = np.abs((x - p.x) * math.cos(b) - (y - p.y) * math.sin(b))
            on = 1 - _smoothstep(p.width_m / 2 - p.edge_m, p.width_m / 2 + p.edge_m, d)
            gravel = p.level + 0.4 * self.contrast * (value_noise(x, y, 0.08, self._salt(105)) - 0.5)
            level = level * (1 - on) + gravel * on
            soil = np.maximum(soil, on)
        return np.clip(level, 0.0, 255.0), soil

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.layers(x, y)[0]


def flat_texture(level: float) -> Texture:
    """A uniform plane: handy background for unit tests."""

    def texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.full(np.shape(x), float(level))

    return texture

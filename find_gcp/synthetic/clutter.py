"""Clutter on a survey site: stones lying over prints and ground, and marker look-alikes.

The field failures they model:

- a stone (a clod, a shoe, a dropped tool) lying on a marker's quiet zone and touching its
  black border: in the thresholded image the dark blob merges with the border, so the marker's
  outer contour is no longer a quadrilateral and the marker is lost;
- things on the ground that a detector may read as a marker: dark printed squares with light
  patches inside (signs, packaging), checkerboard paving, a neighbouring survey's markers of
  another dictionary, black squares with one light square inside (covers, boxes).

A :class:`Stone` is drawn over everything at its plane (``render_view(occluders=...)``); a
:class:`LookAlike` is rendered like a marker, with the same supersampled edges, but is not
part of the survey's truth (``render_view(lookalikes=...)`` puts it in ``View.lookalikes``,
flagged ``TruthMarker.lookalike``). Both are frozen values whose look is fixed by their
fields (a ``seed`` draws a stone's irregular outline), so a scene re-renders byte for byte.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Optional, Sequence, Tuple

import numpy as np

from find_gcp.dictionaries import get_dictionary, marker_cells, resolve_name

from .markers import SquareOnGround
from .render import value_noise

Cells = Tuple[Tuple[bool, ...], ...]

#: what :func:`random_lookalike` can make
LOOKALIKE_KINDS = ("blobs", "single", "checkerboard", "grid", "foreign")

#: harmonics of a stone's outline: a few low ones give a pebble, not a star
_HARMONICS = np.arange(2, 7, dtype=np.float64)


@lru_cache(maxsize=4096)
def _outline_terms(seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """Amplitudes (summing to 1, so the wobble stays in [-1, 1]) and phases of the harmonics."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5704E])
    amp = rng.uniform(0.3, 1.0, _HARMONICS.size) / _HARMONICS
    return amp / amp.sum(), rng.uniform(0.0, 2 * math.pi, _HARMONICS.size)


@dataclass(frozen=True)
class Stone:
    """A dark stone or object lying on the ground or on a print: an opaque irregular blob.

    Its outline is an ellipse of the same area as a circle of ``radius_m``, stretched by
    ``elongation`` along ``angle_deg``, whose radius wobbles by up to ``roughness`` with a few
    harmonics drawn from ``seed``. The edge is sharp in the world: inside a marker's box the
    renderer's supersampling anti-aliases it like the marker's own edges.
    """

    #: world centre, metres
    x: float
    y: float
    #: radius of the circle of the same area, metres
    radius_m: float
    #: mean grey level of its top
    grey: float = 55.0
    #: long axis over short axis, >= 1
    elongation: float = 1.0
    #: direction of the long axis, counter-clockwise from east
    angle_deg: float = 0.0
    #: relative amplitude of the outline's wobble (0: a clean ellipse), < 0.5
    roughness: float = 0.15
    #: relative amplitude of the shading inside (a rounded top, speckle); 0: flat ``grey``
    texture: float = 0.3
    #: draws the outline's harmonics and the speckle
    seed: int = 0
    #: height of the plane it lies in: 0 on the ground, a raised print's z to lie on that print
    z: float = 0.0

    def __post_init__(self) -> None:
        if not self.radius_m > 0:
            raise ValueError(f"Stone: radius_m must be positive, got {self.radius_m}")
        if not self.elongation >= 1:
            raise ValueError(f"Stone: elongation is long over short axis, >= 1, got {self.elongation}")
        if not 0 <= self.roughness < 0.5:
            raise ValueError(f"Stone: roughness must be in [0, 0.5), got {self.roughness}")
        if not 0 <= self.grey <= 255 or self.texture < 0:
            raise ValueError("Stone: grey must be a grey level 0..255 and texture >= 0")

    @property
    def extent_m(self) -> float:
        """Radius of a circle around the centre that holds the whole stone."""
        return self.radius_m * math.sqrt(self.elongation) * (1.0 + self.roughness)

    def outline_world(self, n: int = 16) -> np.ndarray:
        """World points of a polygon around the whole stone, for footprints in an image."""
        r = self.extent_m / math.cos(math.pi / n)
        a = np.arange(n) * (2 * math.pi / n)
        return np.stack([self.x + r * np.cos(a), self.y + r * np.sin(a), np.full(n, self.z)], axis=-1)

    def shade(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(value, covered) at world points on the stone's plane; value only meaningful where covered."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        value = np.zeros(x.shape)
        covered = np.zeros(x.shape, dtype=bool)
        ext = self.extent_m
        near = (np.abs(x - self.x) <= ext) & (np.abs(y - self.y) <= ext)
        if not near.any():
            return value, covered
        xs, ys = x[near], y[near]
        a = math.radians(self.angle_deg)
        e = math.sqrt(self.elongation)
        dx, dy = xs - self.x, ys - self.y
        u = (dx * math.cos(a) + dy * math.sin(a)) / e
        v = (dy * math.cos(a) - dx * math.sin(a)) * e
        rho = np.hypot(u, v)
        amp, phase = _outline_terms(self.seed)
        theta = np.arctan2(v, u)
        wobble = np.zeros_like(theta)
        for k, ak, pk in zip(_HARMONICS, amp, phase):
            wobble += ak * np.cos(k * theta + pk)
        r = self.radius_m * (1.0 + self.roughness * wobble)
        inside = rho < r
        level = np.full(xs.shape, float(self.grey))
        if self.texture > 0:
            t2 = np.minimum(rho / r, 1.0) ** 2
            speck = value_noise(xs, ys, max(self.radius_m / 3.0, 1e-3), self.seed)
            # lit top, darker flanks, and a speckle: the stone is a stone, not a flat disc
            level = level * (1.0 + self.texture * ((0.5 - t2) + (speck - 0.5)))
        idx = np.flatnonzero(near)
        covered[idx[inside]] = True
        value[idx[inside]] = np.clip(level[inside], 0.0, 255.0)
        return value, covered


def _as_cells(cells) -> Cells:
    return tuple(tuple(bool(c) for c in row) for row in np.asarray(cells, dtype=bool))


@dataclass(frozen=True)
class LookAlike(SquareOnGround):
    """A square on the ground that looks like a marker but is none of the survey's.

    Rendered like a marker (a supersampled box, the same sharp edges). Its pattern is either a
    grid of ``cells`` covering the whole square (checkerboard paving, a marker of another
    dictionary), or a dark square with light ``spots`` (irregular discs) and ``rects`` inside,
    placed freely, not on any cell grid. Make them with :func:`foreign_marker`,
    :func:`paving` or :func:`random_lookalike`.
    """

    #: one of ``LOOKALIKE_KINDS``, for reports
    kind: str
    #: world centre, metres
    x: float
    y: float
    #: side of the outer square, metres
    side_m: float
    #: counter-clockwise turn seen from above
    rotation_deg: float = 0.0
    #: rows of cells, True = light, covering the whole square; None: a dark square with spots
    cells: Optional[Cells] = None
    #: light irregular discs (u, v, radius, phase) in sides, (0, 0) = the top-left corner
    spots: Tuple[Tuple[float, float, float, float], ...] = ()
    #: light rectangles (u0, v0, u1, v1) in sides
    rects: Tuple[Tuple[float, float, float, float], ...] = ()
    black: float = 20.0
    white: float = 235.0
    #: light margin around the square, in cells (of ``grid`` when there are no ``cells``)
    quiet_zone_cells: float = 1.0
    #: cells along a side of the nominal grid when there are no ``cells``
    grid: int = 5
    #: False for things that are not prints (paving): no sun burn, ground tint kept
    printed: bool = True
    z: float = 0.0
    #: a marker of another dictionary: that dictionary and the id its own detector reads
    dictionary: str = ""
    marker_id: int = -1

    def __post_init__(self) -> None:
        if self.kind not in LOOKALIKE_KINDS:
            raise ValueError(f"LookAlike: kind must be one of {LOOKALIKE_KINDS}, got {self.kind!r}")
        if not self.side_m > 0:
            raise ValueError(f"LookAlike: side_m must be positive, got {self.side_m}")
        if self.cells is not None:
            cells = _as_cells(self.cells)
            if len(cells) < 2 or any(len(row) != len(cells) for row in cells):
                raise ValueError("LookAlike: cells must be a square grid of at least 2 x 2")
            object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "spots", tuple(tuple(float(v) for v in s) for s in self.spots))
        object.__setattr__(self, "rects", tuple(tuple(float(v) for v in r) for r in self.rects))

    @property
    def n_cells(self) -> int:
        return len(self.cells) if self.cells is not None else int(self.grid)

    def shade(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(value, covered) at world points on its plane, like :meth:`MarkerSpec.shade`."""
        pu, pv = self.world_to_local(x, y)
        n = self.n_cells
        covered = self.on_print(pu, pv)
        light = np.ones(np.shape(x), dtype=bool)  # the quiet zone
        inside = (pu >= 0) & (pu < n) & (pv >= 0) & (pv < n)
        if self.cells is not None:
            cells = np.asarray(self.cells, dtype=bool)
            iu = np.minimum(np.floor(pu[inside]).astype(np.int64), n - 1)
            iv = np.minimum(np.floor(pv[inside]).astype(np.int64), n - 1)
            light[inside] = cells[iv, iu]
        else:
            u, v = pu[inside] / n, pv[inside] / n
            lit = np.zeros(u.shape, dtype=bool)
            for cu, cv, r, phase in self.spots:
                du, dv = u - cu, v - cv
                rr = r * (1.0 + 0.25 * np.cos(3.0 * np.arctan2(dv, du) + phase))
                lit |= du * du + dv * dv < rr * rr
            for u0, v0, u1, v1 in self.rects:
                lit |= (u >= u0) & (u < u1) & (v >= v0) & (v < v1)
            light[inside] = lit
        return np.where(light, self.white, self.black), covered


def foreign_marker(dictionary, marker_id: int, x: float, y: float, side_m: float, rotation_deg: float = 0.0, *,
                   black: float = 20.0, white: float = 235.0, quiet_zone_cells: float = 1.0) -> LookAlike:
    """A marker of another dictionary: a neighbouring survey's, or an old print left on site."""
    name = resolve_name(dictionary)
    return LookAlike("foreign", x, y, side_m, rotation_deg, cells=_as_cells(marker_cells(name, int(marker_id))),
                     black=black, white=white, quiet_zone_cells=quiet_zone_cells, dictionary=name,
                     marker_id=int(marker_id))


def paving(x: float, y: float, side_m: float, tiles: int = 4, rotation_deg: float = 0.0, *, grout: bool = False,
           dark: float = 70.0, light: float = 175.0) -> LookAlike:
    """Paving: a checkerboard of ``tiles`` x ``tiles``, or with ``grout`` dark tiles in a light
    grid of joints as wide as a tile. Not a print: no quiet zone, no sun burn."""
    if grout:
        m = 2 * tiles + 1
        cells = [[i % 2 == 0 or j % 2 == 0 for j in range(m)] for i in range(m)]
        kind = "grid"
    else:
        cells = [[(i + j) % 2 == 1 for j in range(tiles)] for i in range(tiles)]
        kind = "checkerboard"
    return LookAlike(kind, x, y, side_m, rotation_deg, cells=_as_cells(cells), black=dark, white=light,
                     quiet_zone_cells=0.0, printed=False)


def random_lookalike(rng: np.random.Generator, x: float, y: float, side_m: float, *, kind: Optional[str] = None,
                     foreign: Sequence[str] = ("DICT_4X4_50", "DICT_5X5_50")) -> LookAlike:
    """A look-alike of a random (or the given) kind at (x, y), with a random turn and pattern.

    ``foreign`` lists the dictionaries a "foreign" marker is drawn from: leave the survey's own
    out of it, or the look-alike would be a real marker.
    """
    kind = kind if kind is not None else str(rng.choice(LOOKALIKE_KINDS))
    rotation = float(rng.uniform(0, 360))
    white = float(rng.choice([95.0, 235.0]))
    quiet = float(rng.choice([1.0, 2.0]))
    if kind == "foreign":
        name = resolve_name(str(rng.choice(list(foreign))))
        n_ids = int(get_dictionary(name).bytesList.shape[0])
        return foreign_marker(name, int(rng.integers(n_ids)), x, y, side_m, rotation, white=white,
                              quiet_zone_cells=quiet)
    if kind in ("checkerboard", "grid"):
        tiles = int(rng.integers(3, 7)) if kind == "checkerboard" else int(rng.integers(2, 4))
        return paving(x, y, side_m, tiles, rotation, grout=kind == "grid", dark=float(rng.uniform(50, 95)),
                      light=float(rng.uniform(150, 210)))
    border = float(rng.uniform(0.14, 0.24))
    if kind == "single":
        s = float(rng.uniform(0.15, 0.45))
        u0, v0 = (float(rng.uniform(border, 1 - border - s)) for _ in range(2))
        return LookAlike("single", x, y, side_m, rotation, rects=((u0, v0, u0 + s, v0 + s),), white=white,
                         quiet_zone_cells=quiet)
    if kind == "blobs":
        spots = []
        for _ in range(int(rng.integers(2, 6))):
            r = float(rng.uniform(0.06, 0.16))
            lo, hi = border + 1.25 * r, 1 - border - 1.25 * r  # 1.25: the outline's wobble
            u, v = rng.uniform(lo, hi, 2)
            spots.append((float(u), float(v), r, float(rng.uniform(0, 2 * math.pi))))
        return LookAlike("blobs", x, y, side_m, rotation, spots=tuple(spots), white=white, quiet_zone_cells=quiet)
    raise ValueError(f"random_lookalike: kind must be one of {LOOKALIKE_KINDS}, got {kind!r}")

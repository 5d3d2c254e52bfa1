"""Printed ArUco markers lying in the world: their geometry and their texture.

A marker's own frame follows OpenCV: cells are addressed (u, v) from its top-left corner, u
along its top edge to the right, v down its left edge; corners are listed top-left, top-right,
bottom-right, bottom-left, which is the order ``cv2.aruco`` reports them in (a test checks it
against the detector). With ``rotation_deg = 0`` the marker's top edge faces north, so it reads
upright in a yaw-0 nadir photo; positive rotation turns it counter-clockwise seen from above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

import cv2
import numpy as np

from find_gcp.dictionaries import DICT_3X3_32, get_dictionary, marker_cells  # noqa: F401  (re-exported)


def _dictionary(name) -> "cv2.aruco.Dictionary":
    """The ArUco dictionary for any spelling find-gcp accepts (``DICT_4X4_100``, ``3x3``, ``99``).

    One door for every module: the 3x3 set comes from find_gcp.dictionaries' frozen bits, so
    the synthetic markers are exactly the ones the detector reads.
    """
    return get_dictionary(name)


class SquareOnGround:
    """Geometry of anything square lying flat in the world: a printed marker or a look-alike.

    A mixin for frozen dataclasses with the fields ``x``, ``y`` (world centre, metres),
    ``side_m`` (side of the outer dark square), ``rotation_deg``, ``z`` (height of its plane)
    and ``quiet_zone_cells``, and an ``n_cells`` property (cells along a side). Local
    coordinates are in cells from the square's top-left corner, u right and v down.
    """

    #: a print is over-exposed by sun burn and stays neutral grey (see ``Effects.sun_burn``)
    printed = True

    @property
    def cell_m(self) -> float:
        return self.side_m / self.n_cells

    def _axes(self) -> Tuple[np.ndarray, np.ndarray]:
        """World directions of the square's u (right) and v (down) axes."""
        a = math.radians(self.rotation_deg)
        right = np.array([math.cos(a), math.sin(a)])
        down = np.array([math.sin(a), -math.cos(a)])
        return right, down

    def local_to_world(self, u, v) -> np.ndarray:
        """World (x, y, z) of local points given in cells from the top-left corner."""
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        v = np.asarray(v, dtype=np.float64).reshape(-1)
        right, down = self._axes()
        h = self.n_cells / 2.0
        du = (u - h) * self.cell_m
        dv = (v - h) * self.cell_m
        x = self.x + du * right[0] + dv * down[0]
        y = self.y + du * right[1] + dv * down[1]
        return np.stack([x, y, np.full_like(x, self.z)], axis=-1)

    def world_to_local(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Local (u, v) in cells of world points on the square's plane."""
        right, down = self._axes()
        dx = x - self.x
        dy = y - self.y
        h = self.n_cells / 2.0
        pu = (dx * right[0] + dy * right[1]) / self.cell_m + h
        pv = (dx * down[0] + dy * down[1]) / self.cell_m + h
        return pu, pv

    def on_print(self, pu: np.ndarray, pv: np.ndarray) -> np.ndarray:
        """Whether local points (cells) are on the print, quiet zone included."""
        q = self.quiet_zone_cells
        n = self.n_cells
        return (pu >= -q) & (pu < n + q) & (pv >= -q) & (pv < n + q)

    def corners_world(self, margin_cells: float = 0.0) -> np.ndarray:
        """The 4 corners (TL, TR, BR, BL) of the dark square grown by ``margin_cells``."""
        n = self.n_cells
        lo, hi = -margin_cells, n + margin_cells
        return self.local_to_world([lo, hi, hi, lo], [lo, lo, hi, hi])

    def outline_world(self, margin_cells: float = 0.0, per_edge: int = 8) -> np.ndarray:
        """Points along the square's outline, for bounding boxes through a distorted lens."""
        n = self.n_cells
        lo, hi = -margin_cells, n + margin_cells
        s = np.linspace(lo, hi, per_edge + 1)
        u = np.concatenate([s, np.full_like(s, hi), s[::-1], np.full_like(s, lo)])
        v = np.concatenate([np.full_like(s, lo), s, np.full_like(s, hi), s[::-1]])
        return self.local_to_world(u, v)


@dataclass(frozen=True)
class MarkerSpec(SquareOnGround):
    """One printed marker laid on the ground."""

    marker_id: int
    #: world position of the marker's centre, metres
    x: float
    y: float
    #: side of the outer black square (border included), metres
    side_m: float
    #: counter-clockwise turn seen from above; 0 = top edge faces north
    rotation_deg: float = 0.0
    dictionary: str = "DICT_4X4_100"
    #: printed grey levels 0..255 in the rendered image (Find-GCP's grey prints: white=95)
    black: float = 20.0
    white: float = 235.0
    border_bits: int = 1
    #: width of the white/grey margin around the black border, in cells (part of the print)
    quiet_zone_cells: float = 1.0
    #: height of the marker plane, metres (the ground is z = 0)
    z: float = 0.0

    def __post_init__(self) -> None:
        if not self.side_m > 0:
            raise ValueError(f"marker {self.marker_id}: side_m must be positive, got {self.side_m}")
        if self.border_bits < 1:
            raise ValueError(f"marker {self.marker_id}: border_bits must be >= 1, got {self.border_bits}")
        if self.quiet_zone_cells < 0:
            raise ValueError(f"marker {self.marker_id}: quiet_zone_cells must be >= 0")
        if not 0 <= self.black <= 255 or not 0 <= self.white <= 255:
            raise ValueError(f"marker {self.marker_id}: black and white must be grey levels 0..255")
        marker_cells(self.dictionary, int(self.marker_id), self.border_bits)  # validates the id

    @property
    def cells(self) -> np.ndarray:
        return marker_cells(self.dictionary, int(self.marker_id), self.border_bits)

    @property
    def n_cells(self) -> int:
        """Cells along a side, border included."""
        return int(self.cells.shape[0])

    def shade(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(value, covered) at world points on the marker plane.

        ``covered`` is True on the print (quiet zone included); ``value`` is only meaningful
        there. Cells are looked up by nearest cell, never interpolated: the print's edges are
        sharp in the world, so all anti-aliasing comes from the renderer's supersampling.
        """
        pu, pv = self.world_to_local(x, y)
        n = self.n_cells
        covered = self.on_print(pu, pv)
        iu = np.floor(pu).astype(np.int64)
        iv = np.floor(pv).astype(np.int64)
        on_grid = (iu >= 0) & (iu < n) & (iv >= 0) & (iv < n)
        white = np.ones(x.shape, dtype=bool)
        white[on_grid] = self.cells[iv[on_grid], iu[on_grid]]
        value = np.where(white, self.white, self.black)
        return value, covered


def shade_markers(markers: Sequence[SquareOnGround], x_of_z, fallback) -> Tuple[np.ndarray, np.ndarray]:
    """Helper for scenes: value and print coverage where rays meet the markers' planes.

    ``markers`` are :class:`MarkerSpec` or anything else with their geometry and a ``shade``
    (look-alikes); coverage counts only squares that are ``printed``.
    ``x_of_z(z)`` gives the world (x, y) of the samples on the plane at height z (cached per z
    by the caller); ``fallback`` is the ground value used where no marker covers a sample.
    Markers higher up are tested first, so a marker on a raised board hides what lies below.
    """
    value = np.array(fallback, dtype=np.float64, copy=True)
    weight = np.zeros(value.shape)
    done = np.zeros(value.shape, dtype=bool)
    for m in sorted(markers, key=lambda m: -m.z):
        x, y = x_of_z(m.z)
        v, cov = m.shade(x, y)
        cov &= ~done
        value[cov] = v[cov]
        weight[cov] = 1.0 if m.printed else 0.0
        done |= cov
    return value, weight

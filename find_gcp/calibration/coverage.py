"""Which parts of the image the board's corners reached, and what distortion model that supports.

Distortion is a polynomial in the radius; fitted on corners near the centre only, its high
orders (k3, then k2) are free to do anything at the image corners, and plain calibrateCamera
happily extrapolates tens of pixels of error there with a low RMS. So the model is chosen from
how far out the corners went.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Tuple

import numpy as np

#: coarse grid over the image: columns x rows
GRID = (8, 6)
#: reach (fraction of the half-diagonal) needed for k3, and for k2 (from synthetic trials: at
#: reach 0.44, fix-k3 errs ~5 px at the corners, fix-k2k3 ~11 px, the full model ~65 px)
FULL_REACH, K2_REACH = 0.85, 0.4


@dataclass(frozen=True)
class Coverage:
    grid: Tuple[int, int]
    #: (rows, cols) corner counts per cell
    counts: np.ndarray
    #: largest distance of a corner from the image centre, as a fraction of the half-diagonal
    reach: float

    @property
    def covered_fraction(self) -> float:
        return float((self.counts > 0).mean())

    @property
    def corner_cells_covered(self) -> Tuple[bool, bool, bool, bool]:
        """Top-left, top-right, bottom-right, bottom-left cells."""
        c = self.counts
        return bool(c[0, 0]), bool(c[0, -1]), bool(c[-1, -1]), bool(c[-1, 0])

    def supported_model(self) -> str:
        if all(self.corner_cells_covered) and self.reach >= FULL_REACH:
            return "full"
        if self.reach >= K2_REACH:
            return "fix-k3"
        return "fix-k2k3"

    def to_dict(self) -> dict:
        return {"grid": list(self.grid), "counts": self.counts.tolist(), "reach": round(self.reach, 4),
                "covered_fraction": round(self.covered_fraction, 4),
                "corner_cells_covered": list(self.corner_cells_covered)}


def measure(points: Iterable[np.ndarray], size: Tuple[int, int], grid: Tuple[int, int] = GRID) -> Coverage:
    w, h = size
    counts = np.zeros((grid[1], grid[0]), dtype=int)
    reach = 0.0
    half_diag = 0.5 * float(np.hypot(w, h))
    for pts in points:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        if not len(pts):
            continue
        c = np.clip((pts[:, 0] + 0.5) * grid[0] // w, 0, grid[0] - 1).astype(int)
        r = np.clip((pts[:, 1] + 0.5) * grid[1] // h, 0, grid[1] - 1).astype(int)
        np.add.at(counts, (r, c), 1)
        d = np.hypot(pts[:, 0] - (w - 1) / 2, pts[:, 1] - (h - 1) / 2) / half_diag
        reach = max(reach, float(d.max()))
    return Coverage(grid, counts, reach)

"""Calibration boards: what a board is, how it is laid out on paper, and its JSON definition.

A :class:`BoardSpec` carries everything needed to detect a printed board again: kind, squares,
sizes in millimetres, the ArUco dictionary and OpenCV's legacy-pattern flag. The board frame is
OpenCV's: origin at the board's top-left corner, x to the right, y down the page, millimetres
on paper and metres in object points (so calibrated poses come out in metres).

The layout (which squares are black, where each marker sits and its cells) is read from
OpenCV's own board object rather than re-derived, so the printed page, the synthetic test
images and the detector can never disagree about the pattern.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

from .. import dictionaries
from ..errors import CalibrationError
from . import _opencv

logger = logging.getLogger(__name__)

CHARUCO, CHESSBOARD = "charuco", "chessboard"
#: tag and version of a board definition file
BOARD_FORMAT, BOARD_VERSION = "find-gcp board", 1


@dataclass(frozen=True)
class BoardSpec:
    """A printed calibration board."""

    #: "charuco" or "chessboard"
    kind: str
    #: number of squares (columns, rows); a chessboard's inner corners are one fewer each way
    squares: Tuple[int, int]
    #: side of one square, millimetres as printed
    square_mm: float
    #: side of one ArUco marker (ChArUco only), millimetres
    marker_mm: Optional[float] = None
    #: ArUco dictionary name (ChArUco only), e.g. "DICT_4X4_50"
    dictionary: Optional[str] = None
    #: OpenCV's pre-4.6 layout for boards with an even number of rows (vendor boards need it)
    legacy: bool = False

    def __post_init__(self) -> None:
        if self.kind not in (CHARUCO, CHESSBOARD):
            raise CalibrationError(f"board kind must be {CHARUCO!r} or {CHESSBOARD!r}, got {self.kind!r}")
        cols, rows = (int(v) for v in self.squares)
        object.__setattr__(self, "squares", (cols, rows))
        if cols < 3 or rows < 3:
            raise CalibrationError(f"a board needs at least 3x3 squares, got {cols}x{rows}")
        if not self.square_mm > 0:
            raise CalibrationError(f"square size must be positive, got {self.square_mm} mm")
        object.__setattr__(self, "square_mm", float(self.square_mm))
        if self.kind == CHESSBOARD:
            if self.marker_mm is not None or self.dictionary is not None:
                raise CalibrationError("a plain chessboard has no markers: drop the marker size and dictionary")
            if cols == rows:
                # OpenCV cannot tell a square chessboard's orientation: corners would be
                # numbered inconsistently between views.
                raise CalibrationError(f"a chessboard must not be square ({cols - 1}x{rows - 1} inner corners); "
                                       "use e.g. 9x6 inner corners")
            return
        if self.marker_mm is None or self.dictionary is None:
            raise CalibrationError("a ChArUco board needs a marker size and a dictionary")
        object.__setattr__(self, "marker_mm", float(self.marker_mm))
        if not 0 < self.marker_mm < self.square_mm:
            raise CalibrationError(f"marker size ({self.marker_mm} mm) must be positive and smaller than the "
                                   f"square ({self.square_mm} mm); about 0.7x the square is usual")
        try:
            name = dictionaries.resolve_name(self.dictionary)
        except Exception as exc:  # the dictionary module's own message says what it accepts
            raise CalibrationError(f"board dictionary: {exc}") from exc
        object.__setattr__(self, "dictionary", name)
        needed = (cols * rows) // 2
        available = int(dictionaries.get_dictionary(name).bytesList.shape[0])
        if needed > available:
            raise CalibrationError(f"a {cols}x{rows} ChArUco board needs {needed} markers but {name} has "
                                   f"{available}; use fewer squares or a larger dictionary (e.g. DICT_4X4_100)")

    # ---- derived sizes ------------------------------------------------------------------

    @property
    def inner_corners(self) -> Tuple[int, int]:
        return self.squares[0] - 1, self.squares[1] - 1

    @property
    def corner_count(self) -> int:
        cols, rows = self.inner_corners
        return cols * rows

    @property
    def size_mm(self) -> Tuple[float, float]:
        return self.squares[0] * self.square_mm, self.squares[1] * self.square_mm

    @property
    def even_rows_changed(self) -> bool:
        """True when OpenCV's 4.6 layout change matters for this board (even number of rows)."""
        return self.kind == CHARUCO and self.squares[1] % 2 == 0

    def describe(self) -> str:
        cols, rows = self.squares
        if self.kind == CHESSBOARD:
            ic, ir = self.inner_corners
            return f"chessboard {cols}x{rows} squares ({ic}x{ir} inner corners), square {self.square_mm:g} mm"
        legacy = ", legacy pattern" if self.legacy else ""
        return (f"ChArUco {cols}x{rows} squares, square {self.square_mm:g} mm, marker {self.marker_mm:g} mm, "
                f"{self.dictionary}{legacy}")

    # ---- geometry -----------------------------------------------------------------------

    def corner_object_points(self) -> np.ndarray:
        """Board-frame (x, y, 0) in metres of every corner, indexed by corner id (ChArUco id, or
        chessboard corner index in OpenCV's row-major order)."""
        cols, rows = self.inner_corners
        c, r = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
        s = self.square_mm / 1000.0
        return np.stack([c.ravel() * s, r.ravel() * s, np.zeros(c.size)], axis=1)

    def opencv_board(self):
        """The OpenCV ``CharucoBoard`` in metres (ChArUco only)."""
        if self.kind != CHARUCO:
            raise CalibrationError("a chessboard has no OpenCV board object")
        return _opencv.charuco_board(self.squares, self.square_mm / 1000.0, self.marker_mm / 1000.0,
                                     dictionaries.get_dictionary(self.dictionary), self.legacy)

    def layout(self) -> "BoardLayout":
        return BoardLayout.of(self)

    # ---- definition file ----------------------------------------------------------------

    def to_dict(self) -> Dict[str, Any]:
        d: Dict[str, Any] = {"format": BOARD_FORMAT, "version": BOARD_VERSION, "type": self.kind,
                             "squares": list(self.squares), "inner_corners": list(self.inner_corners),
                             "square_mm": self.square_mm}
        if self.kind == CHARUCO:
            d.update(marker_mm=self.marker_mm, dictionary=self.dictionary,
                     dictionary_number=dictionaries.dictionary_number(self.dictionary),
                     legacy_pattern=self.legacy)
        d["description"] = self.describe()
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any], source: str = "board definition") -> "BoardSpec":
        if not isinstance(d, dict) or d.get("format") != BOARD_FORMAT:
            raise CalibrationError(f"{source}: not a find-gcp board definition (no \"format\": \"{BOARD_FORMAT}\"); "
                                   "write one with 'find-gcp board ... -o board.pdf'")
        try:
            kind = d["type"]
            spec = cls(kind=kind, squares=tuple(d["squares"]), square_mm=d["square_mm"],
                       marker_mm=d.get("marker_mm") if kind == CHARUCO else None,
                       dictionary=d.get("dictionary") if kind == CHARUCO else None,
                       legacy=bool(d.get("legacy_pattern", False)))
        except KeyError as exc:
            raise CalibrationError(f"{source}: missing key {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{source}: {exc}") from exc
        return spec

    def save(self, path: Union[str, os.PathLike]) -> None:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_dict(), f, indent=2)
            f.write("\n")

    @classmethod
    def load(cls, path: Union[str, os.PathLike]) -> "BoardSpec":
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as f:
                data = json.load(f)
        except OSError as exc:
            raise CalibrationError(f"{path}: cannot read board definition: {exc.strerror or exc}") from exc
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{path}:{exc.lineno}: not valid JSON: {exc.msg}") from exc
        return cls.from_dict(data, path)


@dataclass(frozen=True)
class BoardLayout:
    """Where the black is on a board, in board millimetres.

    ``squares[r, c]`` is -1 for a black square and otherwise the index into ``cells`` of the
    marker in that (white) square; a chessboard has -2 for white squares. ``cells[k]`` is the
    marker's (n+2, n+2) cell grid including its black border, True = white.
    """

    spec: BoardSpec
    squares: np.ndarray = field(repr=False)
    cells: np.ndarray = field(repr=False)
    marker_ids: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, spec: BoardSpec) -> "BoardLayout":
        cols, rows = spec.squares
        if spec.kind == CHESSBOARD:
            # OpenCV's pattern convention: the top-left square is black.
            r, c = np.mgrid[0:rows, 0:cols]
            squares = np.where((r + c) % 2 == 0, -1, -2)
            return cls(spec, squares, np.zeros((0, 1, 1), bool), np.zeros(0, int))
        board = spec.opencv_board()
        ids, corners = _opencv.charuco_markers(board)
        dictionary = dictionaries.get_dictionary(spec.dictionary)
        squares = np.full((rows, cols), -1, dtype=int)
        s = spec.square_mm / 1000.0
        for k, quad in enumerate(corners):
            centre = quad[:, :2].mean(axis=0)
            c, r = int(centre[0] // s), int(centre[1] // s)
            squares[r, c] = k
        cells = np.stack([_opencv.marker_cells(dictionary, i) for i in ids])
        return cls(spec, squares, cells, ids)

    def black_rectangles(self) -> List[Tuple[float, float, float, float]]:
        """Black areas as (x, y, width, height) mm, board frame; runs of black cells in a row
        are merged so PDF viewers show no hairline seams between them."""
        spec = self.spec
        s = spec.square_mm
        rects: List[Tuple[float, float, float, float]] = []
        rows, cols = self.squares.shape
        for r in range(rows):
            c = 0
            while c < cols:  # runs of black squares
                if self.squares[r, c] == -1:
                    c1 = c
                    while c1 < cols and self.squares[r, c1] == -1:
                        c1 += 1
                    rects.append((c * s, r * s, (c1 - c) * s, s))
                    c = c1
                else:
                    c += 1
        if spec.kind == CHARUCO:
            m = spec.marker_mm
            n = self.cells.shape[1]
            cell = m / n
            off = (s - m) / 2
            for (r, c), k in np.ndenumerate(self.squares):
                if k < 0:
                    continue
                x0, y0 = c * s + off, r * s + off
                for i in range(n):
                    j = 0
                    while j < n:
                        if not self.cells[k, i, j]:
                            j1 = j
                            while j1 < n and not self.cells[k, i, j1]:
                                j1 += 1
                            rects.append((x0 + j * cell, y0 + i * cell, (j1 - j) * cell, cell))
                            j = j1
                        else:
                            j += 1
        return rects

    def sample(self, x_mm: np.ndarray, y_mm: np.ndarray) -> np.ndarray:
        """Reflectance (0 black, 1 white) at board points; outside the board is white paper.

        Vectorised and exact (a step function), so a supersampled renderer turns it into a
        correctly anti-aliased photo.
        """
        x = np.asarray(x_mm, dtype=np.float64)
        y = np.asarray(y_mm, dtype=np.float64)
        spec = self.spec
        s = spec.square_mm
        rows, cols = self.squares.shape
        out = np.ones(np.broadcast_shapes(x.shape, y.shape))
        x, y = np.broadcast_to(x, out.shape), np.broadcast_to(y, out.shape)
        ok = np.isfinite(x) & np.isfinite(y)
        xi = np.where(ok, x, -1.0)
        yi = np.where(ok, y, -1.0)
        c = np.floor(xi / s).astype(np.int64)
        r = np.floor(yi / s).astype(np.int64)
        inside = ok & (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
        state = np.full(out.shape, -2, dtype=np.int64)
        state[inside] = self.squares[r[inside], c[inside]]
        out[state == -1] = 0.0
        marked = state >= 0
        if np.any(marked):
            n = self.cells.shape[1]
            off = (s - spec.marker_mm) / 2
            cell = spec.marker_mm / n
            u = np.floor((xi[marked] - c[marked] * s - off) / cell).astype(np.int64)
            v = np.floor((yi[marked] - r[marked] * s - off) / cell).astype(np.int64)
            in_marker = (u >= 0) & (u < n) & (v >= 0) & (v < n)
            vals = np.ones(u.shape)
            k = state[marked]
            vals[in_marker] = self.cells[k[in_marker], v[in_marker], u[in_marker]].astype(np.float64)
            out[marked] = vals
        return out

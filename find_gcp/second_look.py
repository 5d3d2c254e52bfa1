"""A second look for markers OpenCV's detector missed or could not decode.

OpenCV finds candidate quads in adaptively thresholded copies of the photo (windows of 3, 13
and 23 px by default), then reads each quad's bits by Otsu-thresholding its cells and rejects it
when one border cell reads white or the bits match no id. Drone markers fail both steps:

- a small marker on bright ground, or a grey print whose quiet zone merges with the soil, never
  becomes a separate dark blob at any of the three windows; a window of 7 px, between OpenCV's
  3 and 13, separates 10-20 px markers that the others merge or break;
- a burnt print's black border is thinned by glare until a border cell's mean reads white; a
  marker in a shadow's edge has cells on both sides of one global threshold.

So, when ``DetectorConfig.second_look`` is on:

1. one more detection pass with a single threshold window (:data:`EXTRA_WINDOW_PX`), keeping
   markers the first pass did not find (about a third of the first pass's time);
2. every quad either pass rejected is read again, here: the middle of each cell is sampled
   (:func:`find_gcp.detect.sample_cells`), the cells are split into dark and light by the
   largest gap in their sorted values, the border must be dark, and the inner bits must equal
   an id of the dictionary exactly (in one of its four turns). No error correction: in the
   3x3 set one misread cell is another id.

Whatever is found here goes through the same alignment and decode-margin check as OpenCV's
reads (``Detector.measure``), so it meets the same bar for false ids.
"""

from __future__ import annotations

import logging
from functools import lru_cache
from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from . import dictionaries

if TYPE_CHECKING:  # pragma: no cover
    from .detect import Detector

logger = logging.getLogger(__name__)

#: the extra pass's adaptive threshold window, pixels
EXTRA_WINDOW_PX = 7
#: rejected quads smaller than this (side, pixels) carry too few pixels per cell to read
MIN_SIDE_PX = 6.0
#: the dark/light split must be at least this wide (grey levels) to read any bit
MIN_GAP = 12.0


def extra_parameters(params: "cv2.aruco.DetectorParameters") -> "cv2.aruco.DetectorParameters":
    """The first pass's parameters with a single threshold window of :data:`EXTRA_WINDOW_PX`."""
    extra = cv2.aruco.DetectorParameters()
    for name in dir(params):
        if not name.startswith("_") and not callable(getattr(params, name)):
            try:
                setattr(extra, name, getattr(params, name))
            except (AttributeError, TypeError):  # read-only in some versions
                pass
    extra.adaptiveThreshWinSizeMin = EXTRA_WINDOW_PX
    extra.adaptiveThreshWinSizeMax = EXTRA_WINDOW_PX
    extra.adaptiveThreshWinSizeStep = 10
    return extra


@lru_cache(maxsize=64)
def _codes(dictionary: str) -> Tuple[np.ndarray, np.ndarray]:
    """Every id's inner bits in its four turns: (bits (ids*4, k*k) bool, (id, turn) pairs)."""
    info = dictionaries.info(dictionary)
    rows, keys = [], []
    for marker_id in range(info.n_markers):
        bits = dictionaries.marker_bits(dictionary, marker_id).astype(bool)
        for turn in range(4):
            rows.append(np.rot90(bits, -turn).reshape(-1))
            keys.append((marker_id, turn))
    return np.array(rows), np.array(keys)


#: scales tried when a rejected quad's outer ring reads light: the quad is then the outline of
#: the marker with (part of) its quiet zone, merged with light ground -- a grey print's 2-cell
#: quiet zone makes a 3x3 marker's quad up to 1.8x too large
SHRINK = (0.86, 0.80, 0.74, 0.68, 0.62, 0.56)


def read_quad(gray: np.ndarray, quad: np.ndarray, dictionary: str, border_bits: int) -> Optional[Tuple[np.ndarray, int]]:
    """Read a candidate quad: (corners in the marker's own order, id), or None.

    The quad's corners may be in any cyclic order (OpenCV's rejected candidates are); the
    returned corners start at the marker's top-left. A quad whose outer ring reads light is
    read again shrunk towards its centre (:data:`SHRINK`).
    """
    quad = np.asarray(quad, dtype=np.float64).reshape(4, 2)
    k = dictionaries.info(dictionary).marker_size
    n = k + 2 * border_bits
    read, ring_light, _ = _read_cells(gray, quad, dictionary, n, border_bits)
    if read is not None or not ring_light:
        return read
    # Several scales may read; the one whose cells sit furthest from the threshold fits best.
    centre = quad.mean(axis=0)
    best, best_margin = None, 0.0
    for scale in SHRINK:
        read, _, margin = _read_cells(gray, centre + scale * (quad - centre), dictionary, n, border_bits)
        if read is not None and margin > best_margin:
            best, best_margin = read, margin
    return best


def _read_cells(gray: np.ndarray, quad: np.ndarray, dictionary: str, n: int,
                border_bits: int) -> Tuple[Optional[Tuple[np.ndarray, int]], bool, float]:
    """One read of ``quad`` as ``n`` x ``n`` cells: (read or None, outer ring has light cells,
    smallest distance of a cell from the threshold as a fraction of the dark-light range)."""
    from .detect import sample_cells

    values = sample_cells(gray, quad, n)
    ordered = np.sort(values.reshape(-1))
    gaps = np.diff(ordered)
    split = int(np.argmax(gaps))
    if gaps[split] < MIN_GAP:
        return None, False, 0.0
    threshold = (ordered[split] + ordered[split + 1]) / 2
    margin = float(gaps[split] / 2 / max(ordered[-1] - ordered[0], 1e-9))
    light = values > threshold
    border = np.ones((n, n), dtype=bool)
    border[border_bits:n - border_bits, border_bits:n - border_bits] = False
    if light[border].any():
        return None, bool(light[border].mean() > 0.5), margin
    inner = light[border_bits:n - border_bits, border_bits:n - border_bits].reshape(-1)
    codes, keys = _codes(dictionary)
    hits = np.flatnonzero(np.all(codes == inner, axis=1))
    if len(hits) != 1:  # none, or a pattern that is two ids (a symmetric code): not readable
        return None, False, margin
    marker_id, turn = (int(v) for v in keys[hits[0]])
    # values sampled from corners q are the marker turned by -turn, so its top-left is q[turn]
    return (np.roll(quad, -turn, axis=0), marker_id), False, margin


def _near(quad: np.ndarray, found: Sequence[np.ndarray]) -> bool:
    """True when ``quad``'s centre lies inside (or within half a side of) a marker already found."""
    c = quad.mean(axis=0)
    for f in found:
        side = float(np.mean(np.linalg.norm(f - np.roll(f, -1, axis=0), axis=1)))
        if np.linalg.norm(f.mean(axis=0) - c) < 0.75 * side:
            return True
    return False


def _side(quad: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1)))


def look_again(gray: np.ndarray, detector: "Detector", found: Sequence[np.ndarray],
               rejected: Sequence[np.ndarray]) -> List[Tuple[np.ndarray, int]]:
    """Reads (corners, id) the first pass missed; see the module text."""
    from .detect import _normalise_output

    known = [np.asarray(q, dtype=np.float64).reshape(4, 2) for q in found]
    new: List[Tuple[np.ndarray, int]] = []
    corners, ids, rejected_extra = detector._extra_detector.detectMarkers(gray)
    for quad, marker_id in zip(*_normalise_output(corners, ids)):
        if not _near(quad, known):
            new.append((quad, marker_id))
            known.append(quad)
    candidates = list(rejected)
    if rejected_extra is not None:
        candidates += [np.asarray(c, dtype=np.float64).reshape(4, 2) for c in rejected_extra]
    for quad in candidates:
        if _side(quad) < MIN_SIDE_PX or _near(quad, known):
            continue
        read = read_quad(gray, quad, detector.config.dictionary, detector._border_bits)
        if read is not None:
            new.append(read)
            known.append(read[0])
    if new:
        logger.debug("second look: %d more reads", len(new))
    return new

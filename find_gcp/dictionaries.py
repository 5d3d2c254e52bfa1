"""ArUco marker dictionaries: every OpenCV predefined one, and Find-GCP's 3x3 set.

A dictionary can be named three ways, all case-insensitive:

- OpenCV's name: ``DICT_4X4_100``, ``DICT_APRILTAG_36h11`` (the ``DICT_`` prefix may be left out);
- Find-GCP's number (``gcp_find.py -d N``), which is OpenCV's own enum value: 0 = ``DICT_4X4_50`` ...
  21 = ``DICT_ARUCO_MIP_36h12``;
- ``99``, ``3x3`` or ``DICT_3X3_32``: the 32 markers of 3x3 cells that Find-GCP generates with
  ``cv2.aruco.extendDictionary(32, 3)``.

Markers of that 3x3 set have been printed and laid out on survey sites, so they must be read
exactly as Find-GCP reads them. OpenCV generates the set from a random generator at run time;
an OpenCV release that changed the generator would silently change every id. So the bits are
frozen here (``_DICT_3X3_32_BITS``) and a test checks that they still equal OpenCV's generator.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import List, Optional, Tuple, Union

import cv2
import numpy as np

from .errors import ConfigError

logger = logging.getLogger(__name__)

#: Find-GCP's number for its 3x3 dictionary
FIND_GCP_3X3_NUMBER = 99
DICT_3X3_32 = "DICT_3X3_32"

# OpenCV's predefined dictionaries in enum order; the index is Find-GCP's -d number.
_PREDEFINED = (
    "DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000",
    "DICT_5X5_50", "DICT_5X5_100", "DICT_5X5_250", "DICT_5X5_1000",
    "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250", "DICT_6X6_1000",
    "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11",
    "DICT_ARUCO_MIP_36h12",
)

# The 32 markers of cv2.aruco.extendDictionary(32, 3) (OpenCV 4.8 and 5.1 agree), row-major
# cells of the 3x3 inner grid, 1 = white. Frozen: see the module docstring.
_DICT_3X3_32_BITS = (
    "011110010", "100010111", "110100101", "100001101", "011001010", "000110101", "011111011",
    "011001111", "110100010", "001000001", "001111110", "101110010", "000011010", "100101100",
    "001001000", "111110000", "111011110", "001111000", "110001001", "101101010", "001010000",
    "011010100", "000001100", "000000110", "111110101", "010000100", "111010000", "000010101",
    "100100010", "001011110", "010000011", "101110001",
)


@dataclass(frozen=True)
class DictionaryInfo:
    """A dictionary's names, for listing and for messages."""

    name: str
    #: Find-GCP's -d number
    number: int
    marker_size: int
    n_markers: int


def _canonical(name: str) -> str:
    upper = name.strip().upper()
    if not upper.startswith("DICT_"):
        upper = "DICT_" + upper
    return upper


_BY_UPPER = {n.upper(): n for n in _PREDEFINED}
_BY_UPPER[DICT_3X3_32] = DICT_3X3_32


def resolve_name(value: Union[str, int]) -> str:
    """Canonical dictionary name for any accepted spelling: ``1``, ``"1"``, ``"dict_4x4_100"``, ``"3x3"``."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        number = int(value)
    else:
        text = str(value).strip()
        if text.lstrip("-").isdigit():
            number = int(text)
        elif text.lower() in ("3x3", "3x3_32"):
            return DICT_3X3_32
        else:
            name = _BY_UPPER.get(_canonical(text))
            if name is None:
                import difflib

                hint = difflib.get_close_matches(_canonical(text), list(_BY_UPPER), n=1)
                raise ConfigError(
                    f"unknown marker dictionary {value!r}"
                    + (f"; did you mean {_BY_UPPER[hint[0]]!r}?" if hint else "")
                    + " (find-gcp detect --list shows them all)"
                )
            return name
    if number == FIND_GCP_3X3_NUMBER:
        return DICT_3X3_32
    if 0 <= number < len(_PREDEFINED):
        return _PREDEFINED[number]
    raise ConfigError(
        f"unknown marker dictionary number {number}: use 0-{len(_PREDEFINED) - 1} "
        f"(OpenCV's predefined dictionaries) or {FIND_GCP_3X3_NUMBER} (Find-GCP's 3x3 set)"
    )


def dictionary_number(name: str) -> int:
    """Find-GCP's -d number of a dictionary."""
    name = resolve_name(name)
    if name == DICT_3X3_32:
        return FIND_GCP_3X3_NUMBER
    return _PREDEFINED.index(name)


def bits_3x3() -> np.ndarray:
    """The frozen 3x3 set as a (32, 3, 3) uint8 array of cells (1 = white)."""
    return np.array([[int(c) for c in row] for row in _DICT_3X3_32_BITS], dtype=np.uint8).reshape(32, 3, 3)


@lru_cache(maxsize=None)
def _build(name: str) -> "cv2.aruco.Dictionary":
    if name == DICT_3X3_32:
        bits = bits_3x3()
        byte_list = np.concatenate(
            [cv2.aruco.Dictionary.getByteListFromBits(b) for b in bits], axis=0
        )
        # maxCorrectionBits 0: the set's minimum distance is 1, so no error can be corrected
        # (the same value extendDictionary computes for it).
        return cv2.aruco.Dictionary(byte_list, 3, 0)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def get_dictionary(value: Union[str, int]) -> "cv2.aruco.Dictionary":
    """The OpenCV dictionary for any accepted spelling (see the module docstring).

    The returned object is shared: do not modify it.
    """
    return _build(resolve_name(value))


def marker_bits(value: Union[str, int], marker_id: int) -> np.ndarray:
    """The inner cells of one marker, (n, n) uint8 with 1 = white, in the marker's own orientation."""
    d = get_dictionary(value)
    n_markers = int(np.asarray(d.bytesList).shape[0])
    if not 0 <= marker_id < n_markers:
        raise ConfigError(f"marker id {marker_id} is not in {resolve_name(value)} (ids 0-{n_markers - 1})")
    bits = cv2.aruco.Dictionary.getBitsFromByteList(d.bytesList[marker_id : marker_id + 1], d.markerSize)
    return np.asarray(bits, dtype=np.uint8).reshape(d.markerSize, d.markerSize)


@lru_cache(maxsize=4096)
def marker_cells(value: Union[str, int], marker_id: int, border_bits: int = 1) -> np.ndarray:
    """A marker as printed: its inner cells inside a black border ``border_bits`` cells wide.

    A read-only (n+2b, n+2b) bool array, True = white, in the marker's own orientation. The one
    place every module (detector scoring, synthetic scenes, printing, boards) gets cells from.
    """
    if border_bits < 1:
        raise ConfigError(f"a marker border is at least 1 cell wide, got {border_bits}")
    cells = np.pad(marker_bits(value, marker_id).astype(bool), border_bits, constant_values=False)
    cells.setflags(write=False)
    return cells


#: a code whose white cells are one 4-connected clump within a block of this many cells a side
#: is "spot-like"
SPOT_BLOCK_CELLS = 2


@lru_cache(maxsize=4096)
def spot_like(value: Union[str, int], marker_id: int) -> bool:
    """True when the marker's white cells are one small clump, within a block of
    :data:`SPOT_BLOCK_CELLS` x :data:`SPOT_BLOCK_CELLS` cells: the marker is then a dark square
    with one light spot, which is what many things on the ground look like (a drain, a bucket,
    a look-alike print), so its read must fit more closely. In Find-GCP's 3x3 set these are ids
    12, 14 and 23; in the DICT_4X4 sets id 17 (a 2x2 block), which every dark square with one
    light square spot near that place reads as."""
    bits = marker_bits(value, marker_id).astype(np.uint8)
    rows, cols = np.nonzero(bits)
    if not rows.size or max(np.ptp(rows), np.ptp(cols)) >= SPOT_BLOCK_CELLS:
        return False
    n_labels, _ = cv2.connectedComponents(bits, connectivity=4)
    return n_labels == 2  # the background and one clump


@lru_cache(maxsize=64)
def turned_bits(value: Union[str, int], first: Optional[int] = None) -> np.ndarray:
    """Every id's inner bits in its four turns, read-only (ids, 4, k * k) bool: ``[i, t]`` is id
    ``i`` turned clockwise by ``t`` quarter turns, flattened row by row. The first ``first`` ids
    only, when given."""
    name = resolve_name(value)
    n = info(name).n_markers if first is None else min(first, info(name).n_markers)
    ids = np.stack([marker_bits(name, i).astype(bool) for i in range(n)])  # (n, k, k)
    out = np.stack([np.rot90(ids, -turn, axes=(1, 2)).reshape(n, -1) for turn in range(4)], axis=1)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=64)
def min_distance(value: Union[str, int], first: Optional[int] = None) -> int:
    """The fewest cells in which two ids differ in any turn, or one id from itself turned (a
    marker is read in whichever turn fits; 0 when some id looks the same turned): 1 in the 3x3
    set, where one misread cell is another id, 3 in DICT_4X4_100. Among the ``first`` ids only,
    when given. Counted from the bits, so it does not depend on the OpenCV version (whose
    ``maxCorrectionBits`` differs between 4.8 and 5.x for some sets)."""
    bits = turned_bits(value, first)  # (n, 4, k * k)
    n, size = bits.shape[0], bits.shape[2]
    weights = 1 << np.arange(size, dtype=np.uint64)
    codes = [(bits[:, turn] * weights).sum(axis=1, dtype=np.uint64) for turn in range(4)]
    popcount = np.array([bin(b).count("1") for b in range(256)], dtype=np.uint8)
    best = size
    for turn, turned in enumerate(codes):
        for start in range(0, n, 256):  # a block of ids against every id, as bytes
            xor = codes[0][start:start + 256, None] ^ turned[None, :]
            d = popcount[xor.view(np.uint8)].reshape(*xor.shape, 8).sum(axis=2)
            if turn == 0:
                block = np.arange(start, min(start + 256, n))
                d[block - start, block] = size  # an id is not another id
            best = min(best, int(d.min()))
    return best


def info(value: Union[str, int]) -> DictionaryInfo:
    name = resolve_name(value)
    d = get_dictionary(name)
    return DictionaryInfo(name, dictionary_number(name), int(d.markerSize), int(np.asarray(d.bytesList).shape[0]))


def list_dictionaries() -> List[DictionaryInfo]:
    """Every dictionary, in Find-GCP number order (the 3x3 set, 99, last)."""
    return [info(n) for n in _PREDEFINED] + [info(DICT_3X3_32)]


def all_names() -> Tuple[str, ...]:
    return _PREDEFINED + (DICT_3X3_32,)

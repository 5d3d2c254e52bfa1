"""Choose the ids of a dictionary that are hardest to mistake for one another.

Two markers' distance is the number of cells that differ, minimised over the four rotations
of one of them (a marker lies on the ground in any orientation, so a misread that turns A into
a rotated B gives B's id). A set's distance is the smallest distance between two of its
markers: a set of distance d survives any d-1 misread cells without one laid-out GCP being
read as another. (A marker's distance to its *own* rotations is left out: a misread that only
rotates a marker keeps its id, and a GCP's centre does not depend on orientation.)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import List, Optional, Tuple

import numpy as np

from .. import dictionaries
from ..errors import ConfigError

logger = logging.getLogger(__name__)

# population count of every byte, for numpy versions without np.bitwise_count (< 2.0)
_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)

#: seeds tried by the search (each id below this is one greedy start); bounds the run time
_MAX_SEEDS = 64


@dataclass(frozen=True)
class Suggestion:
    dictionary: str
    #: chosen ids, ascending
    ids: Tuple[int, ...]
    #: smallest rotation-aware Hamming distance between two chosen markers
    min_distance: int
    #: the same for the whole dictionary (1 means: one misread cell can turn an id into another)
    dictionary_distance: int
    #: cells per marker (inner grid), for context
    bits: int

    @property
    def warnings(self) -> List[str]:
        out = []
        if self.min_distance <= 1:
            out.append(f"these {len(self.ids)} markers of {self.dictionary} differ by a single cell: one misread "
                       "cell (sun glare, a leaf, dirt) can turn one of your GCPs into another; use fewer ids "
                       "or a larger dictionary")
        spots = [i for i in self.ids if dictionaries.spot_like(self.dictionary, i)]
        if spots:
            if len(spots) == 1:
                which, them = f"id {spots[0]} is a dark square", "it"
            else:
                which, them = f"ids {', '.join(map(str, spots))} are dark squares", "them"
            out.append(f"{which} with one small light clump, which things on the ground can look like; reads of "
                       f"{them} must fit more closely, so lay {them} out on clean ground")
        if self.dictionary_distance <= 1:
            out.append(f"in {self.dictionary} some markers differ by a single cell, so single-cell errors turn one "
                       "id into another; only lay out the suggested ids and treat reads of other ids as errors")
        return out


def _packed(dictionary: str) -> np.ndarray:
    """All markers in all 4 rotations as bit-packed rows: (n_markers, 4, n_bytes) uint8."""
    info = dictionaries.info(dictionary)
    grids = np.stack([dictionaries.marker_bits(dictionary, i) for i in range(info.n_markers)])
    rotations = np.stack([np.rot90(grids, k, axes=(1, 2)) for k in range(4)], axis=1)
    return np.packbits(rotations.reshape(info.n_markers, 4, -1).astype(np.uint8), axis=2)


@lru_cache(maxsize=8)
def distance_matrix(dictionary: str) -> np.ndarray:
    """(n, n) rotation-aware Hamming distances; the diagonal is set to the number of cells + 1."""
    name = dictionaries.resolve_name(dictionary)
    packed = _packed(name)
    upright = packed[:, 0, :]  # (n, B)
    n, bits = packed.shape[0], dictionaries.info(name).marker_size ** 2
    dist = np.full((n, n), bits + 1, dtype=np.int16)
    for k in range(4):
        # row i against every marker j rotated k times; chunked to keep memory small
        for start in range(0, n, 256):
            xor = upright[start : start + 256, None, :] ^ packed[None, :, k, :]
            d = _POPCOUNT[xor].sum(axis=2, dtype=np.int16)
            dist[start : start + 256] = np.minimum(dist[start : start + 256], d)
    np.fill_diagonal(dist, bits + 1)
    dist.setflags(write=False)
    return dist


def set_distance(dictionary: str, ids: List[int]) -> int:
    """Smallest rotation-aware distance between two of ``ids``."""
    if len(ids) < 2:
        raise ConfigError("the distance of a set needs at least two ids")
    d = distance_matrix(dictionaries.resolve_name(dictionary))
    sub = d[np.ix_(ids, ids)]
    return int(sub.min())


def _greedy(dist: np.ndarray, seed: int, threshold: int, count: int) -> List[int]:
    """Ids at distance >= threshold from each other, from ``seed``, lowest id first."""
    chosen = [seed]
    ok = dist[seed] >= threshold
    ok[seed] = False  # the diagonal is "far" on purpose (see distance_matrix): exclude it here
    while len(chosen) < count:
        candidates = np.flatnonzero(ok)
        if candidates.size == 0:
            break
        nxt = int(candidates[0])
        chosen.append(nxt)
        ok &= dist[nxt] >= threshold
        ok[nxt] = False
    return chosen


def suggest_ids(dictionary: str, count: int) -> Suggestion:
    """``count`` ids of ``dictionary`` with the largest minimum mutual distance we can find,
    leaving out spot-like ids (``dictionaries.spot_like``) while the others suffice.

    Search: for each distance from the largest possible down, try greedy first-fit picks from
    each of the first ids as seed; the first distance at which one seed reaches ``count`` ids
    wins (ties: the lowest seed). Deterministic; not guaranteed optimal for large dictionaries,
    but each answer's distance is computed exactly.
    """
    name = dictionaries.resolve_name(dictionary)
    info = dictionaries.info(name)
    if not 2 <= count <= info.n_markers:
        raise ConfigError(f"--suggest needs 2-{info.n_markers} ids for {name} (it has {info.n_markers} markers), got {count}")
    full = distance_matrix(name)
    whole = int(full.min())
    bits = info.marker_size ** 2
    # Spot-like ids (one small clump of white cells) are what a dark square with a light spot on
    # the ground reads as: left out while enough others remain, at any distance.
    spots = [i for i in range(info.n_markers) if dictionaries.spot_like(name, i)]
    spotless = full.copy()
    spotless[spots, :] = 0
    spotless[:, spots] = 0
    others = [i for i in range(info.n_markers) if i not in spots]
    if count <= len(others):
        ids = _search(spotless, [i for i in others if i < _MAX_SEEDS], count, bits, whole)
        if ids is not None:
            return Suggestion(name, ids, set_distance(name, list(ids)), whole, bits)
    ids = _search(full, range(min(info.n_markers, _MAX_SEEDS)), count, bits, whole)
    if count > len(others):
        # as few spot-like ids as it takes, unless they would buy a larger distance
        fewest = tuple(sorted(others + spots[:count - len(others)]))
        if ids is None or set_distance(name, list(ids)) <= set_distance(name, list(fewest)):
            ids = fewest
    if ids is None:  # every set has at least the whole dictionary's distance: the first ids will do
        ids = tuple(range(count))
    return Suggestion(name, ids, set_distance(name, list(ids)), whole, bits)


def _search(dist: np.ndarray, seeds, count: int, bits: int, whole: int) -> Optional[Tuple[int, ...]]:
    """The first greedy pick of ``count`` ids, from the largest distance down (None: none)."""
    for threshold in range(bits, 0, -1):
        if threshold < whole:
            break
        for seed in seeds:
            chosen = _greedy(dist, seed, threshold, count)
            if len(chosen) == count:
                return tuple(sorted(chosen))
    return None

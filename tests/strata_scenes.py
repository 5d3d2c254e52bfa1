"""Photos of the strata bench (``bench/detect_strata.py``) for tests that pin a case the bench
found (shared by several test modules)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import detect_strata as strata  # noqa: E402  (a script in bench/, not a package)


def strata_scene(k: int, seed: int, dictionary: str = "DICT_3X3_32", *, negative: bool = False,
                 full_shade: bool = False):
    """Photo ``k`` of the bench's mix at ``seed`` (1600x1200), as ``bench/detect_strata.py``
    renders it: one of its extra photos without markers with ``negative``, and with
    ``full_shade`` in the full shade of trees with ragged edges (``--shade-darkness 0.8-0.93
    --ragged``) instead of the default half shade."""
    shade = ((0.8, 0.93), strata.SIDE_BINS, True) if full_shade else ()
    return strata.make_scene((k, seed, dictionary, (1600, 1200), None, negative) + shade)

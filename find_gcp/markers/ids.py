"""Marker id lists as surveyors type them: ``0-9``, ``1,3,7-9``."""

from __future__ import annotations

from typing import List

from .. import dictionaries
from ..errors import ConfigError


def parse_ids(text: str, dictionary: str) -> List[int]:
    """The ids of ``text`` in the order given, each once; every id must be in ``dictionary``."""
    info = dictionaries.info(dictionary)
    valid = f"{info.name} has ids 0-{info.n_markers - 1}"
    ids: List[int] = []
    parts = [p.strip() for p in str(text).split(",")]
    if not any(parts):
        raise ConfigError(f"no marker ids given: use e.g. 0-9 or 1,3,7-9 ({valid})")
    for part in parts:
        if not part:
            raise ConfigError(f"empty item in id list {text!r}: use e.g. 1,3,7-9")
        lo_text, sep, hi_text = part.partition("-")
        try:
            lo = int(lo_text)
            hi = int(hi_text) if sep else lo
        except ValueError:
            raise ConfigError(f"bad marker id {part!r} in {text!r}: use whole numbers and ranges such as 7-9") from None
        if hi < lo:
            raise ConfigError(f"id range {part!r} runs backwards: write it {hi}-{lo}")
        for marker_id in (lo, hi):
            if not 0 <= marker_id < info.n_markers:
                raise ConfigError(f"marker id {marker_id} is not in the dictionary: {valid}")
        for marker_id in range(lo, hi + 1):
            if marker_id not in ids:
                ids.append(marker_id)
    return ids


def format_ids(ids: List[int]) -> str:
    """The shortest ``--ids`` text for a list: consecutive ids as ranges."""
    out: List[str] = []
    ordered = sorted(set(ids))
    i = 0
    while i < len(ordered):
        j = i
        while j + 1 < len(ordered) and ordered[j + 1] == ordered[j] + 1:
            j += 1
        out.append(str(ordered[i]) if i == j else f"{ordered[i]}-{ordered[j]}")
        i = j + 1
    return ",".join(out)

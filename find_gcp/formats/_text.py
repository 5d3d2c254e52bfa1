"""Small text rules shared by the whitespace-separated formats (ODM, VisualSfM, Meshroom, plain)."""

from __future__ import annotations

import logging
import re

_WHITESPACE = re.compile(r"\s")


def px(value: float) -> str:
    """A pixel coordinate as written to GCP files: 3 decimals (a thousandth of a pixel is
    far below any detector's accuracy, and fixed decimals keep files diffable)."""
    return f"{value:.3f}"


def has_whitespace(text: str) -> bool:
    return bool(_WHITESPACE.search(text))


def one_token(label: str, logger: logging.Logger, warned: set) -> str:
    """``label`` with each whitespace character replaced by ``_``, warning once per label.

    Whitespace-separated readers take a label with spaces as several fields (ODM keeps the
    rest of the line, so "GCP 7" would survive there, but scripts that split do not).
    """
    if not has_whitespace(label):
        return label
    safe = _WHITESPACE.sub("_", label)
    if label not in warned:
        warned.add(label)
        logger.warning("GCP label %r contains whitespace; written as %r", label, safe)
    return safe

"""The vocabulary every marker output is drawn in: filled rectangles and short text lines.

A page is a list of these, in millimetres, origin at the sheet's top-left corner, y down. The
PDF, SVG and PNG writers only translate this list; nothing is laid out twice, so the three
outputs cannot disagree, and the PNG rasteriser is also what the decode-back check runs on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple, Union

MM_PER_INCH = 25.4
PT_PER_INCH = 72.0


@dataclass(frozen=True)
class Rect:
    """A filled axis-aligned rectangle."""

    #: left edge, mm from the sheet's left edge
    x: float
    #: top edge, mm from the sheet's top edge
    y: float
    #: width, mm
    w: float
    #: height, mm
    h: float
    #: fill: 0 = black ... 255 = white (greys are a single ink level, as Find-GCP's markers)
    grey: int = 0

    def clip(self, x0: float, y0: float, x1: float, y1: float) -> Optional["Rect"]:
        """The part of this rectangle inside the window, or None if nothing is left."""
        left, top = max(self.x, x0), max(self.y, y0)
        right, bottom = min(self.x + self.w, x1), min(self.y + self.h, y1)
        if right - left <= 1e-9 or bottom - top <= 1e-9:
            return None
        return Rect(left, top, right - left, bottom - top, self.grey)

    def moved(self, dx: float, dy: float) -> "Rect":
        return Rect(self.x + dx, self.y + dy, self.w, self.h, self.grey)


@dataclass(frozen=True)
class Text:
    """One line of black Helvetica text, anchored at the left end of its baseline."""

    x: float
    y: float
    #: font size in points, as printers and PDF count it
    size_pt: float
    #: ASCII only: the PDF writer uses the standard Helvetica font without embedding
    text: str

    def __post_init__(self) -> None:
        if not self.text.isascii():
            raise ValueError(f"marker page text must be ASCII: {self.text!r}")

    def moved(self, dx: float, dy: float) -> "Text":
        return Text(self.x + dx, self.y + dy, self.size_pt, self.text)


Item = Union[Rect, Text]


@dataclass(frozen=True)
class Page:
    """One sheet: its size and what is drawn on it, in drawing order (later items on top)."""

    width_mm: float
    height_mm: float
    items: Tuple[Item, ...]


def pt_to_mm(pt: float) -> float:
    return pt * MM_PER_INCH / PT_PER_INCH

"""SVG output: one sheet per file, user units = millimetres (``viewBox`` in mm, size in mm).

Rectangles carry ``shape-rendering="crispEdges"`` so viewers do not anti-alias abutting cells
into faint seams; the geometry itself is exact either way.
"""

from __future__ import annotations

from typing import List
from xml.sax.saxutils import escape

from .drawing import Page, Rect, pt_to_mm


def _num(value: float) -> str:
    text = f"{value:.4f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def svg_text(page: Page) -> str:
    w, h = _num(page.width_mm), _num(page.height_mm)
    lines: List[str] = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">',
        f'<rect x="0" y="0" width="{w}" height="{h}" fill="#ffffff"/>',
        '<g shape-rendering="crispEdges">',
    ]
    texts: List[str] = []
    for item in page.items:
        if isinstance(item, Rect):
            g = f"#{item.grey:02x}{item.grey:02x}{item.grey:02x}"
            lines.append(f'<rect x="{_num(item.x)}" y="{_num(item.y)}" width="{_num(item.w)}" '
                         f'height="{_num(item.h)}" fill="{g}"/>')
        else:
            texts.append(f'<text x="{_num(item.x)}" y="{_num(item.y)}" font-family="Helvetica, Arial, sans-serif" '
                         f'font-size="{_num(pt_to_mm(item.size_pt))}" fill="#000000">{escape(item.text)}</text>')
    lines.append("</g>")
    lines += texts
    lines.append("</svg>")
    return "\n".join(lines) + "\n"

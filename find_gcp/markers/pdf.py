"""A minimal vector PDF writer: filled grey rectangles and Helvetica text, nothing else.

Rectangles are drawn with ``re f`` at the exact size in points (1/72 inch), so the printer
gets geometry, not pixels: nothing is resampled, and a 30 cm marker prints 30 cm at 100 %.
Helvetica is one of PDF's standard 14 fonts, so no font is embedded (text is ASCII only).
"""

from __future__ import annotations

from typing import List, Sequence

from .drawing import MM_PER_INCH, PT_PER_INCH, Page, Rect

_PT_PER_MM = PT_PER_INCH / MM_PER_INCH


def _num(value: float) -> str:
    # 1/1000 pt is 0.35 micrometre: far below any printer's resolution
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")


def page_content(page: Page) -> bytes:
    """The content stream of one page: PDF's origin is bottom-left with y up, ours top-left."""
    ops: List[str] = []
    grey = None
    height = page.height_mm
    for item in page.items:
        if isinstance(item, Rect):
            if item.grey != grey:
                grey = item.grey
                ops.append(f"{_num(grey / 255)} g")
            x, y = item.x * _PT_PER_MM, (height - item.y - item.h) * _PT_PER_MM
            ops.append(f"{_num(x)} {_num(y)} {_num(item.w * _PT_PER_MM)} {_num(item.h * _PT_PER_MM)} re f")
        else:
            grey = 0
            ops.append(f"0 g BT /F1 {_num(item.size_pt)} Tf {_num(item.x * _PT_PER_MM)} "
                       f"{_num((height - item.y) * _PT_PER_MM)} Td ({_escape(item.text)}) Tj ET")
    return ("\n".join(ops) + "\n").encode("ascii")


def pdf_bytes(pages: Sequence[Page], title: str = "find-gcp markers") -> bytes:
    """A complete PDF file (version 1.4) with one PDF page per ``Page``."""
    if not pages:
        raise ValueError("a PDF needs at least one page")
    # object numbers: 1 catalog, 2 page tree, 3 font, 4 info, then (page, content) pairs
    objects: List[bytes] = [b"", b"", b"", b""]
    kids = []
    for page in pages:
        page_no = len(objects) + 1
        content = page_content(page)
        w, h = page.width_mm * _PT_PER_MM, page.height_mm * _PT_PER_MM
        objects.append(
            (f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_num(w)} {_num(h)}] "
             f"/Resources << /Font << /F1 3 0 R >> >> /Contents {page_no + 1} 0 R >>").encode("ascii"))
        objects.append(f"<< /Length {len(content)} >>\nstream\n".encode("ascii") + content + b"endstream")
        kids.append(f"{page_no} 0 R")
    objects[0] = b"<< /Type /Catalog /Pages 2 0 R >>"
    objects[1] = f"<< /Type /Pages /Kids [{' '.join(kids)}] /Count {len(pages)} >>".encode("ascii")
    objects[2] = b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>"
    objects[3] = f"<< /Title ({_escape(title)}) /Producer (find-gcp) >>".encode("ascii")

    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")  # binary comment: mail/FTP treat it as binary
    offsets = []
    for number, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{number} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode("ascii")
    for offset in offsets:
        out += f"{offset:010d} 00000 n \n".encode("ascii")  # each entry exactly 20 bytes
    out += (f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R /Info 4 0 R >>\n"
            f"startxref\n{xref}\n%%EOF\n").encode("ascii")
    return bytes(out)

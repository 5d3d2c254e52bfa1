"""A calibration board as a print-ready page: vector PDF, SVG in millimetres, or PNG at a DPI.

Calibration is only as good as the printed square size, so the page carries a scale bar to check
the print with a ruler, and the board's parameters in small text. The PDF asks viewers not to
scale it (``/PrintScaling /None``); the text on the page says so too, because not every viewer
listens.

The page is a list of filled rectangles and text lines in page millimetres (origin top-left,
y down); each writer only translates that list, so the three outputs cannot differ.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass
from typing import List, Tuple, Union

import numpy as np

from ..errors import CalibrationError
from .boards import BoardSpec

logger = logging.getLogger(__name__)

#: page sizes (width, height) in mm, portrait
PAGE_SIZES = {"a4": (210.0, 297.0), "a3": (297.0, 420.0), "letter": (215.9, 279.4), "legal": (215.9, 355.6)}
#: white border kept free around everything: most printers cannot print the outer ~5 mm
MARGIN_MM = 8.0
#: height taken under the board by the scale bar and the text lines
FOOTER_MM = 16.0
PT_PER_MM = 72.0 / 25.4

Rect = Tuple[float, float, float, float]


@dataclass(frozen=True)
class Text:
    x_mm: float
    #: baseline, from the page top
    y_mm: float
    size_pt: float
    text: str


@dataclass(frozen=True)
class Page:
    width_mm: float
    height_mm: float
    #: black filled rectangles (x, y, w, h) in page mm
    rects: Tuple[Rect, ...]
    texts: Tuple[Text, ...]
    #: where the board's top-left corner is on the page
    board_origin_mm: Tuple[float, float]


def compose_page(spec: BoardSpec, page: str = "a4", *, definition_name: str = "") -> Page:
    """Lay out the board, a scale bar and a caption on a page (``page``: a name or "fit")."""
    bw, bh = spec.size_mm
    need_w, need_h = bw + 2 * MARGIN_MM, bh + 2 * MARGIN_MM + FOOTER_MM
    if page == "fit":
        pw, ph = need_w, need_h
    else:
        try:
            pw, ph = PAGE_SIZES[page.lower()]
        except KeyError:
            raise CalibrationError(f"unknown page size {page!r}; use one of {', '.join(PAGE_SIZES)} or 'fit'") from None
        if bw > bh:  # landscape for wide boards
            pw, ph = ph, pw
        if need_w > pw or need_h > ph:
            raise CalibrationError(
                f"the board ({bw:g} x {bh:g} mm plus {MARGIN_MM:g} mm margins and a {FOOTER_MM:g} mm footer) does not "
                f"fit on {page.upper()} ({pw:g} x {ph:g} mm); use smaller squares (--square-mm), fewer squares, "
                "a larger page (--page a3) or --page fit")
    x0 = (pw - bw) / 2
    y0 = MARGIN_MM + max(0.0, (ph - need_h) / 2)
    rects: List[Rect] = [(x0 + x, y0 + y, w, h) for x, y, w, h in spec.layout().black_rectangles()]
    # Scale bar: alternating 10 mm blocks, as long as fits under the board (at most 100 mm).
    bar_len = max(10, min(100, int(bw // 10) * 10))
    bar_y = y0 + bh + 4.0
    for i in range(0, bar_len, 20):
        rects.append((x0 + i, bar_y, min(10.0, bar_len - i), 2.0))
    # An outline so the white blocks show: thin bars along the top and bottom edge.
    rects.append((x0, bar_y, bar_len, 0.2))
    rects.append((x0, bar_y + 1.8, bar_len, 0.2))
    rects.append((x0 + bar_len - 0.2, bar_y, 0.2, 2.0))
    texts = [
        Text(x0 + bar_len + 2.0, bar_y + 2.0, 7, f"{bar_len} mm: check with a ruler; print at 100% (actual size)"),
        Text(x0, bar_y + 6.5, 7, spec.describe()),
        Text(x0, bar_y + 10.0, 6, "find-gcp board" + (f"; detect it with --board {definition_name}" if definition_name else "")),
    ]
    return Page(pw, ph, tuple(rects), tuple(texts), (x0, y0))


# ---- writers ---------------------------------------------------------------------------------

def _pdf_text(s: str) -> str:
    s = s.encode("ascii", "replace").decode("ascii")
    return s.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")


def pdf_bytes(page: Page) -> bytes:
    """A one-page vector PDF: filled rectangles and Helvetica text, nothing else."""
    H = page.height_mm * PT_PER_MM
    ops = ["0 g"]
    for x, y, w, h in page.rects:
        # PDF's origin is the bottom-left corner, y up.
        ops.append(f"{x * PT_PER_MM:.4f} {H - (y + h) * PT_PER_MM:.4f} {w * PT_PER_MM:.4f} {h * PT_PER_MM:.4f} re f")
    for t in page.texts:
        ops.append(f"BT /F1 {t.size_pt:g} Tf {t.x_mm * PT_PER_MM:.3f} {H - t.y_mm * PT_PER_MM:.3f} Td "
                   f"({_pdf_text(t.text)}) Tj ET")
    stream = "\n".join(ops).encode("ascii")
    W = page.width_mm * PT_PER_MM
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R /ViewerPreferences << /PrintScaling /None >> >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {W:.4f} {H:.4f}] "
        f"/Resources << /Font << /F1 5 0 R >> >> /Contents 4 0 R >>".encode("ascii"),
        b"<< /Length " + str(len(stream)).encode() + b" >>\nstream\n" + stream + b"\nendstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode()
    out += f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode()
    return bytes(out)


def svg_text(page: Page) -> str:
    """SVG whose user unit is the millimetre (width/height in mm, viewBox in mm)."""
    from xml.sax.saxutils import escape

    lines = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{page.width_mm:g}mm" height="{page.height_mm:g}mm" '
             f'viewBox="0 0 {page.width_mm:g} {page.height_mm:g}">',
             f'<rect x="0" y="0" width="{page.width_mm:g}" height="{page.height_mm:g}" fill="#fff"/>',
             '<g fill="#000" shape-rendering="crispEdges">']
    lines += [f'<rect x="{x:.4f}" y="{y:.4f}" width="{w:.4f}" height="{h:.4f}"/>' for x, y, w, h in page.rects]
    lines.append("</g>")
    for t in page.texts:
        lines.append(f'<text x="{t.x_mm:.3f}" y="{t.y_mm:.3f}" font-family="Helvetica, Arial, sans-serif" '
                     f'font-size="{t.size_pt / PT_PER_MM:.3f}">{escape(t.text)}</text>')
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def raster(page: Page, dpi: float) -> np.ndarray:
    """The page as 8-bit grey pixels at ``dpi``; a pixel is black when its centre is in a rectangle."""
    px = dpi / 25.4
    width, height = int(round(page.width_mm * px)), int(round(page.height_mm * px))
    if width * height > 400_000_000:
        raise CalibrationError(f"{width}x{height} px at {dpi:g} dpi is too large; lower --dpi")
    img = np.full((height, width), 255, np.uint8)
    for x, y, w, h in page.rects:
        c0, c1 = math.ceil(x * px - 0.5), math.ceil((x + w) * px - 0.5)
        r0, r1 = math.ceil(y * px - 0.5), math.ceil((y + h) * px - 0.5)
        img[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = 0
    return img


def png_image(page: Page, dpi: float):
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(raster(page, dpi), mode="L") if _pil_takes_mode() else Image.fromarray(raster(page, dpi))
    draw = ImageDraw.Draw(img)
    px = dpi / 25.4
    for t in page.texts:
        size = max(6, int(round(t.size_pt / PT_PER_MM * px)))
        try:
            font = ImageFont.load_default(size=size)  # Pillow >= 10.1
        except TypeError:
            font = ImageFont.load_default()
        draw.text((t.x_mm * px, t.y_mm * px), t.text, fill=0, font=font, anchor="ls")
    return img


def _pil_takes_mode() -> bool:
    import PIL

    return int(PIL.__version__.split(".")[0]) < 11  # 'mode' is deprecated in Pillow 11


def write_board(spec: BoardSpec, path: Union[str, os.PathLike], *, page: str = "a4", dpi: float = 600,
                definition_name: str = "") -> Page:
    """Write the board page to ``path``: .pdf (vector), .svg (mm) or .png (at ``dpi``)."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".pdf", ".svg", ".png"):
        raise CalibrationError(f"{path}: cannot tell the format from the extension; use .pdf, .svg or .png")
    composed = compose_page(spec, page, definition_name=definition_name)
    try:
        if ext == ".pdf":
            with open(path, "wb") as f:
                f.write(pdf_bytes(composed))
        elif ext == ".svg":
            with open(path, "w", encoding="utf-8") as f:
                f.write(svg_text(composed))
        else:
            png_image(composed, dpi).save(path, dpi=(dpi, dpi))
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot write: {exc.strerror or exc}") from exc
    logger.info("wrote %s (%s, %.0f x %.0f mm page)", path, spec.describe(), composed.width_mm, composed.height_mm)
    return composed

"""Write markers as PDF, SVG or PNG (chosen by the output's extension), checked before writing."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

from .. import dictionaries
from ..errors import ConfigError
from ..formats.atomic import write_files_atomically
from .layout import FIT, Paper, parse_paper, sheet_pages
from .pdf import pdf_bytes
from .png import png_bytes
from .render import QUIET_CELLS_GREY, QUIET_CELLS_WHITE, MarkerArt, verify_marker
from .svg import svg_text

logger = logging.getLogger(__name__)

FORMATS = (".pdf", ".svg", ".png")
DEFAULT_PAPER = "A4"
DEFAULT_DPI = 300.0


def _numbered(path: Path, labels: Sequence[str]) -> List[Path]:
    """``out.svg`` for one page; ``out-<label>.svg`` for each of several."""
    if len(labels) == 1:
        return [path]
    return [path.with_name(f"{path.stem}-{label}{path.suffix}") for label in labels]


def write_markers(
    path: Union[str, "os.PathLike[str]"],
    arts: Sequence[MarkerArt],
    *,
    paper: Union[str, Paper, None] = None,
    dpi: float = DEFAULT_DPI,
    margin_mm: float = 10.0,
    overlap_mm: float = 20.0,
) -> List[Path]:
    """Check every marker decodes back, lay them out and write them; return the files written.

    PDF: all sheets in one file (``paper`` default A4). SVG: one file per sheet. PNG at ``dpi``:
    one file per marker sized to it, or, with ``paper``, one per sheet. Several files are named
    ``<stem>-<id>.png`` (per marker) or ``<stem>-p<n>.svg`` (per sheet). Nothing is written
    unless every marker decodes back to its id and every file could be prepared.
    """
    target = Path(path)
    ext = target.suffix.lower()
    if ext not in FORMATS:
        raise ConfigError(f"cannot tell the output format from {target.name!r}: end the name in "
                          f"{', '.join(FORMATS)}")
    if not arts:
        raise ConfigError("no markers to write")
    for art in arts:
        verify_marker(art)
    if isinstance(paper, str):
        paper = parse_paper(paper)
    files: Dict[Path, bytes] = {}
    if ext == ".png" and (paper is None or paper.is_fit):
        pages = sheet_pages(arts, parse_paper(FIT))
        for name, page in zip(_numbered(target, [str(a.marker_id) for a in arts]), pages):
            files[name] = png_bytes(page, dpi)
    else:
        pages = sheet_pages(arts, paper or parse_paper(DEFAULT_PAPER), margin_mm, overlap_mm)
        if ext == ".pdf":
            files[target] = pdf_bytes(pages)
        else:
            names = _numbered(target, [f"p{i + 1}" for i in range(len(pages))])
            for name, page in zip(names, pages):
                files[name] = png_bytes(page, dpi) if ext == ".png" else svg_text(page).encode("utf-8")
    written = write_files_atomically(files)
    logger.info("wrote %d marker(s) on %d page(s) to %s", len(arts), len(pages),
                ", ".join(str(p) for p in written))
    return written


def make_arts(dictionary: str, ids: Sequence[int], size_cm: float, *, grey: Optional[int] = None,
              quiet_cells: Optional[float] = None, cross: bool = False) -> List[MarkerArt]:
    """The markers to print. ``grey``: white cells/background at that grey level (Find-GCP --gray)."""
    if not size_cm > 0:
        raise ConfigError(f"--size-cm must be positive, got {size_cm:g}")
    name = dictionaries.resolve_name(dictionary)
    white = 255 if grey is None else int(grey)
    if quiet_cells is None:
        quiet_cells = QUIET_CELLS_WHITE if white == 255 else QUIET_CELLS_GREY
    return [MarkerArt(name, int(i), size_cm * 10.0, quiet_cells=quiet_cells, white=white, cross=cross) for i in ids]

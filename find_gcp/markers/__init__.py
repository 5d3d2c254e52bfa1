"""Print-ready GCP markers: exact physical size, decoded back before writing, and id choice.

``make_arts`` describes the markers, ``write_markers`` checks and writes them (PDF, SVG, PNG),
``suggest_ids`` picks the ids least likely to be mistaken for one another.
"""

from .ids import format_ids, parse_ids
from .layout import PAPER_SIZES, Paper, parse_paper
from .output import make_arts, write_markers
from .render import DEFAULT_GREY_VALUE, MarkerArt, verify_marker
from .suggest import Suggestion, suggest_ids

__all__ = ["DEFAULT_GREY_VALUE", "MarkerArt", "PAPER_SIZES", "Paper", "Suggestion", "format_ids", "make_arts",
           "parse_ids", "parse_paper", "suggest_ids", "verify_marker", "write_markers"]

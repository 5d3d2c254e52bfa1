"""Find-GCP's default output (no ``-t``): every detection, with coordinates where known.

One line per detection of every image, sorted by image path then marker id:
``X Y Z col row image id`` when the marker id has a control point, ``col row image id``
otherwise (the field count tells them apart). ``id`` is the marker id, as in Find-GCP. Works
without a coordinate file. Unlike the ODM/VisualSfM/Meshroom writers, images whose names
contain whitespace are still listed (this is a listing of what was found, not a file a program
must parse), with a warning.
"""

from __future__ import annotations

import logging
from typing import TextIO

from ..types import RunResult, image_name
from ._text import has_whitespace, px
from .registry import register

logger = logging.getLogger(__name__)


@register(
    "plain",
    description="every detection: X Y Z col row image id, or col row image id without coordinates",
    default_filename="gcp_plain.txt",
)
def write_plain(result: RunResult, out: TextIO) -> None:
    points = result.control_points.by_marker_id() if result.control_points is not None else {}
    warned: set = set()
    for d in sorted(result.detections, key=lambda d: (d.image, d.marker_id)):
        name = image_name(d.image)
        if has_whitespace(name) and name not in warned:
            warned.add(name)
            logger.warning("%s: image name contains whitespace; its lines have extra fields", d.image)
        pixel = f"{px(d.col)} {px(d.row)} {name} {d.marker_id}"
        point = points.get(d.marker_id)
        if point is None:
            out.write(pixel + "\n")
        else:
            out.write(f"{point.text.x} {point.text.y} {point.text.z} {pixel}\n")

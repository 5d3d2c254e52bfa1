"""CSV table of every detection, for spreadsheets and scripts (named ``table`` so that it does
not shadow the standard library's ``csv``).

One row per detection of every image (in image order, then marker id), with a header row.
Columns: image (the name written to GCP files), marker_id, label (empty when the id has no
control point), col, row, side_px, score, decode_margin, fit_residual, contrast (the score's
three parts, see ``find_gcp.types.MarkerDetection``; empty when not measured), the four corners in OpenCV order as tl/tr/br/bl
col,row (of the marker's own orientation), x, y, z (the surveyor's text, empty when unknown),
used (1 when the detection is one of the run's GCP measurements, else 0), path (the image path
as given, which tells apart images of the same name in different folders).
"""

from __future__ import annotations

import csv
from typing import TextIO

from ..types import RunResult, image_name
from .registry import register

COLUMNS = (
    ["image", "marker_id", "label", "col", "row", "side_px", "score", "decode_margin", "fit_residual", "contrast"]
    + [f"{corner}_{axis}" for corner in ("tl", "tr", "br", "bl") for axis in ("col", "row")]
    + ["x", "y", "z", "used", "path"]
)


def _opt(value, decimals: int) -> str:
    return "" if value is None else f"{value:.{decimals}f}"


@register(
    "CSV",
    description="every detection with corners, score, coordinates and whether it was used (CSV, header)",
    default_filename="detections.csv",
)
def write_csv(result: RunResult, out: TextIO) -> None:
    points = result.control_points.by_marker_id() if result.control_points is not None else {}
    used = {(m.detection.image, m.detection.marker_id) for m in result.measurements}
    # lineterminator: the csv module's default is CRLF; find-gcp writes LF everywhere
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for d in sorted(result.detections, key=lambda d: (d.image, d.marker_id)):
        point = points.get(d.marker_id)
        corners = [f"{v:.3f}" for corner in d.corners for v in corner]
        coords = [point.text.x, point.text.y, point.text.z] if point is not None else ["", "", ""]
        writer.writerow(
            [image_name(d.image), d.marker_id, point.label if point is not None else "",
             f"{d.col:.3f}", f"{d.row:.3f}", f"{d.side_px:.3f}", f"{d.score:.4f}",
             _opt(d.decode_margin, 4), _opt(d.fit_residual, 4), _opt(d.contrast, 1)]
            + corners
            + coords
            + [1 if (d.image, d.marker_id) in used else 0, d.image]
        )

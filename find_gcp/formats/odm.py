"""OpenDroneMap / WebODM / OpenSfM ``gcp_list.txt``.

Reader rules (ODM ``opendm/gcp.py``, OpenSfM ``io.read_gcp_list``; see FORMATS.md): line 1 is
the CRS; each further line is ``geo_x geo_y geo_z im_x im_y image_name [gcp_name]`` split on
whitespace; a GCP is identified by its coordinate *text*, so X Y Z are written exactly as the
surveyor's file had them; pixels are in the stored pixel array with the centre of the top-left
pixel at (0, 0), which is find-gcp's own convention, so no shift is applied.

Image names containing whitespace cannot be read by ODM (the name would be split into several
fields and shift every later column): such lines are **left out** with a warning naming the
image, rather than written into a file ODM would misread. Rename those photos to include them.
"""

from __future__ import annotations

import logging
from typing import TextIO

from ..types import RunResult
from ._text import nameable, one_token, px
from .output import require
from .registry import register

logger = logging.getLogger(__name__)


@register(
    "ODM",
    needs_coordinates=True,
    needs_crs=True,
    description="OpenDroneMap / WebODM / OpenSfM gcp_list.txt (CRS header, X Y Z col row image label)",
    default_filename="gcp_list.txt",
)
def write_odm(result: RunResult, out: TextIO) -> None:
    """Write ``result.measurements`` as an ODM GCP file; needs ``result.control_points.crs``."""
    # Imported here so that the formats package does not pull in pyproj until ODM is written.
    from ..coordinates import odm_crs_header

    require(result, "ODM")
    out.write(odm_crs_header(result.control_points.crs) + "\n")
    warned_labels: set = set()
    for m, name in nameable(result.measurements, logger, ", which ODM cannot read; its GCP lines"
                            " are left out of the ODM file (rename the image to include them)"):
        text = m.point.text
        label = one_token(m.point.label, logger, warned_labels)
        out.write(f"{text.x} {text.y} {text.z} {px(m.col)} {px(m.row)} {name} {label}\n")

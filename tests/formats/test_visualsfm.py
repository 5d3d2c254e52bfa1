import io
import logging

import pytest

from find_gcp.errors import OutputError
from find_gcp.formats import write_gcp_file
from find_gcp.formats.visualsfm import write_visualsfm


def test_golden_text_in_find_gcp_layout(survey):
    out = io.StringIO()
    write_visualsfm(survey, out)
    # Find-GCP: image col row X Y Z id, no header
    assert out.getvalue() == (
        "DJI_0001.JPG 1024.500 768.250 647394.012 5219874.50 102.3 1\n"
        "DJI_0002.JPG 1100.125 800.000 647394.012 5219874.50 102.3 1\n"
        "DJI_0002.JPG 2000.000 1500.333 647410.5 5219880.125 101.07 7\n"
    )


def test_needs_coordinates_but_no_crs(make):
    without = make.result({make.A: [make.detection(make.A, 1)]})
    with pytest.raises(OutputError, match="VisualSfM output needs a coordinate file"):
        write_gcp_file(without, "visualsfm", io.StringIO())
    no_crs = make.result({make.A: [make.detection(make.A, 1, (5.0, 6.0))]},
                         points=[make.point(*make.GCP1)], crs=None)
    out = io.StringIO()
    write_gcp_file(no_crs, "VISUALSFM", out)
    assert out.getvalue() == "DJI_0001.JPG 5.000 6.000 647394.012 5219874.50 102.3 1\n"


def test_spaced_image_left_out(make, caplog):
    spaced = "/x/my photo.jpg"
    run = make.result({spaced: [make.detection(spaced, 1)]}, points=[make.point(*make.GCP1)])
    out = io.StringIO()
    with caplog.at_level(logging.WARNING, logger="find_gcp.formats"):
        write_visualsfm(run, out)
    assert out.getvalue() == ""
    assert spaced in caplog.text

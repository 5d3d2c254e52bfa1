"""ODM gcp_list.txt: golden text written from FORMATS.md, and a reader built from ODM's rules."""

import io
import logging

import pytest

from find_gcp.errors import OutputError
from find_gcp.formats import write_gcp_file
from find_gcp.formats.odm import write_odm


def render(run) -> str:
    out = io.StringIO()
    write_odm(run, out)
    return out.getvalue()


def test_golden_text(survey):
    # by hand: CRS line, then X Y Z as typed, pixels to 3 decimals, basename, label
    assert render(survey) == (
        "EPSG:32633\n"
        "647394.012 5219874.50 102.3 1024.500 768.250 DJI_0001.JPG 1\n"
        "647394.012 5219874.50 102.3 1100.125 800.000 DJI_0002.JPG 1\n"
        "647410.5 5219880.125 101.07 2000.000 1500.333 DJI_0002.JPG 7\n"
    )


def read_like_odm(text: str):
    """ODM opendm/gcp.py + OpenSfM read_gcp_list rules, as FORMATS.md states them: line 1 is
    the CRS; later blank and '#' lines are skipped; a data line splits on whitespace into at
    least 6 tokens X Y Z px py image, floats for the first five; the label is the rest."""
    lines = [line.strip() for line in text.strip().split("\n")]
    header, entries = lines[0], []
    for line in lines[1:]:
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        assert len(parts) >= 6, f"malformed GCP line: {line!r}"
        x, y, z, px, py = (float(v) for v in parts[:5])
        entries.append({"xyz_text": tuple(parts[:3]), "xyz": (x, y, z), "px": (px, py),
                        "image": parts[5], "label": " ".join(parts[6:])})
    return header, entries


def test_round_trip_through_odm_reader_rules(survey):
    header, entries = read_like_odm(render(survey))
    assert header == "EPSG:32633"
    assert len(entries) == len(survey.measurements)
    for entry, m in zip(entries, survey.measurements):
        assert entry["xyz_text"] == (m.point.text.x, m.point.text.y, m.point.text.z)
        assert entry["xyz"] == (m.point.x, m.point.y, m.point.z)
        assert entry["px"] == pytest.approx((m.col, m.row), abs=0.0005)
        assert entry["image"] == m.image.rsplit("/", 1)[1]
        assert entry["label"] == m.point.label
    # ODM identifies a GCP by its coordinate text: one text per label
    texts = {}
    for entry in entries:
        texts.setdefault(entry["label"], set()).add(entry["xyz_text"])
    assert all(len(t) == 1 for t in texts.values())


def test_output_is_single_spaced_lf_without_bom(survey):
    text = render(survey)
    assert "\r" not in text and not text.startswith("\ufeff") and "  " not in text
    assert "\t" not in text


def test_label_with_spaces_becomes_one_token(make, caplog):
    run = make.result({make.A: [make.detection(make.A, 2, (10.0, 20.0))]},
                      points=[make.point("CHK 2", "1.0", "2.0", "3.0", marker_id=2)])
    with caplog.at_level(logging.WARNING, logger="find_gcp.formats"):
        text = render(run)
    assert text.splitlines()[1] == "1.0 2.0 3.0 10.000 20.000 DJI_0001.JPG CHK_2"
    assert "CHK 2" in caplog.text


def test_image_name_with_space_is_left_out_with_a_warning(make, caplog):
    spaced = "/flight/a/DJI 0003.JPG"
    run = make.result({make.A: [make.detection(make.A, 1, (1.0, 2.0))],
                       spaced: [make.detection(spaced, 1, (3.0, 4.0))]},
                      points=[make.point(*make.GCP1)])
    with caplog.at_level(logging.WARNING, logger="find_gcp.formats"):
        text = render(run)
    assert text == "EPSG:32633\n647394.012 5219874.50 102.3 1.000 2.000 DJI_0001.JPG 1\n"
    assert spaced in caplog.text


def test_no_measurements_writes_only_the_header(make):
    run = make.result({make.A: [make.detection(make.A, 5)]}, points=[make.point(*make.GCP1)])
    assert render(run) == "EPSG:32633\n"


def test_needs_a_coordinate_file(make):
    run = make.result({make.A: [make.detection(make.A, 1)]})
    with pytest.raises(OutputError, match=r"coordinate file.*-i/--input"):
        write_gcp_file(run, "odm", io.StringIO())
    # the writer called directly says the same, not an AttributeError
    with pytest.raises(OutputError, match="-i/--input"):
        write_odm(run, io.StringIO())


def test_needs_a_crs(make):
    run = make.result({make.A: [make.detection(make.A, 1)]}, points=[make.point(*make.GCP1)], crs=None)
    out = io.StringIO()
    with pytest.raises(OutputError, match=r"CRS of gcps.txt: add --epsg N or --crs"):
        write_gcp_file(run, "ODM", out)
    assert out.getvalue() == ""


def test_header_comes_from_coordinates_module(survey, odm_crs_header):
    assert render(survey).splitlines()[0] == odm_crs_header(survey.control_points.crs)


def test_crs_without_epsg_code_gets_a_proj_header(make):
    import pyproj

    # a made-up transverse Mercator on GRS80, so that no EPSG code matches it
    crs = pyproj.CRS.from_proj4("+proj=tmerc +lat_0=0 +lon_0=19 +k=0.9993 +x_0=500000"
                                " +y_0=-5300000 +ellps=GRS80 +units=m")
    run = make.result({make.A: [make.detection(make.A, 1, (1.0, 2.0))]},
                      points=[make.point(*make.GCP1)], crs=crs)
    header, entries = read_like_odm(render(run))
    assert header.startswith("+proj=tmerc ") and "  " not in header
    assert entries[0]["xyz_text"] == ("647394.012", "5219874.50", "102.3")

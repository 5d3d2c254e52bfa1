import csv
import io
import logging

import pytest

from find_gcp.errors import OutputError
from find_gcp.formats import write_gcp_file
from find_gcp.formats.meshroom import marker_size, write_meshroom, write_meshroom_coords


def render(writer, run) -> str:
    out = io.StringIO()
    writer(run, out)
    return out.getvalue()


def test_features_golden_text(survey):
    # a 40 px square: longest side 40, 0.707 * diagonal 56.57 = 39.99, so size = 0.5 * 40
    assert render(write_meshroom, survey) == (
        "1024.500 768.250 DJI_0001.JPG 1 20.0000\n"
        "1100.125 800.000 DJI_0002.JPG 1 20.0000\n"
        "2000.000 1500.333 DJI_0002.JPG 7 20.0000\n"
    )


def test_features_read_back_like_import_marker_features(survey):
    # ImportMarkerFeatures: csv.reader(delimiter=" "), (row[2], float 0, float 1, float 4, int 3)
    rows = list(csv.reader(io.StringIO(render(write_meshroom, survey)), delimiter=" "))
    parsed = [(r[2], float(r[0]), float(r[1]), float(r[4]), int(r[3])) for r in rows]
    assert parsed[2] == ("DJI_0002.JPG", 2000.0, 1500.333, 20.0, 7)


def test_marker_size_uses_the_diagonal_for_a_rhombus(make):
    # rhombus with diagonals 60 and 40: sides sqrt(30^2 + 20^2) = 36.06 < 0.707 * 60 = 42.42
    d = make.detection("a.jpg", 3, (100.0, 100.0),
                       corners=((70.0, 100.0), (100.0, 80.0), (130.0, 100.0), (100.0, 120.0)))
    assert marker_size(d) == pytest.approx(21.21)
    # a 30 x 10 rectangle: longest side 30 > 0.707 * 31.62 = 22.36
    r = make.detection("a.jpg", 3, (15.0, 5.0),
                       corners=((0.0, 0.0), (30.0, 0.0), (30.0, 10.0), (0.0, 10.0)))
    assert marker_size(r) == pytest.approx(15.0)


def test_ids_above_127_are_left_out(make, caplog):
    run = make.result({make.A: [make.detection(make.A, 1, (1.0, 2.0)), make.detection(make.A, 200)]},
                      points=[make.point(*make.GCP1), make.point("200", "1", "2", "3")])
    with caplog.at_level(logging.WARNING, logger="find_gcp.formats"):
        features = render(write_meshroom, run)
        coords = render(write_meshroom_coords, run)
    assert features == "1.000 2.000 DJI_0001.JPG 1 20.0000\n"
    assert coords == "1;647394.012;5219874.50;102.3\n"
    assert "200" in caplog.text


def test_coordinates_golden_and_read_back_like_sfm_transform(survey):
    text = render(write_meshroom_coords, survey)
    assert text == "1;647394.012;5219874.50;102.3\n7;647410.5;5219880.125;101.07\n"
    # SfMTransformFromMarker: csv.reader(delimiter=";", quoting=QUOTE_NONNUMERIC)
    rows = list(csv.reader(io.StringIO(text), delimiter=";", quoting=csv.QUOTE_NONNUMERIC))
    assert rows == [[1.0, 647394.012, 5219874.5, 102.3], [7.0, 647410.5, 5219880.125, 101.07]]


def test_coordinates_only_for_measured_points(make):
    run = make.result({make.A: [make.detection(make.A, 7)]},
                      points=[make.point(*make.GCP1), make.point(*make.GCP7)])
    assert render(write_meshroom_coords, run) == "7;647410.5;5219880.125;101.07\n"


def test_both_need_coordinates(make):
    run = make.result({make.A: [make.detection(make.A, 1)]})
    for name in ("meshroom", "meshroom-coords"):
        with pytest.raises(OutputError, match="-i/--input"):
            write_gcp_file(run, name, io.StringIO())

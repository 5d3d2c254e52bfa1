import io

from find_gcp.formats import write_gcp_file
from find_gcp.formats.plain import write_plain


def test_golden_text_with_coordinates(survey):
    out = io.StringIO()
    write_plain(survey, out)
    # every detection, by image then id; X Y Z first when the id has a control point
    assert out.getvalue() == (
        "647394.012 5219874.50 102.3 1024.500 768.250 DJI_0001.JPG 1\n"
        "30.000 40.000 DJI_0001.JPG 5\n"
        "647394.012 5219874.50 102.3 1100.125 800.000 DJI_0002.JPG 1\n"
        "647410.5 5219880.125 101.07 2000.000 1500.333 DJI_0002.JPG 7\n"
    )


def test_works_without_a_coordinate_file(make):
    run = make.result({make.B: [make.detection(make.B, 9, (1.5, 2.25))],
                       make.A: [make.detection(make.A, 3, (7.0, 8.0)), make.detection(make.A, 1, (5.0, 6.0))]})
    out = io.StringIO()
    write_gcp_file(run, "PLAIN", out)
    assert out.getvalue() == (
        "5.000 6.000 DJI_0001.JPG 1\n"
        "7.000 8.000 DJI_0001.JPG 3\n"
        "1.500 2.250 DJI_0002.JPG 9\n"
    )


def test_lists_detections_dropped_from_measurements(make):
    # plain lists what was found, not only what --limit kept
    run = make.result({make.A: [make.detection(make.A, 1, (5.0, 6.0))]},
                      points=[make.point(*make.GCP1)], drop=[(make.A, 1)])
    out = io.StringIO()
    write_plain(run, out)
    assert out.getvalue() == "647394.012 5219874.50 102.3 5.000 6.000 DJI_0001.JPG 1\n"

import csv
import io

from find_gcp.formats import write_gcp_file
from find_gcp.formats.table import write_csv

HEADER = ("image,marker_id,label,col,row,side_px,score,decode_margin,fit_residual,contrast,tl_col,tl_row,tr_col,tr_row,br_col,br_row,"
          "bl_col,bl_row,x,y,z,used,path")


def test_golden_rows(make):
    run = make.result({make.A: [make.detection(make.A, 1, (1024.5, 768.25), decode_margin=0.95,
                                               fit_residual=0.031234, contrast=150.26),
                                make.detection(make.A, 5, (30.0, 40.0), score=0.12345)]},
                      points=[make.point(*make.GCP1)])
    out = io.StringIO()
    write_csv(run, out)
    # 40 px squares around the centres; unknown id 5: empty label and coordinates, used 0, and no
    # score parts measured: empty
    assert out.getvalue() == (
        HEADER + "\n"
        "DJI_0001.JPG,1,1,1024.500,768.250,40.000,0.9000,0.9500,0.0312,150.3,1004.500,748.250,1044.500,748.250,"
        "1044.500,788.250,1004.500,788.250,647394.012,5219874.50,102.3,1,/flight/a/DJI_0001.JPG\n"
        "DJI_0001.JPG,5,,30.000,40.000,40.000,0.1235,,,,10.000,20.000,50.000,20.000,"
        "50.000,60.000,10.000,60.000,,,,0,/flight/a/DJI_0001.JPG\n"
    )


def test_used_is_0_for_a_known_id_dropped_from_measurements(make):
    run = make.result({make.A: [make.detection(make.A, 1)], make.B: [make.detection(make.B, 1)]},
                      points=[make.point(*make.GCP1)], drop=[(make.B, 1)])
    rows = list(csv.DictReader(io.StringIO(_render(run))))
    assert [(r["path"], r["label"], r["used"]) for r in rows] == [(make.A, "1", "1"), (make.B, "1", "0")]


def test_every_detection_of_the_survey(survey):
    rows = list(csv.DictReader(io.StringIO(_render(survey))))
    assert [(r["image"], r["marker_id"]) for r in rows] == [
        ("DJI_0001.JPG", "1"), ("DJI_0001.JPG", "5"), ("DJI_0002.JPG", "1"), ("DJI_0002.JPG", "7")]


def test_labels_with_commas_are_quoted_and_no_coordinates_needed(make):
    run = make.result({make.A: [make.detection(make.A, 4)]},
                      points=[make.point("GCP 4, north", "1", "2", "3", marker_id=4)])
    rows = list(csv.DictReader(io.StringIO(_render(run))))
    assert rows[0]["label"] == "GCP 4, north"
    bare = make.result({make.A: [make.detection(make.A, 4)]})
    out = io.StringIO()
    write_gcp_file(bare, "csv", out)
    assert out.getvalue().splitlines()[1].endswith(",,,,0," + make.A)


def _render(run) -> str:
    out = io.StringIO()
    write_csv(run, out)
    text = out.getvalue()
    assert "\r" not in text  # LF, not the csv module's default CRLF
    return text

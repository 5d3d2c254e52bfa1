import io
import json

from find_gcp.formats import write_gcp_file
from find_gcp.formats.jsonfile import write_json
from find_gcp.types import Problem


def render(run) -> dict:
    out = io.StringIO()
    write_json(run, out)
    text = out.getvalue()
    assert text.endswith("}\n") and text.startswith('{\n  "dictionary"')  # indent 2
    return json.loads(text)


def test_document_layout_and_values(survey, odm_crs_header):
    doc = render(survey)
    assert list(doc) == ["dictionary", "crs", "images", "measurements", "problems", "summary"]
    assert doc["dictionary"] == "DICT_4X4_100"
    assert doc["crs"] == "EPSG:32633"
    first = doc["images"][0]
    assert list(first) == ["path", "name", "width", "height", "detections", "problems"]
    assert (first["path"], first["name"], first["width"], first["height"]) == (
        "/flight/a/DJI_0001.JPG", "DJI_0001.JPG", 4000, 3000)
    known, unknown = first["detections"]
    assert known == {
        "marker_id": 1, "label": "1", "centre": [1024.5, 768.25],
        "corners": [[1004.5, 748.25], [1044.5, 748.25], [1044.5, 788.25], [1004.5, 788.25]],
        "side_px": 40.0, "score": 0.9, "decode_margin": None, "fit_residual": None, "contrast": None,
        "used": True,
        "x": 647394.012, "y": 5219874.5, "z": 102.3,
    }
    assert unknown["label"] is None and unknown["used"] is False and unknown["x"] is None
    assert [(m["label"], m["image"]) for m in doc["measurements"]] == [
        ("1", "DJI_0001.JPG"), ("1", "DJI_0002.JPG"), ("7", "DJI_0002.JPG")]
    assert doc["measurements"][2]["row"] == 1500.3333
    assert doc["summary"] == survey.summary.to_dict()


def test_pixels_rounded_to_4_decimals(make):
    run = make.result({make.A: [make.detection(make.A, 3, (1.234567, 2.0), score=0.987654)]})
    det = render(run)["images"][0]["detections"][0]
    assert det["centre"] == [1.2346, 2.0] and det["score"] == 0.9877


def test_no_coordinates_and_problems(make):
    problem = Problem(source="/flight/a/bad.jpg", message="cannot decode", kind="unreadable")
    run = make.result({make.A: [make.detection(make.A, 3)]}, problems=[problem])
    out = io.StringIO()
    write_gcp_file(run, "json", out)
    doc = json.loads(out.getvalue())
    assert doc["crs"] is None and doc["measurements"] == []
    assert doc["problems"] == [{"source": "/flight/a/bad.jpg", "message": "cannot decode",
                                "kind": "unreadable"}]


def test_deterministic(survey):
    a, b = io.StringIO(), io.StringIO()
    write_json(survey, a)
    write_json(survey, b)
    assert a.getvalue() == b.getvalue()

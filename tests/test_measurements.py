from find_gcp.measurements import assemble, natural_key
from find_gcp.types import ControlPoint, ControlPointSet, CoordinateText, ImageResult, MarkerDetection


def det(image, marker_id, score=0.9, side=30.0, col=100.0, row=50.0):
    corners = ((col - side / 2, row - side / 2), (col + side / 2, row - side / 2),
               (col + side / 2, row + side / 2), (col - side / 2, row + side / 2))
    return MarkerDetection(image, marker_id, corners, (col, row), side, score)


def point(label, marker_id):
    return ControlPoint(label, 1.0, 2.0, 3.0, CoordinateText("1.0", "2.0", "3.0"), marker_id)


POINTS = ControlPointSet((point("GCP2", 2), point("GCP10", 10), point("7", 7)), None, "gcp.txt")


def images(*dets):
    by_image = {}
    for d in dets:
        by_image.setdefault(d.image, []).append(d)
    return [ImageResult(p, 400, 300, tuple(ds)) for p, ds in sorted(by_image.items())]


def test_known_ids_become_measurements_in_natural_label_order():
    a = assemble(images(det("b.jpg", 10), det("a.jpg", 2), det("a.jpg", 10), det("c.jpg", 7)), POINTS)
    assert [(m.point.label, m.image) for m in a.measurements] == [
        ("7", "c.jpg"), ("GCP2", "a.jpg"), ("GCP10", "a.jpg"), ("GCP10", "b.jpg")]


def test_unknown_ids_are_reported_not_measured():
    a = assemble(images(det("a.jpg", 2), det("a.jpg", 5), det("b.jpg", 5)), POINTS)
    assert [m.point.label for m in a.measurements] == ["GCP2"]
    assert a.unknown_ids == {5: ("a.jpg", "b.jpg")}
    assert len(a.problems) == 1 and "marker 5" in a.problems[0].message and a.problems[0].kind == "unknown-id"


def test_limit_keeps_the_best_not_none():
    dets = [det("a.jpg", 2, score=0.5), det("b.jpg", 2, score=0.9), det("c.jpg", 2, score=0.7),
            det("d.jpg", 2, score=0.9, side=40)]
    a = assemble(images(*dets), POINTS, limit=2)
    assert sorted(m.image for m in a.measurements) == ["b.jpg", "d.jpg"]
    assert a.gcp_images["GCP2"] == ("b.jpg", "d.jpg")


def test_limit_ties_fall_back_to_path_order():
    a = assemble(images(det("z.jpg", 2), det("m.jpg", 2), det("a.jpg", 2)), POINTS, limit=2)
    assert [m.image for m in a.measurements] == ["a.jpg", "m.jpg"]


def test_no_control_points_no_measurements():
    a = assemble(images(det("a.jpg", 2)), None)
    assert a.measurements == () and a.problems == () and a.unknown_ids == {2: ("a.jpg",)}


def test_natural_key():
    assert sorted(["GCP10", "GCP2", "gcp1", "CHK-2"], key=natural_key) == ["CHK-2", "gcp1", "GCP2", "GCP10"]

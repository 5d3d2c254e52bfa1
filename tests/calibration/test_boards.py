import re
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from PIL import Image

from find_gcp.calibration import BoardDetector, BoardSpec
from find_gcp.calibration.printing import PT_PER_MM, compose_page, write_board
from find_gcp.errors import CalibrationError


def _rasterize(rects, width_mm, height_mm, px_per_mm):
    img = np.full((int(round(height_mm * px_per_mm)), int(round(width_mm * px_per_mm))), 255, np.uint8)
    for x, y, w, h in rects:
        c0, c1 = int(round(x * px_per_mm)), int(round((x + w) * px_per_mm))
        r0, r1 = int(round(y * px_per_mm)), int(round((y + h) * px_per_mm))
        img[r0:r1, c0:c1] = 0
    return img


def _corner_spacing_px(spec, gray):
    view = BoardDetector(spec).detect(gray)
    assert view.count == spec.corner_count, "every corner of the printed board must be found"
    cols = spec.inner_corners[0]
    pts = view.image_points[np.argsort(view.ids)].reshape(-1, cols, 2)
    # End to end along each row: single squares are whole pixels wide on a raster.
    return float(np.mean(np.hypot(*(pts[:, -1] - pts[:, 0]).T)) / (cols - 1))


@pytest.mark.parametrize("legacy,rows", [(False, 7), (False, 6), (True, 6)])
def test_layout_matches_opencv_board_image(legacy, rows):
    # 10 px per mm: squares of 100 px, cells of 10 px, so OpenCV needs no rounding either.
    spec = BoardSpec("charuco", (5, rows), 10, 6, "DICT_4X4_50", legacy)
    ref = spec.opencv_board().generateImage((500, rows * 100), marginSize=0, borderBits=1) / 255.0
    x = (np.arange(500) + 0.5) / 10
    y = (np.arange(rows * 100) + 0.5) / 10
    mine = spec.layout().sample(x[None, :], y[:, None])
    # OpenCV 4.8's generateImage places markers up to 1 px off their object points (rounding in
    # its drawing code; 5.x is exact), so differences are allowed on ref's edges only.
    kernel = np.ones((3, 3), np.uint8)
    edges = cv2.dilate(ref.astype(np.uint8), kernel) != cv2.erode(ref.astype(np.uint8), kernel)
    differ = np.abs(mine - ref) > 0.5
    assert not np.any(differ & ~edges)
    assert differ.mean() < 0.02


def test_legacy_flag_changes_even_row_boards_and_survives_json(tmp_path):
    new = BoardSpec("charuco", (5, 6), 10, 7, "DICT_4X4_50")
    old = BoardSpec("charuco", (5, 6), 10, 7, "DICT_4X4_50", legacy=True)
    assert not np.array_equal(new.layout().squares, old.layout().squares)
    old.save(tmp_path / "b.json")
    back = BoardSpec.load(tmp_path / "b.json")
    assert back == old and back.legacy


def test_pdf_has_exact_physical_size(tmp_path):
    spec = BoardSpec("charuco", (9, 7), 25, 18, "DICT_4X4_50")
    write_board(spec, tmp_path / "b.pdf")
    data = (tmp_path / "b.pdf").read_bytes()
    box = [float(v) for v in re.search(rb"/MediaBox \[([^\]]+)\]", data).group(1).split()]
    assert box[2] / PT_PER_MM == pytest.approx(297, abs=0.01) and box[3] / PT_PER_MM == pytest.approx(210, abs=0.01)
    H = box[3]
    rects = [(float(x) / PT_PER_MM, (H - float(y) - float(h)) / PT_PER_MM, float(w) / PT_PER_MM, float(h) / PT_PER_MM)
             for x, y, w, h in re.findall(rb"([\d.]+) ([\d.]+) ([\d.]+) ([\d.]+) re f", data)]
    gray = _rasterize(rects, 297, 210, 4.0)
    assert _corner_spacing_px(spec, gray) == pytest.approx(25 * 4.0, abs=0.05)
    assert b"(ChArUco 9x7 squares, square 25 mm, marker 18 mm, DICT_4X4_50) Tj" in data
    assert data.rstrip().endswith(b"%%EOF")


def test_svg_is_in_millimetres(tmp_path):
    spec = BoardSpec("charuco", (7, 5), 20, 14, "DICT_5X5_50")
    write_board(spec, tmp_path / "b.svg")
    root = ET.parse(tmp_path / "b.svg").getroot()
    assert root.get("width") == "297mm" and root.get("viewBox") == "0 0 297 210"
    ns = "{http://www.w3.org/2000/svg}"
    rects = [tuple(float(r.get(k)) for k in ("x", "y", "width", "height")) for r in root.iter(ns + "rect")][1:]
    assert _corner_spacing_px(spec, _rasterize(rects, 297, 210, 5.0)) == pytest.approx(100.0, abs=0.05)


def test_png_carries_dpi_and_scale(tmp_path):
    spec = BoardSpec("charuco", (5, 4), 30, 20, "DICT_4X4_50")
    write_board(spec, tmp_path / "b.png", dpi=150, page="fit")
    im = Image.open(tmp_path / "b.png")
    assert im.info["dpi"][0] == pytest.approx(150, abs=0.05)  # PNG stores whole pixels per metre
    assert _corner_spacing_px(spec, np.asarray(im.convert("L"))) == pytest.approx(30 * 150 / 25.4, abs=0.5)  # edges snap to whole pixels


def test_chessboard_inner_corners_as_opencv_counts_them(tmp_path):
    spec = BoardSpec("chessboard", (10, 7), 20)
    assert spec.inner_corners == (9, 6)
    page = compose_page(spec, "a4")
    gray = _rasterize(page.rects, page.width_mm, page.height_mm, 4.0)
    assert _corner_spacing_px(spec, gray) == pytest.approx(80.0, abs=0.05)


@pytest.mark.parametrize("kwargs,message", [
    (dict(kind="charuco", squares=(9, 7), square_mm=20, marker_mm=20, dictionary="DICT_4X4_50"), "smaller than"),
    (dict(kind="charuco", squares=(12, 10), square_mm=20, marker_mm=14, dictionary="DICT_4X4_50"), "needs 60 markers"),
    (dict(kind="chessboard", squares=(7, 7), square_mm=20), "must not be square"),
    (dict(kind="charuco", squares=(9, 7), square_mm=20, marker_mm=14, dictionary="DICT_9X9_1"), "dictionary"),
])
def test_bad_boards_are_explained(kwargs, message):
    with pytest.raises(CalibrationError, match=message):
        BoardSpec(**kwargs)


def test_board_too_big_for_page():
    with pytest.raises(CalibrationError, match="does not fit on A4"):
        compose_page(BoardSpec("charuco", (9, 7), 30, 22, "DICT_4X4_50"), "a4")

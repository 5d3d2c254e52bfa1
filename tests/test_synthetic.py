"""The synthetic scene generator: its truth must be exact, since every other test trusts it."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from PIL import Image

from find_gcp.synthetic import (
    SUN_BURN, Camera, Effects, GroundTexture, MarkerSpec, Shadow, render_marker_patch, render_plane,
    render_view,
)
from find_gcp.synthetic.flight import load_flight_truth, make_flight
from find_gcp.synthetic.markers import _dictionary, marker_cells

BLACK, WHITE = 20.0, 235.0


def detect(image: np.ndarray, dictionary: str = "DICT_4X4_100"):
    """OpenCV's own detector with subpixel corners: {id: corners (4, 2)}."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # A window smaller than a 40 px marker's cell (6.7 px), so that cornerSubPix sees only the
    # border's corner (OpenCV 4.8's default of 5 reaches into the inner cells and is biased by
    # up to 0.45 px there; 5.x sizes the window itself and ignores this).
    params.cornerRefinementWinSize = 3
    params.cornerRefinementMaxIterations = 100
    params.cornerRefinementMinAccuracy = 0.001
    detector = cv2.aruco.ArucoDetector(_dictionary(dictionary), params)
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return {}
    return {int(i): np.asarray(c, dtype=np.float64).reshape(4, 2) for i, c in zip(np.asarray(ids).reshape(-1), corners)}


# ---- agreement with OpenCV's detector ------------------------------------------------------

@pytest.mark.parametrize("dictionary,marker_id", [("DICT_4X4_100", 7), ("DICT_3X3_32", 5)])
@pytest.mark.parametrize("rotation", [0.0, 30.0, 135.0, 250.0])
def test_detector_finds_id_and_corner_order_matches_truth(dictionary, marker_id, rotation):
    view = render_marker_patch(40, (60.3, 59.8), size=(120, 120), marker_id=marker_id, dictionary=dictionary,
                               rotation_deg=rotation)
    found = detect(view.image, dictionary)
    assert list(found) == [marker_id]
    truth = np.array(view.markers[0].corners)
    err = np.linalg.norm(found[marker_id] - truth, axis=1)
    # Same order: corner k of the detector is corner k of the truth (a wrong order is off by
    # a whole side, 40 px). cornerSubPix pulls an L-shaped corner ~0.2-0.3 px towards the
    # inside whatever the marker size, hence 0.35 and not less; the exactness of the
    # rendering itself is checked by the area tests below.
    assert err.max() < 0.35, err


def test_detector_agrees_under_tilt_and_distortion():
    cam = Camera.nadir(640, 480, 600, 0.0, 0.0, 10.0, yaw_deg=20, tilt_deg=8, tilt_azimuth_deg=120,
                       dist=(-0.25, 0.1, 0.001, -0.001, -0.02))
    specs = [MarkerSpec(3, 1.0, 0.5, 0.7, rotation_deg=10), MarkerSpec(9, -1.5, -0.8, 0.7, rotation_deg=-70, z=0.3)]
    view = render_view(cam, specs, seed=1, ground=lambda x, y: np.full(np.shape(x), 120.0))
    found = detect(view.image)
    assert sorted(found) == [3, 9]
    for m in view.markers:
        assert m.visible
        # Looser than on a flat patch: the corners are no longer right angles and the edges
        # are curved, which cornerSubPix does not model. The lens itself is checked exactly
        # by the edge test below.
        assert np.linalg.norm(found[m.marker_id] - np.array(m.corners), axis=1).max() < 0.5


def test_straight_world_edge_renders_where_the_distorted_lens_puts_it():
    cam = Camera.nadir(400, 300, 350, 0.0, 0.0, 10.0, yaw_deg=5, tilt_deg=4, tilt_azimuth_deg=30,
                       dist=(-0.3, 0.12, 0.002, -0.003, -0.02))
    x0 = 3.1  # the edge x = x0 runs north-south, near the right side where distortion is strong
    line = cam.project(np.c_[np.full(2001, x0), np.linspace(-8, 8, 2001), np.zeros(2001)])
    # Only the columns around the edge need rendering (and finely supersampling).
    inside = line[(line[:, 1] >= 0) & (line[:, 1] <= 299)]
    c0 = int(inside[:, 0].min()) - 3
    c1 = int(inside[:, 0].max()) + 4
    image = np.ones((300, 400), np.float32)
    image[:, c0:c1] = render_plane(cam, lambda x, y: np.where(x < x0, 0.0, 1.0), supersample=16, box=(c0, 0, c1, 300))
    for row in range(20, 280, 37):
        black = 1.0 - image[row]
        k = int(np.argmax((black > 0.0) & (black < 1.0)))  # the one partly covered pixel
        assert 0 < black[k] < 1 and black[k + 1] == 0.0
        rendered = k - 0.5 + black[k]  # a near-vertical step covering that share of the pixel
        order = np.argsort(line[:, 1])
        true_col = np.interp(row, line[order, 1], line[order, 0])
        assert rendered == pytest.approx(true_col, abs=0.03)


# ---- exactness of the rendering itself ------------------------------------------------------

def test_half_covered_pixel_is_the_mean_of_black_and_white():
    # Side 40 centred on (50, 50): the left edge of the black border runs through the centres
    # of the pixels of column 30, so they are half quiet zone (white), half border (black).
    view = render_marker_patch(40, (50.0, 50.0), size=(100, 100), black=BLACK, white=WHITE)
    gray = view.image[..., 0].astype(float)
    assert gray[40, 30] == pytest.approx((BLACK + WHITE) / 2, abs=0.6)
    assert gray[40, 29] == WHITE and gray[40, 31] == BLACK
    # The corner pixel (30, 30) is a quarter black.
    assert gray[30, 30] == pytest.approx(0.25 * BLACK + 0.75 * WHITE, abs=0.6)
    # Without supersampling the same pixel is all or nothing: the mean comes from the sub-samples.
    point_sampled = render_marker_patch(40, (50.0, 50.0), size=(100, 100), supersample=1)
    assert point_sampled.image[40, 30, 0] in (BLACK, WHITE)


@pytest.mark.parametrize("rotation,centre", [(0.0, (50.0, 50.0)), (23.0, (51.37, 48.62)), (200.0, (49.9, 50.41))])
def test_dark_area_and_centroid_match_the_bit_pattern(rotation, centre):
    # Independent of any detector: on a background as bright as the print, the image's
    # darkness is the black cells only. Its total must be their area, and its centroid the
    # centroid of the black cells moved by the same rotation (an affine map keeps centroids).
    side, marker_id = 48.0, 11
    view = render_marker_patch(side, centre, size=(110, 110), marker_id=marker_id, rotation_deg=rotation,
                               background=WHITE, supersample=8)
    dark = (WHITE - view.image[..., 0].astype(float)) / (WHITE - BLACK)
    cells = marker_cells("DICT_4X4_100", marker_id)
    n = cells.shape[0]
    cell_px = side / n
    assert dark.sum() == pytest.approx((~cells).sum() * cell_px**2, rel=2e-3)
    rows, cols = np.nonzero(~cells)
    # Black-cell centres in the marker frame (u right, v down), relative to its centre, px.
    u = (cols + 0.5 - n / 2) * cell_px
    v = (rows + 0.5 - n / 2) * cell_px
    a = math.radians(rotation)
    expected = (centre[0] + np.mean(u * math.cos(a) - v * math.sin(a)),
                centre[1] + np.mean(u * math.sin(a) + v * math.cos(a)))
    r, c = np.mgrid[0:110, 0:110]
    got = ((dark * c).sum() / dark.sum(), (dark * r).sum() / dark.sum())
    assert got == pytest.approx(expected, abs=0.01)


# ---- camera geometry ------------------------------------------------------------------------

@pytest.mark.parametrize("dist", [(0, 0, 0, 0, 0), (-0.3, 0.12, 0.002, -0.003, -0.02)])
def test_projection_and_back_projection_round_trip(dist):
    cam = Camera.nadir(1600, 1200, 1100, 5.0, -3.0, 40.0, yaw_deg=33, tilt_deg=6, tilt_azimuth_deg=250, dist=dist)
    rng = np.random.default_rng(0)
    cols, rows = rng.uniform(0, 1599, 500), rng.uniform(0, 1199, 500)
    for z in (0.0, 1.5):
        x, y = cam.pixels_to_plane(cols, rows, z)
        back = cam.project(np.c_[x, y, np.full_like(x, z)])
        assert np.abs(back - np.c_[cols, rows]).max() < 1e-6
    pts = np.c_[rng.uniform(-20, 30, 200), rng.uniform(-25, 20, 200), np.zeros(200)]
    uv = cam.project(pts)
    x, y = cam.pixels_to_plane(uv[:, 0], uv[:, 1])
    assert np.abs(np.c_[x, y] - pts[:, :2]).max() < 1e-7


def test_nadir_camera_reads_like_a_north_up_map():
    cam = Camera.nadir(1000, 800, 1000, 10.0, 20.0, 50.0)
    centre, east, north = cam.project([[10, 20, 0], [11, 20, 0], [10, 21, 0]])
    assert centre == pytest.approx((499.5, 399.5))
    assert east == pytest.approx((519.5, 399.5))  # 1 m at 50 m altitude, f = 1000 px: 20 px right
    assert north == pytest.approx((499.5, 379.5))  # ... and up
    heading_east = Camera.nadir(1000, 800, 1000, 10.0, 20.0, 50.0, yaw_deg=90)
    assert heading_east.project([[11, 20, 0]])[0] == pytest.approx((499.5, 379.5))  # east is up
    tilted = Camera.nadir(1000, 800, 1000, 10.0, 20.0, 50.0, tilt_deg=10, tilt_azimuth_deg=90)
    ahead = 50.0 * math.tan(math.radians(10))
    assert tilted.project([[10 + ahead, 20, 0]])[0] == pytest.approx((499.5, 399.5))  # looks east
    assert np.allclose(cam.centre, [10, 20, 50])
    assert cam.project([[10, 20, 60]])[0] == pytest.approx((math.nan, math.nan), nan_ok=True)  # behind


def test_camera_rejects_bad_values():
    with pytest.raises(ValueError, match="rotation"):
        Camera(100, 100, np.eye(3) * [10, 10, 1], R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="altitude"):
        Camera.nadir(100, 100, 100, 0, 0, -5)


# ---- scenes -----------------------------------------------------------------------------------

def _small_scene(seed=0, effects=None):
    cam = Camera.nadir(480, 360, 500, 0.0, 0.0, 20.0, yaw_deg=10)
    specs = [MarkerSpec(1, -2.0, 1.0, 1.0, rotation_deg=15), MarkerSpec(2, 3.0, -1.0, 1.0, rotation_deg=80),
             MarkerSpec(4, 9.2, 0.0, 1.0)]  # the last one hangs over the right edge
    return render_view(cam, specs, seed=seed, effects=effects)


def test_render_view_is_deterministic_and_seeded():
    effects = Effects(blur_sigma=0.5, noise_sigma=2.0, vignetting=0.1, jpeg_quality=90)
    a = _small_scene(3, effects).image
    b = _small_scene(3, effects).image
    c = _small_scene(4, effects).image
    assert a.dtype == np.uint8 and a.shape == (360, 480, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_truth_of_a_view_and_the_visible_flag():
    view = _small_scene()
    by_id = {m.marker_id: m for m in view.markers}
    assert by_id[1].visible and by_id[2].visible and not by_id[4].visible
    assert by_id[1].side_px == pytest.approx(25.0, rel=1e-3)  # 1 m at 20 m, f = 500 px
    found = detect(view.image)
    assert {1, 2} <= set(found)
    for mid in (1, 2):
        assert np.linalg.norm(found[mid].mean(axis=0) - np.array(by_id[mid].centre)) < 0.3
    # Markers are neutral grey, the ground is tinted like vegetation.
    c, r = map(int, by_id[1].corners[0])
    quiet = view.image[r - 1, c - 1].astype(int)  # just outside the black corner: the white margin
    assert quiet.max() - quiet.min() <= 2 and quiet.min() > 200
    ground = view.image[5:40, 5:40].reshape(-1, 3).mean(axis=0)
    assert ground[1] > ground[0] + 5  # more green than blue


def test_ground_texture_is_photo_like_world_fixed_and_marker_free():
    ground = GroundTexture(seed=5)
    x, y = np.meshgrid(np.linspace(0, 40, 400), np.linspace(0, 30, 300))
    g = ground(x.ravel(), y.ravel())
    assert 90 <= g.mean() <= 150 and g.std() > 8
    # Defined in world coordinates: a sub-region asked for alone gives the same values.
    part = ground(x[100:120, 50:80].ravel(), y[100:120, 50:80].ravel())
    assert np.allclose(part, g.reshape(300, 400)[100:120, 50:80].ravel(), atol=0.05)
    cam = Camera.nadir(800, 600, 700, 0.0, 0.0, 25.0)
    image = render_view(cam, [], seed=5, effects=Effects(noise_sigma=2)).image
    assert detect(image, "DICT_4X4_100") == {} and detect(image, "DICT_3X3_32") == {}


def test_sun_burn_brightens_black_cells_next_to_white_ones():
    cells = marker_cells("DICT_4X4_100", 0)
    base = render_marker_patch(60, (60, 60), size=(120, 120), marker_id=0)
    burnt = render_marker_patch(60, (60, 60), size=(120, 120), marker_id=0,
                                effects=Effects(sun_burn=SUN_BURN["strong"]))
    # The black border next to the white quiet zone: a 2 px strip just inside the left edge.
    strip = (slice(40, 80), slice(31, 33))
    assert burnt.image[strip].mean() > base.image[strip].mean() + 20
    assert cells[0].sum() == 0  # (the strip really is border: first row of cells is black)
    # The grass does not burn: only the print is over-exposed.
    assert np.array_equal(burnt.image[:5, :5], base.image[:5, :5])
    assert np.array_equal(render_marker_patch(60, (60, 60), size=(120, 120), effects=Effects(sun_burn=0)).image,
                          base.image)


def test_shadow_darkens_its_side_only():
    view = render_marker_patch(40, (50, 50), effects=Effects(shadows=(Shadow(50, 50, angle_deg=0, darkness=0.5),)))
    plain = render_marker_patch(40, (50, 50))
    # angle 0: the line is the row 50, the shadow the rows below it.
    assert np.array_equal(view.image[:40], plain.image[:40])
    assert view.image[60:, 2].mean() == pytest.approx(plain.image[60:, 2].mean() * 0.5, abs=1)


def _edge_rows(light: np.ndarray) -> np.ndarray:
    """The row where each column's light first falls under halfway (a shadow below a line)."""
    return np.argmax(light < 0.75, axis=0)


def test_a_ragged_shadow_wanders_by_its_waves_and_a_straight_one_does_not():
    straight = Shadow(100, 60, angle_deg=0, darkness=0.5, softness_px=1.0)
    waves = ((6.0, 80.0, 0.0), (2.0, 30.0, 1.0))
    ragged = Shadow(100, 60, angle_deg=0, darkness=0.5, softness_px=1.0, ragged=waves)
    rows = _edge_rows(straight.factor((120, 200)))
    assert np.all(rows == rows[0])
    # angle 0: the shadow lies below row 60 + the waves' sum along the columns
    cols = np.arange(200, dtype=np.float64) - 100
    expected = 60 + sum(a * np.sin(cols * 2 * np.pi / wl + ph) for a, wl, ph in waves)
    got = _edge_rows(ragged.factor((120, 200)))
    assert np.abs(got - expected).max() <= 1.0
    assert np.ptp(got) >= 12
    # a band narrows and widens: its second edge wanders the other way
    band = Shadow(100, 60, angle_deg=0, darkness=0.5, softness_px=1.0, width_px=30.0, ragged=waves[:1])
    shaded = (band.factor((120, 200)) < 0.75).sum(axis=0)
    width = 30 + 2 * 6.0 * np.sin(cols * 2 * np.pi / 80.0)
    assert np.abs(shaded - width).max() <= 1.5


# ---- the flight -------------------------------------------------------------------------------

def test_make_flight_writes_photos_coordinates_and_truth(tmp_path):
    truth = make_flight(tmp_path / "flight", dictionary="DICT_4X4_100", markers=[11, 12, 2], labels=["GCP11", "GCP12", "CHK-2"],
                        n_images=6, width=640, height=480, focal_px=440, altitude_m=40, marker_side_m=3.0,
                        seed=2, coordinates_path=tmp_path / "gcp.csv", truth_path=tmp_path / "truth.json")
    names = sorted(p.name for p in (tmp_path / "flight").iterdir())
    assert names == [f"DJI_000{i}.JPG" for i in range(1, 7)]  # only photos in the folder
    for g in truth.gcps:
        assert len(truth.images_of(g.label)) >= 3
    lines = (tmp_path / "gcp.csv").read_text().splitlines()
    assert lines[0] == "label,easting,northing,elevation"
    label, e, n, z = lines[3].split(",")
    assert label == "CHK-2" and len(e.split(".")[1]) == 3
    assert 349900 < float(e) < 350100 and 5259900 < float(n) < 5260100
    # The coordinate text is where the marker really lies (local frame = CRS - origin).
    gcp = truth.gcps[2]
    assert float(e) - 350000.0 == pytest.approx(gcp.spec.x, abs=1e-9)
    assert float(z) == pytest.approx(112.0 + gcp.spec.z, abs=1e-9)
    # Truth JSON round trip, and the photos agree with it through OpenCV's detector.
    again = load_flight_truth(tmp_path / "truth.json")
    assert [im.name for im in again.images] == [im.name for im in truth.images]
    assert json.loads((tmp_path / "truth.json").read_text())["epsg"] == 32634
    for im in again.images:
        photo = cv2.imread(str(tmp_path / "flight" / im.name), cv2.IMREAD_COLOR)
        found = detect(photo)
        for m in im.markers:
            # ~33 px markers: below ~25 px cornerSubPix itself errs by a pixel or more.
            assert np.linalg.norm(found[m.marker_id] - np.array(m.corners), axis=1).max() < 0.5
        # Whatever the detector finds is listed, whole or cut by the border.
        assert set(found) <= {m.marker_id for m in im.markers + im.partial}
        assert not {m.marker_id for m in im.markers} & {m.marker_id for m in im.partial}
    exif = Image.open(tmp_path / "flight" / im.name).getexif()
    assert exif[0x010F] == "DJI" and 0x0132 in exif and 0x0112 not in exif  # no Orientation tag
    assert exif.get_ifd(0x8825)[0x0001] == "N"

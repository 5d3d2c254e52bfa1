import numpy as np
import pytest
from PIL import Image

from conftest import SIZE

from find_gcp.calibration import BoardDetector, CameraModel
from find_gcp.images import read_gray
from find_gcp.calibration.undistort import Undistorter, new_camera_matrix, undistort_points


@pytest.fixture(scope="module")
def true_model(true_camera):
    return CameraModel(SIZE[0], SIZE[1], true_camera.K, true_camera.dist)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_points_land_on_the_ideal_pinhole_projection(true_camera, true_model, alpha):
    rng = np.random.default_rng(2)
    px = np.column_stack([rng.uniform(0, SIZE[0] - 1, 200), rng.uniform(0, SIZE[1] - 1, 200)])
    xn, yn = true_camera.normalized_coordinates(px[:, 0], px[:, 1])  # Newton-exact inverse
    P = new_camera_matrix(true_model, alpha)
    expected = np.column_stack([P[0, 0] * xn + P[0, 2], P[1, 1] * yn + P[1, 2]])
    np.testing.assert_allclose(undistort_points(true_model, px, alpha=alpha), expected, atol=1e-4)


def test_board_on_undistorted_image_agrees_with_undistorted_points(full_set, spec, true_model):
    folder, paths, cams = full_set
    det = BoardDetector(spec)
    und = Undistorter(true_model, alpha=0.0)
    diffs = []
    for path in paths[4:7]:
        img = read_gray(path)
        a = det.detect(und.undistort(img))
        b = det.detect(img)
        common, ia, ib = np.intersect1d(a.ids, b.ids, return_indices=True)
        assert len(common) > 50
        moved = undistort_points(true_model, b.image_points[ib])
        diffs.append(np.hypot(*(a.image_points[ia] - moved).T))
    d = np.concatenate(diffs)
    # Each detection alone scatters ~0.05 px on these images; the two paths agree to that.
    assert np.median(d) < 0.1 and np.percentile(d, 95) < 0.25


def test_undistort_file_keeps_exif_and_reuses_tables(tmp_path, true_model, full_set):
    src = tmp_path / "photo.jpg"
    im = Image.open(full_set[1][0]).convert("RGB")
    exif = Image.Exif()
    exif[0x010F] = "Acme"
    exif[0x0110] = "Cam 1"
    im.save(src, exif=exif.tobytes(), quality=95)
    und = Undistorter(true_model, alpha=0.5)
    cam = und.undistort_file(src, tmp_path / "out.jpg")
    und.undistort_file(src, tmp_path / "out2.jpg")
    assert len(und._maps) == 1
    with Image.open(tmp_path / "out.jpg") as out:
        assert out.size == SIZE and out.getexif()[0x010F] == "Acme" and out.getexif()[0x0110] == "Cam 1"
    assert cam.model == "pinhole" and not any(cam.dist)
    np.testing.assert_allclose(cam.K_array, new_camera_matrix(true_model, 0.5))


def test_resized_photos_use_scaled_intrinsics(true_model):
    und = Undistorter(true_model)
    small = und.undistort(np.zeros((300, 400), np.uint8))
    assert small.shape == (300, 400) and und.output_model((400, 300)).width == 400


def test_16_bit_grey_photos_undistort_exactly_and_16_bit_colour_ones_are_refused(tmp_path, true_model):
    import cv2
    import pytest

    from find_gcp.errors import CalibrationError

    und = Undistorter(true_model, alpha=0.0)
    rng = np.random.default_rng(3)
    grey = (rng.random(SIZE[::-1]) * 65535).astype(np.uint16)
    for ext in (".tif", ".png"):
        cv2.imwrite(str(tmp_path / f"grey{ext}"), grey)
        und.undistort_file(tmp_path / f"grey{ext}", tmp_path / f"out{ext}")
        back = cv2.imread(str(tmp_path / f"out{ext}"), cv2.IMREAD_UNCHANGED)
        assert back.dtype == np.uint16  # not squeezed to 8 bits
        np.testing.assert_array_equal(back, und.undistort(grey))
    colour = (rng.random(SIZE[::-1] + (3,)) * 65535).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "colour.tif"), colour)
    with pytest.raises(CalibrationError, match="colour.tif: a uint16 colour photo cannot be written with its EXIF"):
        und.undistort_file(tmp_path / "colour.tif", tmp_path / "out_colour.tif")
    assert not (tmp_path / "out_colour.tif").exists()

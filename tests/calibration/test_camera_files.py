import errno
import json

import cv2
import numpy as np
import pytest

from find_gcp.calibration import CameraModel
from find_gcp.calibration.camera_files import odm_camera_id, to_odm
from find_gcp.errors import CalibrationError
from find_gcp.formats import atomic


def _model(**kw):
    base = dict(width=4000, height=3000, K=[[3000.5, 0, 2010.2], [0, 2999.1, 1490.7], [0, 0, 1]],
                dist=[-0.11, 0.08, 0.0007, -0.0003, -0.02], model="full", rms=0.21)
    base.update(kw)
    return CameraModel(**base)


def test_round_trip_every_format(tmp_path, full_calibration):
    m = full_calibration.camera
    for name in ("c.yml", "c.xml", "c.json"):
        m.save(tmp_path / name)
        back = CameraModel.load(tmp_path / name)
        np.testing.assert_allclose(back.K_array, m.K_array, rtol=1e-12)
        np.testing.assert_allclose(back.dist_array, m.dist_array, rtol=1e-12)
        assert back.size == m.size and back.model == m.model and back.rms == pytest.approx(m.rms)
    back = CameraModel.load(tmp_path / "c.json")
    assert back == m and back.board == m.board and back.diagnostics["coverage"]["grid"] == [8, 6]
    m.save(tmp_path / "odm.json", kind="odm", camera_id="acme cam1 800 600 brown 0.7")
    back = CameraModel.load(tmp_path / "odm.json")
    np.testing.assert_allclose(back.K_array, m.K_array, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(back.dist_array, m.dist_array, atol=1e-15)


@pytest.mark.parametrize("n", [4, 5, 8, 12, 14])
@pytest.mark.parametrize("column", [False, True])
def test_reads_opencv_yaml_of_other_tools(tmp_path, n, column):
    path = str(tmp_path / "other.yaml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1920)
    fs.write("image_height", 1080)
    K = np.array([[1500.0, 0, 960], [0, 1501, 540], [0, 0, 1]])
    fs.write("camera_matrix", K)
    d = np.arange(1, n + 1) * 1e-3
    fs.write("distortion_coefficients", d.reshape(-1, 1) if column else d.reshape(1, -1))
    fs.release()
    m = CameraModel.load(path)
    assert m.size == (1920, 1080) and m.model == "external"
    np.testing.assert_array_equal(m.dist_array, d)
    np.testing.assert_array_equal(m.K_array, K)


def test_yaml_without_size_or_with_odd_coefficients(tmp_path):
    path = str(tmp_path / "bad.yml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(3))
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()
    with pytest.raises(CalibrationError, match="image_width"):
        CameraModel.load(path)
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 10)
    fs.write("image_height", 10)
    fs.write("camera_matrix", np.eye(3))
    fs.write("distortion_coefficients", np.zeros((1, 6)))
    fs.release()
    with pytest.raises(CalibrationError, match="6 distortion coefficients"):
        CameraModel.load(path)


def _opensfm_brown_project(cam, points_cam):
    """OpenSfM's BrownPerspectiveCamera.project written from its documented maths, then its
    normalised -> pixel conversion (pixel = n * max(W, H) - 0.5 + W / 2)."""
    x, y = points_cam[:, 0] / points_cam[:, 2], points_cam[:, 1] / points_cam[:, 2]
    r2 = x * x + y * y
    radial = 1 + cam["k1"] * r2 + cam["k2"] * r2 ** 2 + cam["k3"] * r2 ** 3
    xd = x * radial + 2 * cam["p1"] * x * y + cam["p2"] * (r2 + 2 * x * x)
    yd = y * radial + cam["p1"] * (r2 + 2 * y * y) + 2 * cam["p2"] * x * y
    u = cam["focal_x"] * xd + cam["c_x"]
    v = cam["focal_y"] * yd + cam["c_y"]
    s = max(cam["width"], cam["height"])
    return np.stack([u * s - 0.5 + cam["width"] / 2, v * s - 0.5 + cam["height"] / 2], axis=1)


def test_odm_conversion_projects_like_opencv():
    m = _model()
    (cam,) = to_odm(m, "dji fc6310 4000 3000 brown 0.6666").values()
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.6, 0.6, 50), rng.uniform(-0.45, 0.45, 50), np.ones(50)]) * 7.0
    ref, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), m.K_array, m.dist_array)
    np.testing.assert_allclose(_opensfm_brown_project(cam, pts), ref.reshape(-1, 2), atol=1e-6)


def test_odm_camera_id_rules():
    assert odm_camera_id({"make": "DJI", "model": "FC6310", "focal_35mm": 24}, 5472, 3648) == \
        "dji fc6310 5472 3648 brown 0.6666"
    assert odm_camera_id({"make": "DJI", "model": None, "focal_35mm": 24}, 10, 10) is None
    with pytest.raises(CalibrationError, match="6 space-separated"):
        to_odm(_model(), "dji fc6310")
    with pytest.raises(CalibrationError, match="camera id"):
        to_odm(_model(), None)


def test_bad_files(tmp_path):
    (tmp_path / "x.json").write_text(json.dumps({"a": 1, "b": 2}))
    with pytest.raises(CalibrationError, match="not a find-gcp camera model"):
        CameraModel.load(tmp_path / "x.json")
    with pytest.raises(CalibrationError, match="no such camera model file"):
        CameraModel.load(tmp_path / "missing.yml")
    with pytest.raises(CalibrationError, match="extension"):
        CameraModel.load(tmp_path / "x.json").save(tmp_path / "x.txt") if False else _model().save(tmp_path / "c.txt")
    with pytest.raises(CalibrationError, match="4, 5, 8, 12 or 14"):
        _model(dist=[0.1, 0.2, 0.3])


def test_scaled_to_keeps_pixel_edge_convention():
    m = _model().scaled_to(2000, 1500)
    assert m.K[0][0] == pytest.approx(1500.25)
    assert m.K[0][2] == pytest.approx((2010.2 + 0.5) / 2 - 0.5)
    with pytest.raises(CalibrationError, match="aspect ratio"):
        _model().scaled_to(2000, 2000)


@pytest.mark.parametrize("name", ["cam.yml", "cam.xml", "cam.json"])
def test_a_failed_save_leaves_the_earlier_file(tmp_path, monkeypatch, name):
    path = tmp_path / name
    _model().save(path)
    before = path.read_bytes()

    def disk_full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    with pytest.raises(CalibrationError, match=rf"{name}: cannot write: No space left"):
        _model(rms=0.5).save(path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [name]
    with pytest.raises(CalibrationError, match="cannot write"):
        _model().save(tmp_path / "missing" / name)

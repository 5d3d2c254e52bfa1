import logging

import cv2
import numpy as np
import pytest

from conftest import F, K_TRUE, SIZE
from synth import model_error

from find_gcp.calibration import BoardView, CalibrationSettings, calibrate
from find_gcp.errors import CalibrationError


def test_full_coverage_recovers_the_camera(full_calibration, true_camera):
    m = full_calibration.camera
    assert m.model == "full" and not full_calibration.warnings and not full_calibration.rejected
    assert abs(m.K[0][0] - F) / F < 1e-3 and abs(m.K[1][1] - F) / F < 1e-3
    assert np.hypot(m.K[0][2] - K_TRUE[0][2], m.K[1][2] - K_TRUE[1][2]) < 1.0
    worst, _ = model_error(true_camera, m.K, m.dist, SIZE)
    assert worst <= 1.0
    assert m.rms < 0.2 and len(m.per_view_errors) == 20
    assert set(full_calibration.std_intrinsics) >= {"fx", "cy", "k3"} and full_calibration.std_intrinsics["fx"] > 0


def test_equals_plain_opencv_when_nothing_is_rejected(full_calibration, full_views):
    obj = [v.object_points.astype(np.float32) for v in full_views]
    img = [v.image_points.astype(np.float32) for v in full_views]
    rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, SIZE, None, None)
    m = full_calibration.camera
    assert m.rms == pytest.approx(rms, rel=1e-9)
    np.testing.assert_allclose(m.K_array, K, rtol=1e-9)
    np.testing.assert_allclose(m.dist_array, dist.reshape(-1), rtol=1e-7, atol=1e-12)


def test_centre_only_views_warn_and_constrain_the_model(centre_views, true_camera, caplog):
    with caplog.at_level(logging.WARNING, logger="find_gcp.calibration"):
        cal = calibrate(centre_views)
    assert cal.camera.model in ("fix-k3", "fix-k2k3")
    assert any("never reached" in r.message for r in caplog.records)
    assert cal.camera.diagnostics["coverage"]["corner_cells_covered"] == [False] * 4
    _, corners = model_error(true_camera, cal.camera.K, cal.camera.dist, SIZE)
    obj = [v.object_points.astype(np.float32) for v in centre_views]
    img = [v.image_points.astype(np.float32) for v in centre_views]
    _, K, dist, _, _ = cv2.calibrateCamera(obj, img, SIZE, None, None)
    _, plain_corners = model_error(true_camera, K, dist, SIZE)
    assert corners < 6.0 and plain_corners > 20.0


def test_outlier_view_is_rejected_with_reason(full_views):
    bad = full_views[3]
    rng = np.random.default_rng(1)
    shaken = BoardView(bad.image, bad.size, bad.ids, bad.image_points + rng.normal(0, 4.0, bad.image_points.shape),
                       bad.object_points)
    cal = calibrate(list(full_views[:3]) + [shaken] + list(full_views[4:8]))
    assert [r.image for r in cal.rejected] == [bad.image]
    assert "outlier" in cal.rejected[0].reason
    assert len(cal.camera.per_view_errors) == 7


def _empty(name, size=SIZE):
    return BoardView(name, size, np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 3)))


def test_no_board_found_is_a_clear_error():
    with pytest.raises(CalibrationError, match=r"only 0 of 3 photos are usable.*board not found"):
        calibrate([_empty("a.jpg"), _empty("b.jpg"), _empty("c.jpg")])


def test_too_few_views(full_views):
    with pytest.raises(CalibrationError, match="at least 3 are needed"):
        calibrate(full_views[:2])


def test_too_few_corners(full_views):
    v = full_views[0]
    few = BoardView(v.image, v.size, v.ids[:5], v.image_points[:5], v.object_points[:5])
    cal = calibrate([few] + list(full_views[1:5]))
    assert "too few corners (5 < 8)" in cal.rejected[0].reason


def test_mixed_sizes_refused(full_views):
    with pytest.raises(CalibrationError, match="several sizes.*640x480.*800x600"):
        calibrate(list(full_views[:3]) + [_empty("small.jpg", (640, 480))])


def test_unknown_model_setting():
    with pytest.raises(CalibrationError, match="unknown model"):
        CalibrationSettings(model="fisheye")


def test_detected_corners_sit_on_the_true_projections(full_set, full_views):
    # Guards the correction of OpenCV 4.7-4.12's +0.5 px ChArUco shift (opencv/opencv#25539).
    cams = full_set[2]
    err = np.concatenate([v.image_points - c.project(v.object_points) for v, c in zip(full_views[:5], cams[:5])])
    assert np.all(np.abs(err.mean(axis=0)) < 0.05)
    assert np.median(np.hypot(*err.T)) < 0.1

"""Shared synthetic board photos, rendered once per test session (rendering is the slow part)."""

from __future__ import annotations

import os
import sys

import cv2
import pytest

sys.path.insert(0, os.path.dirname(__file__))

from synth import TRUE_DIST, render_fast, views_covering  # noqa: E402

from find_gcp.calibration import BoardDetector, BoardSpec  # noqa: E402
from find_gcp.synthetic.camera import Camera  # noqa: E402

SIZE = (800, 600)
F = 700.0
K_TRUE = ((F, 0.0, 401.3), (0.0, F, 297.8), (0.0, 0.0, 1.0))


@pytest.fixture(scope="session")
def spec():
    # Small squares so corners get close to the frame's edges where half the board is cut off.
    return BoardSpec("charuco", (14, 10), 16, 12, "DICT_4X4_100")


@pytest.fixture(scope="session")
def true_camera():
    return Camera(SIZE[0], SIZE[1], K_TRUE, dist=TRUE_DIST)


def _render_set(tmp_path_factory, spec, name, **kw):
    folder = tmp_path_factory.mktemp(name)
    cams = views_covering(spec, K_TRUE, SIZE, TRUE_DIST, **kw)
    paths = []
    for i, cam in enumerate(cams):
        path = str(folder / f"view_{i:02d}.png")
        cv2.imwrite(path, render_fast(cam, spec, supersample=kw_ss(name), seed=i))
        paths.append(path)
    return folder, paths, cams


def kw_ss(name):
    # Full-frame views feed the accuracy test: 4x4 sub-samples keep the anti-aliasing exact enough
    # for corner positions of ~0.05 px; 3x3 is plenty elsewhere.
    return 4 if name == "full" else 3


@pytest.fixture(scope="session")
def full_set(tmp_path_factory, spec):
    """20 views with the board pushed into every part of the frame."""
    return _render_set(tmp_path_factory, spec, "full", n=20, spread=1.2, distance=0.33)


@pytest.fixture(scope="session")
def centre_set(tmp_path_factory, spec):
    """Views with the board only near the image centre."""
    return _render_set(tmp_path_factory, spec, "centre", n=8, spread=0.0, distance=0.42)


@pytest.fixture(scope="session")
def full_views(full_set, spec):
    from find_gcp.images import read_gray

    det = BoardDetector(spec)
    return [det.detect(read_gray(p), p) for p in full_set[1]]


@pytest.fixture(scope="session")
def centre_views(centre_set, spec):
    from find_gcp.images import read_gray

    det = BoardDetector(spec)
    return [det.detect(read_gray(p), p) for p in centre_set[1]]


@pytest.fixture(scope="session")
def full_calibration(full_views, spec):
    from find_gcp.calibration import calibrate

    return calibrate(full_views, board=spec)

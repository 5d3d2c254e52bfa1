"""Clutter in synthetic scenes: stones over prints and ground, and marker look-alikes."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from find_gcp.dictionaries import get_dictionary
from find_gcp.synthetic import (
    LOOKALIKE_KINDS, SUN_BURN, Camera, Effects, LookAlike, MarkerSpec, Stone, foreign_marker, random_lookalike,
    render_view,
)

#: 2.5 cm per pixel, a 1 m marker is 40 px
CAM = Camera.nadir(200, 160, 400, 0.0, 0.0, 10.0)
GSD = 0.025


def flat(level=235.0):
    return lambda x, y: np.full(np.shape(x), level)


def pixel(x, y):
    c, r = CAM.project([[x, y, 0.0]])[0]
    return int(round(r)), int(round(c))


def marker(**kw):
    # 3x3 marker: 5 cells of 0.2 m; its black square spans x, y in [-0.5, 0.5]
    args = dict(marker_id=4, x=0.0, y=0.0, side_m=1.0, dictionary="DICT_3X3_32")
    args.update(kw)
    return MarkerSpec(**args)


def test_a_stone_on_the_quiet_zone_darkens_it_there_only():
    spec = marker()
    stone = Stone(0.6, 0.0, 0.08, grey=50.0, roughness=0.0, texture=0.0)
    plain = render_view(CAM, [spec], seed=1).image
    stoned = render_view(CAM, [spec], seed=1, occluders=[stone]).image
    r, c = pixel(0.6, 0.0)
    assert plain[r, c].min() > 200 and stoned[r, c].max() < 60
    diff = np.any(plain != stoned, axis=2)
    rows, cols = np.nonzero(diff)
    # only around the stone: 0.08 m = 3.2 px, plus one anti-aliased pixel
    assert np.hypot(rows - r, cols - c).max() < 5.0
    radius = 0.08 / GSD
    assert math.pi * (radius - 1) ** 2 < diff.sum() < math.pi * (radius + 1) ** 2


def test_no_sun_burn_under_a_stone_lying_on_the_print():
    spec = marker(quiet_zone_cells=2.0)  # quiet zone 16 px wide
    stone = Stone(0.0, 0.7, 0.15, grey=60.0, roughness=0.0, texture=0.0)
    plain = render_view(CAM, [spec], seed=1, occluders=[stone]).image.astype(int)
    burnt = render_view(CAM, [spec], seed=1, occluders=[stone],
                        effects=Effects(sun_burn=SUN_BURN["strong"])).image.astype(int)
    r, c = pixel(0.0, 0.7)
    assert abs(burnt[r, c] - plain[r, c]).max() <= 2  # the print mask is 0 under the stone
    r, c = pixel(0.0, -0.7)  # the same place in the quiet zone on the other side
    assert (burnt[r, c] - plain[r, c]).min() > 15


def test_stone_edges_are_supersampled_in_marker_boxes_and_point_sampled_on_the_ground():
    spec = marker(quiet_zone_cells=3.0)
    inside = Stone(0.0, -0.8, 0.12, grey=35.0, elongation=1.5, angle_deg=20, roughness=0.0, texture=0.0)
    outside = Stone(-1.6, 1.2, 0.12, grey=35.0, elongation=1.5, angle_deg=20, roughness=0.0, texture=0.0)
    plain = render_view(CAM, [spec], seed=0, ground=flat()).image.astype(float)
    both = render_view(CAM, [spec], seed=0, ground=flat(), occluders=[inside, outside]).image.astype(float)
    area_px = math.pi * (0.12 / GSD) ** 2
    for stone, levels in ((inside, "many"), (outside, "two")):
        r, c = pixel(stone.x, stone.y)
        win = (slice(r - 10, r + 11), slice(c - 10, c + 11), 1)  # green: tinted least
        dark = (plain[win] - both[win]) / (plain[win] - 35.0 * 1.03)
        if levels == "many":
            # the print is neutral and the stone tinted like the ground: 3 % slack on mixed pixels
            assert dark.sum() == pytest.approx(area_px, rel=0.02)
            assert len(np.unique(both[win])) > 5  # 4 x 4 sub-samples: partly covered pixels
        else:
            assert dark.sum() == pytest.approx(area_px, rel=0.08)
            assert len(np.unique(both[win])) == 2


def test_a_stone_stays_inside_its_extent_and_rejects_bad_values():
    stone = Stone(1.0, 2.0, 0.3, elongation=2.0, angle_deg=40, roughness=0.3, seed=7)
    x, y = np.meshgrid(np.linspace(0, 2, 401), np.linspace(1, 3, 401))
    value, covered = stone.shade(x.ravel(), y.ravel())
    d = np.hypot(x.ravel() - 1.0, y.ravel() - 2.0)
    assert covered.any() and d[covered].max() <= stone.extent_m
    assert covered.sum() * (2 / 400) ** 2 == pytest.approx(math.pi * 0.3**2, rel=0.1)  # same area as the circle
    assert np.all((value[covered] >= 0) & (value[covered] <= 255))
    for bad in (dict(radius_m=0.0), dict(radius_m=0.1, elongation=0.5), dict(radius_m=0.1, roughness=0.6)):
        with pytest.raises(ValueError):
            Stone(0.0, 0.0, **bad)


def test_lookalikes_are_rendered_but_are_not_survey_markers():
    rng = np.random.default_rng(3)
    survey = marker(x=-1.2, y=0.5, side_m=0.8)
    foreign = foreign_marker("DICT_4X4_50", 17, 1.2, 0.6, 0.9, rotation_deg=25)
    blobs = random_lookalike(rng, -1.2, -1.1, 0.8, kind="blobs")
    view = render_view(CAM, [survey], seed=2, lookalikes=[foreign, blobs], effects=Effects(blur_sigma=0.5))
    assert [m.marker_id for m in view.markers] == [4] and not view.markers[0].lookalike
    assert [m.lookalike for m in view.lookalikes] == [True, True]
    assert [m.marker_id for m in view.lookalikes] == [17, -1]
    gray = cv2.cvtColor(view.image, cv2.COLOR_BGR2GRAY)
    # the foreign marker is a real marker of its own dictionary, where the truth says
    corners, ids, _ = cv2.aruco.ArucoDetector(get_dictionary("DICT_4X4_50")).detectMarkers(gray)
    assert np.asarray(ids).reshape(-1).tolist() == [17]
    centre = np.asarray(corners[0]).reshape(4, 2).mean(axis=0)
    assert np.hypot(*(centre - view.lookalikes[0].centre)) < 0.5
    _, ids, _ = cv2.aruco.ArucoDetector(get_dictionary("DICT_3X3_32")).detectMarkers(gray)
    assert 4 in np.asarray(ids).reshape(-1).tolist()


def test_lookalike_edges_are_supersampled_like_a_markers():
    # A black square with one light square inside, on a print as bright as its quiet zone:
    # the darkness is exactly the black area (a point-sampled edge would be off by its jaggies).
    single = LookAlike("single", 0.0, 0.0, 1.0, rotation_deg=17, rects=((0.2, 0.3, 0.55, 0.65),),
                       quiet_zone_cells=2.0)
    image = render_view(CAM, [], seed=0, ground=flat(), lookalikes=[single]).image[..., 1].astype(float)
    r, c = pixel(0.0, 0.0)
    half = int(0.5 * math.sqrt(2) / GSD) + 3  # the turned square, within the print
    dark = (235.0 - image[r - half:r + half + 1, c - half:c + half + 1]) / (235.0 - 20.0)
    assert dark.sum() == pytest.approx((1.0 - 0.35**2) / GSD**2, rel=5e-3)
    assert len(np.unique(image)) > 10


@pytest.mark.parametrize("kind", LOOKALIKE_KINDS)
def test_random_lookalikes_are_deterministic(kind):
    a = random_lookalike(np.random.default_rng(5), 1.0, 2.0, 0.7, kind=kind, foreign=["DICT_5X5_50"])
    b = random_lookalike(np.random.default_rng(5), 1.0, 2.0, 0.7, kind=kind, foreign=["DICT_5X5_50"])
    assert a == b and a.kind == kind
    value, covered = a.shade(np.array([1.0, 50.0]), np.array([2.0, 50.0]))
    assert covered.tolist() == [True, False]


def test_cluttered_views_are_deterministic_and_seeded():
    rng = np.random.default_rng(1)
    looks = [random_lookalike(rng, x, -1.2, 0.6, kind=k) for x, k in zip((-2.0, -0.7, 0.6, 1.9), LOOKALIKE_KINDS)]
    stones = [Stone(0.55, 0.3, 0.1, seed=1), Stone(-1.5, 1.0, 0.2, seed=2, elongation=1.4)]
    effects = Effects(blur_sigma=0.5, noise_sigma=2.0, jpeg_quality=90, sun_burn=SUN_BURN["mild"])

    def render(seed):
        return render_view(CAM, [marker(x=0.0, y=0.8, side_m=0.8)], seed=seed, occluders=stones, lookalikes=looks,
                           effects=effects).image

    a, b, c = render(3), render(3), render(4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_no_clutter_or_clutter_off_image_leaves_the_image_unchanged():
    specs = [marker(x=-1.0, y=0.3, rotation_deg=10), marker(marker_id=7, x=1.2, y=-0.4, side_m=0.7)]
    effects = Effects(blur_sigma=0.5, noise_sigma=2.0, jpeg_quality=90)
    plain = render_view(CAM, specs, seed=6, effects=effects)
    empty = render_view(CAM, specs, seed=6, effects=effects, occluders=(), lookalikes=())
    far = render_view(CAM, specs, seed=6, effects=effects, occluders=[Stone(30.0, 0.0, 0.2)],
                      lookalikes=[random_lookalike(np.random.default_rng(0), 0.0, 40.0, 0.8)])
    assert np.array_equal(plain.image, empty.image) and np.array_equal(plain.image, far.image)
    assert plain.markers == empty.markers == far.markers and plain.lookalikes == ()
    assert len(far.lookalikes) == 1 and not far.lookalikes[0].visible
